"""Rerun renderers of the digital twin: virtual vs physical joint plots, both arms in 3D,
latency over time, PCA events and the run's message accounting."""
from __future__ import annotations

from cbtools.twin import constants as C
from cbtools.view.registry import blueprint, renderer

ARM_PERIOD_NS = 20_000_000
"""Draw each stick arm at most every 20 ms (50 Hz) of log time; plots keep every sample."""
_last_arm: dict[str, int] = {}
_SIDES = {C.TOPIC_VIRTUAL: ("virtual", [80, 160, 255]), C.TOPIC_PHYSICAL: ("physical", [255, 110, 0])}


def _robot(names) -> str:
    return "kr120" if "E1" in names else "kr5"


@renderer("sensor_msgs/msg/JointState", topics=[C.TOPIC_VIRTUAL, C.TOPIC_PHYSICAL])
def draw_twin_joints(rr, entity: str, msg, log_time_ns: int) -> None:
    """Only the twin's two joint streams: one plot per joint with both lines, and the arms."""
    side = _SIDES.get(entity)
    if side is None:
        return
    name, color = side
    names = list(msg.name)
    for n, v in zip(names, msg.position):
        rr.log(f"/twin/joints/{n}/{name}", rr.Scalars(float(v)))
    if log_time_ns - _last_arm.get(entity, -ARM_PERIOD_NS) < ARM_PERIOD_NS:
        return
    _last_arm[entity] = log_time_ns
    from cbtools.twin.kinematics import chain

    ch = chain(_robot(names))
    q = ch.home.copy()
    for n, v in zip(names, msg.position):
        q[C.FRAME_JOINTS.index(n)] = v
    pts = ch.joint_positions(q)
    rr.log(f"/twin/arms/{name}", rr.LineStrips3D([pts], colors=[color], radii=0.04))
    rr.log(f"/twin/arms/{name}/tool0", rr.Points3D(pts[-1:], colors=[color], radii=0.06))


@renderer("cbtools_msgs/msg/LatencySample")
def draw_latency(rr, entity: str, msg, log_time_ns: int) -> None:
    rr.log(f"{entity}/{msg.direction}_ms", rr.Scalars((msg.received_ns - msg.sent_ns) * 1e-6))


@renderer("cbtools_msgs/msg/PcaEvent")
def draw_pca(rr, entity: str, msg, log_time_ns: int) -> None:
    level = "WARN" if msg.event in (C.EV_TRIGGER, C.EV_SILENCE) else "INFO"
    text = f"{msg.event} at step {msg.step}"
    if msg.joint:
        text += f": {msg.joint} |virtual - physical| = {msg.diff:.4g} > {msg.threshold:.4g}"
    if msg.duration_ns:
        text += f" after {msg.duration_ns * 1e-6:.1f} ms"
    rr.log(f"{entity}/events", rr.TextLog(text, level=level))
    if msg.event == C.EV_TRIGGER:
        rr.log(f"{entity}/trigger_diff", rr.Scalars(float(msg.diff)))


@renderer("cbtools_msgs/msg/TwinStats")
def draw_stats(rr, entity: str, msg, log_time_ns: int) -> None:
    d = msg.to_dict()
    d.pop("header", None)
    rr.log(f"{entity}/summary", rr.TextDocument("\n".join(f"{k}: {v}" for k, v in d.items())))


@blueprint("twin-run")
def twin_blueprint(rrb, topics: list[str]):
    """Arms in 3D beside one plot per joint (virtual and physical lines), latency and PCA."""
    joints = [rrb.TimeSeriesView(origin=f"/twin/joints/{j}", name=j) for j in C.FRAME_JOINTS]
    return rrb.Blueprint(rrb.Horizontal(
        rrb.Vertical(rrb.Spatial3DView(origin="/twin/arms", name="virtual (blue) / physical (orange)"),
                     rrb.TimeSeriesView(origin=C.TOPIC_LATENCY, name="latency (ms)"),
                     rrb.TextLogView(origin=C.TOPIC_PCA, name="pose checking (Algorithm 5)")),
        rrb.Grid(*joints),
        column_shares=[2, 3]))
