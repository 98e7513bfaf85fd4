"""Generic TD3 additions: actor initialised from a policy file, BC weight annealed to 0,
critic-only warm-up, frozen normaliser, and the training hook carried through checkpoints."""

import csv
import math

import gymnasium as gym
import numpy as np
import pytest
import torch

from flightcombat.td3 import (
    Actor,
    PolicyFileError,
    ReplayBuffer,
    TD3Config,
    TrainConfig,
    load_policy,
    read_checkpoint,
    save_policy,
    train,
)

TINY = dict(hidden_sizes=(16, 16), batch_size=32, buffer_size=5000)


def _pendulum_policy(path, hidden=(16, 16), stats=True):
    env = gym.make("Pendulum-v1")
    torch.manual_seed(5)
    actor = Actor(3, 1, hidden, env.action_space.low, env.action_space.high)
    norm = {"mean": [0.1, -0.2, 0.3], "var": [0.5, 0.4, 2.0], "count": 1000.0} if stats else None
    return save_policy(path, actor, norm, {"kind": "test"})


def _rows(run_dir):
    with open(run_dir / "progress.csv", newline="") as f:
        return list(csv.DictReader(f))


def test_bc_weight_falls_linearly_to_zero():
    cfg = TD3Config(bc="q_filter", bc_weight=2.0, bc_anneal_updates=100)
    assert [cfg.bc_weight_at(n) for n in (0, 50, 100, 1000)] == [2.0, 1.0, 0.0, 0.0]
    assert TD3Config(bc="q_filter", bc_weight=2.0).bc_weight_at(10**6) == 2.0


def test_annealed_bc_weight_is_logged_and_reaches_zero(tmp_path):
    rng = np.random.default_rng(0)
    n = 300
    obs = rng.uniform(-1, 1, (n, 3)).astype(np.float32)
    demos = ReplayBuffer.from_arrays(
        obs, rng.uniform(-2, 2, (n, 1)), rng.normal(size=n), obs, np.zeros(n), seed=0
    )
    cfg = TD3Config(**TINY, warmup=0, warmup_unit="steps", bc="td3bc", bc_anneal_updates=200)
    tcfg = TrainConfig(
        total_steps=400, validation_every_episodes=0, log_every_steps=100, progress=False, seed=1
    )
    train("Pendulum-v1", cfg, tmp_path / "run", train_config=tcfg, demos=demos)
    weights = [float(r["bc_weight"]) for r in _rows(tmp_path / "run")]
    assert weights[0] == pytest.approx(0.5)  # after 100 of the 200 annealing updates
    assert weights[-1] == 0.0
    assert all(a >= b for a, b in zip(weights, weights[1:], strict=False))


def test_init_policy_starts_the_actor_and_carries_its_normaliser(tmp_path):
    path = _pendulum_policy(tmp_path / "init.pt")
    # Critic-only updates all run long: the actor must come out as it went in.
    cfg = TD3Config(
        **TINY,
        warmup=0,
        warmup_unit="steps",
        normalize_obs=True,
        freeze_obs_normaliser=True,
        actor_warmup_updates=10**6,
    )
    tcfg = TrainConfig(total_steps=250, validation_every_episodes=0, progress=False)
    result = train("Pendulum-v1", cfg, tmp_path / "run", train_config=tcfg, init_policy=path)
    before, after = load_policy(path), load_policy(result.policy_path)
    obs = np.random.default_rng(1).normal(size=(20, 3)).astype(np.float32)
    np.testing.assert_allclose(after(obs), before(obs), atol=1e-6)
    assert after.normaliser.stats() == before.normaliser.stats()  # frozen: not updated


def test_a_frozen_normaliser_with_a_constant_feature_says_the_learner_will_not_see_it(
        tmp_path, capsys):
    env = gym.make("Pendulum-v1")
    actor = Actor(3, 1, (16, 16), env.action_space.low, env.action_space.high)
    norm = {"mean": [0.1, 1.0, 0.3], "var": [0.5, 0.0, 2.0], "count": 1000.0}
    path = save_policy(tmp_path / "init.pt", actor, norm,
                       {"observation_fields": ["cos", "sin_never_moved", "rate"]})
    cfg = TD3Config(**TINY, warmup=0, warmup_unit="steps", normalize_obs=True,
                    freeze_obs_normaliser=True)
    tcfg = TrainConfig(total_steps=20, validation_every_episodes=0, progress=False)
    train("Pendulum-v1", cfg, tmp_path / "run", train_config=tcfg, init_policy=path)
    err = capsys.readouterr().err
    assert "holds sin_never_moved at 0" in err and "freeze_obs_normaliser = false" in err
    assert "cos" not in err.split("holds")[1].split("at 0")[0]


def test_without_freeze_the_normaliser_keeps_learning(tmp_path):
    path = _pendulum_policy(tmp_path / "init.pt")
    cfg = TD3Config(**TINY, warmup=0, warmup_unit="steps", normalize_obs=True)
    tcfg = TrainConfig(total_steps=250, validation_every_episodes=0, progress=False)
    result = train("Pendulum-v1", cfg, tmp_path / "run", train_config=tcfg, init_policy=path)
    assert load_policy(result.policy_path).normaliser.count == 1000.0 + 250


def test_actor_learns_after_the_critic_only_warmup(tmp_path):
    path = _pendulum_policy(tmp_path / "init.pt", stats=False)
    cfg = TD3Config(**TINY, warmup=0, warmup_unit="steps", actor_warmup_updates=100)
    tcfg = TrainConfig(total_steps=250, validation_every_episodes=0, progress=False)
    result = train("Pendulum-v1", cfg, tmp_path / "run", train_config=tcfg, init_policy=path)
    obs = np.random.default_rng(1).normal(size=(20, 3)).astype(np.float32)
    assert np.abs(load_policy(result.policy_path)(obs) - load_policy(path)(obs)).max() > 1e-4


@pytest.mark.parametrize(
    "hidden, stats, td3, match",
    [
        ((8, 8), False, {}, "hidden_sizes"),
        ((16, 16), True, {}, "normalize_obs = true"),
        ((16, 16), False, {"normalize_obs": True}, "normalize_obs = false"),
        ((16, 16), False, {"activation": "tanh"}, "activation"),
    ],
)
def test_mismatched_init_policy_is_a_clear_error(tmp_path, hidden, stats, td3, match):
    path = _pendulum_policy(tmp_path / "init.pt", hidden, stats)
    cfg = TD3Config(**{**TINY, **td3})
    tcfg = TrainConfig(total_steps=10, validation_every_episodes=0, progress=False)
    with pytest.raises(PolicyFileError, match=match) as err:
        train("Pendulum-v1", cfg, tmp_path / "run", train_config=tcfg, init_policy=path)
    assert "init.pt" in str(err.value) and "\n" not in str(err.value)


def test_init_policy_for_another_env_is_refused(tmp_path):
    torch.manual_seed(0)
    path = save_policy(tmp_path / "other.pt", Actor(5, 2, (16, 16)), None, {})
    tcfg = TrainConfig(total_steps=10, validation_every_episodes=0, progress=False)
    with pytest.raises(PolicyFileError, match="maps 5 observations to 2 actions"):
        train("Pendulum-v1", TD3Config(**TINY), tmp_path / "run", train_config=tcfg,
              init_policy=path)


class CountingHook:
    """Records the validations it saw; 'changes the envs' every second one."""

    def __init__(self):
        self.rounds, self.attached, self.returns = 0, 0, []

    def attach(self, envs, eval_env):
        self.attached += 1

    def after_validation(self, mean_return, success_rate, save_policy, step):
        self.rounds += 1
        self.returns.append(round(mean_return, 6))
        return self.rounds % 2 == 0

    def log_fields(self):
        return {"curriculum_stage": float(self.rounds)}

    def validation_id(self):
        return "same opponent"

    def state_dict(self):
        return {"rounds": self.rounds, "returns": list(self.returns)}

    def load_state_dict(self, state):
        self.rounds, self.returns = int(state["rounds"]), list(state["returns"])


def test_hook_state_goes_into_the_checkpoint_and_a_resumed_run_matches(tmp_path):
    cfg = TD3Config(**TINY, warmup=200, warmup_unit="steps")

    def tcfg(total):
        return TrainConfig(total_steps=total, validation_every_episodes=1, validation_episodes=1,
                           log_every_steps=200, checkpoint_every_steps=200, progress=False)

    whole = CountingHook()
    train("Pendulum-v1", cfg, tmp_path / "a", train_config=tcfg(800), hook=whole)
    first, second = CountingHook(), CountingHook()
    train("Pendulum-v1", cfg, tmp_path / "b", train_config=tcfg(400), hook=first)
    assert read_checkpoint(tmp_path / "b" / "checkpoint.pt")["hook"]["rounds"] == first.rounds
    train("Pendulum-v1", cfg, tmp_path / "b", resume=True, train_config=tcfg(800), hook=second)
    assert second.attached == 1 and whole.rounds == second.rounds == 4
    assert whole.returns == second.returns
    stages = [r["curriculum_stage"] for r in _rows(tmp_path / "b")]
    assert stages == [r["curriculum_stage"] for r in _rows(tmp_path / "a")]
    assert math.isclose(float(stages[-1]), 4.0)


def test_resume_refuses_a_changed_extra_config(tmp_path):
    cfg = TD3Config(**TINY, warmup=50, warmup_unit="steps")
    tcfg = TrainConfig(total_steps=200, validation_every_episodes=0, progress=False)
    train("Pendulum-v1", cfg, tmp_path / "r", train_config=tcfg, extra_config={"stages": ["a"]})
    with pytest.raises(ValueError, match=r"\[extra\] stages"):
        train("Pendulum-v1", cfg, tmp_path / "r", resume=True, train_config=tcfg,
              extra_config={"stages": ["b"]})


def test_q_filter_annealed_to_zero_updates_like_plain_td3():
    from flightcombat.td3 import Batch, TD3Agent

    rng = np.random.default_rng(0)
    b = 32
    batch = Batch(
        *(torch.as_tensor(x, dtype=torch.float32) for x in (
            rng.normal(size=(b, 3)), rng.uniform(-2, 2, (b, 1)), rng.normal(size=b),
            rng.normal(size=(b, 3)), np.zeros(b))),
        is_demo=torch.arange(b) < 8,
    )
    # Actor steps start at update 2, when the annealed weight is already 0.
    common = dict(hidden_sizes=(16, 16), actor_warmup_updates=2)

    def agent(**bc):
        torch.manual_seed(0)  # the same initial weights
        return TD3Agent(3, 1, -2.0, 2.0, TD3Config(**common, **bc), seed=1)

    agents = [agent(bc="q_filter", bc_weight=5.0, bc_anneal_updates=2), agent()]
    for agent_ in agents:
        for _ in range(6):
            agent_.update(batch)
    a, p = (dict(x.actor.named_parameters()) for x in agents)
    for k in a:
        torch.testing.assert_close(a[k], p[k])
    assert not torch.equal(a["net.0.weight"], agent().actor.net[0].weight)  # it did learn
