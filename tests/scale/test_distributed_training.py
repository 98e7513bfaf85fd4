"""TD3 with rollout workers: every worker killed mid-run, and training still ends right."""

import os
import signal
import threading
import time

import numpy as np
import pytest

from flightcombat.td3.checkpoint import read_checkpoint
from flightcombat.td3.config import TD3Config, TrainConfig
from flightcombat.td3.distributed import WorkersConfig, train_distributed
from flightcombat.td3.networks import load_policy

TOTAL = 3000
WORKERS = 2


def _kill_every_worker_mid_run(pools, run_dir, deadline_s=120.0):
    """Kill every worker once the learner has written its first checkpoint (500 of the 3,000
    steps). Tied to progress, not to a clock, so a fast machine cannot finish first; and with
    no worker left alive the run cannot end before the pool has seen the deaths, however
    slowly Ray reports them (1-2 s here, about as long as the 2,500 steps left take: killing
    one of two workers raced the survivor to the end)."""

    deadline = time.monotonic() + deadline_s

    def wait_for(condition) -> bool:
        while not condition():
            if time.monotonic() > deadline:
                return False
            time.sleep(0.01)
        return True

    def killer():
        if not wait_for(lambda: pools):
            return
        pids = pools[0].pids  # asked before the kill: a restarting actor answers late
        if not wait_for((run_dir / "checkpoint.pt").exists):
            return
        for pid in pids:
            os.kill(pid, signal.SIGKILL)

    t = threading.Thread(target=killer, daemon=True)
    t.start()
    return t


def _train(tmp_path, backend):
    pools = []
    killer = _kill_every_worker_mid_run(pools, tmp_path / backend)
    result = train_distributed(
        "Pendulum-v1",
        TD3Config(hidden_sizes=(32, 32), warmup=300, warmup_unit="steps", batch_size=64),
        tmp_path / backend,
        workers=WorkersConfig(
            workers=WORKERS, backend=backend, chunk_steps=25, weights_every_updates=50
        ),
        train_config=TrainConfig(
            total_steps=TOTAL,
            validation_every_episodes=0,
            log_every_steps=300,
            checkpoint_every_steps=500,
            progress=False,
        ),
        on_pool=pools.append,
    )
    killer.join(timeout=1)
    return result, pools[0]


def _check(result, pool, run_dir):
    assert pool.restarts >= WORKERS  # every worker died once and was replaced
    assert result.steps == TOTAL
    ck = read_checkpoint(run_dir / "checkpoint.pt")
    assert ck["counters"]["step"] == TOTAL
    buf = ck["buffer"]
    assert buf is not None
    # Every transition in the buffer is whole: finite, right shapes, as many as counted.
    assert int(buf["size"]) == TOTAL  # the counter and the buffer agree
    for name, array in buf["arrays"].items():
        a = array.numpy()
        assert len(a) == TOTAL, name
        assert np.isfinite(a.astype(np.float64)).all(), name
    assert load_policy(run_dir / "policy.pt").obs_dim == 3


def test_local_workers_survive_every_worker_killed(tmp_path):
    result, pool = _train(tmp_path, "local")
    _check(result, pool, tmp_path / "local")


def test_ray_workers_survive_every_worker_killed(tmp_path):
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        result, pool = _train(tmp_path, "ray")
        _check(result, pool, tmp_path / "ray")
    finally:
        ray.shutdown()
