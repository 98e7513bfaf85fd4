"""Step responses of the inner and outer loops on the JSBSim F-16 (the issue's bars)."""

import math

import numpy as np
import pytest

from flightcombat.autopilot.config import AutopilotConfig, autopilot_config
from flightcombat.autopilot.outer import Autopilot, course_rad
from flightcombat.config import ConfigError
from flightcombat.jsbsim_env.profiles import load_profile
from flightcombat.jsbsim_env.simulator import InitialCondition
from flightcombat.jsbsim_env.units import M_TO_FT, MPS_TO_KT

#: Flight conditions of the step tests: (altitude m, true airspeed m/s), across the envelope.
CONDITIONS = [(3000.0, 200.0), (5500.0, 240.0), (8000.0, 280.0)]
HEADING_0_RAD = 0.3


def ft(m):
    return m * M_TO_FT


def kt(mps):
    return mps * MPS_TO_KT


@pytest.mark.parametrize("altitude_m, speed_mps", CONDITIONS)
def test_90_deg_heading_change_settles_within_20_s_with_under_10_deg_overshoot(
        fly, altitude_m, speed_mps):
    target = HEADING_0_RAD + math.pi / 2
    states = fly(InitialCondition(0, 0, altitude_m, HEADING_0_RAD, speed_mps),
                 lambda ap, s, k: ap.hold(s, target, altitude_m, speed_mps), 40.0)
    error_deg = np.degrees(np.unwrap([course_rad(s) for s in states]) - target)
    overshoot_deg = max(0.0, error_deg.max())
    outside = np.nonzero(np.abs(error_deg) > 2.0)[0]
    settle_s = (outside[-1] + 1) * 0.1
    assert settle_s < 20.0, f"settled within 2 deg only after {settle_s:.1f} s"
    assert overshoot_deg < 10.0, f"overshoot {overshoot_deg:.1f} deg"
    # The turn is flown level and at speed, too.
    assert max(abs(ft(s.altitude_m - altitude_m)) for s in states) < 100.0
    assert max(abs(kt(s.airspeed_mps - speed_mps)) for s in states) < 10.0


@pytest.mark.parametrize("altitude_m, speed_mps", [(3000.0, 280.0), (8000.0, 200.0)])
def test_altitude_hold_within_50_ft_for_60_s(fly, altitude_m, speed_mps):
    states = fly(InitialCondition(0, 0, altitude_m, 1.0, speed_mps),
                 lambda ap, s, k: ap.hold(s, 1.0, altitude_m, speed_mps), 60.0)
    worst = max(abs(ft(s.altitude_m - altitude_m)) for s in states)
    assert worst < 50.0, f"altitude wandered {worst:.0f} ft"


def test_altitude_step_is_captured_without_overshoot(fly):
    states = fly(InitialCondition(0, 0, 5000.0, 0.0, 250.0),
                 lambda ap, s, k: ap.hold(s, 0.0, 5500.0, 250.0), 60.0)
    alt = np.array([s.altitude_m for s in states])
    assert alt.max() - 5500.0 < ft(1) * 0 + 15.0  # < 50 ft overshoot
    assert abs(alt[-100:] - 5500.0).max() < 15.0


@pytest.mark.parametrize("altitude_m, speed_mps, direction", [
    (5500.0, 240.0, 1.0), (3000.0, 280.0, -1.0), (8000.0, 280.0, 1.0)])
def test_5_g_level_turn_holds_altitude_within_200_ft(fly, altitude_m, speed_mps, direction):
    states = fly(InitialCondition(0, 0, altitude_m, 0.0, speed_mps),
                 lambda ap, s, k: ap.level_turn(s, 5.0, direction, altitude_m, speed_mps), 40.0)
    worst = max(abs(ft(s.altitude_m - altitude_m)) for s in states)
    assert worst < 200.0, f"altitude wandered {worst:.0f} ft in the 5 g turn"
    settled = states[30:]
    g = np.array([s.load_factor_g for s in settled])
    assert abs(g.mean() - 5.0) < 0.1 and g.std() < 0.1, (g.mean(), g.std())
    # A full circle and more, in the commanded direction.
    turned = np.unwrap([s.yaw_rad for s in states])
    assert direction * (turned[-1] - turned[0]) > 2 * math.pi
    assert max(abs(kt(s.airspeed_mps - speed_mps)) for s in settled) < 10.0


def test_speed_hold_captures_a_30_mps_step_within_10_kt(fly):
    states = fly(InitialCondition(0, 0, 5000.0, 0.0, 220.0),
                 lambda ap, s, k: ap.hold(s, 0.0, 5000.0, 250.0), 60.0)
    err_kt = np.array([kt(s.airspeed_mps - 250.0) for s in states])
    outside = np.nonzero(np.abs(err_kt) > 10.0)[0]
    assert (outside[-1] + 1) * 0.1 < 15.0
    assert err_kt.max() < 10.0  # no overshoot past the band
    assert abs(err_kt[-100:]).max() < 3.0


def test_speed_hold_slows_down_with_idle_and_the_speedbrake(fly, f16):
    opened = []

    def law(ap, s, k):
        a = ap.hold(s, 0.0, 5000.0, 230.0)
        opened.append(a[1] > 0)
        return a

    states = fly(InitialCondition(0, 0, 5000.0, 0.0, 280.0), law, 60.0)
    assert any(opened[:50]), "the speedbrake never opened 50 m/s too fast"
    assert not any(opened[-100:]), "the speedbrake stayed open at the target speed"
    assert abs(kt(states[-1].airspeed_mps - 230.0)) < 10.0


@pytest.mark.parametrize("bank_deg", [30.0, -60.0, 80.0])
def test_bank_hold_step(fly, bank_deg):
    states = fly(InitialCondition(0, 0, 5000.0, 0.0, 250.0),
                 lambda ap, s, k: ap.hold_bank(s, math.radians(bank_deg), 5000.0, 250.0), 10.0)
    roll = np.degrees([s.roll_rad for s in states])
    assert abs(roll[30:] - bank_deg).max() < 3.0
    assert (roll.max() - bank_deg if bank_deg > 0 else bank_deg - roll.min()) < 6.0


@pytest.mark.parametrize("g", [3.0, 6.0])
def test_load_factor_loop_tracks_a_pull(fly, g):
    states = fly(InitialCondition(0, 0, 4000.0, 0.0, 270.0),
                 lambda ap, s, k: ap.fly(s, -s.roll_rad, g, throttle_cmd=1.0), 4.0)
    n = np.array([s.load_factor_g for s in states])
    assert abs(n[20:] - g).max() < 0.35, n[::5]
    assert n.max() < g + 0.6


def test_the_g_limit_holds_whatever_is_asked(fly):
    ap = Autopilot(AutopilotConfig(), 0.1)
    limit = ap.config.inner.max_load_factor_g
    states = fly(InitialCondition(0, 0, 3000.0, 0.0, 300.0),
                 lambda a, s, k: a.fly(s, -s.roll_rad, 12.0, throttle_cmd=1.0), 8.0,
                 autopilot=ap)
    peak = max(s.load_factor_g for s in states)
    assert limit - 0.5 < peak < limit + 1.0, f"peak {peak:.2f} g for a {limit} g limit"


def test_the_f16_profile_carries_the_gains(tmp_path):
    cfg = autopilot_config(load_profile("f16"))
    assert cfg.inner.bank.kp > 0 and cfg.outer.max_bank_deg == 75.0
    # A profile's table overrides the defaults, and a bad key names itself.
    text = (load_profile("f16").source and open(load_profile("f16").source).read())
    custom = tmp_path / "custom.toml"
    custom.write_text(text.replace("heading_gain_per_s = 0.8", "heading_gain_per_s = 0.5"))
    assert autopilot_config(load_profile(custom)).outer.heading_gain_per_s == 0.5
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("heading_gain_per_s = 0.8", "heading_gain_per_sec = 0.5"))
    with pytest.raises(ConfigError, match="heading_gain_per_sec"):
        autopilot_config(load_profile(bad))
    worse = tmp_path / "worse.toml"
    worse.write_text(text.replace("max_bank_deg = 75.0", "max_bank_deg = 95.0"))
    with pytest.raises(ConfigError, match="max_bank_deg"):
        autopilot_config(load_profile(worse))
