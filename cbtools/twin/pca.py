"""Pose checking algorithm (Algorithm 5) and the plan playback it gates.

    procedure NextPose(theta_virtual, theta_physical, theta_next)
        diff <- |theta_virtual - theta_physical|
        if diff > threshold: theta_next <- theta_virtual; re-plan from theta_next
        return theta_next

``diff > threshold`` is taken per joint (rad for A1..A6, m for E1) and fires when any joint
exceeds its threshold. The re-plan keeps the remaining waypoints and re-times them from the
held pose: playback resumes where it stopped once the physical robot has caught up.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cbtools.twin.constants import E1_INDEX, EV_REPLAN, EV_SILENCE, EV_SILENCE_END, EV_TRIGGER, N_SLOTS


@dataclass(frozen=True)
class PcaConfig:
    threshold_rad: float = 0.1
    """Largest allowed |virtual - physical| on A1..A6 before holding, rad."""
    threshold_m: float = 0.05
    """Largest allowed |virtual - physical| on E1 before holding, m."""
    silence_s: float = 0.25
    """Physical state older than this counts as silence: hold and record it, seconds."""

    def __post_init__(self) -> None:
        for name in ("threshold_rad", "threshold_m", "silence_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")

    def thresholds(self) -> np.ndarray:
        t = np.full(N_SLOTS, self.threshold_rad)
        t[E1_INDEX] = self.threshold_m
        return t


def next_pose(theta_virtual, theta_physical, theta_next, threshold):
    """Algorithm 5. Returns (theta_next', triggered, diff (7,))."""
    diff = np.abs(np.asarray(theta_virtual) - np.asarray(theta_physical))
    if np.any(diff > threshold):
        return np.array(theta_virtual, dtype=np.float64), True, diff
    return np.array(theta_next, dtype=np.float64), False, diff


@dataclass(frozen=True)
class PcaEventRecord:
    t_ns: int
    event: str
    step: int
    """Index of the plan waypoint the virtual robot holds."""
    joint: int
    """Slot with the largest difference (-1 for silence events)."""
    diff: float
    """That largest |virtual - physical|, rad or m (0 for silence)."""
    threshold: float
    duration_ns: int = 0
    """For replan / silence_end: how long the hold / silence lasted, ns."""


@dataclass
class Playback:
    """Steps a planned trajectory (N, 7) one waypoint per tick, gated by Algorithm 5."""

    plan: np.ndarray
    cfg: PcaConfig
    index: int = 0
    holding_since_ns: int | None = None
    silent_since_ns: int | None = None
    events: list[PcaEventRecord] = field(default_factory=list)
    triggers: int = 0

    def __post_init__(self) -> None:
        self.plan = np.asarray(self.plan, dtype=np.float64)
        self._thr = self.cfg.thresholds()

    @property
    def virtual(self) -> np.ndarray:
        return self.plan[self.index]

    @property
    def done(self) -> bool:
        return self.index >= len(self.plan) - 1

    def tick(self, t_ns: int, physical, physical_t_ns: int | None) -> np.ndarray:
        """One control step. physical: latest measured joints (7,) or None. Returns the command."""
        age = None if physical_t_ns is None else (t_ns - physical_t_ns) * 1e-9
        if physical is None or age > self.cfg.silence_s:
            if self.silent_since_ns is None:
                self.silent_since_ns = t_ns
                self.events.append(PcaEventRecord(t_ns, EV_SILENCE, self.index, -1, 0.0, self.cfg.silence_s))
            return self.virtual.copy()
        if self.silent_since_ns is not None:
            self.events.append(PcaEventRecord(t_ns, EV_SILENCE_END, self.index, -1, 0.0, self.cfg.silence_s,
                                              t_ns - self.silent_since_ns))
            self.silent_since_ns = None
        nxt = self.plan[min(self.index + 1, len(self.plan) - 1)]
        theta, triggered, diff = next_pose(self.virtual, physical, nxt, self._thr)
        j = int(np.argmax(diff / self._thr))
        if triggered:
            self.triggers += 1
            if self.holding_since_ns is None:
                self.holding_since_ns = t_ns
            self.events.append(PcaEventRecord(t_ns, EV_TRIGGER, self.index, j, float(diff[j]), float(self._thr[j])))
            return theta
        if self.holding_since_ns is not None:
            self.events.append(PcaEventRecord(t_ns, EV_REPLAN, self.index, j, float(diff[j]), float(self._thr[j]),
                                              t_ns - self.holding_since_ns))
            self.holding_since_ns = None
        if not self.done:
            self.index += 1
        return theta
