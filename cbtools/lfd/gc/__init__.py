"""The generalized cylinder (stage gc, §3.5.1-3.5.3, Eq 3.11-3.12, 3.16-3.19): directrix,
rotation-minimizing frames, cross-sections (`sections`), insertion point and critical
orientations (`gc`); `logio` is the GeneralizedCylinder message and the topics of the GC
stages (align, gc, reproduce, refine).
"""
