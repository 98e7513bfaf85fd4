"""The 2D dogfight: geometry, zero-sum reward, gun-cone kills, PettingZoo and Gymnasium APIs."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test

import flightcombat  # noqa: F401  (registers the envs)
from flightcombat.dubins.dogfight import (
    DogfightTask,
    DogfightWorld,
    Dubins2DDogfightEnv,
    DubinsDogfightEnv,
    batched_engagements,
    geometry,
)
from flightcombat.dubins.opponents import (
    PrecisePursuit,
    PurePursuit,
    Standoff,
    Straight,
    make_opponent,
)
from flightcombat.dubins.vehicle import VehicleState


def placed(x0, y0, h0, x1, y1, h1, speed=(0.0, 0.0), task=None) -> DogfightWorld:
    w = DogfightWorld(1, task or DogfightTask())
    w.reset_games(np.array([0]), [np.random.default_rng(0)])
    w.state.x_m[:] = [x0, x1]
    w.state.y_m[:] = [y0, y1]
    w.state.heading_rad[:] = [h0, h1]
    w.state.speed_mps[:] = speed
    w.geo = geometry(w.state, 1)  # as after a step: observations read the cached geometry
    return w


def test_geometry_tail_and_head_on():
    s = VehicleState.zeros(2)
    # uav_0 at (0, 0) heading east, uav_1 at (300, 0) heading east: uav_0 sits on its tail.
    s.x_m[:] = [0.0, 300.0]
    s.heading_rad[:] = [0.0, 0.0]
    g = geometry(s, 1)
    assert g["range_m"][0].tolist() == [300.0, 300.0]
    assert g["ata_rad"][0, 0] == pytest.approx(0.0) and g["aa_rad"][0, 0] == pytest.approx(0.0)
    assert abs(g["ata_rad"][0, 1]) == pytest.approx(math.pi)  # uav_1's tail faces uav_0
    assert g["aa_rad"][0, 1] == pytest.approx(math.pi)
    # Head-on: both ATA 0, both AA pi.
    s.heading_rad[:] = [0.0, math.pi]
    g = geometry(s, 1)
    np.testing.assert_allclose(g["ata_rad"][0], 0.0, atol=1e-12)
    np.testing.assert_allclose(g["aa_rad"][0], math.pi)
    # Beam: uav_1 north of uav_0, crossing west; uav_0 points east: ATA +90 deg.
    s.x_m[:], s.y_m[:], s.heading_rad[:] = [0.0, 0.0], [0.0, 400.0], [0.0, math.pi]
    g = geometry(s, 1)
    assert g["ata_rad"][0, 0] == pytest.approx(math.pi / 2)
    assert g["aa_rad"][0, 0] == pytest.approx(math.pi / 2)


def test_reward_is_zero_sum_and_geometry_score_antisymmetric():
    task = DogfightTask()
    world = DogfightWorld(64, task)
    rng = np.random.default_rng(0)
    world.reset_games(np.arange(64), [np.random.default_rng(i) for i in range(64)])
    for _ in range(200):
        r = world.step(rng.uniform(-1, 1, (64, 2, 2)))
        np.testing.assert_allclose(r[:, 0], -r[:, 1], atol=1e-12)
        g = world.geo
        score = 1 - (g["aa_rad"] + np.abs(g["ata_rad"])) / math.pi
        np.testing.assert_allclose(score[:, 0], -score[:, 1], atol=1e-9)


def test_kill_after_holding_the_gun_cone():
    # uav_0 500 m behind uav_1, both heading east at 300 m/s, full throttle, straight:
    # uav_0 holds uav_1 at 0 deg, 300 m range: killed after 10 steps.
    w = placed(1000.0, 2000.0, 0.0, 1300.0, 2000.0, 0.0, speed=(300.0, 300.0),
               task=DogfightTask(observation="extended", tracking_reward=1.0))
    total = np.zeros(2)
    for t in range(10):
        r = w.step(np.tile([1.0, 0.0], (1, 2, 1)))[0]
        total += r
        assert w.terminated()[0] == (t == 9)
        o = w.observations()[0]  # the extended layout shows both gun-hold counters
        assert o[0, 15] == pytest.approx((t + 1) / 10) and o[1, 16] == pytest.approx((t + 1) / 10)
        assert o[0, 14] == pytest.approx(0.0, abs=1e-6) and o[1, 15] == 0.0
    assert w.outcome()[0] == 1 and w.killed[0].tolist() == [False, True]
    # Last step: the kill (+100), tracking (+1: only uav_0 has the other in its cone) and
    # the best geometry (g = 1 at 300 m: +0.1).
    assert r[0] == pytest.approx(100.0 + 1.0 + 0.1)
    assert r[1] == pytest.approx(-r[0])
    # Every step before: tracking and geometry only.
    assert total[0] == pytest.approx(10 * (1.0 + 0.1) + 100.0)


def test_tracking_term_rewards_the_cone_only():
    # uav_0 aims 2 deg off uav_1 (inside the 2.9 deg cone), then 4 deg off (outside).
    for off_deg, expected in ((2.0, 1.0), (4.0, 0.0)):
        w = placed(1000.0, 2000.0, math.radians(off_deg), 1400.0, 2000.0, 0.0,
                   task=DogfightTask(tracking_reward=1.0))
        r = w.step(np.zeros((1, 2, 2)))[0]
        g = w.geo
        geometry_term = 0.1 * (1 - (g["aa_rad"][0, 0] + abs(g["ata_rad"][0, 0])) / math.pi)
        assert r[0] == pytest.approx(expected + geometry_term)
    assert DogfightTask().tracking_reward == 0.0  # the study's reward by default
    w = placed(1000.0, 2000.0, 0.0, 1400.0, 2000.0, 0.0)
    assert w.step(np.zeros((1, 2, 2)))[0, 0] == pytest.approx(0.1)


def test_head_on_pass_is_no_kill_and_mutual_holds_are_a_draw():
    # Head-on at 600 m/s closure from 1200 m: in the gun range for under 10 steps.
    w = placed(1400.0, 2000.0, 0.0, 2600.0, 2000.0, math.pi, speed=(300.0, 300.0))
    for _ in range(30):
        w.step(np.tile([1.0, 0.0], (1, 2, 1)))
        assert not w.terminated()[0]
    # Two stationary vehicles facing each other 300 m apart: both hold, both die: a draw.
    w = placed(1000.0, 2000.0, 0.0, 1300.0, 2000.0, math.pi)
    for _ in range(10):
        w.step(np.zeros((1, 2, 2)))
    assert w.terminated()[0] and w.killed[0].all() and w.outcome()[0] == 0


def test_aspect_limit_blocks_head_on_kills():
    task = DogfightTask(gun_max_aspect_rad=math.radians(90))
    w = placed(1000.0, 2000.0, 0.0, 1300.0, 2000.0, math.pi, task=task)
    for _ in range(20):
        w.step(np.zeros((1, 2, 2)))
    assert not w.terminated()[0]


@pytest.mark.parametrize("penalty", [0.0, 1.0])
def test_wall_hit_is_zero_sum(penalty):
    task = DogfightTask(wall_penalty=penalty)
    w = placed(3990.0, 2000.0, 0.0, 1000.0, 1000.0, 0.0, speed=(300.0, 0.0), task=task)
    r = w.step(np.array([[[1.0, 0.0], [0.0, 0.0]]]))[0]
    assert w.wall_hit[0].tolist() == [True, False]
    g = w.geo
    geometry_term = 0.1 * (1 - (g["aa_rad"][0, 0] + abs(g["ata_rad"][0, 0])) / math.pi) \
        * math.exp(-(g["range_m"][0, 0] - 500.0) / 1000.0)
    assert r[0] == pytest.approx(-penalty + geometry_term)
    assert r[1] == pytest.approx(-r[0])


def test_pure_pursuit_points_at_the_target():
    task = DogfightTask()
    w = placed(1000.0, 1000.0, 0.0, 1000.0, 3000.0, 0.0, task=task)  # target due north
    pp = PurePursuit(task)
    for _ in range(15):
        obs = w.observations()
        w.step(np.stack([pp.act(obs[:, 0]), np.zeros((1, 2))], axis=1))
    assert abs(w.geo["ata_rad"][0, 0]) < math.radians(4)
    assert w.state.speed_mps[0] == 300.0
    assert w.state.y_m[0] > 1300.0  # 360 m flown in 15 steps from rest, nearly all north


def test_pure_pursuit_is_a_fair_but_beatable_opponent():
    task = DogfightTask()
    seeds = list(range(100, 160))
    pp = PurePursuit(task)
    straight = batched_engagements(task, Straight().act, pp, seeds)["outcome"]
    assert (straight == -1).mean() >= 0.6 and (straight == 1).sum() == 0  # no pushover
    mirror = batched_engagements(task, PurePursuit(task).act, pp, seeds)["outcome"]
    assert (mirror == 0).all()  # symmetric pilots: no side wins
    # Aiming finer than full-speed pursuit can (slower: smaller heading steps) wins often.
    precise = batched_engagements(task, PrecisePursuit(task).act, pp, seeds)["outcome"]
    assert (precise == 1).mean() >= 0.3 and (precise == -1).mean() <= 0.05


def test_standoff_pilot_beats_pure_pursuit():
    task = DogfightTask(observation="extended")
    seeds = list(range(100, 160))
    out = batched_engagements(task, Standoff(task).act, PurePursuit(task), seeds)["outcome"]
    assert (out == 1).mean() >= 0.95, f"standoff won {(out == 1).sum()} of {len(seeds)}"
    # It also wins from the other seat (as uav_1), flying from uav_1's observation.
    pp_first = batched_engagements(task, PurePursuit(task).act, make_opponent("standoff", task),
                                   seeds)["outcome"]
    assert (pp_first == -1).mean() >= 0.95
    with pytest.raises(ValueError, match="extended"):
        Standoff(DogfightTask())
    with pytest.raises(ValueError, match="20 fields"):
        Standoff(task).act(np.zeros((1, 17)))


def test_observation_layouts():
    env = Dubins2DDogfightEnv()
    obs, infos = env.reset(seed=3)
    assert obs["uav_0"].shape == (9,)
    w = env.world
    s = w.state
    o0 = obs["uav_0"]
    np.testing.assert_allclose(o0[:2], [(s.x_m[0] - 2000) / 2000, (s.y_m[0] - 2000) / 2000],
                               rtol=1e-6)
    np.testing.assert_allclose(o0[5:7], obs["uav_1"][:2])
    assert o0[8] == pytest.approx(infos["uav_0"]["ata_rad"] / math.pi, rel=1e-6)
    ext = Dubins2DDogfightEnv(observation="extended")
    o, _ = ext.reset(seed=3)
    assert o["uav_0"].shape == (20,)
    np.testing.assert_allclose(o["uav_0"][:9], o0)
    assert o["uav_0"][9] == pytest.approx(o["uav_1"][2])


def test_extended_fields_opponent_aim_speed_and_range_rate():
    # uav_0 heads east at 100 m/s; uav_1 400 m east of it heads 4 deg off due west (its nose
    # 4 deg off uav_0) at 200 m/s.
    task = DogfightTask(observation="extended")
    w = placed(1000.0, 2000.0, 0.0, 1400.0, 2000.0, math.pi - math.radians(4.0),
               speed=(100.0, 200.0), task=task)
    o = w.observations()[0]
    cone = task.gun_cone_half_angle_rad
    # uav_0 sees uav_1's aim error (4 deg, over twice the 2.9 deg cone), uav_1 sees uav_0's (0)
    assert o[0, 17] == pytest.approx(math.radians(4.0) / (2 * cone), rel=1e-5)
    assert abs(o[0, 17]) > 0.5 and o[1, 17] == pytest.approx(0.0, abs=1e-6)
    assert o[0, 18] == pytest.approx(100.0 / 300.0) and o[1, 18] == pytest.approx(200.0 / 300)
    closing = (100.0 + 200.0 * math.cos(math.radians(4.0))) / 600.0
    assert o[0, 19] == pytest.approx(-closing, rel=1e-5) and o[1, 19] == o[0, 19]
    w.state.speed_mps[:] = [-150.0, 0.0]  # reversing: negative own speed, opening range
    o = w.observations()[0]
    assert o[0, 18] == pytest.approx(-0.5) and o[0, 19] == pytest.approx(0.25)


def test_parallel_api():
    parallel_api_test(Dubins2DDogfightEnv(), num_cycles=300)
    parallel_api_test(Dubins2DDogfightEnv(observation="extended", max_episode_steps=50),
                      num_cycles=300)


def test_parallel_env_episode_and_errors():
    env = Dubins2DDogfightEnv(max_episode_steps=20)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="missing"):
        env.step({"uav_0": np.zeros(2, np.float32)})
    with pytest.raises(ValueError, match="shape"):
        env.step({"uav_0": np.zeros(3, np.float32), "uav_1": np.zeros(2, np.float32)})
    with pytest.raises(ValueError, match="non-finite"):
        env.step({"uav_0": np.array([np.nan, 0], np.float32), "uav_1": np.zeros(2, np.float32)})
    for _ in range(20):
        obs, rew, term, trunc, infos = env.step({a: np.zeros(2, np.float32) for a in env.agents})
        assert rew["uav_0"] == pytest.approx(-rew["uav_1"])
    assert trunc["uav_0"] and env.agents == []
    with pytest.raises(RuntimeError, match="reset"):
        env.step({"uav_0": np.zeros(2), "uav_1": np.zeros(2)})


@pytest.mark.parametrize("obs_kind", ["study", "extended"])
def test_single_agent_env(obs_kind):
    env = DubinsDogfightEnv(observation=obs_kind)
    check_env(env)
    g = gym.make("flightcombat/DubinsDogfight-v0", opponent="straight")
    obs, info = g.reset(seed=0)
    assert g.observation_space.contains(obs) and "is_success" in info


def test_single_agent_env_matches_batched_engagements():
    """One engagement flown by the env, step by step, equals the batched fly-off."""
    task_kwargs = {"max_episode_steps": 300}
    seeds = [7, 8, 9]
    agent = PurePursuit(DogfightTask(**task_kwargs))
    batch = batched_engagements(DogfightTask(**task_kwargs), agent.act,
                                PurePursuit(DogfightTask(**task_kwargs), throttle=0.5), seeds)
    for k, seed in enumerate(seeds):
        env = DubinsDogfightEnv(opponent=PurePursuit(DogfightTask(**task_kwargs), throttle=0.5),
                                **task_kwargs)
        obs, _ = env.reset(seed=seed)
        total, steps = 0.0, 0
        while True:
            obs, r, term, trunc, info = env.step(agent.act(obs[None])[0].astype(np.float32))
            total, steps = total + r, steps + 1
            if term or trunc:
                break
        assert steps == batch["steps"][k]
        assert info["outcome"] == batch["outcome"][k]
        assert total == pytest.approx(batch["return"][k], rel=1e-6, abs=1e-6)


def test_deterministic_under_a_seed():
    def run(seed):
        env = DubinsDogfightEnv(opponent="random")
        obs, _ = env.reset(seed=seed)
        out = [obs]
        for _ in range(100):
            obs, r, term, trunc, _ = env.step(np.array([0.5, 0.3], np.float32))
            out.append(np.append(obs, r))
            if term or trunc:
                break
        return np.concatenate(out)

    np.testing.assert_array_equal(run(4), run(4))
    assert not np.array_equal(run(4), run(5))


def test_bad_arguments():
    with pytest.raises(ValueError, match="observation"):
        DogfightTask(observation="full")
    with pytest.raises(ValueError, match="gun_hold_steps"):
        DogfightTask(gun_hold_steps=0)
    with pytest.raises(ValueError, match="unknown opponent"):
        make_opponent("ace", DogfightTask())
    env = DubinsDogfightEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3, np.float32))
