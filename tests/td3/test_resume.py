"""Resume: a training process killed with SIGKILL after a checkpoint, then resumed, ends with
the same counters and logs exactly the losses an uninterrupted run logs."""

import csv
import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

from flightcombat.td3 import read_checkpoint

CONFIG = """
trainer = "td3"
env_id = "Pendulum-v1"
[td3]
hidden_sizes = [32, 32]
batch_size = 64
warmup = 400
warmup_unit = "steps"
buffer_size = 10000
[train]
total_steps = 3000
validation_every_episodes = 5
validation_episodes = 2
log_every_steps = 200
checkpoint_every_steps = 1000
seed = 3
torch_threads = 1
"""
LOSS_COLUMNS = (
    "actor_loss",
    "critic_loss",
    "q",
    "mean_reward_100",
    "validation_reward",
    "episodes",
    "updates",
)


def _train(config: Path, *extra: str) -> subprocess.Popen:
    cmd = [
        sys.executable,
        "-m",
        "flightcombat.cli",
        "train",
        "--config",
        str(config),
        "--no-progress",
        *extra,
    ]
    return subprocess.Popen(
        cmd,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env={**os.environ, "OMP_NUM_THREADS": "1"},
    )


def _rows(run_dir: Path) -> dict[int, dict[str, str]]:
    with open(run_dir / "progress.csv", newline="") as f:
        return {int(r["step"]): r for r in csv.DictReader(f)}


def test_killed_run_resumes_exactly(tmp_path):
    config = tmp_path / "pendulum.toml"
    config.write_text(textwrap.dedent(CONFIG))
    killed_dir, ref_dir = tmp_path / "killed", tmp_path / "reference"
    reference = _train(config, "--run-dir", str(ref_dir))
    victim = _train(config, "--run-dir", str(killed_dir))
    ckpt = killed_dir / "checkpoint.pt"
    deadline = time.monotonic() + 120
    while not ckpt.exists():
        assert victim.poll() is None, victim.communicate()[0]
        assert time.monotonic() < deadline, "no checkpoint within 120 s"
        time.sleep(0.02)
    victim.send_signal(signal.SIGKILL)
    victim.wait()
    assert victim.returncode == -signal.SIGKILL
    killed_at = read_checkpoint(ckpt)["counters"]["step"]
    assert 1000 <= killed_at < 3000
    rows_at_kill = _rows(killed_dir)
    assert max(rows_at_kill) < 3000  # it really died mid-run

    resumed = _train(config, "--resume", str(killed_dir))
    out = resumed.communicate(timeout=300)[0]
    assert resumed.returncode == 0, out
    ref_out = reference.communicate(timeout=300)[0]
    assert reference.returncode == 0, ref_out

    # Same counters at the end.
    end, ref_end = (
        read_checkpoint(ckpt)["counters"],
        read_checkpoint(ref_dir / "checkpoint.pt")["counters"],
    )
    for key in ("step", "episodes", "env_episodes", "learning_step"):
        assert end[key] == ref_end[key], key
    # One row per logged step, none lost or doubled across the kill; the losses logged after
    # the resume (and before it) are the uninterrupted run's, to the last bit.
    rows, ref_rows = _rows(killed_dir), _rows(ref_dir)
    assert sorted(rows) == sorted(ref_rows) == list(range(200, 3001, 200))
    after = [s for s in rows if s > killed_at]
    assert after and after[0] == killed_at + 200
    for step in rows:
        for col in LOSS_COLUMNS:
            a, b = rows[step][col], ref_rows[step][col]
            assert a == b or (math.isnan(float(a or "nan")) and math.isnan(float(b or "nan"))), (
                step,
                col,
                a,
                b,
            )


def test_ctrl_c_finishes_the_episode_writes_the_run_and_it_resumes(tmp_path):
    config = tmp_path / "pendulum.toml"
    config.write_text(textwrap.dedent(CONFIG).replace("total_steps = 3000", "total_steps = 50000"))
    run = tmp_path / "run"
    proc = _train(config, "--run-dir", str(run))
    deadline = time.monotonic() + 120
    while not (run / "checkpoint.pt").exists():
        assert proc.poll() is None, proc.communicate()[0]
        assert time.monotonic() < deadline, "no checkpoint within 120 s"
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    out = proc.communicate(timeout=120)[0]
    assert proc.returncode == 0, out
    assert "stopping at the end of this episode" in out
    counters = read_checkpoint(run / "checkpoint.pt")["counters"]
    # Stopped early, on an episode end (Pendulum's episodes are 200 steps), with the policy
    # written; the last log row is the stopping step.
    assert 1000 <= counters["step"] < 50000 and counters["step"] % 200 == 0
    assert (run / "policy.pt").is_file()
    assert max(_rows(run)) == counters["step"]
    resumed = _train(config, "--resume", str(run))
    while max(_rows(run)) <= counters["step"]:  # it is training again: SIGTERM stops it alike
        assert resumed.poll() is None, resumed.communicate()[0]
        assert time.monotonic() < deadline + 120, "the resumed run logged nothing"
        time.sleep(0.05)
    resumed.send_signal(signal.SIGTERM)
    out = resumed.communicate(timeout=120)[0]
    assert resumed.returncode == 0, out
    assert read_checkpoint(run / "checkpoint.pt")["counters"]["step"] > counters["step"]
