"""Keypoint annotation from ground truth: projection, visibility, bounding box, scale.

Visibility is decided from the rendered label image and depth, never guessed:

* 0 (outside) — the keypoint is behind the camera or projects outside the image;
* 2 (visible) — at its pixel the renderer shows either one of the keypoint's own links (it
  lies inside them: a pin inside the boom/stick overlap) no more than ``radius`` in front
  of it, or a surface that is not in front of it by more than ``tol`` (nothing hides it);
* 1 (occluded) — anything else: a truck, a mound, the ground, or another part of the
  machine lies in front of it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cbtools.pose.constants import SCALE_REFERENCE_PX, VIS_OCCLUDED, VIS_OUTSIDE, VIS_VISIBLE
from cbtools.sim.camera import project


@dataclass(frozen=True)
class FrameAnnotation:
    """Annotation of one image. K keypoints."""

    uv: np.ndarray           # (K, 2) px, NaN behind the camera
    xyz: np.ndarray          # (K, 3) m in the camera optical frame
    visibility: np.ndarray   # (K,) uint8 VIS_*
    bbox: np.ndarray         # (4,) px x_min, y_min, x_max, y_max; NaN if nothing seen
    objpos: np.ndarray       # (2,) px bbox centre
    scale: float             # bbox height / 200 px

    @property
    def sees_machine(self) -> bool:
        return bool(np.isfinite(self.bbox).all())


def pixel_of(uv: np.ndarray, width: int, height: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nearest pixel (col, row) of each projection and whether it lies in the image."""
    finite = np.isfinite(uv).all(axis=1)
    col = np.where(finite, np.round(np.nan_to_num(uv[:, 0])), -1).astype(int)
    row = np.where(finite, np.round(np.nan_to_num(uv[:, 1])), -1).astype(int)
    inside = finite & (col >= 0) & (col < width) & (row >= 0) & (row < height)
    return col, row, inside


def visibility(uv: np.ndarray, z: np.ndarray, depth: np.ndarray, labels: np.ndarray,
               owners: list[set[int]], radius: np.ndarray, tol: float = 0.05) -> np.ndarray:
    """Visibility codes (K,) of keypoints at uv (K, 2) px and optical depth z (K,) m.

    depth  : (H, W) m along optical z, 0 where nothing was rendered.
    labels : (H, W) label ids; owners[k] are the ids of keypoint k's own links.
    radius : (K,) m, how far in front of a keypoint its own links' surface may lie.
    """
    h, w = labels.shape
    col, row, inside = pixel_of(uv, w, h)
    out = np.full(len(uv), VIS_OUTSIDE, dtype=np.uint8)
    for k in np.flatnonzero(inside & (z > 0)):
        d = float(depth[row[k], col[k]])
        d = np.inf if d <= 0 else d
        own = int(labels[row[k], col[k]]) in owners[k]
        seen = (own and d >= z[k] - radius[k]) or d >= z[k] - tol
        out[k] = VIS_VISIBLE if seen else VIS_OCCLUDED
    return out


def bounding_box(labels: np.ndarray, machine_ids: np.ndarray, uv: np.ndarray,
                 vis: np.ndarray) -> np.ndarray:
    """(4,) px box around the machine's rendered pixels and its in-image keypoints."""
    mask = np.isin(labels, machine_ids)
    rows, cols = np.nonzero(mask)
    xs = list(cols.astype(float))
    ys = list(rows.astype(float))
    if xs:
        xs, ys = [min(xs), max(xs)], [min(ys), max(ys)]
    inside = vis != VIS_OUTSIDE
    xs += list(uv[inside, 0])
    ys += list(uv[inside, 1])
    if not xs:
        return np.full(4, np.nan)
    h, w = labels.shape
    return np.array([max(min(xs), 0.0), max(min(ys), 0.0), min(max(xs), w - 1.0), min(max(ys), h - 1.0)])


def annotate_frame(points_optical: np.ndarray, P: np.ndarray, depth: np.ndarray,
                   labels: np.ndarray, owners: list[set[int]], radius: np.ndarray,
                   machine_ids: np.ndarray) -> FrameAnnotation:
    """Annotate one image from its keypoints in the optical frame (K, 3) m and CameraInfo P."""
    uv, z = project(P, points_optical)
    vis = visibility(uv, z, depth, labels, owners, radius)
    bbox = bounding_box(labels, machine_ids, uv, vis)
    if np.isfinite(bbox).all():
        objpos = np.array([(bbox[0] + bbox[2]) / 2, (bbox[1] + bbox[3]) / 2])
        scale = float((bbox[3] - bbox[1] + 1.0) / SCALE_REFERENCE_PX)
    else:
        objpos, scale = np.full(2, np.nan), 0.0
    return FrameAnnotation(uv, np.asarray(points_optical, dtype=np.float64), vis, bbox, objpos, scale)


def split_runs(runs: np.ndarray, val_fraction: float, rng: np.random.Generator) -> set[int]:
    """Runs (camera poses) held out for validation: no camera pose is in both splits."""
    unique = np.unique(runs)
    n_val = int(round(val_fraction * len(unique)))
    if val_fraction > 0 and n_val == 0 and len(unique) > 1:
        n_val = 1
    return {int(r) for r in rng.permutation(unique)[:n_val]}
