"""`make screenshots`: each study's recording opened in Rerun's web viewer (headless Chromium,
software GL) as a user opens it, written to docs/screens/<study>.png.

    python scripts/screenshots.py [--work DIR] [--out docs/screens] [--only lfd,pose,twin]

Recordings (made in --work, reused when present):
  lfd   the LfD small pipeline: one cell's demos, GC, trajectory, and the experiment's trials
  pose  a 16-frame site dataset with its annotation
  twin  a 5 s twin run
  ctrl  the CTRL small pipeline: videos, scenes, translations and executed trials
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CBTOOLS = [str(Path(sys.executable).with_name("cbtools"))]


def _run(args: list[str]) -> None:
    print("+", " ".join(str(a) for a in args), file=sys.stderr, flush=True)
    subprocess.run([str(a) for a in args], check=True, cwd=ROOT)


def lfd_logs(work: Path) -> list[Path]:
    out = work / "lfd_small"
    if not (out / "experiment.mcap").exists():
        _run([*CBTOOLS, "run", ROOT / "pipelines/ceiling_tile_lfd_small.toml", "--out", out, "-q"])
    return [out / f for f in ("cell_demos.mcap", "cell_gc.mcap", "cell_traj.mcap", "experiment.mcap")]


def pose_logs(work: Path) -> list[Path]:
    raw, site = work / "site_raw.mcap", work / "site.mcap"
    if not site.exists():
        _run([*CBTOOLS, "collect-excavator", "--frames", "16", "-o", raw, "--force", "-q"])
        _run([*CBTOOLS, "annotate", raw, "-o", site, "--force", "-q"])
    return [site]


def twin_logs(work: Path) -> list[Path]:
    twin = work / "twin.mcap"
    if not twin.exists():
        _run([*CBTOOLS, "twin", "run", "--duration", "5", "-o", twin, "--force", "-q"])
    return [twin]


def ctrl_logs(work: Path) -> list[Path]:
    out = work / "ctrl_small"
    if not (out / "tables.mcap").exists():
        _run([*CBTOOLS, "run", ROOT / "pipelines/ceiling_tile_ctrl_small.toml", "--out", out, "-q"])
    return [out / f for f in ("demo_videos.mcap", "scenes1.mcap", "translated1.mcap", "trials1.mcap", "ctrl.mcap")]


STUDIES = {"lfd": lfd_logs, "pose": pose_logs, "twin": twin_logs, "ctrl": ctrl_logs}


def recording(study: str, work: Path) -> Path:
    """The study's .rrd as `cbtools view --save` writes it, but for its playback speed: it
    plays through at once, so the viewer (software GL: a few frames a second) rests on the
    recording's end, where everything is drawn."""
    from cbtools.view.render import view_logs

    logs = STUDIES[study](work)
    rrd = work / f"{study}.rrd"
    print(f"+ cbtools view {' '.join(map(str, logs))} --save {rrd}", file=sys.stderr, flush=True)
    view_logs(logs, rrd, play_s=0.001)
    return rrd


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, default=ROOT / "runs" / "screens")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "screens")
    ap.add_argument("--only", default=",".join(STUDIES))
    ap.add_argument("--width", type=int, default=1280)
    ap.add_argument("--height", type=int, default=800)
    a = ap.parse_args(argv)
    sys.path.insert(0, str(ROOT))
    from cbtools.view.browser import screenshot, why_no_browser

    if (why := why_no_browser()) is not None:
        print(f"screenshots: {why}", file=sys.stderr)
        return 2
    a.work.mkdir(parents=True, exist_ok=True)
    for study in a.only.split(","):
        rrd = recording(study, a.work)
        t = time.monotonic()
        png = screenshot(rrd, a.out / f"{study}.png", width=a.width, height=a.height)
        print(f"wrote {png} ({time.monotonic() - t:.0f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
