"""Rollout worker pools: chunks arrive whole, a killed worker is restarted, nothing corrupt."""

import os
import signal
import time

import numpy as np
import pytest

from flightcombat.td3.networks import Actor
from flightcombat.td3.workers import LocalWorkerPool, Weights, WorkerSpec

ENV_ID = "Pendulum-v1"


def _spec(env_id=ENV_ID, env_kwargs=None, chunk_steps=20):
    actor = Actor(3, 1, (16, 16), -2.0, 2.0)
    return WorkerSpec(
        env_id, env_kwargs or {}, 2, dict(actor.init_kwargs), seed=0, chunk_steps=chunk_steps
    ), actor


def _weights(actor, version=0, warmup=False):
    return Weights(
        version, {k: v.numpy() for k, v in actor.state_dict().items()}, None, 0.1, warmup
    )


def _collect(pool, n_chunks, timeout_s=60.0):
    chunks, t0 = [], time.monotonic()
    while len(chunks) < n_chunks:
        assert time.monotonic() - t0 < timeout_s, "workers sent nothing"
        chunks += pool.poll(1.0)
    return chunks


def _collect_until(pool, done, timeout_s=90.0):
    """Chunks until ``done(chunks)``: workers start at their own pace (spawned processes)."""
    chunks, t0 = [], time.monotonic()
    while not done(chunks):
        assert time.monotonic() - t0 < timeout_s, f"gave up after {len(chunks)} chunks"
        chunks += pool.poll(1.0)
    return chunks


def _check_whole(chunk, spec):
    n = spec.chunk_steps * spec.envs_per_worker
    assert chunk.obs.shape == (n, 3) and chunk.next_obs.shape == (n, 3)
    assert chunk.actions.shape == (n, 1) and chunk.rewards.shape == (n,)
    assert chunk.terminated.shape == chunk.truncated.shape == (n,)
    for a in (chunk.obs, chunk.next_obs, chunk.actions, chunk.rewards):
        assert np.isfinite(a).all()
    assert np.all(np.abs(chunk.actions) <= 2.0)


def test_chunks_arrive_from_every_worker_with_the_weights_version():
    spec, actor = _spec()
    pool = LocalWorkerPool(spec, 2)
    try:
        pool.broadcast(_weights(actor, version=3))
        chunks = _collect_until(pool, lambda cs: {c.worker for c in cs} == {0, 1})
        for c in chunks:
            _check_whole(c, spec)
            assert c.weights_version == 3
    finally:
        pool.close()


def test_a_killed_worker_is_restarted_and_nothing_half_written_arrives():
    spec, actor = _spec(chunk_steps=200)  # long chunks: likely killed mid-collection
    pool = LocalWorkerPool(spec, 2)
    try:
        pool.broadcast(_weights(actor))
        _collect(pool, 2)
        victim = pool.pids[0]
        os.kill(victim, signal.SIGKILL)
        chunks = _collect_until(
            pool, lambda cs: any(c.worker == 0 and c.incarnation >= 1 for c in cs)
        )
        assert pool.restarts >= 1 and pool.incarnations[0] >= 1
        assert pool.pids[0] != victim
        for c in chunks:
            _check_whole(c, spec)
        # Once the new incarnation speaks, nothing of the dead one arrives any more.
        w0 = [c.incarnation for c in chunks if c.worker == 0]
        first_new = next(i for i, inc in enumerate(w0) if inc >= 1)
        assert all(inc >= 1 for inc in w0[first_new:])
    finally:
        pool.close()


def test_a_worker_that_cannot_start_is_a_clear_error():
    spec, actor = _spec(env_id="NoSuchEnv-v9")
    pool = LocalWorkerPool(spec, 1)
    pool.broadcast(_weights(actor))
    with pytest.raises(RuntimeError, match="cannot build its env 'NoSuchEnv-v9'"):
        _collect(pool, 1, timeout_s=120)
