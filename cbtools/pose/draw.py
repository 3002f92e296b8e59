"""Draw an annotation over its image (for figures and quick looks; the Rerun view is separate)."""

from __future__ import annotations

import numpy as np

from cbtools.pose.constants import KEYPOINTS, SKELETON, VIS_OCCLUDED, VIS_VISIBLE

VIS_COLOURS = {VIS_VISIBLE: (40, 220, 60), VIS_OCCLUDED: (255, 60, 40), 0: (150, 150, 150)}
"""Keypoint colour per visibility code: visible green, occluded red, outside grey."""
BBOX_COLOUR = (60, 160, 255)


def draw_annotation(rgb: np.ndarray, x, y, vis, bbox=None, scale: int = 1) -> np.ndarray:
    """RGB (H*scale, W*scale, 3) with bones, keypoints coloured by visibility and the bbox."""
    from PIL import Image, ImageDraw

    img = Image.fromarray(np.asarray(rgb, dtype=np.uint8))
    if scale != 1:
        img = img.resize((img.width * scale, img.height * scale), Image.NEAREST)
    d = ImageDraw.Draw(img)

    def px(i):  # pixel-centre coordinates -> PIL coordinates of the scaled image
        return ((float(x[i]) + 0.5) * scale - 0.5, (float(y[i]) + 0.5) * scale - 0.5)

    idx = {k: i for i, k in enumerate(KEYPOINTS)}
    if bbox is not None and np.isfinite(bbox).all():
        b = [(v + 0.5) * scale - 0.5 for v in bbox]
        d.rectangle(b, outline=BBOX_COLOUR, width=max(1, scale // 2))
    for a, b in SKELETON:
        i, j = idx[a], idx[b]
        if vis[i] and vis[j] and np.isfinite([x[i], y[i], x[j], y[j]]).all():
            d.line([px(i), px(j)], fill=(255, 255, 255), width=max(1, scale))
    r = max(2, 2 * scale)
    for i in range(len(KEYPOINTS)):
        if vis[i] and np.isfinite([x[i], y[i]]).all():
            cx, cy = px(i)
            d.ellipse([cx - r, cy - r, cx + r, cy + r], fill=VIS_COLOURS[int(vis[i])], outline=(0, 0, 0))
    return np.asarray(img)
