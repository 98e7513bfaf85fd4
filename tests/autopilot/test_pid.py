"""The PID block on a first-order plant: step response, anti-windup, derivative, reset."""

import math

import numpy as np
import pytest

from flightcombat.autopilot.pid import PID, PIDGains

DT_S = 0.1
#: The plant: tau dy/dt = -y + K u, discretised exactly at DT_S.
PLANT_GAIN = 2.0
PLANT_TAU_S = 1.0


class Plant:
    def __init__(self, gain=PLANT_GAIN, tau_s=PLANT_TAU_S):
        self.a = math.exp(-DT_S / tau_s)
        self.gain = gain
        self.y = 0.0

    def step(self, u):
        self.y = self.a * self.y + (1.0 - self.a) * self.gain * u
        return self.y


def run(pid, setpoints, plant=None):
    plant = plant or Plant()
    ys, us = [], []
    for sp in setpoints:
        u = pid.update(sp, plant.y)
        us.append(u)
        ys.append(plant.step(u))
    return np.array(ys), np.array(us)


def settling_time_s(ys, target, band):
    outside = np.nonzero(np.abs(ys - target) > band)[0]
    return 0.0 if len(outside) == 0 else (outside[-1] + 1) * DT_S


def test_pi_step_response_settles_fast_without_overshoot():
    # ki / kp = 1 / tau cancels the plant pole: a first-order closed loop, tau / (K kp).
    pid = PID(PIDGains(kp=1.0, ki=1.0, output_min=-10, output_max=10), DT_S)
    ys, _ = run(pid, [1.0] * 100)
    assert ys.max() - 1.0 < 0.01, f"overshoot {ys.max() - 1.0:.3f}"
    assert settling_time_s(ys, 1.0, 0.02) < 2.5
    assert abs(ys[-1] - 1.0) < 1e-3


def test_proportional_only_leaves_the_textbook_steady_state_error():
    pid = PID(PIDGains(kp=1.0, output_min=-10, output_max=10), DT_S)
    ys, _ = run(pid, [1.0] * 150)
    assert ys[-1] == pytest.approx(PLANT_GAIN / (1.0 + PLANT_GAIN), abs=1e-6)


def test_a_too_large_integral_gain_overshoots():
    # The same test rig catches an underdamped loop, so the first test can fail.
    pid = PID(PIDGains(kp=1.0, ki=2.0, output_min=-10, output_max=10), DT_S)
    ys, _ = run(pid, [1.0] * 100)
    assert ys.max() - 1.0 > 0.05


def naive_pi(kp, ki, lo, hi):
    """A PI whose integrator never stops (only the output is clipped): the windup case."""
    state = {"i": 0.0}

    class Naive:
        def update(self, sp, y):
            e = sp - y
            state["i"] += ki * e * DT_S
            return min(max(kp * e + state["i"], lo), hi)

    return Naive()


def test_no_windup_after_saturation():
    # The actuator saturates at 0.3 (the plant reaches 0.6 at most) while the setpoint asks 1
    # for 20 s; then the setpoint drops to 0.4, which is reachable.
    gains = PIDGains(kp=1.0, ki=1.0, output_min=-0.3, output_max=0.3)
    setpoints = [1.0] * 200 + [0.4] * 100
    ys, us = run(PID(gains, DT_S), setpoints)
    ys_naive, us_naive = run(naive_pi(1.0, 1.0, -0.3, 0.3), setpoints)
    after = slice(200, None)
    # The integrator held only what the actuator could use: the output leaves the limit at
    # once and the plant settles on the new setpoint.
    assert us[200] < 0.3, "still saturated the step after the setpoint dropped"
    assert settling_time_s(ys[after], 0.4, 0.02) < 6.0
    # The naive integrator wound up (20 s x 0.4 of error) and holds the actuator at its limit
    # long after: what the anti-windup is for (else this test would show nothing).
    assert (us_naive[200:250] >= 0.3 - 1e-9).all()
    assert settling_time_s(ys_naive[after], 0.4, 0.02) >= 9.9


def test_integrator_is_clamped_to_the_output_range_and_its_own_limit():
    pid = PID(PIDGains(kp=0.0, ki=10.0, output_min=-1, output_max=1), DT_S)
    for _ in range(100):
        pid.update(1.0, 0.0)
    assert pid.integral == pytest.approx(1.0)
    pid = PID(PIDGains(kp=0.0, ki=10.0, output_min=-1, output_max=1, integral_limit=0.2), DT_S)
    for _ in range(100):
        pid.update(-1.0, 0.0)
    assert pid.integral == pytest.approx(-0.2)


def test_derivative_acts_on_the_measurement_no_kick_on_a_setpoint_step():
    pid = PID(PIDGains(kp=1.0, kd=0.5, output_min=-100, output_max=100), DT_S)
    pid.update(0.0, 0.0)
    u = pid.update(10.0, 0.0)  # setpoint jumps, measurement still
    assert u == pytest.approx(10.0)  # kp * e only: no derivative kick
    u = pid.update(10.0, 1.0)  # measurement moves by 1 in one step: rate 10/s
    assert u == pytest.approx(1.0 * 9.0 - 0.5 * 10.0)


def test_measured_rate_replaces_the_difference():
    pid = PID(PIDGains(kp=0.0, kd=2.0, output_min=-100, output_max=100), DT_S)
    assert pid.update(0.0, 5.0, measurement_rate=0.25) == pytest.approx(-0.5)


def test_derivative_filter_attenuates_noise():
    rng = np.random.default_rng(0)
    noise = rng.normal(0.0, 0.01, 500)
    raw = PID(PIDGains(kp=0.0, kd=1.0, output_min=-1e6, output_max=1e6), DT_S)
    filt = PID(PIDGains(kp=0.0, kd=1.0, output_min=-1e6, output_max=1e6,
                        derivative_filter_s=0.5), DT_S)
    u_raw = [raw.update(0.0, n) for n in noise]
    u_filt = [filt.update(0.0, n) for n in noise]
    assert np.std(u_filt[10:]) < 0.25 * np.std(u_raw[10:])


def test_feedforward_and_wrapped_error():
    pid = PID(PIDGains(kp=2.0, output_min=-10, output_max=10), DT_S)
    assert pid.update(0.0, 0.0, feedforward=0.7) == pytest.approx(0.7)
    # An error passed in (a wrapped heading difference) overrides setpoint - measurement.
    assert pid.update(math.pi, -math.pi, error=0.1) == pytest.approx(0.2)


def test_reset_forgets_and_preloads():
    pid = PID(PIDGains(kp=1.0, ki=1.0, kd=0.1, output_min=-10, output_max=10), DT_S)
    for _ in range(10):
        pid.update(1.0, 0.0)
    pid.reset(integral=0.25)
    assert pid.integral == 0.25
    # No stale measurement: the first update after a reset takes no derivative.
    assert pid.update(0.0, 3.0) == pytest.approx(0.25 - 3.0 + 0.25 * 0.0)


@pytest.mark.parametrize("kwargs, match", [
    ({"kp": 1.0, "ki": -1.0}, "ki"),
    ({"kp": 1.0, "output_min": 1.0, "output_max": 1.0}, "output_min"),
    ({"kp": float("nan")}, "kp"),
    ({"kp": 1.0, "integral_limit": -0.1}, "integral_limit"),
])
def test_bad_gains_are_clear_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        PIDGains(**kwargs)


def test_bad_step_is_a_clear_error():
    with pytest.raises(ValueError, match="dt_s"):
        PID(PIDGains(kp=1.0), 0.0)
