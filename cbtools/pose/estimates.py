"""Keypoint logs in and out: the one place the estimators read and write Keypoints2D/3D.

Every pose estimator writes one message per image, at the image's log time and stamp:

* 2D (``/pose2d/keypoints``, ``/pose/keypoints2d`` for the annotation): ``Keypoints2D``, x, y
  in px of the original image;
* 3D (``/pose3d/keypoints``, ``/pose_imu/keypoints``, ``/pose_fused/keypoints``,
  ``/pose/keypoints3d`` for the truth): ``Keypoints3D``, x, y, z in m in the camera optical
  frame, u, v their projection in px (NaN where the camera model is unknown).

A missing keypoint is NaN with score 0. ``is_validation`` and ``run`` are copied from the
annotation of the same image where the input has one (so the split travels with the
estimate), else false and 0.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cbtools.errors import BadInput
from cbtools.pose import constants as C
from cbtools.pose import messages as M

K = len(C.KEYPOINTS)


@dataclass
class Keypoints:
    """The keypoint messages of one topic, one row per message, in log-time order."""

    path: Path
    topic: str
    t_ns: np.ndarray
    """(N,) int64 log time of each message (= the image's)."""
    xy: np.ndarray
    """(N, K, 2) px: Keypoints2D x, y, or Keypoints3D u, v."""
    xyz: np.ndarray | None
    """(N, K, 3) m in the camera optical frame (Keypoints3D), else None."""
    score: np.ndarray
    """(N, K) confidence; 0 where missing. Logs written before the field: 1 where finite."""
    is_val: np.ndarray
    """(N,) bool, the validation/test split."""
    run: np.ndarray
    """(N,) int, collection run (camera pose)."""
    visibility: np.ndarray | None = None
    """(N, K) uint8 VIS_* (Keypoints2D), else None."""
    bbox: np.ndarray | None = None
    """(N, 4) px (Keypoints2D), else None."""
    image_topic: tuple[str, ...] = ()
    """Keypoints2D image_topic of each message."""

    def __len__(self) -> int:
        return len(self.t_ns)

    @property
    def points(self) -> np.ndarray:
        """xyz for 3D keypoints, xy for 2D."""
        return self.xy if self.xyz is None else self.xyz

    def aligned(self, t_ns: np.ndarray) -> Keypoints:
        """These keypoints at the log times ``t_ns`` (M,), missing rows where there are none."""
        return self.take(self.index_of(t_ns), t_ns)

    def index_of(self, t_ns: np.ndarray) -> np.ndarray:
        """(M,) row of each log time in ``t_ns`` (M,), -1 where this topic has none."""
        t = np.asarray(t_ns, dtype=np.int64)
        pos = np.clip(np.searchsorted(self.t_ns, t), 0, max(len(self.t_ns) - 1, 0))
        hit = (len(self.t_ns) > 0) & (self.t_ns[pos] == t) if len(self.t_ns) else np.zeros(len(t), bool)
        return np.where(hit, pos, -1)

    def take(self, rows: np.ndarray, t_ns: np.ndarray | None = None) -> Keypoints:
        """The rows ``rows`` (M,), -1 giving an all-missing row (NaN, score 0), at log times
        ``t_ns`` (M,) (default: the rows' own, -1 for a missing row)."""
        rows = np.asarray(rows, dtype=np.int64)
        ok = rows >= 0
        r = np.where(ok, rows, 0)

        def pick(a, fill):
            if a is None:
                return None
            if not len(a):
                return np.full((len(rows),) + a.shape[1:], fill, dtype=a.dtype)
            out = a[r].copy()
            out[~ok] = fill
            return out

        times = pick(self.t_ns, -1) if t_ns is None else np.asarray(t_ns, dtype=np.int64)
        return Keypoints(self.path, self.topic, times, pick(self.xy, np.nan),
                         pick(self.xyz, np.nan), pick(self.score, 0.0), pick(self.is_val, False),
                         pick(self.run, 0), pick(self.visibility, 0), pick(self.bbox, np.nan),
                         tuple(self.image_topic[i] if o else "" for i, o in zip(r, ok))
                         if self.image_topic else ())


def _array(msg, field: str, here: str) -> np.ndarray:
    a = np.asarray(getattr(msg, field), dtype=np.float64).reshape(-1)
    if len(a) != K:
        raise BadInput(f"{here}: field '{field}' has {len(a)} values; expected {K}, one per keypoint "
                       f"({', '.join(C.KEYPOINTS)})")
    return a


def read_keypoints(reader, topic: str, dims: int | None = None, required: bool = True) -> Keypoints | None:
    """The Keypoints2D (dims 2) or Keypoints3D (dims 3) messages on ``topic`` of an open
    `cbtools.log.LogReader`. BadInput, one sentence, for a wrong type, other keypoint names or
    a wrong number of values; None (or BadInput if ``required``) when the topic is absent."""
    if topic not in reader.topics():
        if required:
            want = {2: "cbtools_msgs/msg/Keypoints2D", 3: "cbtools_msgs/msg/Keypoints3D"}.get(dims, "keypoints")
            raise BadInput(f"{reader.path}: no topic {topic} ({want}); it has: "
                           f"{', '.join(reader.topics()) or 'no topics'}")
        return None
    schema = {2: M.KP2D, 3: M.KP3D}.get(dims)
    if schema is None:
        ch = reader.require(topic)
        schema = ch.schema if ch.schema in (M.KP2D, M.KP3D) else M.KP2D
    reader.require(topic, schema)
    three = schema == M.KP3D
    t, xy, xyz, score, is_val, run, vis, bbox, img = [], [], [], [], [], [], [], [], []
    for m in reader.messages(topic):
        here = M.where(reader.path, topic, m.log_time_ns)
        msg = m.msg
        names = tuple(msg.names)
        if names != C.KEYPOINTS:
            raise BadInput(f"{here}: keypoint names are {', '.join(names) or 'none'}; expected "
                           f"{', '.join(C.KEYPOINTS)} in that order")
        t.append(m.log_time_ns)
        if three:
            xy.append(np.stack([_array(msg, "u", here), _array(msg, "v", here)], axis=1))
            xyz.append(np.stack([_array(msg, f, here) for f in "xyz"], axis=1))
        else:
            xy.append(np.stack([_array(msg, "x", here), _array(msg, "y", here)], axis=1))
            v = msg.visibility
            v = np.frombuffer(bytes(v), np.uint8) if isinstance(v, (bytes, bytearray, memoryview)) else v
            vis.append(np.asarray(v, dtype=np.uint8).reshape(-1))
            if len(vis[-1]) != K:
                raise BadInput(f"{here}: field 'visibility' has {len(vis[-1])} values; expected {K}, "
                               "one per keypoint")
            bbox.append(np.asarray(msg.bbox, dtype=np.float64).reshape(4))
            img.append(str(msg.image_topic))
        pts = xyz[-1] if three else xy[-1]
        if hasattr(msg, "score") and len(np.asarray(msg.score).reshape(-1)):
            s = _array(msg, "score", here)
        else:
            s = np.isfinite(pts).all(axis=1).astype(np.float64)
        score.append(np.where(np.isfinite(pts).all(axis=1), s, 0.0))
        is_val.append(bool(msg.is_validation))
        run.append(int(msg.run))
    n = len(t)
    order = np.argsort(np.asarray(t, dtype=np.int64), kind="stable")

    def arr(rows, shape, dtype=np.float64):
        a = np.asarray(rows, dtype=dtype).reshape((n,) + shape)
        return a[order]

    return Keypoints(Path(reader.path), topic, arr(t, (), np.int64), arr(xy, (K, 2)),
                     arr(xyz, (K, 3)) if three else None, arr(score, (K,)),
                     arr(is_val, (), bool), arr(run, (), np.int64),
                     None if three else arr(vis, (K,), np.uint8),
                     None if three else arr(bbox, (4,)),
                     tuple(img[i] for i in order) if img else ())


def _bbox(xy: np.ndarray) -> np.ndarray:
    ok = np.isfinite(xy).all(axis=1)
    if not ok.any():
        return np.full(4, np.nan)
    p = xy[ok]
    return np.array([p[:, 0].min(), p[:, 1].min(), p[:, 0].max(), p[:, 1].max()])


def keypoints2d_estimate(t_ns: int, xy: np.ndarray, score: np.ndarray, image_topic: str,
                         is_val: bool = False, run: int = 0) -> dict:
    """A Keypoints2D message of an estimate: xy (K, 2) original px (NaN missing), score (K,).

    visibility is 2 where there is an estimate and 0 where not; bbox, objpos and scale are
    those of the estimated keypoints (MPII convention)."""
    xy = np.asarray(xy, dtype=np.float64).reshape(K, 2)
    ok = np.isfinite(xy).all(axis=1)
    box = _bbox(xy)
    return {"header": M.header(t_ns, C.CAMERA_OPTICAL_FRAME), "names": list(C.KEYPOINTS),
            "x": xy[:, 0], "y": xy[:, 1],
            "visibility": np.where(ok, C.VIS_VISIBLE, C.VIS_OUTSIDE).astype(np.uint8),
            "bbox": box, "objpos": np.array([(box[0] + box[2]) / 2, (box[1] + box[3]) / 2]),
            "scale": float((box[3] - box[1]) / C.SCALE_REFERENCE_PX) if ok.any() else float("nan"),
            "is_validation": bool(is_val), "run": int(run), "image_name": "",
            "image_topic": image_topic,
            "score": np.where(ok, np.nan_to_num(np.asarray(score, dtype=np.float64).reshape(K)), 0.0)}


def keypoints3d_estimate(t_ns: int, xyz: np.ndarray, score: np.ndarray, P: np.ndarray | None = None,
                         is_val: bool = False, run: int = 0) -> dict:
    """A Keypoints3D message of an estimate: xyz (K, 3) m in the camera optical frame (NaN
    missing), score (K,); u, v projected with the 3x4 (or 3x3) camera matrix P if given."""
    xyz = np.asarray(xyz, dtype=np.float64).reshape(K, 3)
    ok = np.isfinite(xyz).all(axis=1)
    uv = project_optical(xyz, P) if P is not None else np.full((K, 2), np.nan)
    return {"header": M.header(t_ns, C.CAMERA_OPTICAL_FRAME), "names": list(C.KEYPOINTS),
            "u": uv[:, 0], "v": uv[:, 1], "x": xyz[:, 0], "y": xyz[:, 1], "z": xyz[:, 2],
            "is_validation": bool(is_val), "run": int(run),
            "score": np.where(ok, np.nan_to_num(np.asarray(score, dtype=np.float64).reshape(K)), 0.0)}


def project_optical(xyz: np.ndarray, P: np.ndarray) -> np.ndarray:
    """(..., 2) px of points (..., 3) in the optical frame through P (3x4 or 3x3); NaN behind
    the camera."""
    P = np.asarray(P, dtype=np.float64)
    Kmat = P[:, :3]
    x = np.asarray(xyz, dtype=np.float64)
    h = x @ Kmat.T
    if P.shape[1] == 4:
        h = h + P[:, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = h[..., :2] / h[..., 2:3]
    return np.where((h[..., 2:3] > 0) & np.isfinite(uv), uv, np.nan)


def write_estimates(w, topic: str, kp: Keypoints) -> None:
    """Write ``kp`` (2D when kp.xyz is None) on ``topic``; one message per row at kp.t_ns."""
    for i, t in enumerate(kp.t_ns):
        if kp.xyz is None:
            msg = keypoints2d_estimate(int(t), kp.xy[i], kp.score[i],
                                       kp.image_topic[i] if kp.image_topic else "",
                                       bool(kp.is_val[i]), int(kp.run[i]))
            w.write(topic, M.KP2D, msg, log_time_ns=int(t))
        else:
            msg = keypoints3d_estimate(int(t), kp.xyz[i], kp.score[i], None, bool(kp.is_val[i]),
                                       int(kp.run[i]))
            msg["u"], msg["v"] = kp.xy[i][:, 0], kp.xy[i][:, 1]
            w.write(topic, M.KP3D, msg, log_time_ns=int(t))
