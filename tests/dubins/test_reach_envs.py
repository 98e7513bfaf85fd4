"""DubinsReach-v0 / DubinsObstacles-v0: Gymnasium API, rewards, goals, determinism, errors."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import flightcombat  # noqa: F401  (registers the envs)
from flightcombat.dubins.envs import DubinsObstaclesEnv, DubinsReachEnv


@pytest.mark.parametrize("kwargs", [{}, {"random_target": True},
                                    {"position_in_observation": False},
                                    {"render_mode": "rgb_array"}])
@pytest.mark.parametrize("cls", [DubinsReachEnv, DubinsObstaclesEnv])
def test_check_env(cls, kwargs):
    env = cls(**kwargs)
    check_env(env, skip_render_check=kwargs.get("render_mode") is None)


@pytest.mark.parametrize("env_id", ["flightcombat/DubinsReach-v0",
                                    "flightcombat/DubinsObstacles-v0"])
def test_registered(env_id):
    env = gym.make(env_id, reward_scale=0.5)
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert set(info) == {"distance_m", "is_success", "wall_hit", "steps"}
    assert env.unwrapped.task.reward_scale == 0.5


def test_observation_fields_are_the_scaled_state():
    env = DubinsReachEnv()
    obs, _ = env.reset(seed=0, options={"start_m": (1000.0, 500.0), "heading_rad": math.pi / 2})
    o = obs["observation"]
    assert o.shape == (16,)
    # LIDAR / 1000 m: beam 0 north 3500 m (capped), beam 2 west 1000 m, beam 4 south 500 m.
    assert o[0] == 1.0 and o[2] == pytest.approx(1.0) and o[4] == pytest.approx(0.5)
    np.testing.assert_allclose(o[8:13], 0.0, atol=1e-6)  # at rest, wheel straight
    assert o[13] == pytest.approx(0.5)  # heading pi/2 over pi
    np.testing.assert_allclose(o[14:], [-0.5, -0.75])  # (x - 2000) / 2000
    np.testing.assert_allclose(obs["achieved_goal"], [-0.5, -0.75])
    np.testing.assert_allclose(obs["desired_goal"], [0.5, 0.5])  # (3000, 3000)
    obs, *_ = env.step(np.array([1.0, 0.0], np.float32))
    o = obs["observation"]
    # 50 m/s north over 300; 500 m/s^2 north over 600; steering 0.
    assert o[8] == pytest.approx(0.0, abs=1e-6) and o[9] == pytest.approx(50 / 300)
    assert o[11] == pytest.approx(500 / 600) and o[12] == 0.0


def test_step_reward_is_the_studys():
    env = DubinsReachEnv()
    env.reset(seed=0, options={"start_m": (1000.0, 1000.0), "heading_rad": 0.0})
    _, r, term, trunc, info = env.step(np.array([0.0, 0.0], np.float32))
    d = math.hypot(2000.0, 2000.0)
    assert info["distance_m"] == pytest.approx(d)
    assert r == pytest.approx(-1e-5 * d)
    assert not (term or trunc or info["wall_hit"] or info["is_success"])


def test_reaching_the_target_terminates_with_the_bonus():
    env = DubinsReachEnv(target_radius_m=100.0)
    env.reset(seed=0, options={"start_m": (2880.0, 3000.0), "heading_rad": 0.0,
                               "target_m": (3000.0, 3000.0)})
    total, steps = 0.0, 0
    while True:
        _, r, term, trunc, info = env.step(np.array([1.0, 0.0], np.float32))
        total, steps = total + r, steps + 1
        if term or trunc:
            break
    assert term and info["is_success"] and info["distance_m"] <= 100.0
    assert r == pytest.approx(10_000.0 - 1e-5 * info["distance_m"])
    assert steps == 3  # 2.5 m, 10 m, 22.5 m: within 100 m after the third step
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(2, np.float32))


def test_reward_scale_scales_every_term():
    a, b = DubinsReachEnv(), DubinsReachEnv(reward_scale=1e-3)
    opts = {"start_m": (3960.0, 2000.0), "heading_rad": 0.0}
    a.reset(seed=0, options=opts)
    b.reset(seed=0, options=opts)
    for _ in range(4):
        act = np.array([1.0, 0.0], np.float32)
        ra, rb = a.step(act)[1], b.step(act)[1]
        assert rb == pytest.approx(1e-3 * ra)


def test_truncation_after_max_steps():
    env = DubinsReachEnv(max_episode_steps=7)
    env.reset(seed=3)
    for t in range(7):
        _, _, term, trunc, info = env.step(np.zeros(2, np.float32))
        assert term is False
        assert trunc == (t == 6)
    assert info["steps"] == 7


def test_compute_reward_and_terminated_match_the_env():
    env = DubinsObstaclesEnv(max_episode_steps=200)
    obs, _ = env.reset(seed=5)
    rng = np.random.default_rng(5)
    ags, dgs, infos, rewards, terms = [], [], [], [], []
    for t in range(200):
        # Straight ahead first (it must meet a wall within 20 s), then random.
        act = np.array([1.0, 0.0]) if t < 100 else rng.uniform(-1, 1, 2)
        obs, r, term, trunc, info = env.step(act.astype(np.float32))
        ags.append(obs["achieved_goal"])
        dgs.append(obs["desired_goal"])
        infos.append(info)
        rewards.append(r)
        terms.append(term)
        if term or trunc:
            break
    ag, dg = np.array(ags), np.array(dgs)
    assert sum(i["wall_hit"] for i in infos) > 10
    got = env.compute_reward(ag, dg, np.array(infos, dtype=object))
    np.testing.assert_allclose(got, rewards, rtol=1e-5, atol=1e-6)
    # The dict-of-arrays form (vector envs) gives the same.
    got2 = env.compute_reward(ag, dg, {"wall_hit": np.array([i["wall_hit"] for i in infos])})
    np.testing.assert_allclose(got2, rewards, rtol=1e-5, atol=1e-6)
    np.testing.assert_array_equal(env.compute_terminated(ag, dg, None), terms)
    # Relabelled to the achieved goal itself: success (+10,000) and terminated.
    np.testing.assert_array_equal(env.compute_terminated(ag, ag, None), True)
    assert (env.compute_reward(ag, ag, None) == 10_000.0).all()
    assert env.compute_truncated(ag, dg, None).shape == (len(ags),)


def test_compute_reward_with_a_wall_hit():
    env = DubinsReachEnv()
    obs, _ = env.reset(seed=0, options={"start_m": (3990.0, 2000.0), "heading_rad": 0.0})
    for _ in range(3):  # 2.5 m, then 7.5 m: the wall, 10 m away, is hit in the second step
        obs, r, _, _, info = env.step(np.array([1.0, 0.0], np.float32))
        if info["wall_hit"]:
            break
    assert info["wall_hit"] and info["steps"] == 2
    got = env.compute_reward(obs["achieved_goal"][None], obs["desired_goal"][None], [info])
    assert got[0] == pytest.approx(r, rel=1e-5)
    assert env.compute_reward(obs["achieved_goal"], obs["desired_goal"], info) == pytest.approx(r)
    with pytest.raises(ValueError, match="same shape"):
        env.compute_reward(np.zeros((3, 2)), np.zeros((2, 2)), None)


def test_same_seed_same_episode():
    def run(seed):
        env = DubinsObstaclesEnv(random_target=True)
        obs, _ = env.reset(seed=seed)
        env.action_space.seed(seed)
        out = [obs["observation"]]
        for _ in range(50):
            obs, r, *_ = env.step(env.action_space.sample())
            out.append(np.append(obs["observation"], r))
        return np.concatenate(out)

    np.testing.assert_array_equal(run(11), run(11))
    assert not np.array_equal(run(11), run(12))


def test_random_starts_respect_the_rules():
    env = DubinsObstaclesEnv()
    for seed in range(50):
        _, info = env.reset(seed=seed)
        s = env.world.state
        assert info["distance_m"] >= 500.0
        assert env.task.layout.clearance_ok(s.x_m, s.y_m, 100.0)[0]
        assert s.speed_mps[0] == 0.0
    assert env.task.target_m == (3300.0, 3300.0)


@pytest.mark.parametrize("action,match", [
    (np.zeros(3, np.float32), "shape"), (np.zeros((1, 2), np.float32), "shape"),
    (np.array([np.nan, 0.0], np.float32), "non-finite"),
    (np.array([0.0, np.inf], np.float32), "non-finite"),
])
def test_bad_actions(action, match):
    env = DubinsReachEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(action)


@pytest.mark.parametrize("kwargs,match", [
    ({"target_m": (5000.0, 1.0)}, "outside"), ({"target_radius_m": 0.0}, "target_radius_m"),
    ({"max_episode_steps": 0}, "max_episode_steps"),
    ({"reward_scale": float("nan")}, "reward_scale"),
    ({"render_mode": "human"}, "render_mode"), ({"vehicle": {"wheelbase_m": -1.0}}, "wheelbase_m"),
])
def test_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        DubinsReachEnv(**kwargs)


def test_bad_reset_options():
    env = DubinsReachEnv()
    with pytest.raises(ValueError, match="unknown reset option 'speed'"):
        env.reset(seed=0, options={"speed": 3})
    with pytest.raises(ValueError, match="inside an obstacle"):
        DubinsObstaclesEnv().reset(seed=0, options={"start_m": (1900.0, 1900.0)})


def test_render_frame():
    env = DubinsObstaclesEnv(render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(5):
        env.step(np.array([1.0, 0.3], np.float32))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.std() > 0
