"""Topic, type and record names of the CTRL stages (render-demos, make-scenes, train-ctrl,
translate, train-policy, run-ctrl), used by the stages, the view and the tests. The names of
what lfd-experiment's report reads (translate's TranslationResult, run-ctrl's trials per
phase) are in cbtools.lfd.names, with the other trial names."""

IMAGE_TYPE = "sensor_msgs/msg/Image"
SCENE_TYPE = "cbtools_msgs/msg/CtrlScene"
POSE_TYPE = "geometry_msgs/msg/PoseStamped"
METRIC_TYPE = "sensor_msgs/msg/JointState"
"""Training curves: one JointState per step, name = [metric], position = [value]."""

VIEWS = ("iso", "bottom")
"""The two fixed viewpoints of Fig 3.22."""

VIDEO_TOPIC = "/video/{demo}/{view}/image_raw"
VIDEO_INFO_TOPIC = "/video/{demo}/info"
SCENE_IMAGE_TOPIC = "/scene/{scene}/{view}/image_raw"
SCENE_INFO_TOPIC = "/scene/{scene}/info"
TRANSLATED_TOPIC = "/translated/{scene}/{view}/{source}/image_raw"
"""source: 'mean' (the mean over demonstrations) or a demonstration's name (translated singly)."""
TRAIN_TOPIC = "/train/{metric}"
EXECUTED_TOPIC = "/executed/{scene}/{view}/image_raw"
"""run-ctrl: what the camera sees while the policy executes, at the policy's steps."""
TILE_PATH_TOPIC = "/executed/{scene}/tile_pose"

MODEL_KIND = "ctrl"
POLICY_KIND = "ctrl_policy"
