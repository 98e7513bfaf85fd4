"""The ``gunnery`` preset: extended + the target off the nose at the gun's scale, the LOS rate."""

import math

import numpy as np
import pytest

from flightcombat.jsbsim_env.dogfight import F16DogfightEnv
from flightcombat.jsbsim_env.engagement import DogfightConfig, Engagement
from flightcombat.jsbsim_env.observations import (
    BORESIGHT_SCALE_RAD,
    EXTENDED,
    GUNNERY,
    _los_rate,
)
from flightcombat.jsbsim_env.simulator import InitialCondition

NAMES = [f.name for f in GUNNERY]


def _obs(view):
    return {f.name: f.get(view) for f in GUNNERY}


def test_gunnery_extends_the_extended_preset():
    assert NAMES[: len(EXTENDED)] == [f.name for f in EXTENDED]
    ext, gun = F16DogfightEnv({"observation": "extended"}), F16DogfightEnv(
        {"observation": "gunnery"})
    a, _ = ext.reset(seed=4)
    b, _ = gun.reset(seed=4)
    np.testing.assert_array_equal(a, b[: len(EXTENDED)])
    assert gun.observation_space.contains(b)


def test_a_target_a_degree_above_the_nose_reads_half_a_cone():
    """Red 500 m out along blue's nose, raised by 1 deg: the elevation field reads 1 deg."""
    eng = Engagement()
    blue = InitialCondition(0.0, 0.0, 5000.0, 0.0, 240.0)
    eng.reset(np.random.default_rng(0), starts=(blue, blue))
    pitch = eng.fighters[0].sim.state.pitch_rad  # the nose, alpha above the path
    up = pitch + math.radians(1.0)
    red = InitialCondition(0.0, 500.0 * math.cos(up), 5000.0 + 500.0 * math.sin(up), 0.0, 240.0)
    eng.reset(np.random.default_rng(0), starts=(blue, red))
    o = _obs(eng.views[0])
    assert o["boresight_elevation"] == pytest.approx(math.radians(1.0), abs=math.radians(0.05))
    assert abs(o["boresight_azimuth"]) < math.radians(0.05)
    assert o["boresight_elevation"] / BORESIGHT_SCALE_RAD == pytest.approx(0.5, abs=0.03)
    # Both flying the same straight line at the same speed: the LOS does not turn.
    assert abs(o["los_rate_pitch"]) < 1e-3 and abs(o["los_rate_yaw"]) < 1e-3
    # Red pulls up: the LOS turns nose-up (+ about body y) and the target climbs off the
    # nose at the LOS rate less blue's own pitch rate.
    trims = [f.sim.trim_throttle_cmd * 2 - 1 for f in eng.fighters]
    rel = []
    for _ in range(10):
        eng.step([trims[0], -1, 0, 0, 0], [trims[1], -1, -0.4, 0, 0])
        v = eng.views[0]
        rel.append(_los_rate(1)(v) - v.own.pitch_rate_rps)
    o2 = _obs(eng.views[0])
    assert o2["los_rate_pitch"] > 0.0 and abs(o2["los_rate_yaw"]) < 0.2 * o2["los_rate_pitch"]
    climbed = o2["boresight_elevation"] - o["boresight_elevation"]
    assert climbed == pytest.approx(np.mean(rel) * 10 * eng.decision_dt_s, rel=0.2)


def test_los_rate_is_how_fast_the_line_of_sight_turns():
    """In a real crossing fight, the angle the LOS turns through in one step is the LOS
    rate's (all three body components) times the step, within a few percent."""
    eng = Engagement()
    eng.reset(np.random.default_rng(3), "neutral")
    trims = [f.sim.trim_throttle_cmd * 2 - 1 for f in eng.fighters]
    turn = [trims[1], -1.0, -0.3, 0.0, 0.4]  # red rolls and pulls: the LOS swings

    def los_enu(e):
        a, b = e.fighters[0].sim.state, e.fighters[1].sim.state
        r = np.array([b.east_m - a.east_m, b.north_m - a.north_m, b.up_m - a.up_m])
        return r / np.linalg.norm(r)

    checked = 0
    for _ in range(30):
        before, v0 = los_enu(eng), eng.views[0]
        w0 = np.array([_los_rate(i)(v0) for i in range(3)])
        eng.step([trims[0], -1, 0, 0, 0], turn)
        w1 = np.array([_los_rate(i)(eng.views[0]) for i in range(3)])
        turned = math.acos(min(1.0, float(before @ los_enu(eng))))
        rate = 0.5 * (np.linalg.norm(w0) + np.linalg.norm(w1))
        if rate * eng.decision_dt_s > 1e-3:
            assert turned == pytest.approx(rate * eng.decision_dt_s, rel=0.05)
            checked += 1
    assert checked > 10


def test_energy_extends_gunnery_with_the_targets_airspeed_and_load_factor():
    from flightcombat.jsbsim_env.observations import ENERGY, LOAD_FACTOR_SCALE_G, SPEED_SCALE_MPS

    assert [f.name for f in ENERGY[: len(GUNNERY)]] == NAMES
    from flightcombat.envs import make_opponent

    config = DogfightConfig(observation="energy")
    env = F16DogfightEnv(config, opponent=make_opponent("level_turn", config))
    obs, _ = env.reset(seed=4)
    for _ in range(60):  # the level turn loads the target up
        obs, *_ = env.step(np.array([0.5, -1.0, 0.0, 0.0, 0.0], dtype=np.float32))
    target = env.engagement.fighters[1].sim.state
    assert target.load_factor_g > 1.5
    assert obs[len(GUNNERY)] == pytest.approx(target.calibrated_airspeed_mps / SPEED_SCALE_MPS)
    assert obs[len(GUNNERY) + 1] == pytest.approx(target.load_factor_g / LOAD_FACTOR_SCALE_G)
    assert env.observation_space.contains(obs)
