"""The Dubins vehicle against hand-computed cases: dead zones, drag, braking, speed cap, turns."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flightcombat.dubins.vehicle import (
    DT_S,
    MAX_STEER_RAD,
    WHEELBASE_M,
    VehicleParams,
    VehicleState,
    check_actions,
    step_kinematics,
    wrap_angle_rad,
)

P = VehicleParams()


def one(x=0.0, y=0.0, heading=0.0, speed=0.0) -> VehicleState:
    s = VehicleState.zeros(1)
    s.x_m[:], s.y_m[:], s.heading_rad[:], s.speed_mps[:] = x, y, heading, speed
    return s


def step(state: VehicleState, throttle: float, steering: float, params=P) -> VehicleState:
    new, _ = step_kinematics(state, check_actions(np.array([[throttle, steering]]), 1), params)
    return new


def test_defaults_are_the_studys_values():
    assert (P.dt_s, P.wheelbase_m, P.max_speed_mps) == (0.1, 50.0, 300.0)
    assert (P.accel_per_throttle_mps2, P.max_accel_mps2, P.drag_mps2) == (500.0, 600.0, 50.0)
    assert (P.throttle_dead_zone, P.steer_dead_zone) == (0.15, 0.1)
    assert P.max_steer_rad == pytest.approx(math.radians(60))
    # Tightest turn: 50 m / tan(60 deg) = 28.8675 m.
    assert P.min_turn_radius_m == pytest.approx(28.867513, rel=1e-6)


def test_full_throttle_from_rest():
    s = step(one(), 1.0, 0.0)
    # v = 0 + 500 * 0.1 = 50 m/s; distance = (0 + 50) / 2 * 0.1 = 2.5 m; a = 500 m/s^2.
    assert s.speed_mps[0] == pytest.approx(50.0)
    assert s.x_m[0] == pytest.approx(2.5)
    assert s.y_m[0] == pytest.approx(0.0, abs=1e-12)
    assert s.accel_mps2[0] == pytest.approx(500.0)


def test_throttle_along_heading():
    s = step(one(heading=math.pi / 2, speed=100.0), 0.5, 0.0)
    # a = 250: v = 125, distance = (100 + 125) / 2 * 0.1 = 11.25 m north.
    assert s.speed_mps[0] == pytest.approx(125.0)
    assert s.x_m[0] == pytest.approx(0.0, abs=1e-9)
    assert s.y_m[0] == pytest.approx(11.25)


@pytest.mark.parametrize("throttle", [0.0, 0.1, -0.149, 0.149])
def test_throttle_dead_zone_applies_drag(throttle):
    s = step(one(speed=100.0), throttle, 0.0)
    # Drag 50 m/s^2 opposes the motion: v = 100 - 5 = 95 m/s, distance 9.75 m.
    assert s.speed_mps[0] == pytest.approx(95.0)
    assert s.x_m[0] == pytest.approx(9.75)
    assert s.accel_mps2[0] == pytest.approx(-50.0)
    back = step(one(speed=-100.0), throttle, 0.0)
    assert back.speed_mps[0] == pytest.approx(-95.0)


def test_dead_zone_edge_is_thrust():
    # |a| < 0.15 is the dead zone, so 0.15 itself thrusts: 0.15 * 500 = 75 m/s^2.
    assert step(one(), 0.15, 0.0).speed_mps[0] == pytest.approx(7.5)


def test_drag_stops_without_reversing():
    s = step(one(speed=3.0), 0.0, 0.0)
    assert s.speed_mps[0] == 0.0
    assert s.accel_mps2[0] == pytest.approx(-30.0)
    rest = step(one(), 0.0, 0.0)
    assert rest.speed_mps[0] == 0.0 and rest.x_m[0] == 0.0


def test_negative_throttle_brakes_then_reverses():
    s = step(one(speed=20.0), -0.5, 0.0)
    # a = -250: v = 20 - 25 = -5 m/s: it braked through zero and now drives backwards.
    assert s.speed_mps[0] == pytest.approx(-5.0)
    assert s.x_m[0] == pytest.approx(0.75)  # (20 + -5) / 2 * 0.1
    r = step(one(), -1.0, 0.0)
    assert r.speed_mps[0] == pytest.approx(-50.0)
    assert r.x_m[0] == pytest.approx(-2.5)
    assert r.heading_rad[0] == 0.0  # reversing keeps the nose where it was


def test_speed_cap_forwards_and_backwards():
    s = one()
    speeds = []
    for _ in range(8):
        s = step(s, 1.0, 0.0)
        speeds.append(s.speed_mps[0])
    np.testing.assert_allclose(speeds, [50, 100, 150, 200, 250, 300, 300, 300])
    capped = step(one(speed=280.0), 1.0, 0.0)
    assert capped.speed_mps[0] == 300.0
    assert capped.x_m[0] == pytest.approx(29.0)  # (280 + 300) / 2 * 0.1
    assert capped.accel_mps2[0] == pytest.approx(200.0)  # what was actually applied
    assert step(one(speed=-290.0), -1.0, 0.0).speed_mps[0] == -300.0


def test_acceleration_cap():
    strong = VehicleParams(accel_per_throttle_mps2=1000.0)
    assert step(one(), 1.0, 0.0, strong).speed_mps[0] == pytest.approx(60.0)  # 600 * 0.1


@pytest.mark.parametrize("steering,angle_deg", [(0.0, 0.0), (0.09, 0.0), (-0.0999, 0.0),
                                                 (0.1, 6.0), (0.5, 30.0), (-1.0, -60.0)])
def test_steering_map_and_dead_zone(steering, angle_deg):
    s = step(one(speed=100.0), 0.5, steering)
    assert s.steer_rad[0] == pytest.approx(math.radians(angle_deg))


@pytest.mark.parametrize("steering", [1.0, 0.5, -0.3])
def test_turn_radius_is_wheelbase_over_tan_steer(steering):
    delta = steering * MAX_STEER_RAD
    radius = WHEELBASE_M / math.tan(abs(delta))
    s = one(x=1000.0, y=1000.0, heading=0.3, speed=300.0)
    side = math.copysign(1.0, delta)  # left turn: centre on the left of the heading
    cx = 1000.0 - side * radius * math.sin(0.3)
    cy = 1000.0 + side * radius * math.cos(0.3)
    headings = [0.3]
    for _ in range(25):
        s = step(s, 1.0, steering)  # at the cap the speed stays 300 m/s
        assert math.hypot(s.x_m[0] - cx, s.y_m[0] - cy) == pytest.approx(radius, rel=1e-9)
        headings.append(s.heading_rad[0])
    # Yaw per step: v * dt * tan(delta) / L.
    dpsi = wrap_angle_rad(np.diff(headings))
    np.testing.assert_allclose(dpsi, 300.0 * DT_S * math.tan(delta) / WHEELBASE_M, rtol=1e-9)


def test_straight_line_has_no_drift():
    s = one(heading=math.radians(30), speed=300.0)
    for _ in range(10):
        s = step(s, 1.0, 0.05)
    assert s.x_m[0] == pytest.approx(300.0 * math.cos(math.radians(30)))
    assert s.y_m[0] == pytest.approx(300.0 * math.sin(math.radians(30)))


def test_batched_equals_one_by_one():
    rng = np.random.default_rng(3)
    n = 64
    s = VehicleState(rng.uniform(0, 4000, n), rng.uniform(0, 4000, n), rng.uniform(-3, 3, n),
                     rng.uniform(-300, 300, n), np.zeros(n), np.zeros(n))
    a = rng.uniform(-1, 1, (n, 2))
    batched, _ = step_kinematics(s, a, P)
    for i in range(n):
        single = step(one(s.x_m[i], s.y_m[i], s.heading_rad[i], s.speed_mps[i]), *a[i])
        for got, want in zip(single.arrays(), batched.arrays(), strict=True):
            assert got[0] == pytest.approx(want[i], rel=1e-12, abs=1e-12)


def test_check_actions_errors_and_clipping():
    with pytest.raises(ValueError, match="shape"):
        check_actions(np.zeros((3, 2)), 2)
    with pytest.raises(ValueError, match="non-finite"):
        check_actions(np.array([[0.0, np.nan]]), 1)
    with pytest.raises(ValueError, match="non-finite"):
        check_actions(np.array([[np.inf, 0.0]]), 1)
    np.testing.assert_array_equal(check_actions(np.array([[2.0, -5.0]]), 1), [[1.0, -1.0]])


def test_bad_params_are_rejected():
    with pytest.raises(ValueError, match="wheelbase_m"):
        VehicleParams(wheelbase_m=0.0)
    with pytest.raises(ValueError, match="throttle_dead_zone"):
        VehicleParams(throttle_dead_zone=1.5)
    with pytest.raises(ValueError, match="90 deg"):
        VehicleParams(max_steer_rad=2.0)
