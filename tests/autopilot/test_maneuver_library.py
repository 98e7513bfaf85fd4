"""The maneuver library flies what its docstring table promises, through the Opponent protocol."""

import copy
import math

import gymnasium as gym
import numpy as np
import pytest

import flightcombat  # noqa: F401  (registers the envs)
from flightcombat.autopilot.maneuvers import (
    MANEUVERS,
    BreakTurnPilot,
    ClimbPilot,
    LevelTurnPilot,
    PursuitExpert,
    StraightPilot,
)
from flightcombat.envs import make_opponent
from flightcombat.jsbsim_env.engagement import DogfightConfig, Engagement
from flightcombat.jsbsim_env.opponents import Opponent, StraightOpponent
from flightcombat.jsbsim_env.runner import fly_engagement
from flightcombat.jsbsim_env.simulator import InitialCondition
from flightcombat.jsbsim_env.units import M_TO_FT

FAR_AWAY = InitialCondition(-20000.0, -20000.0, 6000.0, 0.0, 240.0)


@pytest.fixture(scope="module")
def eng():
    return Engagement(DogfightConfig(max_duration_s=180.0))


def fly(eng, blue, red, starts, seconds):
    """Fly the two pilots from given starts; return (blue states, red states, outcome)."""
    eng.reset(np.random.default_rng(0), starts=starts)
    blue.reset(1)
    red.reset(2)
    b, r = [], []
    out = None
    for _ in range(int(seconds * 10)):
        out = eng.step(blue.act(None, eng.views[0]), red.act(None, eng.views[1]))
        b.append(eng.fighters[0].sim.state.copy())
        r.append(eng.fighters[1].sim.state.copy())
        if out.terminated or out.truncated:
            break
    return b, r, out


@pytest.mark.parametrize("name", sorted(MANEUVERS))
def test_every_maneuver_is_an_opponent_by_name(name):
    pilot = make_opponent(name)
    assert isinstance(pilot, MANEUVERS[name])
    assert isinstance(pilot, Opponent)
    assert pilot.uses_observation is False


def test_gymnasium_make_flies_the_autopilot_opponent():
    env = gym.make("flightcombat/F16Dogfight-v0", opponent="autopilot", max_duration_s=5.0)
    assert isinstance(env.unwrapped.opponent, PursuitExpert)
    env.reset(seed=0)
    for _ in range(20):
        env.step(env.action_space.sample())


def test_ap_straight_holds_altitude_and_course(eng):
    red = StraightPilot()
    _, r, out = fly(eng, StraightOpponent(), red,
                    (FAR_AWAY, InitialCondition(0, 0, 5000.0, 1.0, 250.0)), 60.0)
    assert not out.terminated
    assert max(abs(s.altitude_m - 5000.0) for s in r) * M_TO_FT < 30.0
    course = [math.atan2(s.v_east_mps, s.v_north_mps) for s in r]
    assert max(abs(math.remainder(c - 1.0, 2 * math.pi)) for c in course) < math.radians(1.0)
    assert abs(r[-1].airspeed_mps - 250.0) < 2.0


@pytest.mark.parametrize("direction", [1, -1])
def test_ap_level_turn_holds_its_g_and_altitude(eng, direction):
    red = LevelTurnPilot(4.0, direction=direction)
    _, r, out = fly(eng, StraightOpponent(), red,
                    (FAR_AWAY, InitialCondition(0, 0, 5000.0, 0.0, 250.0)), 40.0)
    assert not out.terminated
    settled = r[30:]
    g = np.array([s.load_factor_g for s in settled])
    assert abs(g.mean() - 4.0) < 0.1
    assert max(abs(s.altitude_m - 5000.0) for s in r) * M_TO_FT < 150.0
    # The level-turn rate g sqrt(n^2 - 1) / V, in the drawn direction.
    yaw = np.unwrap([s.yaw_rad for s in settled])
    rate = (yaw[-1] - yaw[0]) / (0.1 * (len(settled) - 1))
    speed = np.mean([s.airspeed_mps for s in settled])
    assert direction * rate == pytest.approx(9.80665 * math.sqrt(15.0) / speed, rel=0.05)


def test_level_turn_direction_is_drawn_from_the_seed():
    pilot = LevelTurnPilot()
    dirs = set()
    for seed in range(10):
        pilot.reset(seed)
        dirs.add(pilot.direction)
    assert dirs == {1.0, -1.0}
    with pytest.raises(ValueError, match="load_factor_g"):
        LevelTurnPilot(0.5)


def test_climb_climbs_at_its_angle_and_levels_at_the_ceiling(eng):
    red = ClimbPilot(climb_angle_deg=20.0, ceiling_m=7000.0)
    _, r, out = fly(eng, StraightOpponent(), red,
                    (FAR_AWAY, InitialCondition(0, 0, 4500.0, 0.5, 250.0)), 80.0)
    assert not out.terminated
    gamma = [math.degrees(math.asin(s.v_up_mps / s.airspeed_mps)) for s in r[50:100]]
    assert abs(np.mean(gamma) - 20.0) < 2.0
    assert abs(r[-1].altitude_m - 7000.0) < 60.0
    assert abs(r[-1].v_up_mps) < 3.0


def test_break_turn_cruises_until_threatened_then_breaks(eng):
    red = BreakTurnPilot()
    # An attacker 2 km behind and a little to the left, pointing at it: it must break into
    # the attacker (to the left) at once, hard.
    attacker = InitialCondition(-300, -2000, 5000.0, math.atan2(300, 2000), 250.0)
    _, r, _ = fly(eng, StraightOpponent(), red,
                  (attacker, InitialCondition(0, 0, 5000.0, 0.0, 250.0)), 4.0)
    assert red.engaged
    assert max(s.load_factor_g for s in r) > 5.0
    assert min(s.roll_rad for s in r) < math.radians(-45.0)
    # The same pilot with the other aircraft 6 km ahead, flying away: no threat, no break.
    red = BreakTurnPilot()
    _, r, _ = fly(eng, StraightOpponent(), red,
                  (InitialCondition(0, 6000, 5000.0, 0.0, 250.0),
                   InitialCondition(0, 0, 5000.0, 0.0, 250.0)), 20.0)
    assert not red.engaged
    assert max(abs(s.altitude_m - 5000.0) for s in r) * M_TO_FT < 30.0


@pytest.mark.parametrize("seed, start", [(0, "offensive"), (1, "neutral"), (2, "offensive"),
                                         (3, "neutral")])
def test_expert_kills_a_straight_target(eng, seed, start):
    result = fly_engagement(PursuitExpert(), StraightOpponent(), seed=seed, start=start,
                            engagement=eng)
    assert result.winner == "blue" and result.reason == "killed", result.summary()
    assert result.duration_s < 120.0


def test_expert_kills_a_4g_turning_target(eng):
    result = fly_engagement(PursuitExpert(), LevelTurnPilot(4.0), seed=1, start="neutral",
                            engagement=eng)
    assert result.winner == "blue" and result.reason == "killed", result.summary()


def test_expert_meets_a_head_on_opponent_nose_on(eng):
    # At the merge (the opponent at high aspect inside 3 km) the expert points its gun at
    # it instead of lead-turning, and the gun fires on the pass.
    blue, red = PursuitExpert(), StraightPilot()
    eng.reset(np.random.default_rng(0), starts=(
        InitialCondition(0, 0, 5000.0, 0.0, 250.0),
        InitialCondition(150, 2800, 5000.0, math.pi, 250.0)))
    blue.reset(1)
    red.reset(2)
    modes = []
    for _ in range(50):
        eng.step(blue.act(None, eng.views[0]), red.act(None, eng.views[1]))
        modes.append(blue.mode)
    assert "merge" in modes[:5]
    gun = eng.fighters[0].gun
    assert gun.rounds < gun.spec.rounds
    assert eng.fighters[1].health < 1.0


def test_expert_chasing_a_low_target_never_busts_the_hard_deck(eng):
    # The target flies level at 900 m (below the soft deck); the expert dives on it from
    # 3 km. Ground avoidance and the soft deck must keep it above the 300 m hard deck.
    b, _, out = fly(eng, PursuitExpert(), StraightPilot(),
                    (InitialCondition(0, -3000, 3000.0, 0.0, 280.0),
                     InitialCondition(0, 0, 900.0, 0.0, 230.0)), 90.0)
    floor = eng.fighters[0].profile.limits.altitude_floor_m
    assert min(s.altitude_m for s in b) > floor + 100.0
    assert out.seat_reasons.get("blue") is None


def test_expert_is_deterministic_under_its_seed(eng):
    # The same views give the same actions: record one fight's views, replay them into two
    # fresh experts. (The flight model itself leaves a 1e-15 rad roll residue between
    # resets, which a fight amplifies, so whole trajectories are compared in the env's
    # own determinism tests, not here.)
    blue, red = PursuitExpert(), LevelTurnPilot()
    eng.reset(np.random.default_rng(5), kind="neutral")
    blue.reset(3)
    red.reset(4)
    views = []
    for _ in range(150):
        views.append(copy.deepcopy(eng.views[0]))
        eng.step(blue.act(None, eng.views[0]), red.act(None, eng.views[1]))

    def replay():
        pilot = PursuitExpert()
        pilot.reset(3)
        return np.array([pilot.act(None, v) for v in views])

    first = replay()
    np.testing.assert_array_equal(first, replay())
    assert np.abs(np.diff(first, axis=0)).max() > 0.1  # it did fly something


def test_expert_learns_the_env_step_and_flies_at_20_hz():
    eng20 = Engagement(DogfightConfig(decision_rate_hz=20.0, max_duration_s=120.0))
    blue = PursuitExpert()
    result = fly_engagement(blue, StraightOpponent(), seed=0, start="offensive",
                            engagement=eng20)
    assert blue.autopilot.dt_s == pytest.approx(0.05)
    assert result.winner == "blue" and result.reason == "killed", result.summary()
