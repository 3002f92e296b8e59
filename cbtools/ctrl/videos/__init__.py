"""Demonstration videos and target scenes (stages render-demos and make-scenes, §3.4.3,
Fig 3.22): the scenes (`scene`), the pybullet renderer of the two fixed views and the tile read
back from a frame (`render`), the videos sampled from demonstrations (`videos`), and their log
IO (`logio`), which translation and policy read.
"""
