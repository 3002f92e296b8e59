"""What the PLC does with commanded joints (section 4.4.2), as pure, steppable maths.

Relative mode: at activation the robot records its measured joints as the origin; each
command becomes a correction relative to that origin. The correction passes through the
first-order delay filter of the TwinCAT program and is quantized like the RSI layer
(values scaled by 1000 and sent as integers: 0.001 deg, 0.001 mm), once per PLC cycle.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cbtools.twin.constants import E1_INDEX, N_SLOTS

#: RSI quantum per slot in SI units: 0.001 deg for A1..A6, 0.001 mm for E1.
RSI_STEP = np.array([math.radians(1e-3)] * 6 + [1e-6])


class FirstOrderFilter:
    """Discrete PT1 (first-order delay) filter, backward Euler.

    y[k] = y[k-1] + a (u[k] - y[k-1]),  a = dt / (T + dt)
    The step response is y[k] = 1 - (T / (T + dt))^k, which tends to 1 - exp(-t/T) as dt -> 0.
    """

    def __init__(self, time_constant_s: float, dt_s: float, y0) -> None:
        if time_constant_s < 0 or dt_s <= 0:
            raise ValueError(f"filter needs T >= 0 and dt > 0, got T={time_constant_s}, dt={dt_s}")
        self.alpha = dt_s / (time_constant_s + dt_s)
        self.y = np.array(y0, dtype=np.float64)

    def step(self, u) -> np.ndarray:
        self.y = self.y + self.alpha * (np.asarray(u, dtype=np.float64) - self.y)
        return self.y


def rsi_quantize(q: np.ndarray) -> np.ndarray:
    """Round each slot to the RSI quantum (integer thousandths of deg / mm)."""
    return np.round(np.asarray(q) / RSI_STEP) * RSI_STEP


@dataclass(frozen=True)
class PhysicalConfig:
    cycle_s: float = 0.001
    """PLC cycle in seconds (TwinCAT task period)."""
    filter_tau_s: float = 0.02
    """Time constant of the first-order delay filter, seconds."""
    quantize: bool = True
    """Quantize the correction like the RSI layer (0.001 deg, 0.001 mm)."""

    def __post_init__(self) -> None:
        if not 0 < self.cycle_s <= 1:
            raise ValueError(f"cycle_s must be in (0, 1] s, got {self.cycle_s}")
        if self.filter_tau_s < 0:
            raise ValueError(f"filter_tau_s must be >= 0, got {self.filter_tau_s}")


class PhysicalRobotCore:
    """One simulated KUKA behind the PLC: origin, relative mode, PT1 filter, RSI quantization.

    lower, upper : (7,) joint limits (rad, m); a command outside them is refused (not applied).
    origin : (7,) measured joints at activation.
    """

    def __init__(self, cfg: PhysicalConfig, origin, lower, upper) -> None:
        self.cfg = cfg
        self.origin = np.array(origin, dtype=np.float64)
        self.lower = np.asarray(lower, dtype=np.float64)
        self.upper = np.asarray(upper, dtype=np.float64)
        assert self.origin.shape == (N_SLOTS,)
        self.target_rel = np.zeros(N_SLOTS)          # commanded correction from origin
        self.filter = FirstOrderFilter(cfg.filter_tau_s, cfg.cycle_s, np.zeros(N_SLOTS))
        self.measured = self.origin.copy()
        self.refused = 0

    def command(self, q_abs) -> bool:
        """Accept an absolute joint command; False (and not applied) if out of limits."""
        q = np.asarray(q_abs, dtype=np.float64)
        if q.shape != (N_SLOTS,) or not np.all(np.isfinite(q)) or np.any(q < self.lower) or np.any(q > self.upper):
            self.refused += 1
            return False
        self.target_rel = q - self.origin           # relative mode: difference to the origin
        return True

    def cycle(self) -> np.ndarray:
        """Advance one PLC cycle; returns the measured joints (7,) rad/m."""
        rel = self.filter.step(self.target_rel)
        if self.cfg.quantize:
            rel = rsi_quantize(rel)
        self.measured = self.origin + rel
        return self.measured


def limits_violation(q, lower, upper, names) -> str | None:
    """None if lower <= q <= upper everywhere, else a sentence naming the first bad joint."""
    q = np.asarray(q, dtype=np.float64)
    for i, name in enumerate(names):
        v = q[i]
        if not math.isfinite(v) or v < lower[i] or v > upper[i]:
            unit = "m" if i == E1_INDEX else "rad"
            return f"{name}={v:.6g} {unit} is outside its limits [{lower[i]:.6g}, {upper[i]:.6g}]"
    return None
