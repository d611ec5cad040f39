"""The control domain's bindings (PidBank, SmaActuators) and the shared supply of the robot model."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import origami
from origami.controller import Gains, swing_deg
from origami.simrobot import RobotModel


def bank(n: int = 1, **kw: float) -> origami.PidBank:
    g = {"kp": 0.5, "ki": 0.5, "kd": 0.05, "derivative_tau_s": 0.05, "max_duty": 0.6, **kw}
    return origami.PidBank(
        [g["kp"]] * n,
        [g["ki"]] * n,
        [g["kd"]] * n,
        derivative_tau_s=[g["derivative_tau_s"]] * n,
        max_duty=[g["max_duty"]] * n,
    )


def test_pid_is_one_way_and_reports_saturation():
    pid = bank(2)
    duty = pid.step([3.0, 0.0], [0.0, 1.0], 0.005)
    assert duty.tolist() == [0.6, 0.0]
    assert pid.saturation.tolist() == [1, -1]
    assert pid.step([math.nan, 0.5], [0.0, 0.5], 0.005)[0] == 0.0
    assert pid.saturation[0] == 2


def test_pid_errors_name_the_setting_and_hinge():
    with pytest.raises(origami.ControlError) as e:
        bank(max_duty=1.5)
    assert e.value.setting == "max_duty"
    pid = bank(2)
    with pytest.raises(origami.ControlError) as e:
        pid.step([0.1, 0.1], [0.0, math.nan], 0.005)
    assert e.value.hinge == 1 and "measured[1]" in str(e.value)
    with pytest.raises(ValueError, match="kp has 2"):
        origami.PidBank([1.0, 1.0], [1.0], [1.0, 1.0], derivative_tau_s=[0, 0], max_duty=[1, 1])


@settings(max_examples=50, deadline=None)
@given(
    st.lists(st.tuples(st.floats(-3, 3), st.floats(-3, 3), st.floats(1e-4, 0.1)), min_size=1, max_size=100)
)
def test_pid_output_always_within_limits(samples):
    pid = bank(kp=5.0, ki=5.0, kd=0.5, max_duty=0.4)
    for sp, y, dt in samples:
        d = pid.step([sp], [y], dt)[0]
        assert 0.0 <= d <= 0.4


def test_sma_heats_transforms_and_is_one_way():
    sma = origami.SmaActuators(2)
    for _ in range(2000):
        torque = sma.step([1.0, 0.0], [0.5, 0.5], 0.005)
    assert sma.temperature_c[0] > 120 and abs(sma.temperature_c[1] - 25.0) < 1e-9
    assert sma.austenite.tolist() == [1.0, 0.0]
    assert torque[0] > 0 and torque[1] == 0.0
    assert (sma.step([1.0, 1.0], [4.0, 4.0], 0.005) >= 0).all()  # past its memorised angle: no push back


TUNED = Gains(kp=0.23, ki=0.18, kd=0.0)
"""What ``origami tune`` proposes for the simulated tetra4 at 60 deg (docs/control.md: kp 0.23-0.25, ki
0.18-0.19)."""


def test_robot_model_settles_in_a_few_seconds():
    pat = origami.load_pattern("tetra4")
    t, y = _closed_loop(pat, [60.0, 0.0, 0.0], TUNED, math.inf, 8.0)
    err = np.abs(y[:, 0] - 60.0)
    settle = t[np.flatnonzero(err > 5.0)[-1]]  # the last moment outside 5 deg
    assert 0.5 < settle < 5.0
    assert y[:, 0].max() < 65.0  # tuned: a few degrees of overshoot
    # The default gains, untuned, overshoot by over 8 deg and hunt across the wire's hysteresis.
    t, y = _closed_loop(pat, [60.0, 0.0, 0.0], Gains(), math.inf, 8.0)
    assert y[:, 0].max() > 68.0


def test_swing_counts_overshoot_and_oscillation_but_not_the_approach():
    t = np.linspace(0.0, 4.0, 401)
    approach = np.radians(np.minimum(60.0 * t, 59.0))[:, None]  # straight up to 59 deg, then held
    settled, target, mask = approach[-1], np.radians([60.0]), np.array([True])
    assert swing_deg(approach, settled, target, mask, math.radians(5.0)) == pytest.approx(0.0)
    ringing = np.radians(60.0 + 15.0 * np.exp(-t) * np.sin(4.0 * t))[:, None]
    swing = swing_deg(ringing, np.radians([60.0]), target, mask, math.radians(5.0))
    assert swing == pytest.approx(float(np.ptp(np.degrees(ringing[:, 0]))), abs=0.5)
    assert math.isnan(swing_deg(approach * 0.0, settled, target, mask, math.radians(5.0)))


def _closed_loop(pat, targets_deg, g, supply_w, duration_s, max_duty=None):
    """The PID on the robot model without a port (fast): times (N,) s and true angles (N, A) deg."""
    m = RobotModel(pat, supply_limit_w=supply_w, supply_trip_s=1.0, supply_retry_s=0.6)
    n = m.actuated_hinges.size
    md = g.max_duty if max_duty is None else max_duty
    pid = origami.PidBank(
        [g.kp] * n, [g.ki] * n, [g.kd] * n, derivative_tau_s=[g.derivative_tau_s] * n, max_duty=[md] * n
    )
    ch = pat.hinge_sensor[m.actuated_hinges]
    avg = origami.MovingAverage(n, 20)
    sp = np.radians(targets_deg)
    ts, ys = [], []
    for _ in range(int(duration_s / m.dt_s)):
        r = m.scan()[ch] / 1000.0
        y = avg.process((r - m.sensors.r0_ohm[ch]) / m.sensors.sensitivity_ohm_per_rad[ch])
        duty = np.zeros(m.n_heater_channels)
        duty[m.heater_channels] = pid.step(sp, y, m.dt_s)
        m.set_duty(duty)
        m.advance(1)
        ts.append(m.time_s)
        ys.append(np.degrees(m.angles[m.actuated_hinges]))
    return np.array(ts), np.array(ys)


def test_shared_supply_oscillates_when_every_heater_is_on():
    """All three heaters on one 1 W supply that trips after a 1 s overload, at the default duty limit: the
    supply trips and the hinges swing by far more than the 5 deg they hold on separate supplies. Capping
    each heater's duty at the supply's share (1 W over three 1 W heaters) keeps it from tripping."""
    pat = origami.load_pattern("tetra4")
    t, y = _closed_loop(pat, [109.5] * 3, Gains(), 1.0, 15.0)
    assert np.ptp(y[t > 3.0], axis=0).max() > 10.0
    t, y = _closed_loop(pat, [100.0] * 3, Gains(), math.inf, 15.0)
    assert np.ptp(y[t > 6.0], axis=0).max() < 5.0
    assert np.abs(y[-1] - 100.0).max() < 5.0
    t, y = _closed_loop(pat, [109.5] * 3, Gains(), 1.0, 15.0, max_duty=1.0 / 3.0)
    assert np.ptp(y[t > 8.0], axis=0).max() < 5.0
    assert np.abs(y[-1] - 109.5).max() < 5.0
