"""Demonstration alignment (stage align, §3.5.1): RDP simplification, resampling to n points
that keeps the key points, and multivariate DTW onto a common reference (`align`).
"""
