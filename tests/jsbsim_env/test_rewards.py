"""Reward terms flown in real engagements: the damage term pays the gun's hits as they land."""

import math

import numpy as np
import pytest

from flightcombat.config import ConfigError
from flightcombat.jsbsim_env.engagement import DogfightConfig, Engagement
from flightcombat.jsbsim_env.simulator import InitialCondition

ONLY_DAMAGE = {"advantage": {"enabled": False}, "events": {"enabled": False},
               "damage": {"enabled": True, "dealt": 40.0, "taken": -60.0}}


def _gun_line_engagement(reward: dict) -> Engagement:
    """Blue 400 m behind red on its gun line, both straight and level (as in test_gun)."""
    eng = Engagement(DogfightConfig.from_dict({"reward": reward}))
    ic_blue = InitialCondition(0.0, 0.0, 5000.0, 0.0, 240.0)
    eng.reset(np.random.default_rng(0), starts=(ic_blue, ic_blue))
    pitch = eng.fighters[0].sim.state.pitch_rad
    ic_red = InitialCondition(0.0, 400.0, 5000.0 + 400.0 * math.tan(pitch), 0.0, 240.0)
    eng.reset(np.random.default_rng(0), starts=(ic_blue, ic_red))
    return eng


def test_damage_term_pays_each_hit_and_sums_to_a_kill():
    eng = _gun_line_engagement(ONLY_DAMAGE)
    trims = [f.sim.trim_throttle_cmd * 2 - 1 for f in eng.fighters]
    blue, red, paid_steps = 0.0, 0.0, 0
    while True:
        health = eng.fighters[1].health
        out = eng.step([trims[0], -1, 0, 0, 0], [trims[1], -1, 0, 0, 0])
        r_blue, r_red = eng.reward(0), eng.reward(1)
        # Each step pays exactly the health this step's rounds took, no more.
        assert r_blue == pytest.approx(40.0 * (health - eng.fighters[1].health))
        paid_steps += r_blue > 0.0
        blue, red = blue + r_blue, red + r_red
        if out.terminated or out.truncated:
            break
    assert out.reason == "killed" and out.winner == "blue"
    assert blue == pytest.approx(40.0)    # the whole health of the target, in hits
    assert red == pytest.approx(-60.0)    # red paid for its whole health, in hits taken
    assert paid_steps > 1                 # paid as the burst lands, not only at the kill


def test_damage_term_charges_the_target_for_what_it_took():
    eng = _gun_line_engagement(ONLY_DAMAGE)
    trims = [f.sim.trim_throttle_cmd * 2 - 1 for f in eng.fighters]
    eng.step([trims[0], -1, 0, 0, 0], [trims[1], -1, 0, 0, 0])
    lost = 1.0 - eng.fighters[1].health
    assert lost > 0.0
    assert eng.reward(1) == pytest.approx(-60.0 * lost)


def test_damage_term_is_off_by_default_and_bad_keys_are_named():
    assert DogfightConfig().reward.damage.enabled is False
    with pytest.raises(ConfigError, match="damage"):
        DogfightConfig.from_dict({"reward": {"damage": {"dealtt": 1.0}}})
