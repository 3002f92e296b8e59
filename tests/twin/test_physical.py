import math

import numpy as np
import pytest
from scipy import signal

from cbtools.twin.physical import (
    RSI_STEP,
    FirstOrderFilter,
    PhysicalConfig,
    PhysicalRobotCore,
    limits_violation,
    rsi_quantize,
)


def test_filter_step_response_matches_discrete_and_continuous_pt1():
    tau, dt, n = 0.02, 0.001, 200
    f = FirstOrderFilter(tau, dt, [0.0])
    y = np.array([f.step([1.0])[0] for _ in range(n)])
    k = np.arange(1, n + 1)
    np.testing.assert_allclose(y, 1 - (tau / (tau + dt)) ** k, rtol=0, atol=1e-12)
    # scipy's discretisation of 1/(tau s + 1) with backward differences is the same filter
    b, a, _ = signal.cont2discrete(([1.0], [tau, 1.0]), dt, method="backward_diff")
    ys = signal.lfilter(np.ravel(b), a, np.ones(n))
    np.testing.assert_allclose(y, ys, atol=1e-12)
    # and it approaches the continuous response 1 - exp(-t/tau) within O(dt/tau)
    assert np.max(np.abs(y - (1 - np.exp(-k * dt / tau)))) < 0.02
    # 63.2 % after one time constant, monotone, never overshoots
    assert abs(y[int(tau / dt) - 1] - (1 - math.exp(-1))) < 0.01
    assert np.all(np.diff(y) > 0) and y.max() < 1.0


def test_zero_time_constant_passes_through():
    f = FirstOrderFilter(0.0, 0.001, [0.0, 0.0])
    np.testing.assert_array_equal(f.step([1.0, -2.0]), [1.0, -2.0])


def test_rsi_quantization_is_thousandths_of_deg_and_mm():
    q = np.array([math.radians(10.00049), 0, 0, 0, 0, 0, 0.0012346])
    out = rsi_quantize(q)
    assert math.isclose(math.degrees(out[0]), 10.0, abs_tol=1e-9)
    assert math.isclose(out[6], 0.001235, abs_tol=1e-12)
    assert np.all(np.abs(rsi_quantize(q) - q) <= RSI_STEP / 2 + 1e-15)


def _core(origin=None):
    lo, hi = -np.full(7, 3.0), np.full(7, 3.0)
    origin = np.zeros(7) if origin is None else origin
    return PhysicalRobotCore(PhysicalConfig(cycle_s=0.001, filter_tau_s=0.01), origin, lo, hi)


def test_relative_mode_converges_from_origin_and_refuses_out_of_limits():
    origin = np.array([0.5, -0.2, 0.1, 0, 0, 0, 1.0])
    core = _core(origin)
    np.testing.assert_allclose(core.cycle(), origin)
    target = origin + 0.3
    assert core.command(target)
    for _ in range(200):
        m = core.cycle()
    np.testing.assert_allclose(m, target, atol=RSI_STEP.max())
    assert not core.command(np.full(7, 5.0))
    assert not core.command([np.nan] * 7)
    assert core.refused == 2
    np.testing.assert_allclose(core.cycle(), target, atol=RSI_STEP.max())   # refused, never applied


def test_limits_violation_names_the_joint():
    names = ["A1", "A2", "A3", "A4", "A5", "A6", "E1"]
    lo, hi = -np.ones(7), np.ones(7)
    assert limits_violation(np.zeros(7), lo, hi, names) is None
    msg = limits_violation([0, 0, 1.5, 0, 0, 0, 0], lo, hi, names)
    assert msg.startswith("A3=1.5 rad")
    assert "E1=2 m" in limits_violation([0, 0, 0, 0, 0, 0, 2], lo, hi, names)


def test_config_validates():
    with pytest.raises(ValueError, match="cycle_s"):
        PhysicalConfig(cycle_s=0)
