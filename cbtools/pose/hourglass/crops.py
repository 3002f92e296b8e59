"""Network crops: a square box around the machine, the image warped into it, and keypoints
mapped between original-image, crop and heatmap pixels.

Pixel convention everywhere (the one of ``Keypoints2D``): coordinate 0 is the centre of the
first pixel; pixel i covers [i - 0.5, i + 0.5]. A crop of side S covers [-0.5, S - 0.5].

A crop is a similarity transform ``crop_T_image`` (3, 3) acting on homogeneous pixel
coordinates: ``[u_c, v_c, 1] = crop_T_image @ [u, v, 1]``. The box's centre goes to the crop's
centre ((S - 1) / 2, (S - 1) / 2) and its side to S px; augmentation adds a rotation and a
scale about the same centre (``crop_transform``). The inverse maps are exact (a 3x3 inverse),
so original -> crop -> original returns the same pixels to rounding.

Heatmaps are the crop downsampled by S / Hm (4 for both presets); a heatmap pixel covers
S / Hm crop pixels, so ``u_h = (u_c + 0.5) * Hm / S - 0.5`` (not ``u_c * Hm / S``, which
would shift every keypoint by (S / Hm - 1) / 2 crop px).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from scipy.ndimage import gaussian_filter


@dataclass(frozen=True)
class Box:
    """A square crop box in original-image px."""

    cx: float
    """Centre column, px."""
    cy: float
    """Centre row, px."""
    side: float
    """Side length, px (> 0)."""


def crop_box(bbox: np.ndarray, image_size: tuple[int, int], pad: float = 1.25,
             fit: str = "pad") -> Box:
    """Square box around a machine's bounding box.

    bbox       : (4,) px x_min, y_min, x_max, y_max, inclusive pixel centres (Keypoints2D.bbox).
    image_size : (height, width) of the image, px.
    pad        : side = pad * max(bbox width, bbox height), pad >= 1.
    fit        : "pad": keep the box where it is; what lies outside the image is filled by
                 ``warp_image``. "shift": move the box inside the image where it fits (where
                 it is larger than the image it is centred on it), so less fill is seen.
    """
    b = np.asarray(bbox, dtype=np.float64)
    if b.shape != (4,) or not np.isfinite(b).all() or b[2] < b[0] or b[3] < b[1]:
        raise ValueError(f"bbox must be 4 finite px x_min <= x_max, y_min <= y_max, got {b.tolist()}")
    if not pad >= 1.0:
        raise ValueError(f"pad must be >= 1, got {pad}")
    if fit not in ("pad", "shift"):
        raise ValueError(f"fit must be 'pad' or 'shift', got {fit!r}")
    h, w = image_size
    # inclusive pixel centres: the box spans x_min - 0.5 .. x_max + 0.5
    side = pad * max(b[2] - b[0] + 1.0, b[3] - b[1] + 1.0)
    cx, cy = (b[0] + b[2]) / 2.0, (b[1] + b[3]) / 2.0
    if fit == "shift":
        cx, cy = _shift_inside(cx, side, w), _shift_inside(cy, side, h)
    return Box(float(cx), float(cy), float(side))


def _shift_inside(c: float, side: float, n: int) -> float:
    """Centre of a box of this side moved to lie within [-0.5, n - 0.5], or centred if larger."""
    lo, hi = -0.5 + side / 2.0, n - 0.5 - side / 2.0
    return (n - 1) / 2.0 if lo > hi else min(max(c, lo), hi)


def crop_transform(box: Box, size: int, rotation_deg: float = 0.0, scale: float = 1.0) -> np.ndarray:
    """crop_T_image (3, 3): original px -> crop px of a size x size crop of ``box``.

    rotation_deg : the image content turns by this angle (counter-clockwise on screen) about
                   the box centre.
    scale        : content magnification (> 1 zooms in: the crop sees a smaller box).
    """
    if not (box.side > 0 and size > 0 and scale > 0):
        raise ValueError(f"box side, crop size and scale must be > 0, got {box.side}, {size}, {scale}")
    s = scale * size / box.side
    # rows grow downward, so a counter-clockwise turn on screen is -theta in (u, v)
    t = -np.deg2rad(rotation_deg)
    c, sn = np.cos(t), np.sin(t)
    centre = (size - 1) / 2.0
    rot = np.array([[s * c, -s * sn], [s * sn, s * c]])
    m = np.eye(3)
    m[:2, :2] = rot
    # box centre -> crop centre
    m[:2, 2] = np.array([centre, centre]) - rot @ np.array([box.cx, box.cy])
    return m


def apply(points: np.ndarray, a_T_b: np.ndarray) -> np.ndarray:
    """Points (..., 2) px in frame b mapped to frame a by a_T_b (3, 3); NaN stays NaN."""
    p = np.asarray(points, dtype=np.float64)
    return p @ a_T_b[:2, :2].T + a_T_b[:2, 2]


def image_to_crop(points: np.ndarray, crop_T_image: np.ndarray) -> np.ndarray:
    """Original-image px (..., 2) -> crop px."""
    return apply(points, crop_T_image)


def crop_to_image(points: np.ndarray, crop_T_image: np.ndarray) -> np.ndarray:
    """Crop px (..., 2) -> original-image px (the exact inverse of image_to_crop)."""
    return apply(points, np.linalg.inv(crop_T_image))


def crop_to_heatmap(points: np.ndarray, crop_size: int, heatmap_size: int) -> np.ndarray:
    """Crop px (..., 2) -> heatmap px: u_h = (u_c + 0.5) * Hm / S - 0.5."""
    r = heatmap_size / crop_size
    return (np.asarray(points, dtype=np.float64) + 0.5) * r - 0.5


def heatmap_to_crop(points: np.ndarray, crop_size: int, heatmap_size: int) -> np.ndarray:
    """Heatmap px (..., 2) -> crop px (the exact inverse of crop_to_heatmap)."""
    r = crop_size / heatmap_size
    return (np.asarray(points, dtype=np.float64) + 0.5) * r - 0.5


def inside(points: np.ndarray, size: int) -> np.ndarray:
    """(...,) bool: finite and within the size x size crop [-0.5, size - 0.5)."""
    p = np.asarray(points, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        return np.isfinite(p).all(axis=-1) & (p >= -0.5).all(axis=-1) & (p < size - 0.5).all(axis=-1)


def warp_image(image: np.ndarray, crop_T_image: np.ndarray, size: int,
               fill: float | np.ndarray = 0.0, antialias: bool = True) -> np.ndarray:
    """The size x size crop of an image (bilinear sampling).

    image : (H, W, C) or (H, W), any numeric dtype; returned as float32 of the same value range.
    fill  : value (or (C,) values) where the crop lies outside the image (e.g. the dataset's
            mean colour, as the occlusion protocol uses).
    antialias : blur with sigma = (1/s - 1) / 2 original px first where the crop shrinks the
            image by 1/s > 1 (the resize rule of skimage), so fine texture does not alias.
    """
    img = np.asarray(image, dtype=np.float32)
    flat = img.ndim == 2
    if flat:
        img = img[:, :, None]
    h, w, ch = img.shape
    image_T_crop = np.linalg.inv(crop_T_image)
    s = float(np.sqrt(abs(np.linalg.det(crop_T_image[:2, :2]))))
    # only the part of the image the crop sees (plus a margin for the blur) is processed
    corners = apply(np.array([[-0.5, -0.5], [size - 0.5, -0.5], [-0.5, size - 0.5],
                              [size - 0.5, size - 0.5]]), image_T_crop)
    sigma = max(0.0, (1.0 / s - 1.0) / 2.0) if antialias else 0.0
    margin = int(np.ceil(4 * sigma)) + 2
    x0 = int(np.clip(np.floor(corners[:, 0].min()) - margin, 0, w))
    x1 = int(np.clip(np.ceil(corners[:, 0].max()) + margin + 1, 0, w))
    y0 = int(np.clip(np.floor(corners[:, 1].min()) - margin, 0, h))
    y1 = int(np.clip(np.ceil(corners[:, 1].max()) + margin + 1, 0, h))
    fill_v = np.broadcast_to(np.asarray(fill, dtype=np.float32), (ch,))
    x0, x1 = _at_least_two(x0, x1, w)
    y0, y1 = _at_least_two(y0, y1, h)
    if x1 <= x0 or y1 <= y0:
        out = np.broadcast_to(fill_v, (size, size, ch)).copy()
        return out[:, :, 0] if flat else out
    region = img[y0:y1, x0:x1] - fill_v
    if sigma > 0:
        region = gaussian_filter(region, sigma=(sigma, sigma, 0), mode="nearest")
    # crop pixel centres -> region pixel coordinates -> grid_sample's [-1, 1]
    # (align_corners=True: -1 and 1 are the centres of the first and last pixels)
    g = np.arange(size, dtype=np.float64)
    uc, vc = np.meshgrid(g, g)
    src = apply(np.stack([uc, vc], axis=-1), image_T_crop) - np.array([x0, y0])
    rw, rh = x1 - x0, y1 - y0
    gx = 2.0 * src[..., 0] / max(rw - 1, 1) - 1.0
    gy = 2.0 * src[..., 1] / max(rh - 1, 1) - 1.0
    grid = torch.from_numpy(np.stack([gx, gy], axis=-1)[None].astype(np.float32))
    t = torch.from_numpy(np.ascontiguousarray(region.transpose(2, 0, 1))[None])
    # zero padding on (image - fill) is the fill outside, and blends linearly at the edge
    out = F.grid_sample(t, grid, mode="bilinear", padding_mode="zeros", align_corners=True)
    out = out[0].numpy().transpose(1, 2, 0) + fill_v
    return out[:, :, 0] if flat else out


def _at_least_two(lo: int, hi: int, n: int) -> tuple[int, int]:
    """Widen a non-empty pixel range [lo, hi) to two pixels where the image has them
    (grid_sample's normalisation needs two)."""
    if hi - lo == 1 and n >= 2:
        return (lo - 1, hi) if hi == n else (lo, hi + 1)
    return lo, hi
