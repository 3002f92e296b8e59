"""The 2D pose estimator (§2.4.1, trained as §2.4.4 says): the stages train-2d and infer-2d train
the stacked hourglass (net.py) on crops of annotated images (data.py, crops.py, augment.py) with
Gaussian heatmap targets (heatmaps.py, Eq 2.1), and estimate /pose2d/keypoints with DARK decoding
and a second pass for unannotated images (estimator.py)."""
