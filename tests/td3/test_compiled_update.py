"""``[td3] compile = true``: the torch.compile'd update computes what the eager one does."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch

from flightcombat.td3 import ReplayBuffer, TD3Agent, TD3Config

OBS, ACT, BATCH = 7, 3, 64


def _agent(**cfg) -> TD3Agent:
    torch.manual_seed(0)
    config = TD3Config(hidden_sizes=(32, 32), batch_size=BATCH, normalize_obs=True, **cfg)
    return TD3Agent(OBS, ACT, -2.0, 2.0, config, seed=3)


def _buffer() -> ReplayBuffer:
    rng = np.random.default_rng(0)
    buf = ReplayBuffer(1000, OBS, ACT, seed=1)
    n = 1000
    buf.add(
        rng.standard_normal((n, OBS)).astype(np.float32),
        rng.uniform(-2, 2, (n, ACT)).astype(np.float32),
        rng.standard_normal(n).astype(np.float32),
        rng.standard_normal((n, OBS)).astype(np.float32),
        (rng.random(n) < 0.05).astype(np.float32),
    )
    return buf


def test_compiled_update_matches_the_eager_update_and_compiles_once():
    graphs = torch._dynamo.utils.counters["stats"]
    eager, compiled = _agent(), _agent(compile=True)
    built = graphs["unique_graphs"]
    obs_stats = np.random.default_rng(5).normal(1.0, 3.0, (100, OBS))
    for agent in (eager, compiled):
        agent.normaliser.update(obs_stats)
    buf = _buffer()
    for _ in range(8):  # four critic-only and four critic-and-actor updates
        batch = buf.sample(BATCH)  # column views of one gathered block, as in training
        m_eager, m_compiled = eager.update(batch), compiled.update(batch)
        assert m_eager.keys() == m_compiled.keys()
        for key in m_eager:
            torch.testing.assert_close(m_compiled[key], m_eager[key], rtol=1e-4, atol=1e-6)
    for name in ("actor", "critic", "actor_target", "critic_target"):
        for key, value in getattr(eager, name).state_dict().items():
            torch.testing.assert_close(
                getattr(compiled, name).state_dict()[key], value, rtol=1e-4, atol=1e-6
            )
    # The graphs built with the agent (critic-only, with actor) served every update: the
    # buffer's strided column views did not trigger a recompilation.
    assert built >= 2 and graphs["unique_graphs"] == built
    # A compiled agent's checkpoint continues in an eager agent (same optimiser state).
    resumed = _agent()
    resumed.load_state_dict(copy.deepcopy(compiled.state_dict()))
    batch = buf.sample(BATCH)
    torch.testing.assert_close(
        resumed.update(batch)["critic_loss"],
        compiled.update(batch)["critic_loss"],
        rtol=1e-5,
        atol=1e-7,
    )


@pytest.mark.parametrize(
    "cfg, named", [({"activation": "tanh"}, "'tanh'"), ({"adam_impl": "foreach"}, "'foreach'")]
)
def test_compile_needs_relu_nets_and_fused_adam(cfg, named):
    with pytest.raises(ValueError, match=rf"\[td3\] compile = true needs .*{named}"):
        _agent(compile=True, **cfg)


def test_a_run_started_eager_resumes_compiled(tmp_path):
    from flightcombat.td3 import TrainConfig, train
    from flightcombat.td3.checkpoint import read_checkpoint

    tiny = dict(hidden_sizes=(16, 16), batch_size=32, buffer_size=5000)
    warm = dict(warmup=200, warmup_unit="steps")

    def tcfg(total: int) -> TrainConfig:
        return TrainConfig(
            total_steps=total,
            validation_every_episodes=0,
            checkpoint_every_steps=200,
            progress=False,
        )

    run = tmp_path / "run"
    train("Pendulum-v1", TD3Config(**tiny, **warm), run, train_config=tcfg(400))
    # How the update runs is not part of the run's identity: the resume is accepted.
    train(
        "Pendulum-v1",
        TD3Config(**tiny, **warm, compile=True),
        run,
        resume=True,
        train_config=tcfg(600),
    )
    assert read_checkpoint(run / "checkpoint.pt")["counters"]["step"] == 600
