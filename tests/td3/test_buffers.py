"""Replay buffers: uniform storage, HER relabelling (rewards AND terminations), demo share."""

import numpy as np
import pytest
import torch

from flightcombat.td3 import BatchSampler, DemoSeededReplayBuffer, HerReplayBuffer, ReplayBuffer
from flightcombat.td3.testing_envs import PointMassGoalEnv


def _fill_uniform(buf, n, seed=0):
    rng = np.random.default_rng(seed)
    o = rng.standard_normal((n, buf.obs_dim)).astype(np.float32)
    a = rng.uniform(-1, 1, (n, buf.act_dim)).astype(np.float32)
    buf.add(o, a, np.arange(n, dtype=np.float32), o + 1, rng.random(n) < 0.1)
    return o, a


def test_uniform_add_sample_and_wraparound():
    buf = ReplayBuffer(10, 3, 2, seed=0)
    _fill_uniform(buf, 4)
    assert len(buf) == 4
    b = buf.sample(32)
    assert b.obs.shape == (32, 3) and b.actions.shape == (32, 2) and b.rewards.shape == (32,)
    assert b.obs.dtype == torch.float32 and set(b.rewards.tolist()) <= {0.0, 1.0, 2.0, 3.0}
    torch.testing.assert_close(b.next_obs, b.obs + 1)
    _fill_uniform(buf, 9, seed=1)  # 13 written into 10 slots: the oldest 3 are gone
    assert len(buf) == 10 and buf.pos == 3
    assert sorted(buf.rewards.tolist()) == sorted([3.0] + list(range(9)))


def test_uniform_rejects_bad_shapes_and_nan():
    buf = ReplayBuffer(10, 3, 2)
    with pytest.raises(ValueError, match=r"action has shape \(1, 3\), expected \(1, 2\)"):
        buf.add(np.zeros((1, 3)), np.zeros((1, 3)), [0.0], np.zeros((1, 3)), [False])
    with pytest.raises(ValueError, match="NaN"):
        buf.add(np.full((1, 3), np.nan), np.zeros((1, 2)), [0.0], np.zeros((1, 3)), [False])
    with pytest.raises(ValueError, match="empty"):
        buf.sample(4)


def test_uniform_state_dict_restores_samples():
    a = ReplayBuffer(100, 3, 2, seed=5)
    _fill_uniform(a, 50)
    state = a.state_dict()
    b = ReplayBuffer(100, 3, 2, seed=99)
    b.load_state_dict(state)
    for _ in range(3):
        x, y = a.sample(16), b.sample(16)
        torch.testing.assert_close(x.obs, y.obs)
        torch.testing.assert_close(x.rewards, y.rewards)
    with pytest.raises(ValueError, match="capacity"):
        ReplayBuffer(50, 3, 2).load_state_dict(state)


# --- HER --------------------------------------------------------------------------------------


def _her(env, strategy="future", capacity=5000, k=4, num_envs=1, seed=0):
    return HerReplayBuffer(
        capacity,
        2,
        2,
        2,
        env.compute_reward,
        env.compute_terminated,
        strategy=strategy,
        k=k,
        num_envs=num_envs,
        seed=seed,
    )


def _rollouts(env, buf, episodes, seed=0, toward_goal=0.0):
    """Random (optionally goal-biased) episodes of the point mass, added step by step."""
    rng = np.random.default_rng(seed)
    lengths = []
    for e in range(episodes):
        obs, _ = env.reset(seed=seed * 1000 + e)
        for t in range(1000):
            direction = obs["desired_goal"] - obs["observation"]
            a = np.clip(toward_goal * direction / 0.1 + rng.uniform(-1, 1, 2), -1, 1).astype(
                np.float32
            )
            nxt, r, term, trunc, _ = env.step(a)
            buf.add(
                {k: v[None] for k, v in obs.items()},
                a[None],
                [r],
                {k: v[None] for k, v in nxt.items()},
                [term],
                [trunc],
            )
            obs = nxt
            if term or trunc:
                lengths.append(t + 1)
                break
    return lengths


@pytest.mark.parametrize("strategy", ["future", "final", "episode"])
def test_relabelled_reward_and_termination_match_the_new_goal(strategy):
    env = PointMassGoalEnv()
    buf = _her(env, strategy)
    _rollouts(env, buf, 40)
    batch = buf.sample(2000)
    obs, nxt = batch.obs.numpy(), batch.next_obs.numpy()
    # In the point mass, observation == achieved goal, so next_obs holds (achieved, goal).
    np.testing.assert_array_equal(obs[:, 2:], nxt[:, 2:])  # the goal is the same on both sides
    expected_r = env.compute_reward(nxt[:, :2], nxt[:, 2:], None)
    expected_t = env.compute_terminated(nxt[:, :2], nxt[:, 2:], None).astype(np.float32)
    np.testing.assert_array_equal(batch.rewards.numpy(), expected_r)
    np.testing.assert_array_equal(batch.terminations.numpy(), expected_t)
    n_her = round(2000 * 4 / 5)
    if strategy != "episode":  # future/final: goals reached later, so some relabels are successes
        assert batch.terminations[:n_her].sum() > 0.05 * n_her


def test_relabelling_recomputes_done_not_only_reward():
    """The known defect: keeping the stored (real) termination for a relabelled goal."""
    env = PointMassGoalEnv()
    buf = _her(env, "future")
    _rollouts(env, buf, 40)  # random walks: almost no real success
    assert buf.terminations[: buf.size].sum() == 0
    batch = buf.sample(1000)
    relabelled_success = (batch.rewards == 0) & (batch.terminations == 1)
    assert relabelled_success.sum() > 50  # reached in hindsight: reward 0 AND terminal
    assert torch.equal(batch.rewards == 0, batch.terminations == 1)


def test_future_never_picks_a_goal_before_the_transition():
    env = PointMassGoalEnv()
    buf = _her(env, "future", capacity=700)  # small: episodes wrap around the array end
    _rollouts(env, buf, 60)
    idx = buf.sample_indices(20_000)
    goal = buf.relabel_goal_indices(idx)
    assert np.array_equal(buf.ep_start[goal], buf.ep_start[idx])  # same episode
    t = (idx - buf.ep_start[idx]) % buf.capacity
    t_goal = (goal - buf.ep_start[idx]) % buf.capacity
    assert np.all(t_goal >= t) and np.all(t_goal < buf.ep_len[idx])
    assert np.any(t_goal == t) and np.any(t_goal > t)  # both ends of [t, L) are drawn


def test_final_and_episode_strategies_pick_inside_the_episode():
    env = PointMassGoalEnv()
    for strategy in ("final", "episode"):
        buf = _her(env, strategy)
        _rollouts(env, buf, 30)
        idx = buf.sample_indices(5000)
        off = (buf.relabel_goal_indices(idx) - buf.ep_start[idx]) % buf.capacity
        if strategy == "final":
            assert np.array_equal(off, buf.ep_len[idx] - 1)
        else:
            t = (idx - buf.ep_start[idx]) % buf.capacity
            assert np.all(off < buf.ep_len[idx]) and np.any(off < t)  # may pick the past


def test_her_share_and_unchanged_rows():
    env = PointMassGoalEnv()
    buf = _her(env, "future", k=3)
    _rollouts(env, buf, 20)
    rng_state = buf.rng.bit_generator.state
    batch = buf.sample(400)
    buf.rng.bit_generator.state = rng_state
    idx = buf.sample_indices(400)
    n_her = 300  # k / (k + 1) of the batch
    np.testing.assert_array_equal(batch.obs[n_her:, 2:].numpy(), buf.desired_goal[idx[n_her:]])
    np.testing.assert_array_equal(batch.rewards[n_her:].numpy(), buf.rewards[idx[n_her:]])


def test_overwritten_episode_tails_are_never_sampled():
    env = PointMassGoalEnv(max_episode_steps=30)
    buf = _her(env, "future", capacity=100)
    _rollouts(env, buf, 20)
    valid = buf.valid[: buf.size]
    assert len(buf) == valid.sum() <= 100
    # Every valid slot's whole episode is stored and valid.
    for j in np.flatnonzero(valid):
        span = (buf.ep_start[j] + np.arange(buf.ep_len[j])) % buf.capacity
        assert buf.valid[span].all() and (buf.ep_start[span] == buf.ep_start[j]).all()
    idx = buf.sample_indices(5000)
    assert buf.valid[idx].all()


def test_vector_envs_are_staged_per_env():
    env = PointMassGoalEnv(max_episode_steps=5)
    buf = _her(env, num_envs=2)
    rng = np.random.default_rng(0)
    for t in range(7):  # env 0 ends at step 5; env 1 only via truncated at step 7
        obs = {
            k: rng.standard_normal((2, 2)).astype(np.float32)
            for k in ("observation", "achieved_goal", "desired_goal")
        }
        obs["observation"][:, 0] = [0, 1]  # tag the env
        buf.add(obs, np.zeros((2, 2)), [-1, -1], obs, [False, False], [t == 4, t == 6])
    assert len(buf) == 12
    assert np.all(buf.observation[:5, 0] == 0) and np.all(buf.observation[5:12, 0] == 1)
    assert list(buf.ep_len[:12]) == [5] * 5 + [7] * 7


def test_non_vectorised_compute_reward_is_a_clear_error():
    env = PointMassGoalEnv()
    buf = HerReplayBuffer(
        500, 2, 2, 2, lambda a, d, i: np.zeros((len(a), 3)), env.compute_terminated
    )
    _rollouts(env, buf, 3)
    with pytest.raises(ValueError, match="compute_reward returned shape .* vectorised"):
        buf.sample(8)


def test_her_state_dict_round_trip():
    env = PointMassGoalEnv()
    a = _her(env, seed=1)
    _rollouts(env, a, 10)
    b = _her(env, seed=2)
    b.load_state_dict(a.state_dict())
    torch.testing.assert_close(a.sample(64).obs, b.sample(64).obs)


# --- demonstrations -------------------------------------------------------------------------


def test_demo_share_in_every_batch():
    online = ReplayBuffer(1000, 3, 2, seed=0)
    _fill_uniform(online, 500)
    n = 200
    demos = ReplayBuffer.from_arrays(
        np.ones((n, 3)),
        np.full((n, 2), 0.5),
        np.full(n, -7.0),
        np.ones((n, 3)),
        np.zeros(n),
        seed=1,
    )
    buf = DemoSeededReplayBuffer(online, demos, demo_share=0.25)
    for _ in range(5):
        b = buf.sample(64)
        assert b.is_demo.sum() == 16
        assert torch.all(b.rewards[b.is_demo] == -7.0) and torch.all(b.rewards[~b.is_demo] >= 0)
    buf.add(np.zeros((1, 3)), np.zeros((1, 2)), [0.0], np.zeros((1, 3)), [False])
    assert len(online) == 501 and len(demos) == n
    with pytest.raises(ValueError, match="obs/act dims"):
        DemoSeededReplayBuffer(ReplayBuffer(10, 4, 2), demos, 0.5)


# --- the trainers' sampler ------------------------------------------------------------------


def _three_buffers(seed):
    """A uniform, a HER and a demo-seeded (HER online) buffer, filled the same for a seed."""
    uniform = ReplayBuffer(1000, 3, 2, seed=seed)
    _fill_uniform(uniform, 300)
    env = PointMassGoalEnv()
    her = _her(env, seed=seed)
    _rollouts(env, her, 5)
    online = _her(env, seed=seed + 1)
    _rollouts(env, online, 5)
    n = 50
    demos = ReplayBuffer.from_arrays(
        np.ones((n, 4)), np.full((n, 2), 0.5), np.full(n, -7.0), np.ones((n, 4)), np.zeros(n),
        seed=seed + 2,
    )
    return uniform, her, DemoSeededReplayBuffer(online, demos, demo_share=0.25)


def test_batch_sampler_draws_what_sample_draws_into_one_reused_batch():
    for by_sample, by_sampler in zip(_three_buffers(3), _three_buffers(3), strict=True):
        sampler = BatchSampler(by_sampler, 32)
        first, _ = sampler(), by_sample.sample(32)
        for _ in range(4):
            want, got = by_sample.sample(32), sampler()
            assert got is first  # one batch, refilled: valid until the next call
            for name in ("obs", "actions", "rewards", "next_obs", "terminations"):
                torch.testing.assert_close(getattr(got, name), getattr(want, name))
            if want.is_demo is None:
                assert got.is_demo is None
            else:
                assert torch.equal(got.is_demo, want.is_demo)
    with pytest.raises(ValueError, match="batch_size"):
        BatchSampler(ReplayBuffer(10, 3, 2), 0)
