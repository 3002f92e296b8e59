"""Pose estimation of articulated construction machines (Chapter 2): datasets, annotation.

Stages live in ``cbtools.pose.stages``; their commands in ``cbtools.pose.commands``.
"""
