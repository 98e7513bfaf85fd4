"""The trainer end to end on small budgets: logs, checkpoints, vector and goal envs, CLI, plot."""

import csv
import subprocess
import sys
import textwrap

import gymnasium as gym
import numpy as np
import pytest
import torch

from flightcombat.cli import main as cli_main
from flightcombat.td3 import (
    CheckpointError,
    TD3Agent,
    TD3Config,
    TrainConfig,
    load_policy,
    read_checkpoint,
    train,
)
from flightcombat.td3.testing_envs import PointMassGoalEnv

TINY = TD3Config(
    hidden_sizes=(16, 16), batch_size=32, warmup=200, warmup_unit="steps", buffer_size=5000
)


def _tc(**kw):
    base = dict(
        total_steps=600,
        validation_every_episodes=2,
        validation_episodes=2,
        log_every_steps=200,
        checkpoint_every_steps=400,
        progress=False,
        torch_threads=1,
    )
    return TrainConfig(**{**base, **kw})


def _rows(run_dir):
    with open(run_dir / "progress.csv", newline="") as f:
        return list(csv.DictReader(f))


def test_pendulum_run_writes_logs_checkpoint_and_policy(tmp_path):
    res = train("Pendulum-v1", TINY, tmp_path / "run", train_config=_tc())
    assert (res.steps, res.episodes, res.updates) == (600, 3, 400)
    rows = _rows(tmp_path / "run")
    assert [int(r["step"]) for r in rows] == [200, 400, 600]
    for col in ("actor_loss", "critic_loss", "mean_reward_100", "steps_per_s"):
        assert rows[-1][col] != ""
    assert rows[0]["critic_loss"] == ""  # warm-up: no updates yet
    assert any(r["validation_reward"] != "" for r in rows)
    assert list((tmp_path / "run" / "tb").glob("events.out.tfevents.*"))
    ck = read_checkpoint(tmp_path / "run" / "checkpoint.pt")
    assert ck["counters"]["step"] == 600 and ck["agent"]["n_updates"] == 400
    assert ck["buffer"]["size"] == 600
    env = gym.make("Pendulum-v1")
    obs, _ = env.reset(seed=0)
    assert load_policy(res.policy_path)(obs).shape == (1,)


def test_vector_envs(tmp_path):
    res = train(
        "Pendulum-v1", TINY, tmp_path / "run", train_config=_tc(num_envs=2, total_steps=800)
    )
    assert res.steps == 800 and res.episodes == 4 and res.updates == 600


def test_goal_env_with_her_logs_success(tmp_path):
    cfg = TINY.replace(her=True, warmup=2, warmup_unit="episodes")
    res = train(
        PointMassGoalEnv,
        cfg,
        tmp_path / "run",
        train_config=_tc(total_steps=300, log_every_steps=100),
    )
    rows = _rows(tmp_path / "run")
    assert rows[-1]["success_rate_100"] != ""
    assert any(r["validation_success_rate"] != "" for r in rows)
    policy = load_policy(res.policy_path)
    obs, _ = PointMassGoalEnv().reset(seed=0)
    assert policy(obs).shape == (2,)  # dict observations accepted (obs_keys in the file)


def test_her_needs_compute_terminated(tmp_path):
    class NoTermination(PointMassGoalEnv):
        compute_terminated = None

    with pytest.raises(ValueError, match="HER needs .*compute_terminated"):
        train(NoTermination, TINY.replace(her=True), tmp_path / "run", train_config=_tc())


def test_bad_spaces_are_refused(tmp_path):
    with pytest.raises(ValueError, match="Box action space"):
        train("CartPole-v1", TINY, tmp_path / "a", train_config=_tc())


def test_existing_run_dir_and_missing_checkpoint(tmp_path):
    train("Pendulum-v1", TINY, tmp_path / "run", train_config=_tc(total_steps=200))
    with pytest.raises(ValueError, match="already holds a run"):
        train("Pendulum-v1", TINY, tmp_path / "run", train_config=_tc())
    with pytest.raises(CheckpointError, match="no checkpoint here"):
        train("Pendulum-v1", TINY, tmp_path / "other", resume=True, train_config=_tc())


def test_resume_with_other_hyper_parameters_is_refused(tmp_path):
    train("Pendulum-v1", TINY, tmp_path / "run", train_config=_tc(total_steps=200))
    with pytest.raises(
        CheckpointError, match=r"\[td3\] hidden_sizes: checkpoint \[16, 16\], now \[32, 32\]"
    ):
        train(
            "Pendulum-v1",
            TINY.replace(hidden_sizes=(32, 32)),
            tmp_path / "run",
            resume=True,
            train_config=_tc(total_steps=400),
        )


def test_corrupt_and_wrong_shape_checkpoints_are_clear(tmp_path):
    train("Pendulum-v1", TINY, tmp_path / "run", train_config=_tc(total_steps=200))
    path = tmp_path / "run" / "checkpoint.pt"
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 3])
    with pytest.raises(CheckpointError, match=r"checkpoint.pt: corrupt or not a checkpoint"):
        train("Pendulum-v1", TINY, tmp_path / "run", resume=True, train_config=_tc())
    # A checkpoint whose tensors do not fit (e.g. edited or from another build) names them.
    path.write_bytes(data)
    payload = torch.load(path, weights_only=True)
    other = TD3Agent(3, 1, -2.0, 2.0, TD3Config(hidden_sizes=(8, 8)))
    payload["agent"] = other.state_dict()
    torch.save(payload, path)
    with pytest.raises(
        CheckpointError,
        match=r"checkpoint.pt: agent does not fit this run: .*file has \(8, 3\), "
        r"this config builds \(16, 3\)",
    ):
        train("Pendulum-v1", TINY, tmp_path / "run", resume=True, train_config=_tc())


def _write(path, text):
    path.write_text(textwrap.dedent(text))
    return path


def test_cli_train_resume_and_plot(tmp_path, capsys):
    cfg = _write(
        tmp_path / "tiny.toml",
        """
        trainer = "td3"
        env_id = "Pendulum-v1"
        [td3]
        hidden_sizes = [16, 16]
        batch_size = 32
        warmup = 200
        warmup_unit = "steps"
        buffer_size = 5000
        [train]
        total_steps = 400
        validation_every_episodes = 1
        validation_episodes = 1
        log_every_steps = 100
        torch_threads = 1
    """,
    )
    run_dir = tmp_path / "run"
    assert (
        cli_main(["train", "--config", str(cfg), "--run-dir", str(run_dir), "--no-progress"]) == 0
    )
    assert "Pendulum-v1: 400 steps" in capsys.readouterr().out
    # Extend the budget on resume (total_steps may change; the run's copy of the config is used).
    text = (run_dir / "config.toml").read_text().replace("total_steps = 400", "total_steps = 600")
    (run_dir / "config.toml").write_text(text)
    assert cli_main(["train", "--resume", str(run_dir), "--no-progress"]) == 0
    assert "600 steps" in capsys.readouterr().out
    assert [int(r["step"]) for r in _rows(run_dir)][-2:] == [500, 600]
    assert cli_main(["plot", str(run_dir)]) == 0
    png = run_dir / "training.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000


@pytest.mark.parametrize(("steps", "label"), [
    (0, "0"), (950, "950"), (25_000, "25k"), (125_000, "125k"), (1_500_000, "1.5M")])
def test_plot_labels_steps_in_thousands_and_millions(steps, label):
    from flightcombat.commands.plot import _steps_label

    assert _steps_label(steps) == label


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            'trainer = "td3"\nenv_id = "Pendulum-v1"\nlr = 3\n',
            "unknown top-level key 'lr' for trainer 'td3'",
        ),
        ('trainer = "ppo"\nenv_id = "Pendulum-v1"\n', "unknown trainer 'ppo'; available: .*td3"),
        ('env_id = "Pendulum-v1"\n[td3]\ntau = 2.0\n', r"\[td3\] tau must be in \(0, 1\]"),
        ('env_id = "Pendulum-v1"\n[train]\nsteps = 5\n', r"\[train\] unknown key 'steps'"),
        ('env_id = "NoSuchEnv-v9"\n', "env_id 'NoSuchEnv-v9' is not a registered Gymnasium env"),
        ("[td3]\n", "env_id .* is required"),
        ("env_id = \n", "not valid TOML"),
    ],
)
def test_cli_config_errors(tmp_path, capsys, text, message):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(text)
    assert cli_main(["train", "--config", str(cfg), "--run-dir", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert "flightcombat train: error:" in err
    import re

    assert re.search(message, err), err


def test_help_does_not_import_torch():
    code = (
        "import sys; from flightcombat.cli import build_parser; build_parser(); "
        "print('torch' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_validation_uses_fixed_seeds(tmp_path):
    from flightcombat.td3 import evaluate, inspect_spaces

    env = gym.make("Pendulum-v1")
    sp = inspect_spaces(env.observation_space, env.action_space)
    zero = lambda x: np.zeros(1, np.float32)  # noqa: E731
    assert evaluate(zero, env, 3, seed=1, spaces=sp) == evaluate(zero, env, 3, seed=1, spaces=sp)


def test_vector_env_instances_same_step_and_next_step(tmp_path):
    same = gym.vector.SyncVectorEnv(
        [lambda: gym.make("Pendulum-v1")] * 2, autoreset_mode=gym.vector.AutoresetMode.SAME_STEP
    )
    res = train(
        same,
        TINY,
        tmp_path / "same",
        train_config=_tc(total_steps=800),
        eval_env=gym.make("Pendulum-v1"),
    )
    assert (res.steps, res.episodes) == (800, 4) and res.validation_reward is not None
    nxt = gym.vector.SyncVectorEnv([lambda: gym.make("Pendulum-v1")] * 2)  # NEXT_STEP default
    with pytest.raises(ValueError, match="autoreset_mode DISABLED or SAME_STEP"):
        train(nxt, TINY, tmp_path / "next", train_config=_tc())


@pytest.mark.skipif(torch.cuda.is_available(), reason="checks the message where CUDA is absent")
def test_cuda_without_a_gpu_is_a_clear_error(tmp_path):
    with pytest.raises(ValueError, match="device 'cuda' asked for, but torch sees no CUDA device"):
        train("Pendulum-v1", TINY, tmp_path / "run", train_config=_tc(), device="cuda")


def test_observation_normaliser_trains_and_travels_with_the_policy(tmp_path):
    cfg = TINY.replace(normalize_obs=True)
    res = train("Pendulum-v1", cfg, tmp_path / "run", train_config=_tc(total_steps=400))
    assert res.updates == 200
    policy = load_policy(res.policy_path)
    assert policy.normaliser is not None and policy.normaliser.count == 400
    ck = read_checkpoint(tmp_path / "run" / "checkpoint.pt")
    assert ck["agent"]["normaliser"]["count"] == 400


def test_demo_seeded_training_logs_the_bc_term(tmp_path):
    from flightcombat.td3 import ReplayBuffer

    rng = np.random.default_rng(0)
    n = 300
    obs = rng.uniform(-1, 1, (n, 3)).astype(np.float32)
    demos = ReplayBuffer.from_arrays(obs, rng.uniform(-2, 2, (n, 1)), -np.ones(n), obs, np.zeros(n))
    cfg = TINY.replace(bc="q_filter", demo_share=0.5)
    train("Pendulum-v1", cfg, tmp_path / "run", train_config=_tc(total_steps=400), demos=demos)
    assert _rows(tmp_path / "run")[-1]["bc_loss"] != ""
    with pytest.raises(ValueError, match="needs demonstrations"):
        train("Pendulum-v1", cfg, tmp_path / "other", train_config=_tc())
