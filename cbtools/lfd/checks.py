"""What the LfD stages accept: range checks of config fields, checks of poses read from a log,
and the limits that bound a stage's work before it starts.

Config dataclasses call `number(...)` from ``__post_init__``; it raises ValueError naming the
field and the allowed range in one sentence (the stage runner turns it into BadInput). The
checks several methods' configs and stages share are here too: `text`, `vector`,
`parse_cells`, `robot`, `start_point`, `min_success`, and `scene` (the cell a target names).
`checked_poses` validates (N, 7) poses read from a log and normalises their quaternions.

Limits (named here, stated in every refusal):

* MAX_WAYPOINTS: the longest trajectory ``reproduce`` builds (its GC plus the straight lines
  of Algorithm 3 from a start outside it); it sizes the rebuilt cylinder and the output.
* MAX_START_FACTOR: a start (or the cylinder translated to a target) may lie at most this many
  bounding-box diagonals of the GC away from the GC's bounding box, and never farther than
  twice the longest robot reach (`cbtools.sim.robots.max_tile_reach`), the widest span one
  robot of cbtools.sim can carry a tile over.
* MAX_POINTS: the most points per aligned demonstration (align --n, lfd-experiment --n);
  DTW's cost grows with its square.
* MAX_DEMOS, MAX_COLLECT_SAMPLES: collect-demos' demonstrations (targets x per_target) and
  recorded samples (demonstrations x samples_max).
* MAX_STARTS, MAX_TRIALS: lfd-experiment's start points per GC / phase 2, and trials in all.
* MAX_PROCESSES: worker processes of evaluate / lfd-experiment.
* MAX_REPLAY_POSES: tile poses evaluate checks for one trial (waypoints plus interpolations).
"""

from __future__ import annotations

import math
import re
from numbers import Integral, Real

import numpy as np

from cbtools.errors import BadInput
from cbtools.params import range_text
from cbtools.sim import ceiling as C

MAX_WAYPOINTS = 50_000
MAX_START_FACTOR = 10.0
MAX_POINTS = 20_000
MAX_DEMOS = 1_000
MAX_COLLECT_SAMPLES = 2_000_000
MAX_STARTS = 1_000
MAX_TRIALS = 10_000
MAX_PROCESSES = 64
MAX_REPLAY_POSES = 2_000_000
MIN_QUAT_NORM = 1e-6
"""A quaternion shorter than this cannot be normalised (zero or round-off of zero)."""

POSE_FIELDS = ("position.x", "position.y", "position.z", "orientation.x", "orientation.y",
               "orientation.z", "orientation.w")


def number(name: str, value, lo=None, hi=None, *, lo_open: bool = False, hi_open: bool = False,
           integer: bool = False, unit: str = "", why: str = "") -> None:
    """ValueError naming ``name`` unless value is a (finite) number in the range."""
    ok = (isinstance(value, Integral) if integer else isinstance(value, Real)) \
        and not isinstance(value, bool)
    if ok:
        v = float(value)
        ok = math.isfinite(v) and not (lo is not None and (v < lo or (lo_open and v == lo))) \
            and not (hi is not None and (v > hi or (hi_open and v == hi)))
    if not ok:
        text = range_text(lo, hi, lo_open, hi_open, integer) + (f" {unit}" if unit else "")
        raise ValueError(f"{name} must be {text}{f' ({why})' if why else ''}, got {value!r}")


def choice(name: str, value, allowed) -> None:
    if value not in allowed:
        raise ValueError(f"{name} must be one of {', '.join(map(str, allowed))}, got {value!r}")


def checked_poses(poses: np.ndarray, times: np.ndarray | None, source: str,
                  min_count: int = 1, what: str = "pose") -> np.ndarray:
    """(N, 7) poses read from ``source`` ('file: topic'), as float with unit quaternions.

    BadInput (one sentence naming source, pose index and log_time) for fewer than
    ``min_count`` poses, a NaN / infinite value or a quaternion that cannot be normalised."""
    a = np.array(poses, dtype=float)
    if a.ndim != 2 or a.shape[1] != 7:
        raise BadInput(f"{source}: expected (N, 7) poses x, y, z, qx, qy, qz, qw, got shape {a.shape}")
    if len(a) < min_count:
        raise BadInput(f"{source}: has {len(a)} {what}(s); expected at least {min_count}")

    def at(k: int) -> str:
        return f"{what} {k}" + (f" (log_time {int(times[k])} ns)" if times is not None else "")

    bad = ~np.isfinite(a)
    if bad.any():
        k, c = np.argwhere(bad)[0]
        raise BadInput(f"{source}: {POSE_FIELDS[c]} of {at(int(k))} is {a[k, c]}; expected a finite number")
    norms = np.linalg.norm(a[:, 3:], axis=1)
    small = norms < MIN_QUAT_NORM
    if small.any():
        k = int(np.argmax(small))
        raise BadInput(f"{source}: orientation of {at(k)} has norm {norms[k]:.3g}; "
                       f"expected a quaternion that can be normalised (norm >= {MIN_QUAT_NORM:g})")
    a[:, 3:] /= norms[:, None]
    return a


def text(name: str, value) -> None:
    if not isinstance(value, str) or not value:
        raise ValueError(f"{name} must be a non-empty string, got {value!r}")


def vector(value, n: int, name: str):
    if value is None:
        return None
    if isinstance(value, str):
        from cbtools.cli_util import parse_vector
        return parse_vector(value, n, f"--{name.replace('_', '-')}")
    v = tuple(float(x) for x in value)
    if len(v) != n or not np.isfinite(v).all():
        raise BadInput(f"--{name.replace('_', '-')}: expected {n} finite numbers, got {list(value)}")
    return v


def parse_cells(text: str, flag: str = "--targets") -> tuple[tuple[int, int], ...]:
    """'2,-1;2,0' -> ((2, -1), (2, 0))."""
    cells = []
    for part in [p for p in re.split(r"[;\s]+", text.strip()) if p]:
        try:
            ix, iy = (int(v) for v in part.split(","))
        except ValueError:
            raise BadInput(f"{flag} '{text}': expected cells as IX,IY separated by ';'") from None
        cells.append((ix, iy))
    if not cells:
        raise BadInput(f"{flag} '{text}': no cell given")
    for c in cells:
        try:
            C.CellSpec(target=c)
        except ValueError as exc:
            raise BadInput(f"{flag} '{text}': {exc}") from None
    return tuple(cells)


def robot(name) -> None:
    from cbtools.sim.robots import urdf_path

    if not isinstance(name, str):
        raise ValueError(f"robot must be a string, got {name!r}")
    urdf_path(name)   # BadInput naming the known robots


def start_point(text: str, flag: str = "--start"):
    """X,Y,Z (m, world) parsed, finite, and within reach of the largest robot at the origin."""
    from cbtools.cli_util import parse_vector

    v = np.array(parse_vector(text, 3, flag))
    if not np.isfinite(v).all():
        raise BadInput(f"{flag} '{text}': expected 3 finite numbers")
    robot, reach = C.max_tile_reach()
    if np.linalg.norm(v) > reach:
        raise BadInput(f"{flag} '{text}' is {np.linalg.norm(v):.4g} m from the robot base at the world "
                       f"origin; the farthest any robot ({robot}) carries the tile is {reach:.3g} m")
    return v


def min_success(v) -> None:
    number("min_success", v, hi=100, unit="%", why="< 0: no check")


def scene(target, ducts: bool, cell: str = "simple") -> C.CellSpec:
    """The scene of a trial or a demonstration: target cell, the site's ducts or none, cell model."""
    try:
        return C.site(target, cell) if ducts else C.CellSpec(target=tuple(target), webs=cell == "realistic")
    except ValueError as exc:
        raise BadInput(f"--target: {exc}") from None
