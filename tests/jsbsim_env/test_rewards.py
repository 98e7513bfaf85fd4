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


ONLY_ENERGY = {"advantage": {"enabled": False}, "events": {"enabled": False},
               "target_energy": {"enabled": True, "scale": 30.0, "low_cas_mps": 100.0,
                                 "high_cas_mps": 300.0, "gamma": 0.99}}


def _energy_potential(eng: Engagement, seat: int) -> float:
    cas = eng.fighters[1 - seat].sim.state.calibrated_airspeed_mps
    return min(max((cas - 100.0) / 200.0, 0.0), 1.0)


def _abreast_engagement(reward: dict) -> Engagement:
    """Blue and red 2 km abreast, straight and level at 240 m/s: no gun, no fight."""
    eng = Engagement(DogfightConfig.from_dict({"reward": reward}))
    eng.reset(np.random.default_rng(0), starts=(InitialCondition(0.0, 0.0, 5000.0, 0.0, 240.0),
                                                 InitialCondition(2000.0, 0.0, 5000.0, 0.0, 240.0)))
    return eng


def test_target_energy_term_is_the_discounted_change_of_the_targets_airspeed():
    eng = _abreast_engagement(ONLY_ENERGY)
    phi = start = [_energy_potential(eng, s) for s in (0, 1)]
    assert 0.0 < start[0] < 1.0   # the target flies between the two bounds: the term moves
    # Red on full burner, blue on idle: blue's target speeds up and red's slows down.
    total, discount = 0.0, 1.0
    for _ in range(30):
        out = eng.step([-1, -1, 0, 0, 0], [1, -1, 0, 0, 0])
        new = [_energy_potential(eng, s) for s in (0, 1)]
        for seat in (0, 1):
            paid = 30.0 * (0.99 * new[seat] - phi[seat])
            assert eng.reward(seat) == pytest.approx(paid, abs=1e-9)
        total += discount * eng.reward(0)
        discount *= 0.99
        phi = new
        assert not (out.terminated or out.truncated)
    assert phi[0] > start[0] and phi[1] < start[1]
    # Potential-based: the discounted sum telescopes to the potentials at the two ends.
    assert total == pytest.approx(30.0 * (discount * phi[0] - start[0]), abs=1e-9)


def test_target_energy_term_is_off_by_default_and_its_bounds_are_checked():
    assert DogfightConfig().reward.target_energy.enabled is False
    with pytest.raises(ConfigError, match="high_cas_mps"):
        DogfightConfig.from_dict({"reward": {"target_energy": {"low_cas_mps": 250.0,
                                                                "high_cas_mps": 200.0}}})
    with pytest.raises(ConfigError, match="target_energy.gamma"):
        DogfightConfig.from_dict({"reward": {"target_energy": {"gamma": 1.5}}})
    with pytest.raises(ConfigError, match="target_energy"):
        DogfightConfig.from_dict({"reward": {"target_energy": {"scal": 1.0}}})
