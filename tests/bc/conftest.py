"""Shared fixtures: demonstrations of a real (scripted) expert flying the JSBSim F-16."""

import numpy as np
import pytest

from flightcombat.jsbsim_env.engagement import DogfightConfig, Engagement
from flightcombat.jsbsim_env.opponents import StraightOpponent


def collect_straight_demos(episodes=8, seconds=20.0, noise=0.1):
    """The straight-and-level pilot flies blue; record its seat's observations and actions.

    The executed action carries Gaussian noise while the clean expert action is recorded,
    so the demonstrations show recoveries (without them a clone drifts off and over-g's).
    """
    rng = np.random.default_rng(99)
    eng = Engagement(DogfightConfig(max_duration_s=seconds))
    expert, red = StraightOpponent(), StraightOpponent()
    obs, act, ep = [], [], []
    for e in range(episodes):
        eng.reset(np.random.default_rng(e), kind="neutral")
        expert.reset(e)
        red.reset(e)
        while True:
            o = eng.observation(0)
            a = expert.act(o, eng.views[0])
            obs.append(o)
            act.append(a)
            ep.append(e)
            executed = np.clip(a + rng.normal(0.0, noise, 5), -1, 1)
            out = eng.step(executed, red.act(None, eng.views[1]))
            if out.terminated or out.truncated:
                break
    return np.array(obs), np.array(act), np.array(ep)


@pytest.fixture(scope="session")
def make_demos():
    return collect_straight_demos
