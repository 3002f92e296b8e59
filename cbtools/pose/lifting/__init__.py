"""2D-to-3D lifting (§2.4.2): the stages train-3d and infer-3d train the lifting network of
Martinez et al. (net.py) on 2D keypoints with their scores (lift.py: inputs, augmentation,
training, inference; Eq 2.2) and lift /pose2d/keypoints to /pose3d/keypoints; logio.py joins the
estimate logs on log time and reads and writes the models and 3D estimates (fusion uses it too)."""
