"""`cbtools align` on ordinary recordings with its defaults (issue 9): noisy high-rate demos
whose RDP key points outnumber n, and demos shorter than n.

The demos are generated here (seeded): one smooth 3D path p(s), s in [0, 1], about 1.16 m
long, whose orientation q(s) turns with s (at most 0.09 deg per mm of arc); each demo samples
it with its own time warp s_i(t) (speed varying up to tenfold) and its own sample count, plus
1 mm (sigma, per axis) of position noise. After alignment, point k of each demo is mapped to
its arc length along p (nearest point of a dense sampling); the spread of those arc lengths
across the demos at each k is what alignment is for (unaligned, at equal fractions of each
recording, the median spread is 7-18 cm here).

Bounds, and why. Each aligned point is (close to) a noisy sample, so its arc length is off by
the noise's component along the path, ~N(0, sigma) per demo, plus DTW's discretisation (about
half a sample, 0.4 mm; 0.6 mm at most without noise). The range of 4 such values has median
~2 sigma and 99th percentile ~4.4 sigma (studentised range, 4 samples). Asserted, with sigma =
1 mm: median <= 3 mm, 99th percentile <= 7 mm, worst k <= 12 mm (about 1 % of the path; the
max over 1,500 correlated k). Measured over 12 seeds: long demos median 2.2-2.3 mm, p99
5.0-5.6 mm, worst 6.3-9.4 mm; short demos (RDP at 2 mm smooths them more) median 1.0-1.1,
p99 2.9-3.2, worst 3.8-5.1, asserted at 2 / 5 / 8 mm. Orientation has no noise, so the
demos' quaternions at k differ by the path's turn over their arc spread: asserted within
0.09 deg/mm x the arc bounds (measured: at most 0.24 deg), and each aligned quaternion is the
path's own at its aligned position within 0.09 deg/mm x 5 mm (measured: at most 0.17 deg).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from cbtools.lfd import quat as Q
from cbtools.lfd.align.align import align_demos
from cbtools.lfd.gc.logio import POSE_TYPE, pose_msg
from cbtools.log import LogReader, LogWriter, read_frame

from cbtest import run_cli

NOISE = 0.001  # m, per axis
LONG = (3000, 4200, 5700, 3600)  # samples per demo, at 500 Hz
SHORT = (900, 900, 900, 900)     # at 100 Hz
N = 1500  # the default --n
POSE_COLS = ["pose_position_x", "pose_position_y", "pose_position_z", "pose_orientation_x",
             "pose_orientation_y", "pose_orientation_z", "pose_orientation_w"]


def path_pos(s):
    s = np.asarray(s, float)
    return np.stack([0.25 * np.sin(np.pi * s), 0.15 * (1 - np.cos(1.5 * np.pi * s)), 0.4 + 0.9 * s], -1)


def path_rot(s):
    s = np.asarray(s, float)
    return Rotation.from_rotvec(np.stack([0.7 * s, 0.4 * np.sin(np.pi * s), 1.2 * s], -1))


def make_demo(rng, n: int, noise: float = NOISE) -> np.ndarray:
    """(n, 7): p, q along s_i(t), a monotone warp with the demo's own speed profile."""
    t = np.linspace(0.0, 1.0, n)
    a, b, c = rng.uniform(-0.8, 0.8), rng.uniform(-0.5, 0.5), rng.uniform(0, 2 * np.pi)
    speed = 1 + 0.9 * a * np.sin(2 * np.pi * t) + 0.4 * b * np.sin(4 * np.pi * t + c)
    s = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(t))])
    s /= s[-1]
    return np.hstack([path_pos(s) + rng.normal(0.0, noise, (n, 3)), path_rot(s).as_quat()])


def make_demos(counts, seed: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    return [make_demo(rng, n) for n in counts]


def write_log(path, demos, rate_hz: float) -> None:
    t0 = 0
    with LogWriter(path) as w:
        for i, d in enumerate(demos):
            for k, row in enumerate(d):
                t = t0 + int(k * 1e9 / rate_hz)
                w.write(f"/demos/d{i}/ee_pose", POSE_TYPE, pose_msg(row, "world", t), log_time_ns=t)
            t0 = t + 1_000_000_000


class Curve:
    """p and q densely sampled, to map a position to its arc length and orientation."""

    def __init__(self, samples: int = 200_001):
        self.s = np.linspace(0.0, 1.0, samples)
        p = path_pos(self.s)
        self.arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
        self.tree = cKDTree(p)
        rot = path_rot(self.s)
        turn = (rot[1:] * rot[:-1].inv()).magnitude() / np.diff(self.arc)
        self.omega = float(np.degrees(turn.max()))  # deg per m of arc: the path's fastest turn

    def locate(self, xyz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(arc length (...), path quaternion (..., 4)) of the nearest path point."""
        _, j = self.tree.query(np.asarray(xyz).reshape(-1, 3))
        shape = np.shape(xyz)[:-1]
        return self.arc[j].reshape(shape), path_rot(self.s[j]).as_quat().reshape(shape + (4,))


@pytest.fixture(scope="module")
def path():
    return Curve()


def check_phase(aligned: np.ndarray, path: Curve, bounds: tuple[float, float, float]) -> dict:
    """Assert point k of every demo is one point of the path; return the measured figures."""
    med_b, p99_b, max_b = bounds
    arc, q_path = path.locate(aligned[..., :3])
    spread = arc.max(axis=0) - arc.min(axis=0)  # (n,) across demos at each k
    figures = {"median": np.median(spread), "p99": np.percentile(spread, 99), "max": spread.max()}
    assert figures["median"] <= med_b and figures["p99"] <= p99_b and figures["max"] <= max_b, figures
    q = aligned[..., 3:]
    ang = np.degrees(np.stack([Q.angle_between(q[i], q[j]) for i in range(len(q))
                               for j in range(i + 1, len(q))])).max(axis=0)  # (n,) worst pair
    assert np.percentile(ang, 99) <= path.omega * p99_b, np.percentile(ang, 99)
    assert ang.max() <= path.omega * max_b, ang.max()
    own = np.degrees(Q.angle_between(q, q_path))
    assert own.max() <= path.omega * 0.005, own.max()
    return figures


def assert_samples_kept(keys: np.ndarray, resampled: np.ndarray) -> None:
    """Every key point (K, 7) is one of the resampled points, exactly (up to sign of q)."""
    _, j = cKDTree(resampled[:, :3]).query(keys[:, :3])
    assert np.abs(resampled[j, :3] - keys[:, :3]).max() < 1e-12
    assert np.degrees(Q.angle_between(resampled[j, 3:], keys[:, 3:])).max() < 1e-6


def read_aligned(path, m: int) -> np.ndarray:
    with LogReader(path) as r:
        assert r.topics() == [f"/aligned/d{i}/ee_pose" for i in range(m)]
    return np.stack([read_frame(path, f"/aligned/d{i}/ee_pose").select(POSE_COLS).to_numpy()
                     for i in range(m)])


@pytest.mark.parametrize("case, counts, rate, bounds", [
    ("long", LONG, 500.0, (0.003, 0.007, 0.012)),
    ("short", SHORT, 100.0, (0.002, 0.005, 0.008)),
])
def test_cli_aligns_ordinary_recordings_with_defaults(tmp_path, path, case, counts, rate, bounds):
    demos = make_demos(counts, seed=1)
    src, out = tmp_path / "demos.mcap", tmp_path / "aligned.mcap"
    write_log(src, demos, rate)
    r = run_cli("align", src, "-o", out)
    assert r.returncode == 0, r.stderr
    aligned = read_aligned(out, len(demos))
    assert aligned.shape == (len(demos), N, 7)
    assert np.allclose(np.linalg.norm(aligned[..., 3:], axis=2), 1.0)
    # Ends are the recordings' own ends; in between, one phase of the path at each k.
    assert np.allclose(aligned[:, 0, :3], [d[0, :3] for d in demos])
    assert np.allclose(aligned[:, -1, :3], [d[-1, :3] for d in demos])
    check_phase(aligned, path, bounds)
    # Without alignment (equal fractions of each recording) the same demos are far apart.
    raw = np.stack([d[np.linspace(0, len(d) - 1, N).round().astype(int)] for d in demos])
    arc, _ = path.locate(raw[..., :3])
    assert np.median(arc.max(axis=0) - arc.min(axis=0)) > 10 * bounds[0]


@pytest.mark.parametrize("seed", [0, 2])
def test_noisy_long_demos_are_capped_and_share_phase(path, seed):
    demos = make_demos(LONG, seed)
    res = align_demos(demos)
    # RDP at 2 mm keeps more than 1,500 of these samples in most demos: capped, not refused.
    assert (res.keypoints_dropped > 0).sum() >= 2
    for d, k, drop, tol in zip(demos, res.keypoints, res.keypoints_dropped, res.tolerance):
        assert len(k) <= N and k[0] == 0 and k[-1] == len(d) - 1
        assert (tol > 0.002) == (drop > 0) and tol < 0.004  # a little looser than epsilon
    for d, k, r in zip(demos, res.keypoints, res.resampled):
        assert_samples_kept(d[k], r)
    check_phase(res.aligned, path, (0.003, 0.007, 0.012))


@pytest.mark.parametrize("seed", [0, 2])
def test_short_demos_are_resampled_up_and_share_phase(path, seed):
    demos = make_demos(SHORT, seed)
    res = align_demos(demos)
    assert res.aligned.shape == (4, N, 7) and not res.keypoints_dropped.any()
    assert np.all(res.tolerance == 0.002)
    for d, k, r in zip(demos, res.keypoints, res.resampled):
        assert_samples_kept(d[k], r)
        # The new points lie on the key polyline: no step longer than the polyline's.
        steps = np.linalg.norm(np.diff(r[:, :3], axis=0), axis=1)
        assert steps.max() <= np.linalg.norm(np.diff(d[k, :3], axis=0), axis=1).max() + 1e-12
    check_phase(res.aligned, path, (0.002, 0.005, 0.008))


def test_demos_of_mixed_length_align(path):
    """A short and a long recording of the same motion, in one call."""
    rng = np.random.default_rng(5)
    demos = [make_demo(rng, n) for n in (400, 900, 5700, 3000)]
    res = align_demos(demos)
    assert res.aligned.shape == (4, N, 7)
    check_phase(res.aligned, path, (0.003, 0.007, 0.012))


def test_two_pose_demo_is_resampled(path):
    """The fewest poses a demo can have: its start and end, joined by a straight line."""
    d = np.array([[0, 0, 0, 0, 0, 0, 1], [0.3, 0, 0, 0, 0, np.sin(0.25), np.cos(0.25)]], float)
    res = align_demos([d, d.copy()], n=50)
    assert np.allclose(res.aligned[0, :, 0], np.linspace(0, 0.3, 50))
    ang = 2 * np.arctan2(res.aligned[0, :, 5], res.aligned[0, :, 6])
    assert np.allclose(ang, np.linspace(0, 0.5, 50))
