"""Rerun drawing of the LfD types: the generalized cylinder as a mesh with its directrix, the
demonstrations it holds, the insertion point and the critical orientations; and, as an extra
to Rerun's own PoseStamped poses, the paths of `/demos/*/ee_pose`, `/aligned/*/ee_pose` and
`/trajectory/ee_pose`.
"""

from __future__ import annotations

import numpy as np

from cbtools.view.registry import finisher, renderer

MAX_RINGS = 240  # cross-sections drawn; a 1,500-ring tube adds nothing to the eye

TUBE_RGBA = (80, 160, 255, 90)
DIRECTRIX_RGB = (255, 255, 255)
DEMO_RGB = (255, 190, 60)
INSERTION_RGB = (230, 40, 40)
CRITICAL_RGB = (250, 120, 120)


def tube_mesh(boundaries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rings (R, A, 3) -> (vertices (R*A, 3), triangles (2*(R-1)*A, 3)) of a closed tube."""
    r, a, _ = boundaries.shape
    i = np.arange(r - 1)[:, None]
    j = np.arange(a)[None, :]
    v00 = i * a + j
    v01 = i * a + (j + 1) % a
    v10 = (i + 1) * a + j
    v11 = (i + 1) * a + (j + 1) % a
    tris = np.concatenate([np.stack([v00, v10, v11], -1), np.stack([v00, v11, v01], -1)], axis=1)
    return boundaries.reshape(-1, 3), tris.reshape(-1, 3).astype(np.uint32)


def _xyz(items) -> np.ndarray:
    return np.array([[p.x, p.y, p.z] for p in items], float).reshape(-1, 3)


@renderer("cbtools_msgs/msg/GeneralizedCylinder")
def draw_gc(rr, entity: str, msg, log_time_ns: int) -> None:
    directrix = _xyz(msg.directrix)
    n = len(directrix)
    a = len(msg.angles)
    rings = _xyz(msg.boundaries).reshape(n, a, 3)
    keep = np.unique(np.linspace(0, n - 1, min(n, MAX_RINGS)).round().astype(int))
    verts, tris = tube_mesh(rings[keep])
    rr.log(entity + "/tube", rr.Mesh3D(vertex_positions=verts, triangle_indices=tris,
                                       albedo_factor=TUBE_RGBA))
    rr.log(entity + "/directrix", rr.LineStrips3D([directrix], colors=[DIRECTRIX_RGB], radii=[0.002]))
    demos = np.asarray(msg.demos, float).reshape(-1, n, 7)
    if len(demos):
        rr.log(entity + "/demos", rr.LineStrips3D(list(demos[..., :3]), colors=[DEMO_RGB] * len(demos),
                                                  radii=[0.0015], labels=list(msg.demo_names) or None))
    ins = int(msg.insertion_index)
    rr.log(entity + "/insertion", rr.Points3D([directrix[ins]], colors=[INSERTION_RGB], radii=[0.012],
                                              labels=[f"insertion {ins}"]))
    crit = np.asarray(msg.critical_indices, int)
    if len(crit):
        quats = np.array([[q.x, q.y, q.z, q.w] for q in msg.critical_orientations], float)
        step = max(1, len(crit) // 12)  # a few orientation triads, not a thousand
        sel = np.arange(0, len(crit), step)
        rr.log(entity + "/critical", rr.Points3D(directrix[crit], colors=[CRITICAL_RGB], radii=[0.003]))
        rr.log(entity + "/critical_orientations",
               rr.Boxes3D(centers=directrix[crit[sel]], half_sizes=[[0.05, 0.05, 0.002]] * len(sel),
                          quaternions=[rr.Quaternion(xyzw=q) for q in quats[sel]],
                          colors=[CRITICAL_RGB]))


PATH_RGB = {"demos": (160, 160, 160), "aligned": DEMO_RGB, "trajectory": (60, 230, 90)}
PATH_CHUNK = 20  # poses per logged piece of path
_pending: dict[str, tuple[int, list[list[float]]]] = {}


@renderer("geometry_msgs/msg/PoseStamped", topics=["/demos/*", "/aligned/*", "/trajectory/*"])
def draw_lfd_path(rr, entity: str, msg, log_time_ns: int) -> None:
    """Demos, aligned demos and trajectories as paths growing over time (Rerun's own loader
    shows each PoseStamped as a pose only): a piece of line every PATH_CHUNK poses, joined to
    the previous piece; `flush_lfd_path` draws the rest after the stream's last message."""
    kind = entity.strip("/").split("/")[0]
    if kind not in PATH_RGB or not entity.endswith("ee_pose"):
        return
    p = msg.pose.position
    last_t, pts = _pending.get(entity, (log_time_ns, []))
    if last_t > log_time_ns:  # the same topic again, from another log
        pts = []
    pts.append([p.x, p.y, p.z])
    if len(pts) > PATH_CHUNK:
        rr.log(entity + "/path", rr.LineStrips3D([pts], colors=[PATH_RGB[kind]], radii=[0.002]))
        pts = pts[-1:]
    _pending[entity] = (log_time_ns, pts)


@finisher("geometry_msgs/msg/PoseStamped")
def flush_lfd_path(rr, entity: str) -> None:
    """The last (< PATH_CHUNK) poses of a path."""
    kind = entity.strip("/").split("/")[0]
    _, pts = _pending.pop(entity, (0, []))
    if kind in PATH_RGB and len(pts) > 1:
        rr.log(entity + "/path", rr.LineStrips3D([pts], colors=[PATH_RGB[kind]], radii=[0.002]))
