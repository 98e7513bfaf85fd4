"""The 2D-dogfight self-play trainer: a tiny real run through ``flightcombat train``, its
run dir, logs, policies, resume, and config errors."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from flightcombat.cli import main
from flightcombat.dubins.selfplay import SelfPlayConfig

CONFIG = """
trainer = "dubins_selfplay"

[env_kwargs]
observation = "extended"
max_episode_steps = 60

[td3]
hidden_sizes = [16, 16]
warmup = 100
warmup_unit = "steps"
buffer_size = 5000
batch_size = 32

[selfplay]
total_steps = {total}
num_games = 2
scripted_share = 0.5
validation_every_episodes = 4
validation_engagements = 3
log_every_steps = 50
checkpoint_every_steps = 100
seed = 3
progress = false
"""


def write_config(tmp_path, total=300):
    p = tmp_path / "sp.toml"
    p.write_text(CONFIG.format(total=total))
    return p


def rows(run):
    with open(run / "progress.csv", newline="") as f:
        return list(csv.DictReader(f))


def test_tiny_selfplay_run(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["train", "--config", str(write_config(tmp_path)), "--run-dir", str(run)]) == 0
    out = capsys.readouterr().out
    assert "self-play" in out and "win rate against pure pursuit" in out
    for name in ("config.json", "config.toml", "progress.csv", "checkpoint.pt", "policy.pt",
                 "policy_b.pt", "policy_best.pt"):
        assert (run / name).is_file(), name
    r = rows(run)
    assert int(r[-1]["step"]) == 300
    assert int(r[-1]["updates"]) > 0
    assert any(x["validation_success_rate"] != "" for x in r)
    assert any(x["critic_loss"] not in ("", "nan") for x in r)
    # The policy file flies the dogfight (through the eval command) ...
    assert main(["eval", str(run), "--episodes", "2"]) == 0
    assert "against pure_pursuit" in capsys.readouterr().out
    # ... and the four-panel figure draws from the log.
    assert main(["plot", str(run)]) == 0
    assert (run / "training.png").stat().st_size > 10_000


def test_resume_continues_the_run(tmp_path):
    run = tmp_path / "run"
    assert main(["train", "--config", str(write_config(tmp_path, 200)), "--run-dir",
                 str(run)]) == 0
    assert int(rows(run)[-1]["step"]) == 200
    # A longer budget, same everything else: resume from the checkpoint.
    (run / "config.toml").write_text(CONFIG.format(total=400))
    assert main(["train", "--resume", str(run)]) == 0
    r = rows(run)
    steps = [int(x["step"]) for x in r]
    assert steps[-1] == 400 and steps == sorted(steps)
    # Resuming with a changed hyper-parameter is refused, naming it.
    (run / "config.toml").write_text(CONFIG.format(total=500).replace("batch_size = 32",
                                                                      "batch_size = 64"))
    assert main(["train", "--resume", str(run)]) == 2


def test_selfplay_updates_both_agents_from_one_buffer(tmp_path):
    from flightcombat.dubins.dogfight import DogfightTask
    from flightcombat.dubins.selfplay import SelfPlayTrainer
    from flightcombat.td3 import TD3Config

    td3 = TD3Config(hidden_sizes=(16, 16), warmup=50, warmup_unit="steps", buffer_size=2000,
                    batch_size=16)
    cfg = SelfPlayConfig(total_steps=120, num_games=1, validation_every_episodes=0,
                         log_every_steps=60, checkpoint_every_steps=1000, progress=False,
                         scripted_share=0.0)
    t = SelfPlayTrainer(DogfightTask(max_episode_steps=40), td3, cfg, tmp_path / "r")
    before = [p.detach().clone() for a in t.agents for p in a.actor.parameters()]
    t.run()
    assert len(t.buffer) == 2 * 120  # both sides' transitions, one buffer
    assert t.agents[0].n_updates == t.agents[1].n_updates == 120 - 50
    after = [p for a in t.agents for p in a.actor.parameters()]
    assert all(not np.allclose(b.numpy(), a.detach().numpy()) for b, a in
               zip(before, after, strict=True) if b.ndim == 2)


@pytest.mark.parametrize("table,match", [
    ({"scripted_share": 1.5}, "scripted_share"), ({"total_steps": 0}, "total_steps"),
    ({"colour": 1}, "unknown key 'colour'"), ({"num_games": 2.5}, "num_games"),
])
def test_selfplay_config_errors(table, match):
    with pytest.raises(ValueError, match=match):
        SelfPlayConfig.from_dict(table)


def test_selfplay_refuses_her(tmp_path, capsys):
    p = tmp_path / "bad.toml"
    p.write_text(CONFIG.format(total=100).replace("[td3]\n", "[td3]\nher = true\n"))
    assert main(["train", "--config", str(p), "--run-dir", str(tmp_path / "r")]) == 2
    assert "her" in capsys.readouterr().err


def test_selfplay_with_demonstrations(tmp_path):
    from flightcombat.dubins.dogfight import DogfightTask
    from flightcombat.dubins.selfplay import SelfPlayTrainer
    from flightcombat.td3 import TD3Config

    td3 = TD3Config(hidden_sizes=(16, 16), warmup=20, warmup_unit="steps", buffer_size=5000,
                    batch_size=16, demo_share=0.25, bc="q_filter")
    cfg = SelfPlayConfig(total_steps=60, validation_every_episodes=0, log_every_steps=30,
                         checkpoint_every_steps=1000, progress=False,
                         demo_pilot="precise_pursuit", demo_engagements=4)
    t = SelfPlayTrainer(DogfightTask(max_episode_steps=50, observation="extended"), td3, cfg,
                        tmp_path / "r")
    assert len(t.buffer.demos) > 0 and len(t.buffer.online) == len(t.buffer.demos)
    batch = t.buffer.sample(16)
    assert int(batch.is_demo.sum()) == 4
    t.run()
    assert t.agents[0].n_updates == 40
    with pytest.raises(ValueError, match="needs demonstrations"):
        SelfPlayTrainer(DogfightTask(), td3, SelfPlayConfig(progress=False), tmp_path / "s")
    with pytest.raises(ValueError, match="go together"):
        SelfPlayConfig(demo_pilot="precise_pursuit")


def test_selfplay_bc_pretraining_and_demo_noise(tmp_path):
    import json

    import torch

    from flightcombat.dubins.dogfight import DogfightTask
    from flightcombat.dubins.selfplay import SelfPlayTrainer
    from flightcombat.td3 import TD3Config

    td3 = TD3Config(hidden_sizes=(16, 16), warmup=20, warmup_unit="steps", buffer_size=5000,
                    batch_size=32, demo_share=0.25, bc="q_filter")
    task = DogfightTask(max_episode_steps=60, observation="extended")

    def trainer(name, **kw):
        cfg = SelfPlayConfig(total_steps=40, validation_every_episodes=0, log_every_steps=20,
                             checkpoint_every_steps=1000, progress=False,
                             validation_engagements=4, demo_pilot="standoff",
                             demo_engagements=4, **kw)
        return SelfPlayTrainer(task, td3, cfg, tmp_path / name)

    clean, noisy = trainer("clean"), trainer("noisy", demo_noise=0.3)
    n = len(clean.buffer.demos)
    assert not np.allclose(clean.buffer.demos.actions[:n], noisy.buffer.demos.actions[:n])
    t = trainer("bc", bc_pretrain_updates=300, bc_pretrain_lr=3e-3, bc_dagger_rounds=1,
                bc_dagger_engagements=3)
    before = [a.actor.state_dict() for a in trainer("nobc").agents]
    demos = t.buffer.demos
    obs = torch.as_tensor(demos.obs[: len(demos)])
    act = torch.as_tensor(demos.actions[: len(demos)])
    with torch.no_grad():
        mse = (t.agents[0].actor(obs) - act).square().mean().item()
        mse0 = (trainer("nobc2").agents[0].actor(obs) - act).square().mean().item()
    assert mse < 0.75 * mse0, (mse, mse0)  # the clone fits the demonstrations better
    for a in t.agents:  # both actors and their targets start from the clone
        for k, v in t.agents[0].actor.state_dict().items():
            assert torch.equal(a.actor.state_dict()[k], v)
            assert torch.equal(a.actor_target.state_dict()[k], v)
    assert any(not torch.equal(before[0][k], v)
               for k, v in t.agents[0].actor.state_dict().items())
    report = json.loads((tmp_path / "bc" / "pretrain.json").read_text())
    assert report["updates_per_round"] == 300 and report["demo_rows"] == len(demos)
    r0, r1 = report["rounds"]  # the first clone, then one DAgger round adds labelled states
    assert r0["states"] == len(demos) and r1["states"] > r0["states"]
    assert 0.0 <= report["validation_win_rate"] <= 1.0
    with pytest.raises(ValueError, match="bc_pretrain_updates needs demonstrations"):
        SelfPlayConfig(bc_pretrain_updates=10)
    with pytest.raises(ValueError, match="bc_dagger_rounds needs"):
        SelfPlayConfig(demo_pilot="standoff", demo_engagements=1, bc_dagger_rounds=2)
    with pytest.raises(ValueError, match="demo_noise"):
        SelfPlayConfig(demo_pilot="standoff", demo_engagements=1, demo_noise=-0.1)
