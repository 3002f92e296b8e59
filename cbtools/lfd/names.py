"""Topic, frame and type names of the simulated LfD stages, used by stages, views and tests,
and the names of the visual method's logs (run-ctrl, translate) that lfd-experiment's report
reads (cbtools.lfd.experiment.tables; CTRL writes them with these names)."""

WORLD_FRAME = "world"
POSE_TYPE = "geometry_msgs/msg/PoseStamped"
JOINT_TYPE = "sensor_msgs/msg/JointState"
STRING_TYPE = "std_msgs/msg/String"
TRIAL_TYPE = "cbtools_msgs/msg/TrialResult"
SUMMARY_TYPE = "cbtools_msgs/msg/TrialSummary"

DEMO_TOPIC = "/demos/{name}/ee_pose"
DEMO_GLOB = "/demos/*/ee_pose"
TRAJECTORY_TOPIC = "/trajectory/ee_pose"
JOINTS_SUFFIX = "joint_states"
UNREACHABLE_SUFFIX = "ik_unreachable"
JOINTS_GLOB = "*/joint_states"
TRIAL_TOPIC = "/trials/{method}/result"
TRIAL_GLOB = "/trials/*/result"
SUMMARY_TOPIC = "/trials/{method}/summary"
TRIAL_PATH_TOPIC = "/trials/{method}/{index}/ee_pose"
TABLE_TOPIC = "/experiment/table"
SCENE_RECORD = "cbtools.scene"
"""MCAP metadata record: the scene (CellSpec JSON) a log was made for."""


def sibling(topic: str, suffix: str) -> str:
    """'/trajectory/ee_pose' -> '/trajectory/<suffix>' (the last path element replaced)."""
    head = topic.rsplit("/", 1)[0]
    return f"{head}/{suffix}"
TRAJECTORY_RECORD = "cbtools.trajectory"
"""MCAP metadata record the ik stage carries from its input: {"method": the reproduce method}."""

CTRL_METHOD = {1: "ctrl", 2: "ctrl_new"}
"""run-ctrl's trial method per scene phase: its TrialResult on TRIAL_TOPIC, its TrialSummary on
SUMMARY_TOPIC of that method (the CTRL rows of Table 3.4 / Table 3.5)."""
TRANSLATION_TYPE = "cbtools_msgs/msg/TranslationResult"
TRANSLATION_TOPIC = "/translation/result"
"""translate's results, one per (scene, view, source), counted by Table 3.3."""
