"""The scripted opponents fly what their docstrings promise."""

import math

import numpy as np
import pytest

from flightcombat.jsbsim_env.engagement import Engagement
from flightcombat.jsbsim_env.opponents import LevelTurnOpponent, Opponent, StraightOpponent
from flightcombat.jsbsim_env.simulator import InitialCondition


@pytest.fixture(scope="module")
def engagement():
    return Engagement()


def fly_red(eng, opponent, seconds, alt=5500.0, speed=240.0):
    blue = StraightOpponent()
    blue.reset(0)
    opponent.reset(1)
    eng.reset(
        np.random.default_rng(0),
        starts=(
            InitialCondition(-15000, -15000, 6000, 0, 240),
            InitialCondition(0, 0, alt, 0.5, speed),
        ),
    )
    states = []
    for _ in range(int(seconds * 10)):
        out = eng.step(blue.act(None, eng.views[0]), opponent.act(None, eng.views[1]))
        states.append(eng.fighters[1].sim.state.copy())
        assert not out.terminated, out
    return states


def test_they_implement_the_protocol():
    assert isinstance(StraightOpponent(), Opponent)
    assert isinstance(LevelTurnOpponent(), Opponent)


def test_straight_holds_altitude_heading_and_speed_for_90_s(engagement):
    states = fly_red(engagement, StraightOpponent(), 90.0)
    s0, s1 = states[0], states[-1]
    assert max(abs(s.altitude_m - s0.altitude_m) for s in states) < 30.0
    assert abs(math.remainder(s1.yaw_rad - 0.5, 2 * math.pi)) < math.radians(3)
    assert abs(s1.airspeed_mps - 240.0) < 5.0


def test_level_turn_holds_its_bank_altitude_and_turns_at_the_expected_rate(engagement):
    opp = LevelTurnOpponent(bank_deg=60.0)
    states = fly_red(engagement, opp, 60.0)
    settled = states[50:]
    assert all(abs(abs(math.degrees(s.roll_rad)) - 60.0) < 5.0 for s in settled)
    assert max(abs(s.altitude_m - states[0].altitude_m) for s in states) < 60.0
    # Turn rate g sqrt(n^2 - 1) / V = 4.1 deg/s at 240 m/s: check the heading change rate.
    yaw = np.unwrap([s.yaw_rad for s in settled])
    rate = abs(yaw[-1] - yaw[0]) / (0.1 * (len(settled) - 1))
    assert rate == pytest.approx(opp.turn_rate_rps(240.0), rel=0.25)


def test_level_turn_rejects_an_impossible_bank():
    with pytest.raises(ValueError, match="bank_deg"):
        LevelTurnOpponent(bank_deg=90.0)
