"""score-pose: pose estimates against the truth, in the layout of §2.6 (Tables 2.3-2.6, Fig
2.21/2.22/2.25), as one JSON-able result, printed tables and per-frame error series.

Truth (the first log, an annotated collection): ``/pose/keypoints3d`` (optical frame, m) and
``/pose/keypoints2d`` (px, visibility), ``/camera/camera_info`` (focal length for px -> mm),
``/tf`` (``world_T_camera_optical``: the Z-up frame of Table 2.6 and the protocol figures;
the machine's base stands at the world origin with the world's axes on both rigs),
``/capture`` (``camera_mode``: the Table 2.6 groups) and, on a protocol log, ``/occlusion``.

Estimates: every topic of ``ESTIMATE_TOPICS`` in any input log (the truth log included),
matched to the truth frames by log time. Labels: ``vision2d`` (/pose2d), ``vision`` (/pose3d),
``imu`` (/pose_imu), and for /pose_fused the ``method`` parameter of the log's provenance
(``ekf``, ``dnn``; ``fused`` when it has none); a repeated label gets ``-2``, ``-3``...

* Table 2.3 (2D sources): ``metrics.table_2_3``, truth keypoints inside the image
  (visibility != outside) scored, occluded ones included (the seed scores its occluded
  buckets); mm = px x z / f at the keypoint's true depth z, f = (fx + fy) / 2.
* Table 2.4: as the seed (§2.6.1, "the error percentage of the predicted component length"
  of the 2D network), from the 2D estimates in px; ``table_2_4_3d`` adds the same figure of
  the 3D estimates (lengths in m), labelled, beyond the seed.
* Table 2.5 (3D sources): ``metrics.table_2_5``, cabin-aligned, the cabin not scored.
* Table 2.6 (3D sources): bucket-tip |error| per world axis X, Y, Z (cabin-aligned, as
  Table 2.5) per ``camera_mode``; the seed's drone angles are drone45/70/90. The seed scored
  its site drones against the IMU pose; here the truth is the simulation's.
* Protocol (truth with /occlusion): per point 1..n the bucket X/Y/Z error averaged over the
  repeats, per 3D source; ``mean`` over all scored frames and ``cumulative``, the running
  sum over the points of the per-point means (Fig 2.22; a point with no estimate adds 0 and
  has n = 0). All protocol frames are scored whatever ``split`` says (the seed's 160 images).

Split: ``test`` = is_validation true, ``train`` false, ``all``; ``auto`` = test where the truth
has test frames, else all.

Reading the logs and writing the errors log: logio.py; the printed tables: report.py.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cbtools.errors import BadInput
from cbtools.pose import constants as C
from cbtools.pose import metrics

SCORED = [k for k in C.KEYPOINTS if k != "cabin"]


def error_topic(label: str, what: str) -> str:
    """Per-frame error series: /score/<label>/{error_px, error_mm, bucket_xyz_mm}."""
    return f"/score/{label}/{what}"


@dataclass
class Truth:
    path: Path
    t_ns: np.ndarray
    uv: np.ndarray              # (N, K, 2) px
    inside: np.ndarray          # (N, K) truth keypoint inside the image
    xyz: np.ndarray | None      # (N, K, 3) m, optical frame
    focal: np.ndarray           # (N,) px, NaN without camera info
    world_T_opt: np.ndarray     # (N, 4, 4), NaN without /tf
    mode: np.ndarray            # (N,) camera_mode
    point: np.ndarray           # (N,) protocol point, 0 = none
    is_val: np.ndarray
    machine: str = ""


@dataclass
class Source:
    label: str
    topic: str
    log: Path
    method: str
    rows: np.ndarray            # (N,) row of the truth frame in the estimate, -1 none
    points: np.ndarray          # (N, K, D) aligned to the truth frames

    @property
    def three(self) -> bool:
        return self.points.shape[2] == 3


@dataclass
class Scored:
    truth: Truth
    sources: list[Source]
    result: dict
    series: list[tuple[int, str, list[str], np.ndarray]] = field(default_factory=list)
    """(t_ns, topic, names, values) per-frame errors."""

    def headline(self) -> dict:
        out = {"frames": self.result["frames_scored"], "split": self.result["split"]}
        for label, r in self.result["table_2_3"].items():
            out[f"{label}_mm"], out[f"{label}_pck"] = r["mm_all"], r["pck_all"]
        for label, r in self.result["table_2_5"].items():
            out[f"{label}_3d_mm"] = r["mm_all"]
        for label, r in (self.result.get("protocol") or {}).get("methods", {}).items():
            out[f"{label}_bucket_mm"] = r["mean"]["xyz"]
        return out


def _f(x):
    """Float or None (JSON has no NaN)."""
    x = float(x)
    return x if np.isfinite(x) else None


def _per_kp(values, names=C.KEYPOINTS) -> dict:
    return {k: _f(v) for k, v in zip(C.KEYPOINTS, values) if k in names}


def _world(T: np.ndarray, p: np.ndarray) -> np.ndarray:
    return np.einsum("nij,nkj->nki", T[:, :3, :3], p) + T[:, None, :3, 3]


def select(truth: Truth, split: str) -> tuple[np.ndarray, str]:
    """(mask of the frames Tables 2.3-2.6 score, the split used)."""
    if split == "auto":
        split = "test" if truth.is_val.any() else "all"
    mask = {"test": truth.is_val, "train": ~truth.is_val}.get(split, np.ones(len(truth.t_ns), bool))
    if not mask.any():
        raise BadInput(f"--split {split}: the truth {truth.path} has no {split} frames "
                       "(is_validation decides; try --split all)")
    return mask, split


def score(truth: Truth, sources: list[Source], split: str = "auto", alpha: float = 0.5) -> Scored:
    sel, used = select(truth, split)
    res: dict = {"truth": str(truth.path), "machine": truth.machine, "split": used,
                 "frames": len(truth.t_ns), "frames_scored": int(sel.sum()), "alpha": alpha,
                 "estimates": {s.label: {"topic": s.topic, "log": str(s.log), "method": s.method,
                                         "frames": int((s.rows[sel] >= 0).sum())} for s in sources},
                 "table_2_3": {}, "table_2_4": {}, "table_2_4_3d": {}, "table_2_5": {},
                 "table_2_6": {}, "protocol": None}
    series: list = []
    has_pose = np.isfinite(truth.world_T_opt).all(axis=(1, 2))
    depth = truth.xyz[..., 2] if truth.xyz is not None else np.full(truth.uv.shape[:2], np.nan)
    for s in sources:
        have = s.rows >= 0
        if not s.three:
            e = metrics.table_2_3(s.points[sel], truth.uv[sel], depth[sel], truth.focal[sel],
                                  truth.inside[sel], alpha)
            res["table_2_3"][s.label] = {"px": _per_kp(e.px), "mm": _per_kp(e.mm),
                                         "px_all": _f(e.px_all), "mm_all": _f(e.mm_all),
                                         "pck": _per_kp(e.pck), "pck_all": _f(e.pck_all),
                                         "n": {k: int(v) for k, v in zip(C.KEYPOINTS, e.n)}}
            lengths = metrics.table_2_4(s.points[sel], truth.uv[sel])
            res["table_2_4"][s.label] = dict(zip(metrics.COMPONENTS, map(_f, lengths)))
            err = np.where(truth.inside, metrics.errors_px(s.points, truth.uv), np.nan)
            series += [(int(t), error_topic(s.label, "error_px"), list(C.KEYPOINTS), err[i])
                       for i, t in enumerate(truth.t_ns) if have[i]]
            continue
        if truth.xyz is None:
            continue
        e3 = metrics.table_2_5(s.points[sel], truth.xyz[sel])
        res["table_2_5"][s.label] = {"mm": _per_kp(e3.mm, SCORED), "mm_all": _f(e3.mm_all),
                                     "n": {k: int(v) for k, v in zip(C.KEYPOINTS, e3.n) if k in SCORED}}
        res["table_2_4_3d"][s.label] = dict(zip(metrics.COMPONENTS, map(
            _f, metrics.table_2_4(s.points[sel], truth.xyz[sel]))))
        aligned = metrics.cabin_aligned(s.points, truth.xyz)
        err3 = np.linalg.norm(aligned - truth.xyz, axis=-1)[:, 1:] * 1000.0
        series += [(int(t), error_topic(s.label, "error_mm"), SCORED, err3[i])
                   for i, t in enumerate(truth.t_ns) if have[i]]
        if not has_pose.any():
            continue
        est_w, tru_w = _world(truth.world_T_opt, s.points), _world(truth.world_T_opt, truth.xyz)
        bxyz = metrics.bucket_xyz_error(est_w, tru_w)                          # (N, 3) mm
        series += [(int(t), error_topic(s.label, "bucket_xyz_mm"), ["x", "y", "z"], bxyz[i])
                   for i, t in enumerate(truth.t_ns) if have[i] and has_pose[i]]
        g = sel & has_pose
        if g.any():
            groups = metrics.table_2_6(est_w[g], tru_w[g], truth.mode[g].astype(str))
            res["table_2_6"][s.label] = {
                str(k): {"x": _f(v[0]), "y": _f(v[1]), "z": _f(v[2]),
                         "n": int(np.isfinite(bxyz[g][truth.mode[g] == k]).all(axis=1).sum())}
                for k, v in groups.items()}
        if (truth.point > 0).any():
            res["protocol"] = _protocol(res["protocol"], truth, s.label,
                                        np.where(has_pose[:, None], bxyz, np.nan))
    return Scored(truth, sources, res, sorted(series, key=lambda r: (r[0], r[1])))


def _protocol(prev: dict | None, truth: Truth, label: str, bxyz: np.ndarray) -> dict:
    """Fig 2.21/2.22/2.25: per protocol point the bucket X/Y/Z error over the repeats."""
    points = np.arange(1, int(truth.point.max()) + 1)
    out = prev or {"points": points.tolist(),
                   "repeats": int(max((truth.point == p).sum() for p in points)), "methods": {}}
    on = truth.point > 0
    per = np.full((len(points), 3), np.nan)
    n = np.zeros(len(points), dtype=int)
    for i, p in enumerate(points):
        e = bxyz[truth.point == p]
        ok = np.isfinite(e).all(axis=1)
        n[i] = int(ok.sum())
        if ok.any():
            per[i] = e[ok].mean(axis=0)
    ok = np.isfinite(bxyz[on]).all(axis=1)
    mean = bxyz[on][ok].mean(axis=0) if ok.any() else np.full(3, np.nan)
    cum = np.nancumsum(per, axis=0)
    out["methods"][label] = {
        **{ax: [_f(v) for v in per[:, j]] for j, ax in enumerate("xyz")}, "n": n.tolist(),
        "mean": {**{ax: _f(mean[j]) for j, ax in enumerate("xyz")}, "xyz": _f(mean.mean())},
        "cumulative": {ax: [_f(v) for v in cum[:, j]] for j, ax in enumerate("xyz")}}
    return out
