"""The recordings in Rerun's web viewer, in headless Chromium, as a user sees them: the site
image view shows the keypoints inside the bounding box, the twin's joint plots have both
lines. Skipped, with the reason, where there is no Chromium (`.ci/run` installs it)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cbtools.view.browser import screenshot, why_no_browser
from cbtools.view.pose import COLOURS
from cbtools.view.render import view_logs
from cbtools.view.twin import PHYSICAL_RGB, VIRTUAL_RGB

pytestmark = pytest.mark.skipif(why_no_browser() is not None, reason=str(why_no_browser()))

FIX = Path(__file__).resolve().parents[2] / "fixtures"
BBOX_RGB = (60, 160, 255)


def _near(img: np.ndarray, rgb, tol: int = 40) -> np.ndarray:
    return (np.abs(img.astype(int) - np.asarray(rgb)).max(axis=2) <= tol)


def _png(path: Path) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(path).convert("RGB"))


def test_site_image_shows_keypoints_inside_the_bbox(tmp_path):
    rrd = tmp_path / "site.rrd"
    view_logs([FIX / "annotate/input.mcap", FIX / "annotate/golden.mcap"], rrd, play_s=0.001)
    img = _png(screenshot(rrd, tmp_path / "site.png", width=1280, height=800))
    h, w, _ = img.shape
    view = img[: h * 3 // 5, : w // 3]  # the image view: top left
    box = _near(view, BBOX_RGB, 30)
    assert box.sum() > 20, "no bounding box drawn in the image view"
    ys, xs = np.nonzero(box)
    inside = view[ys.min():ys.max() + 1, xs.min():xs.max() + 1]
    kp = _near(inside, COLOURS[2], 40) | _near(inside, COLOURS[1], 40)
    assert kp.sum() > 5, "no keypoint colour inside the bounding box"


def test_twin_joint_plots_are_not_blank(tmp_path):
    rrd = tmp_path / "twin.rrd"
    view_logs([FIX / "twin-analyze/input.mcap"], rrd, play_s=0.001)
    img = _png(screenshot(rrd, tmp_path / "twin.png", width=1280, height=800))
    _h, w, _ = img.shape
    plots = img[:, w * 2 // 5:]  # the joint grid: right three fifths
    assert _near(plots, VIRTUAL_RGB, 30).sum() > 200, "no virtual (blue) line in the joint plots"
    assert _near(plots, PHYSICAL_RGB, 30).sum() > 200, "no physical (orange) line in the joint plots"
