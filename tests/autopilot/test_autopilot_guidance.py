"""Guidance laws and lift-vector steering, on hand-built states (no simulator)."""

import dataclasses
import math

import numpy as np
import pytest

from flightcombat.autopilot.config import GuidanceConfig
from flightcombat.autopilot.guidance import (
    Aim,
    Protections,
    Steering,
    gun_solution,
    lag_pursuit,
    lead_pursuit,
    offset_aim,
    pure_pursuit,
)
from flightcombat.jsbsim_env.geometry import pair_geometry
from flightcombat.jsbsim_env.profiles import load_profile
from flightcombat.jsbsim_env.seat import SeatView
from flightcombat.jsbsim_env.simulator import AircraftState

PROFILE = load_profile("f16")
SPEED_MPS = 250.0


def state(east=0.0, north=0.0, up=5000.0, heading_deg=0.0, speed=SPEED_MPS, roll_deg=0.0,
          pitch_deg=0.0, climb_mps=0.0):
    h = math.radians(heading_deg)
    horizontal = math.sqrt(max(speed * speed - climb_mps * climb_mps, 0.0))
    return AircraftState(east_m=east, north_m=north, up_m=up, altitude_m=up,
                         v_east_mps=horizontal * math.sin(h), v_north_mps=horizontal * math.cos(h),
                         v_up_mps=climb_mps, roll_rad=math.radians(roll_deg),
                         pitch_rad=math.radians(pitch_deg), yaw_rad=h, airspeed_mps=speed,
                         calibrated_airspeed_mps=speed, load_factor_g=1.0)


def view(own, target):
    g, tg = pair_geometry(own, target)
    return SeatView(own, target, g, tg, PROFILE, PROFILE, 1.0, 1.0, 1.0, 1.0, 0.0, 0.4)


def test_pursuit_aim_points():
    own = state()
    target = state(east=0.0, north=1000.0, heading_deg=90.0)  # 1 km ahead, flying east
    v = view(own, target)
    assert pure_pursuit(v).rel_position_m == pytest.approx((0.0, 1000.0, 0.0))
    assert lead_pursuit(v, 2.0).rel_position_m == pytest.approx((500.0, 1000.0, 0.0))
    assert lag_pursuit(v, 2.0).rel_position_m == pytest.approx((-500.0, 1000.0, 0.0))
    assert gun_solution(v, 0.0).rel_position_m == pytest.approx((0.0, 1000.0, 0.0))


def test_line_of_sight_rate_is_relative_velocity_over_range():
    # Target 1 km north moving east at 250 m/s relative to us: the LOS turns clockwise
    # (seen from above) at v / r = 0.25 rad/s, i.e. -0.25 about "up".
    aim = Aim((0.0, 1000.0, 0.0), (250.0, 0.0, 0.0))
    assert aim.rotation_rate_rps() == pytest.approx((0.0, 0.0, -0.25))


def test_hold_fire_offset_keeps_the_nose_below_the_target():
    los = (0.0, 2000.0, 0.0)
    held = offset_aim(Aim(los, (0.0, 0.0, 0.0)), los, math.radians(3.5))
    d = np.array(held.direction())
    angle = math.degrees(math.acos(d @ np.array([0.0, 1.0, 0.0])))
    assert angle == pytest.approx(3.5, abs=1e-6)
    assert d[2] < 0.0  # below
    # An aim already off the target is left alone.
    off = Aim((500.0, 2000.0, 0.0), (0.0, 0.0, 0.0))
    assert offset_aim(off, los, math.radians(3.5)) is off


def aim_at(bearing_deg, elevation_deg, distance=2000.0):
    b, e = math.radians(bearing_deg), math.radians(elevation_deg)
    return Aim((distance * math.cos(e) * math.sin(b), distance * math.cos(e) * math.cos(b),
                distance * math.sin(e)), (0.0, 0.0, 0.0))


@pytest.fixture
def steering():
    return Steering(GuidanceConfig(), 0.1)


def test_dead_ahead_needs_wings_level_and_one_g(steering):
    cmd = steering.point(state(), aim_at(0.0, 0.0))
    assert cmd.roll_error_rad == pytest.approx(0.0, abs=1e-9)
    assert cmd.load_factor_g == pytest.approx(1.0, abs=1e-9)


def test_a_target_to_the_right_rolls_right_and_pulls(steering):
    cmd = steering.point(state(), aim_at(30.0, 0.0))
    assert math.degrees(cmd.roll_error_rad) > 60.0
    assert cmd.load_factor_g >= 1.0


def test_a_target_above_pulls_wings_level(steering):
    cmd = steering.point(state(), aim_at(0.0, 10.0))
    assert abs(cmd.roll_error_rad) < 1e-6
    assert cmd.load_factor_g > 2.0


def test_a_small_correction_below_unloads_instead_of_rolling_inverted(steering):
    cmd = steering.point(state(), aim_at(0.0, -1.0))
    assert abs(cmd.roll_error_rad) < 1e-6
    assert 0.0 <= cmd.load_factor_g < 1.0


def test_a_target_far_below_rolls_inverted_and_pulls(steering):
    cmd = steering.point(state(), aim_at(0.0, -60.0))
    assert abs(math.degrees(cmd.roll_error_rad)) > 150.0


def test_from_a_bank_the_roll_error_is_relative(steering):
    # Banked 60 deg right, the same target above-ahead asks to roll back left (not all the
    # way: the pitch axis, quicker, carries more of the correction than the lateral one).
    cmd = steering.point(state(roll_deg=60.0), aim_at(0.0, 10.0))
    assert -62.0 < math.degrees(cmd.roll_error_rad) < -30.0


def test_fine_tracking_keeps_the_wings_near_the_feedforward_plane(steering):
    # 3 deg right of a target flying straight: without the fine-tracking limit the lift
    # vector would swing well past 30 deg for that.
    cmd = steering.point(state(), aim_at(3.0, 0.0), track=True)
    # (+1 deg: the integrator's first step tilts the feedforward plane a little.)
    assert 0.0 < math.degrees(cmd.roll_error_rad) <= GuidanceConfig().fine_bank_deg + 1.0


def _in_plane_steering() -> Steering:
    return Steering(dataclasses.replace(GuidanceConfig(), fine_plane_bank_deg=20.0), 0.1)


def test_in_plane_fine_tracking_pulls_without_rolling_far():
    # 3 deg right and 1 deg above: roll a little towards it, pull in the present plane.
    cmd = _in_plane_steering().point(state(), aim_at(3.0, 1.0), track=True)
    assert 0.0 < math.degrees(cmd.roll_error_rad) <= 20.0 + 1e-9
    assert cmd.load_factor_g > 1.0


def test_in_plane_fine_tracking_pushes_for_a_target_just_below():
    # 2 deg below the nose: the lift-vector law unloads and waits for gravity (or rolls);
    # the in-plane law pushes; pushing, the nose goes right by a roll to the left.
    below = _in_plane_steering().point(state(), aim_at(0.0, -2.0), track=True)
    assert below.load_factor_g < 0.0 and abs(below.roll_error_rad) < 1e-6
    right = _in_plane_steering().point(state(), aim_at(2.0, -2.0), track=True)
    assert right.load_factor_g < 1.0 and right.roll_error_rad < 0.0


def test_in_plane_law_is_off_by_default():
    assert GuidanceConfig().fine_plane_bank_deg == 0.0


def test_tracking_integrates_and_resets(steering):
    for _ in range(20):
        steering.point(state(), aim_at(1.0, 1.0), track=True)
    assert any(abs(p.integral) > 0 for p in steering.pids)
    steering.point(state(), aim_at(1.0, 1.0), track=False)
    assert all(p.integral == 0 for p in steering.pids)


def test_pull_up_loss_grows_with_the_dive_and_triggers_recovery():
    prot = Protections(GuidanceConfig(), floor_m=300.0, max_load_factor_g=7.0)
    level = state(up=1500.0)
    shallow = state(up=1500.0, climb_mps=-50.0)
    steep = state(up=1500.0, climb_mps=-150.0, roll_deg=120.0)
    assert prot.pull_up_loss_m(level) == 0.0
    assert 0.0 < prot.pull_up_loss_m(shallow) < prot.pull_up_loss_m(steep)
    assert not prot.needs_recovery(state(up=3000.0, climb_mps=-50.0))
    assert prot.needs_recovery(steep)
    cmd = prot.recovery(steep, Steering(GuidanceConfig(), 0.1))
    # Lift vector up: roll back the 120 deg of bank; then the recovery g.
    assert math.degrees(cmd.roll_error_rad) == pytest.approx(-120.0, abs=1.0)
    assert cmd.load_factor_g == GuidanceConfig().recovery_load_factor_g
    # It hands back once climbing with the margin restored.
    assert not prot.needs_recovery(state(up=1500.0, climb_mps=20.0))


def test_soft_deck_lifts_aim_points_under_the_horizon():
    prot = Protections(GuidanceConfig(), floor_m=300.0, max_load_factor_g=7.0)
    low = state(up=1000.0)
    aim = aim_at(0.0, -20.0)
    lifted = prot.soft_deck(low, aim)
    assert lifted.rel_position_m[2] == 0.0
    assert prot.soft_deck(state(up=5000.0), aim) is aim


def test_low_speed_caps_the_pull_and_lets_a_high_nose_fall():
    prot = Protections(GuidanceConfig(), floor_m=300.0, max_load_factor_g=7.0)
    c = GuidanceConfig()
    slow = state(speed=90.0)
    slow_nose_high = state(speed=90.0, pitch_deg=60.0)
    from flightcombat.autopilot.guidance import SteeringCommand

    assert prot.low_speed(state(), SteeringCommand(0.0, 6.0)).load_factor_g == 6.0
    assert prot.low_speed(slow, SteeringCommand(0.0, 6.0)).load_factor_g == \
        c.low_speed_load_factor_g
    assert prot.low_speed(slow_nose_high, SteeringCommand(0.0, 6.0)).load_factor_g == \
        c.low_speed_nose_high_load_factor_g


def test_low_energy_keeps_the_aim_out_of_the_climb():
    prot = Protections(GuidanceConfig(), floor_m=300.0, max_load_factor_g=7.0)
    up = aim_at(0.0, 40.0)
    assert prot.low_energy(state(speed=130.0), up).rel_position_m[2] == 0.0
    assert prot.low_energy(state(), up) is up
    down = aim_at(0.0, -10.0)
    assert prot.low_energy(state(speed=130.0), down) is down


def _damped_steering(tau_s: float) -> Steering:
    return Steering(dataclasses.replace(GuidanceConfig(), tracking_rate_damping_s=tau_s), 0.1)


def test_rate_damping_pulls_off_early_a_nose_already_swinging_onto_the_aim():
    # 3 deg below the aim, the nose already pitching up at 10 deg/s: in 0.15 s it will be
    # 1.5 deg closer, so the damped law asks less pull than the undamped one.
    swinging = dataclasses.replace(state(), pitch_rate_rps=math.radians(10.0))
    undamped = _damped_steering(0.0).point(swinging, aim_at(0.0, 3.0), track=True)
    damped = _damped_steering(0.15).point(swinging, aim_at(0.0, 3.0), track=True)
    assert damped.load_factor_g < undamped.load_factor_g - 0.5
    # Swinging away from the aim, it pulls harder.
    away = dataclasses.replace(state(), pitch_rate_rps=math.radians(-10.0))
    assert (_damped_steering(0.15).point(away, aim_at(0.0, 3.0), track=True).load_factor_g
            > _damped_steering(0.0).point(away, aim_at(0.0, 3.0), track=True).load_factor_g + 0.5)


def test_rate_damping_acts_only_while_tracking_and_not_on_a_still_nose():
    swinging = dataclasses.replace(state(), pitch_rate_rps=math.radians(10.0))
    for track, s in ((False, swinging), (True, state())):
        a = _damped_steering(0.0).point(s, aim_at(0.0, 3.0), track=track)
        b = _damped_steering(0.15).point(s, aim_at(0.0, 3.0), track=track)
        assert (a.roll_error_rad, a.load_factor_g) == (b.roll_error_rad, b.load_factor_g)


def test_rate_damping_is_off_by_default_and_checked():
    assert GuidanceConfig().tracking_rate_damping_s == 0.0
    with pytest.raises(ValueError, match="tracking_rate_damping_s"):
        GuidanceConfig(tracking_rate_damping_s=-0.1)
