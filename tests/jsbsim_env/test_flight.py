"""Flight tests of the JSBSim F-16 through the Simulator and the env."""

import dataclasses
import math

import numpy as np
import pytest

from flightcombat.jsbsim_env.actions import action_to_controls, throttle_action, validate_action
from flightcombat.jsbsim_env.dogfight import F16DogfightEnv
from flightcombat.jsbsim_env.geodesy import EnuFrame
from flightcombat.jsbsim_env.simulator import InitialCondition, Simulator
from flightcombat.jsbsim_env.units import KT_TO_MPS, M_TO_FT

DECISION_SUBSTEPS = 12  # 10 Hz at 120 Hz


def fly(sim, action, seconds):
    """Hold an action (or a function of state -> action) for ``seconds``, 10 Hz decisions."""
    states = []
    for _ in range(int(round(seconds * 10))):
        a = action(sim.state) if callable(action) else action
        sim.set_controls(*action_to_controls(validate_action(np.asarray(a, dtype=float))))
        sim.run(DECISION_SUBSTEPS)
        states.append(sim.read_state().copy())
    return states


def test_trimmed_f16_with_a_wings_leveller_holds_altitude_within_100_ft_for_60_s(f16_sim):
    s0 = f16_sim.reset(InitialCondition(0.0, 0.0, 5000.0, math.radians(45.0), 240.0))
    throttle = throttle_action(f16_sim.trim_throttle_cmd)

    def wings_leveller(s):
        return [throttle, -1.0, 0.0, 0.0, -2.0 * s.roll_rad - 0.4 * s.roll_rate_rps]

    states = fly(f16_sim, wings_leveller, 60.0)
    worst_ft = max(abs(s.altitude_m - s0.altitude_m) for s in states) * M_TO_FT
    assert worst_ft < 100.0, f"altitude wandered {worst_ft:.0f} ft"
    assert max(abs(s.roll_rad) for s in states) < math.radians(2.0)


def test_full_aft_stick_at_450_kt_pulls_more_than_6_g_within_3_s(f16_sim):
    f16_sim.reset(InitialCondition(0.0, 0.0, 4000.0, 0.0, 450.0 * KT_TO_MPS))
    # TAS 450 kt at 4 km: full military power, full aft stick.
    states = fly(f16_sim, [0.0, -1.0, -1.0, 0.0, 0.0], 3.0)
    peak = max(s.load_factor_g for s in states)
    assert peak > 6.0, f"peak Nz {peak:.2f} g"


def _velocity_direction(s):
    v = np.asarray(s.velocity_enu_mps)
    return v / np.linalg.norm(v)


def _full_stick_pull(sim, altitude_m, speed_mps):
    """Full aft stick and full afterburner from level flight for 2 s: the peak load factor
    and the velocity vector's turn rate between 1 s and 2 s (deg/s)."""
    sim.reset(InitialCondition(0.0, 0.0, altitude_m, 0.0, speed_mps))
    states = fly(sim, [1.0, -1.0, -1.0, 0.0, 0.0], 2.0)
    cos_turn = float(np.dot(_velocity_direction(states[9]), _velocity_direction(states[19])))
    return max(s.load_factor_g for s in states), math.degrees(math.acos(min(cos_turn, 1.0)))


def test_a_full_stick_pull_from_level_flight_stays_under_the_over_g_limit(f16_sim, f16_profile):
    # docs/f16_td3_log.md ("How far the jet can turn"): the FCS stops a level pull under 9 g
    # at every speed flown; a 10 g over-g is a transient (a dive pull-out, a roll stopped).
    limit_g = f16_profile.limits.max_load_factor_g
    for altitude_m in (2000.0, 4000.0, 6000.0):
        for speed_mps in (200.0, 240.0, 280.0, 300.0):
            peak_g, _ = _full_stick_pull(f16_sim, altitude_m, speed_mps)
            assert peak_g < limit_g - 1.0, f"{peak_g:.2f} g at {altitude_m} m, {speed_mps} m/s"


def test_a_full_stick_pull_turns_fastest_near_corner_speed_at_4_km(f16_sim):
    # 200 / 260 / 300 m/s TAS at 4 km are about 166 / 219 / 254 m/s CAS: the turn rate peaks
    # near the expert's corner speed (PursuitConfig.corner_cas_mps, 220 m/s CAS) and the
    # load factor there is past the ace's 7 g limit, as the log's table says.
    (_, slow), (corner_g, corner), (_, fast) = (
        _full_stick_pull(f16_sim, 4000.0, v) for v in (200.0, 260.0, 300.0))
    assert corner > slow + 1.0 and corner > fast + 1.0, (slow, corner, fast)
    assert 7.0 < corner_g < 8.5, corner_g


def test_the_speedbrake_slows_the_aircraft(f16_sim):
    ic = InitialCondition(0.0, 0.0, 5000.0, 0.0, 260.0)
    speeds = {}
    for brake in (-1.0, 1.0):
        f16_sim.reset(ic)
        throttle = throttle_action(f16_sim.trim_throttle_cmd)
        states = fly(
            f16_sim, lambda s, b=brake, t=throttle: [t, b, 0.0, 0.0, -2.0 * s.roll_rad], 10.0
        )
        speeds[brake] = states[-1].airspeed_mps
        if brake > 0:
            assert f16_sim.speedbrake_position_norm > 0.5
    assert speeds[1.0] < speeds[-1.0] - 5.0, speeds


def _dive_env(floor_m):
    env = F16DogfightEnv(config={"max_duration_s": 120.0})
    f = env.engagement.fighters[0]
    limits = dataclasses.replace(f.profile.limits, altitude_floor_m=floor_m)
    from flightcombat.jsbsim_env.terminations import Arena, default_conditions

    f.conditions = default_conditions(limits, Arena())
    return env


@pytest.mark.parametrize("floor_m, reason", [(0.0, "crash"), (300.0, "altitude_floor")])
def test_a_dive_into_the_ground_ends_the_episode(floor_m, reason):
    """With the hard deck off, a dive ends at ground contact as `crash`; with it on, at the deck."""
    env = _dive_env(floor_m)
    env.reset(seed=3, options={"start": "neutral"})
    push = np.array([1.0, -1.0, 0.2, 0.0, 0.0], dtype=np.float32)  # forward stick, ~-1.7 g
    for _ in range(1200):
        _, reward, terminated, truncated, info = env.step(push)
        if terminated or truncated:
            break
    assert terminated and not truncated
    assert info["reason"] == reason
    assert info["winner"] == "opponent"
    assert reward <= -100.0
    state = env.engagement.fighters[0].sim.state
    if reason == "crash":
        assert state.altitude_agl_m <= 0.0 or not state.finite or abs(state.load_factor_g) > 15


def test_a_reset_does_not_depend_on_the_flights_before(f16_profile):
    """Same initial condition, same state and same flight, bit for bit, whatever the executive
    flew before: JSBSim's initial-condition object carries a round-off wind from reset to
    reset, and its kinematic FCS components (the f16's trailing- and leading-edge flaps, the
    speedbrake) keep their last position through a reset; either turned a seeded fight into
    another one, depending on the fights flown before it."""
    frame = EnuFrame(math.radians(37.0), math.radians(-116.0))
    fresh, used = Simulator(f16_profile, frame), Simulator(f16_profile, frame)
    used.reset(InitialCondition(300.0, -200.0, 4200.0, 1.0, 215.0))
    fly(used, [1.0, 0.0, -0.8, 0.1, 0.5], 8.0)  # full burner, a hard rolling pull
    # ...then slow, nose high at idle with the brake out: below 250 kt CAS the flaps come down.
    fly(used, [-1.0, 1.0, -0.6, 0.0, 0.0], 16.0)
    assert used.get_property("fcs/tef-control") > 0.5, "the flaps should be out before the reset"
    ic = InitialCondition(-700.0, 600.0, 6600.0, 5.3, 231.0)
    assert dataclasses.astuple(fresh.reset(ic)) == dataclasses.astuple(used.reset(ic))
    for name in ("fcs/tef-control", "fcs/lef-control", "fcs/speedbrake-pos-norm"):
        assert used.get_property(name) == fresh.get_property(name), name

    def manoeuvre(state):
        return [0.2, 0.0, -0.4 if state.time_s < 5.0 else 0.1, 0.05, 0.3]

    flown = [fly(sim, manoeuvre, 10.0) for sim in (fresh, used)]
    assert [dataclasses.astuple(s) for s in flown[0]] == [dataclasses.astuple(s) for s in flown[1]]
