"""Gun tests: kill time as predicted, no round outside the cone, rounds decrease."""

import math

import numpy as np
import pytest

from flightcombat.jsbsim_env.engagement import Engagement
from flightcombat.jsbsim_env.geometry import Geometry, relative_geometry
from flightcombat.jsbsim_env.gun import Gun
from flightcombat.jsbsim_env.profiles import load_profile
from flightcombat.jsbsim_env.simulator import InitialCondition


def geometry(range_m, gun_angle_deg):
    a = math.radians(gun_angle_deg)
    return Geometry(range_m, 0.0, a, 0.0, a, 0.0, 0.0, (range_m, 0.0, 0.0), (0.0, 0.0, 0.0))


def test_no_round_outside_the_cone_or_range_band():
    gun = Gun(load_profile("f16").gun)
    spec = gun.spec
    for g in (
        geometry(500, spec.cone_half_angle_deg * 1.01),
        geometry(spec.min_range_m * 0.9, 0),
        geometry(spec.max_range_m * 1.01, 0),
        geometry(500, 90),
    ):
        shot = gun.fire(g, 0.1)
        assert shot.rounds_fired == 0 and shot.damage == 0.0
    assert gun.rounds == spec.rounds


def test_rounds_decrease_at_the_rate_of_fire_and_run_out():
    gun = Gun(load_profile("f16").gun)
    spec = gun.spec
    shot = gun.fire(geometry(500, 0), 0.1)
    assert shot.rounds_fired == round(spec.rate_of_fire_rps * 0.1)
    assert gun.rounds == spec.rounds - shot.rounds_fired
    fired = shot.rounds_fired
    for _ in range(1000):
        fired += gun.fire(geometry(500, 0), 0.1).rounds_fired
    assert fired == spec.rounds and gun.rounds == 0
    assert gun.fire(geometry(500, 0), 0.1).rounds_fired == 0


def test_damage_falls_off_with_angle_and_range():
    gun = Gun(load_profile("f16").gun)
    s = gun.spec
    assert gun.hit_probability(300, 0) == pytest.approx(s.hit_probability_max)
    assert gun.hit_probability(300, 0.5 * gun.cone_half_angle_rad) == pytest.approx(
        0.5 * s.hit_probability_max
    )
    mid = 0.5 * (s.effective_range_m + s.max_range_m)
    assert gun.hit_probability(mid, 0) == pytest.approx(0.5 * s.hit_probability_max)


def test_a_target_held_in_the_cone_dies_when_the_damage_model_predicts():
    """Blue flies right behind red at the same speed, both straight and level."""
    eng = Engagement()
    spec = eng.fighters[0].profile.gun
    range_m = 400.0
    ic_blue = InitialCondition(0.0, 0.0, 5000.0, 0.0, 240.0)
    eng.reset(np.random.default_rng(0), starts=(ic_blue, ic_blue))
    # Put red on blue's gun line: level flight at trim flies the nose alpha above the path.
    pitch = eng.fighters[0].sim.state.pitch_rad
    ic_red = InitialCondition(0.0, range_m, 5000.0 + range_m * math.tan(pitch), 0.0, 240.0)
    eng.reset(np.random.default_rng(0), starts=(ic_blue, ic_red))
    g = relative_geometry(eng.fighters[0].sim.state, eng.fighters[1].sim.state)
    predicted_s = Gun(spec).time_to_kill_s(g.range_m, g.gun_angle_rad)
    assert math.isfinite(predicted_s)
    trims = [f.sim.trim_throttle_cmd * 2 - 1 for f in eng.fighters]
    t = 0.0
    while True:
        out = eng.step([trims[0], -1, 0, 0, 0], [trims[1], -1, 0, 0, 0])
        t += eng.decision_dt_s
        if out.terminated or out.truncated:
            break
    assert out.reason == "killed" and out.winner == "blue"
    # Level flight at trim: the geometry barely changes, so the kill comes on time to a step.
    assert t == pytest.approx(predicted_s, abs=eng.decision_dt_s + 1e-9)
    assert eng.fighters[1].health == 0.0
    assert eng.fighters[0].health == 1.0  # red never had blue in its cone
    rounds_used = spec.rounds - eng.fighters[0].gun.rounds
    assert rounds_used == pytest.approx(
        predicted_s * spec.rate_of_fire_rps, abs=spec.rate_of_fire_rps * 0.1
    )
