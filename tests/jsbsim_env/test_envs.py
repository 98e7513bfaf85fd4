"""The Gymnasium and PettingZoo envs: API compliance, determinism, fuzz, outcomes."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pettingzoo.test import parallel_api_test

import flightcombat  # noqa: F401  (registers the envs)
from flightcombat.config import ConfigError
from flightcombat.envs import make_f16_dogfight, make_opponent
from flightcombat.jsbsim_env.dogfight import F16DogfightEnv
from flightcombat.jsbsim_env.engagement import DogfightConfig
from flightcombat.jsbsim_env.observations import PRESETS, ObservationBuilder, describe_preset
from flightcombat.jsbsim_env.opponents import LevelTurnOpponent, StraightOpponent
from flightcombat.jsbsim_env.parallel import F16DogfightParallelEnv


@pytest.fixture(scope="module")
def env():
    e = F16DogfightEnv()
    yield e
    e.close()


def test_check_env_passes():
    env = gym.make("flightcombat/F16Dogfight-v0", max_duration_s=30.0)
    check_env(env.unwrapped, skip_render_check=True)


def test_parallel_api_test_passes():
    parallel_api_test(F16DogfightParallelEnv({"max_duration_s": 20.0}), num_cycles=100)


def test_make_by_opponent_name():
    env = gym.make("flightcombat/F16Dogfight-v0", opponent="level_turn")
    assert isinstance(env.unwrapped.opponent, LevelTurnOpponent)
    assert isinstance(make_opponent("straight"), StraightOpponent)


def test_unknown_opponent_is_a_clear_error():
    with pytest.raises(ValueError, match=r"unknown opponent 'red_baron'.*straight"):
        make_f16_dogfight(opponent="red_baron")


def test_bad_config_keys_are_named():
    with pytest.raises(ConfigError, match=r"unknown key 'env.max_duraton_s'"):
        DogfightConfig.from_dict({"max_duraton_s": 3})
    with pytest.raises(
        ConfigError, match=r"env.start.kinds.*unknown start geometry 'behind'|start.kinds"
    ):
        DogfightConfig.from_dict({"start": {"kinds": ["behind"]}})
    with pytest.raises(ValueError, match="must divide"):
        DogfightConfig(decision_rate_hz=7.0)
    with pytest.raises(ValueError, match="unknown observation preset"):
        DogfightConfig(observation="pixels")


def _rollout(env, seed, steps):
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for _ in range(steps):
        obs, r, term, trunc, _ = env.step(rng.uniform(-1, 1, 5).astype(np.float32))
        out.append(obs)
        if term or trunc:
            obs, _ = env.reset()
            out.append(obs)
    return np.stack(out)


def test_same_seed_same_trajectory():
    a = _rollout(F16DogfightEnv(), 7, 500)
    b = _rollout(F16DogfightEnv(), 7, 500)
    assert a.shape == b.shape
    assert np.array_equal(a, b)
    c = _rollout(F16DogfightEnv(), 8, 50)
    assert not np.array_equal(a[:51], c[:51])


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_observations_stay_in_their_box(preset):
    env = F16DogfightEnv({"observation": preset})
    assert env.observation_space.shape == (len(PRESETS[preset]),)
    for obs in _rollout(env, 1, 300):
        assert env.observation_space.contains(obs)
    assert f"| 0 | {PRESETS[preset][0].name} |" in describe_preset(preset)


def test_a_non_finite_state_gives_an_observation_inside_the_box():
    """NaN reads 0 and an infinity its bound: the engagement ends on such a state, but the
    observation handed out with it must still be one the policy's Box allows."""
    import copy

    env = F16DogfightEnv()
    env.reset(seed=3)
    env.step(np.zeros(5, dtype=np.float32))
    view = copy.copy(env.engagement.views[0])
    view.own = copy.copy(view.own)
    view.own.airspeed_mps, view.own.altitude_m = float("nan"), float("inf")
    view.own.load_factor_g = float("-inf")
    builder = ObservationBuilder("egocentric")
    obs = builder(view)
    names = builder.names
    assert env.observation_space.contains(obs)
    assert obs[names.index("airspeed")] == 0.0
    assert obs[names.index("altitude")] == env.observation_space.high[names.index("altitude")]
    assert obs[names.index("load_factor")] == env.observation_space.low[names.index("load_factor")]


def _actions(kind: str, scale: float, seed: int, n: int) -> np.ndarray:
    """500 actions of one family: uniform, bang-bang extremes, huge values, or a constant."""
    rng = np.random.default_rng(seed)
    if kind == "uniform":
        return rng.uniform(-1, 1, (n, 5))
    if kind == "bang_bang":
        return rng.choice([-1.0, 1.0], (n, 5))
    if kind == "huge":
        return rng.uniform(-scale, scale, (n, 5))
    return np.tile(rng.choice([-1.0, 0.0, 1.0], 5), (n, 1))  # held constant


@settings(
    max_examples=20, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    kind=st.sampled_from(["uniform", "bang_bang", "huge", "constant"]),
    scale=st.floats(1.0, 1e30),
    seed=st.integers(0, 2**16),
    env_seed=st.integers(0, 2**16),
)
def test_fuzz_random_and_extreme_actions_never_give_nan(env, kind, scale, seed, env_seed):
    """20 examples x 500 steps = 10,000 steps of random, extreme and out-of-range actions."""
    obs, _ = env.reset(seed=env_seed)
    for a in _actions(kind, scale, seed, 500):
        obs, r, term, trunc, info = env.step(a.astype(np.float32))
        assert np.isfinite(obs).all() and np.isfinite(r)
        assert env.observation_space.contains(obs)
        if term or trunc:
            assert info["reason"] and info["winner"] in ("agent", "opponent", "draw")
            obs, _ = env.reset()


def test_nan_action_raises_and_loses_nothing(env):
    obs, _ = env.reset(seed=0)
    t0 = env.engagement.step_count
    with pytest.raises(ValueError, match=r"action\[2\] \(elevator\) is nan"):
        env.step(np.array([0, 0, np.nan, 0, 0], dtype=np.float32))
    assert env.engagement.step_count == t0  # the bad action was never applied
    env.step(np.zeros(5, dtype=np.float32))
    with pytest.raises(ValueError, match=r"shape \(5,\)"):
        env.step(np.zeros(4, dtype=np.float32))


def test_time_limit_is_a_truncation_and_a_draw():
    env = F16DogfightEnv(
        {"max_duration_s": 2.0, "start": {"kinds": ["neutral"], "range_min_m": 4000.0}}
    )
    env.reset(seed=0)
    trim = 2 * env.engagement.fighters[0].sim.trim_throttle_cmd - 1
    for _ in range(20):
        _, _, term, trunc, info = env.step(np.array([trim, -1, 0, 0, 0], dtype=np.float32))
    assert trunc and not term
    assert info["reason"] == "time_limit" and info["winner"] == "draw"
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(5, dtype=np.float32))


@pytest.mark.parametrize("kind", ["offensive", "defensive", "neutral", "head_on"])
def test_start_geometries(kind):
    env = F16DogfightEnv()
    env.reset(seed=11, options={"start": kind})
    info = env._info()
    assert info["start"] == kind
    assert 1000.0 <= info["range_m"] <= 5000.0 + 1.0
    aa, ata = info["aa_deg"], info["ata_deg"]
    jitter = 15 + 10  # heading jitter plus the altitude offset's share
    expected = {
        "offensive": (0, 0),
        "defensive": (180, 180),
        "neutral": (90, 90),
        "head_on": (180, 0),
    }[kind]
    assert abs(aa - expected[0]) < jitter + 15 and abs(ata - expected[1]) < jitter + 15


def test_starts_are_randomised_in_place_and_bearing():
    env = F16DogfightEnv()
    headings = set()
    for seed in range(5):
        env.reset(seed=seed, options={"start": "offensive"})
        headings.add(round(env.engagement.fighters[0].sim.state.yaw_rad, 2))
    assert len(headings) == 5


def test_reward_is_idempotent_with_stateful_shaping():
    env = F16DogfightEnv({"reward": {"posture": {"enabled": True}}})
    env.reset(seed=0)
    _, r, *_ = env.step(np.zeros(5, dtype=np.float32))
    assert env.engagement.reward(0) == r == env.engagement.reward(0)
