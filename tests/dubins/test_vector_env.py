"""The native DubinsVectorEnv equals N single envs step for step, autoresets included."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

from flightcombat.dubins.envs import DubinsObstaclesEnv, DubinsReachEnv, DubinsVectorEnv


def assert_same(a, b, path="obs"):
    """Recursive exact equality of (nested dicts of) arrays, object arrays of dicts included."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), (path, sorted(a), sorted(b))
        for k in a:
            assert_same(a[k], b[k], f"{path}.{k}")
        return
    a, b = np.asarray(a), np.asarray(b)
    if a.dtype == object:
        assert a.shape == b.shape, path
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            if x is None or y is None:
                assert x is None and y is None, f"{path}[{i}]"
            else:
                assert_same(x, y, f"{path}[{i}]")
        return
    assert a.dtype == b.dtype, (path, a.dtype, b.dtype)
    np.testing.assert_array_equal(a, b, err_msg=path)


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
@pytest.mark.parametrize("task,single", [("reach", DubinsReachEnv),
                                          ("obstacles", DubinsObstaclesEnv)])
def test_vector_env_equals_n_single_envs(task, single, mode):
    n, steps = 6, 160
    # Short episodes and a big target so that both truncations and successes autoreset.
    kwargs = {"max_episode_steps": 40, "target_radius_m": 400.0, "random_target": True}
    vec = DubinsVectorEnv(n, task=task, autoreset_mode=mode, **kwargs)
    ref = SyncVectorEnv([lambda: single(**kwargs) for _ in range(n)], autoreset_mode=mode)
    assert vec.single_observation_space == ref.single_observation_space
    assert vec.single_action_space == ref.single_action_space
    assert vec.observation_space == ref.observation_space
    assert vec.action_space == ref.action_space
    o1, i1 = vec.reset(seed=42)
    o2, i2 = ref.reset(seed=42)
    assert_same(o1, o2)
    assert_same(i1, i2, "info")
    rng = np.random.default_rng(0)
    ends = 0
    for t in range(steps):
        a = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
        a[:, 0] = np.where(t % 30 < 20, 1.0, a[:, 0])  # mostly full throttle: hits and arrivals
        out1, out2 = vec.step(a), ref.step(a)
        for k, name in enumerate(("obs", "reward", "terminated", "truncated", "info")):
            assert_same(out1[k], out2[k], f"step {t} {name}")
        ends += int(np.sum(out1[2] | out1[3]))
    assert ends >= n * 2  # the comparison went through several autoresets


def test_seed_list_and_unseeded_reset():
    vec = DubinsVectorEnv(3)
    a, _ = vec.reset(seed=[1, 2, 3])
    b, _ = vec.reset(seed=1)
    np.testing.assert_array_equal(a["observation"], b["observation"])
    c, _ = vec.reset()  # continues the generators: new episodes
    assert not np.array_equal(b["observation"], c["observation"])
    with pytest.raises(ValueError, match="2 seeds for 3 envs"):
        vec.reset(seed=[1, 2])


def test_vector_errors():
    vec = DubinsVectorEnv(4)
    vec.reset(seed=0)
    with pytest.raises(ValueError, match=r"expected \(4, 2\)"):
        vec.step(np.zeros((3, 2)))
    bad = np.zeros((4, 2))
    bad[2, 1] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        vec.step(bad)
    with pytest.raises(ValueError, match="num_envs"):
        DubinsVectorEnv(0)
    with pytest.raises(ValueError, match="task"):
        DubinsVectorEnv(2, task="dogfight")
    with pytest.raises(TypeError, match="unexpected keyword argument 'colour'"):
        DubinsVectorEnv(2, colour="red")


def test_vector_compute_reward_matches_steps():
    vec = DubinsVectorEnv(8, task="obstacles")
    vec.reset(seed=0)
    for _ in range(30):
        obs, r, term, trunc, info = vec.step(np.tile([1.0, 0.2], (8, 1)))
    got = vec.compute_reward(obs["achieved_goal"], obs["desired_goal"], info)
    np.testing.assert_allclose(got, r, rtol=1e-5, atol=1e-6)
