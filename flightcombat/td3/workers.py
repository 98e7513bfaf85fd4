"""Parallel rollout workers feeding one learner: local processes or Ray actors.

Each worker owns its envs and a copy of the actor. It steps its envs with the actor's action
plus Gaussian exploration noise (uniform random actions during the warm-up) and ships the
transitions to the learner in chunks; the learner adds them to its replay buffer, updates,
and sends fresh weights every ``weights_every_updates`` updates. Acting and learning overlap,
which is what buys speed when the envs are the slow part (JSBSim).

Fault handling. A worker that dies is restarted, with the latest weights and a new seed
stream (``incarnation``), and training goes on. Its transitions reach the learner only as
whole chunks, one pickle per message on a pipe of its own: a worker killed mid-message
leaves a truncated message on its own pipe, which is detected (EOF or a broken pickle) and
dropped with the pipe, so a transition is either whole in the buffer or absent. With Ray,
the actor is declared with ``max_restarts=-1`` and a failed ``collect`` is resubmitted.

Messages from a worker (:class:`Chunk`) carry flat observations, actions, rewards, next
observations, terminations, truncations, the returns and success flags of the episodes that
ended, and the number of env steps.
"""

from __future__ import annotations

import dataclasses
import multiprocessing as mp
import os
import pickle
import time
from collections.abc import Mapping
from multiprocessing.connection import Connection
from typing import Any

import numpy as np

#: A worker that dies this many times in a row, each within CRASH_LOOP_S of its start and
#: before sending a chunk, cannot start at all: the pool gives up with the reason.
CRASH_LOOP_RESTARTS = 3
CRASH_LOOP_S = 60.0
#: Seeds of restarted workers: incarnation k of worker w uses seed + w * STRIDE + k * 7919.
_WORKER_SEED_STRIDE = 1_000_003
_INCARNATION_SEED_STRIDE = 7919


@dataclasses.dataclass(frozen=True)
class WorkerSpec:
    """Everything a worker needs to build its envs and its actor (picklable)."""

    env_id: str
    env_kwargs: Mapping[str, Any]
    envs_per_worker: int
    actor_kwargs: Mapping[str, Any]
    seed: int
    #: Env steps per env between two messages.
    chunk_steps: int = 50
    success_key: str = "is_success"

    def worker_seed(self, worker: int, incarnation: int) -> int:
        return (
            self.seed + (worker + 1) * _WORKER_SEED_STRIDE + incarnation * _INCARNATION_SEED_STRIDE
        )


@dataclasses.dataclass
class Weights:
    """What the learner sends: the actor's weights, its observation normaliser, the policy."""

    version: int
    actor_state: dict[str, np.ndarray]
    normaliser: dict | None
    noise_std: float
    warmup: bool


@dataclasses.dataclass
class Chunk:
    worker: int
    incarnation: int
    obs: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    next_obs: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    episode_returns: list[float]
    episode_successes: list[float]
    weights_version: int

    @property
    def steps(self) -> int:
        return len(self.rewards)


class RolloutWorker:
    """The acting side, independent of how it is hosted (a process or a Ray actor)."""

    def __init__(self, spec: WorkerSpec, worker: int, incarnation: int) -> None:
        import gymnasium as gym
        import torch

        import flightcombat  # noqa: F401  (registers the envs in a fresh process)
        from flightcombat.td3.networks import Actor, ObsNormaliser

        torch.set_num_threads(1)  # one core per worker; the learner has its own
        self.spec, self.worker, self.incarnation = spec, worker, incarnation
        self.rng = np.random.default_rng(spec.worker_seed(worker, incarnation))
        self.envs = [
            gym.make(spec.env_id, **dict(spec.env_kwargs)) for _ in range(spec.envs_per_worker)
        ]
        self.actor = Actor(**dict(spec.actor_kwargs)).eval()
        self.normaliser = ObsNormaliser(self.actor.obs_dim)
        self.low = np.asarray(self.actor.init_kwargs["action_low"], dtype=np.float32)
        self.high = np.asarray(self.actor.init_kwargs["action_high"], dtype=np.float32)
        self.weights: Weights | None = None
        self.obs = [self._reset(env) for env in self.envs]
        self.returns = np.zeros(len(self.envs))
        self._torch = torch

    def _reset(self, env) -> np.ndarray:
        obs, _ = env.reset(seed=int(self.rng.integers(2**31 - 1)))
        return self._flat(obs)

    @staticmethod
    def _flat(obs: Any) -> np.ndarray:
        if isinstance(obs, Mapping):
            from flightcombat.td3.buffers import flatten_goal_obs

            return flatten_goal_obs({k: v[None] for k, v in obs.items()})[0]
        return np.asarray(obs, dtype=np.float32).ravel()

    def set_weights(self, weights: Weights) -> None:
        torch = self._torch
        self.actor.load_state_dict({k: torch.as_tensor(v) for k, v in weights.actor_state.items()})
        if weights.normaliser is not None:
            self.normaliser.load_state_dict(weights.normaliser)
        self.weights = weights

    def _actions(self, obs: np.ndarray) -> np.ndarray:
        w = self.weights
        if w is None or w.warmup:
            return self.rng.uniform(self.low, self.high, (len(obs), len(self.low))).astype(
                np.float32
            )
        x = self.normaliser.normalise_np(obs) if w.normaliser is not None else obs
        with self._torch.no_grad():
            a = self.actor(self._torch.as_tensor(x)).numpy()
        half = 0.5 * (self.high - self.low)
        a = a + self.rng.normal(0.0, w.noise_std, a.shape) * half
        return np.clip(a, self.low, self.high).astype(np.float32)

    def collect(self) -> Chunk:
        """Step every env ``chunk_steps`` times; return the transitions."""
        out: dict[str, list] = {k: [] for k in ("obs", "act", "rew", "nxt", "term", "trunc")}
        ep_returns: list[float] = []
        ep_success: list[float] = []
        for _ in range(self.spec.chunk_steps):
            obs = np.stack(self.obs)
            actions = self._actions(obs)
            for i, env in enumerate(self.envs):
                nxt, r, term, trunc, info = env.step(actions[i])
                flat_next = self._flat(nxt)
                out["obs"].append(obs[i])
                out["act"].append(actions[i])
                out["rew"].append(float(r))
                out["nxt"].append(flat_next)
                out["term"].append(bool(term))
                out["trunc"].append(bool(trunc))
                self.returns[i] += float(r)
                if term or trunc:
                    ep_returns.append(float(self.returns[i]))
                    if self.spec.success_key in info:
                        ep_success.append(float(info[self.spec.success_key]))
                    self.returns[i] = 0.0
                    self.obs[i] = self._reset(env)
                else:
                    self.obs[i] = flat_next
        return Chunk(
            self.worker,
            self.incarnation,
            np.asarray(out["obs"], np.float32),
            np.asarray(out["act"], np.float32),
            np.asarray(out["rew"], np.float32),
            np.asarray(out["nxt"], np.float32),
            np.asarray(out["term"], bool),
            np.asarray(out["trunc"], bool),
            ep_returns,
            ep_success,
            self.weights.version if self.weights else -1,
        )

    def close(self) -> None:
        for env in self.envs:
            env.close()


# -- local processes ----------------------------------------------------------------------------


def _process_main(spec: WorkerSpec, worker: int, incarnation: int, conn: Connection) -> None:
    """A worker process: collect chunks forever, taking the newest weights between them."""
    worker_obj = RolloutWorker(spec, worker, incarnation)
    try:
        while True:
            latest = None
            while conn.poll():
                msg = conn.recv()
                if msg is None:  # stop
                    return
                latest = msg
            if latest is not None:
                worker_obj.set_weights(latest)
            if worker_obj.weights is None:  # wait for the first weights
                msg = conn.recv()
                if msg is None:
                    return
                worker_obj.set_weights(msg)
            conn.send_bytes(pickle.dumps(worker_obj.collect(), protocol=pickle.HIGHEST_PROTOCOL))
    except (EOFError, BrokenPipeError, KeyboardInterrupt):
        return
    finally:
        worker_obj.close()


class LocalWorkerPool:
    """``n`` worker processes (spawned: JSBSim executives cannot be pickled or forked safely)."""

    def __init__(self, spec: WorkerSpec, n_workers: int) -> None:
        if n_workers < 1:
            raise ValueError(f"workers must be >= 1, got {n_workers}")
        self.spec, self.n = spec, n_workers
        self._ctx = mp.get_context("spawn")
        self._procs: list[Any] = [None] * n_workers
        self._conns: list[Connection | None] = [None] * n_workers
        self.incarnations = [0] * n_workers
        self.restarts = 0
        self.dropped_messages = 0
        self._weights: Weights | None = None
        self._started_at = [0.0] * n_workers
        self._delivered = [False] * n_workers
        self._fast_failures = [0] * n_workers
        for w in range(n_workers):
            self._start(w)

    def _start(self, w: int) -> None:
        parent, child = self._ctx.Pipe(duplex=True)
        proc = self._ctx.Process(
            target=_process_main,
            args=(self.spec, w, self.incarnations[w], child),
            daemon=True,
            name=f"flightcombat-rollout-{w}",
        )
        proc.start()
        child.close()
        self._procs[w], self._conns[w] = proc, parent
        self._started_at[w] = time.monotonic()
        if self._weights is not None:
            try:
                parent.send(self._weights)
            except (BrokenPipeError, OSError):
                pass  # died at once: poll() sees it and restarts (or gives up on a crash loop)

    def _restart(self, w: int) -> None:
        conn, proc = self._conns[w], self._procs[w]
        if conn is not None:
            conn.close()  # drops whatever partial message the dead worker left
        if proc is not None and proc.is_alive():
            proc.kill()
        if proc is not None:
            proc.join(timeout=5)
        exitcode = proc.exitcode if proc is not None else None
        if time.monotonic() - self._started_at[w] < CRASH_LOOP_S and not self._delivered[w]:
            self._fast_failures[w] += 1
        else:
            self._fast_failures[w] = 0
        if self._fast_failures[w] >= CRASH_LOOP_RESTARTS:
            self.close()
            raise RuntimeError(
                f"rollout worker {w} died {CRASH_LOOP_RESTARTS} times within {CRASH_LOOP_S:g} s"
                f" of starting (exit code {exitcode}) before sending anything: it cannot build"
                f" its env {self.spec.env_id!r} with {dict(self.spec.env_kwargs)}; run the same"
                " config with --workers 0 to see the error"
            )
        self.incarnations[w] += 1
        self.restarts += 1
        self._delivered[w] = False
        self._start(w)

    @property
    def pids(self) -> list[int]:
        return [p.pid for p in self._procs]

    def broadcast(self, weights: Weights) -> None:
        self._weights = weights
        for w, conn in enumerate(self._conns):
            try:
                conn.send(weights)
            except (BrokenPipeError, OSError):
                self._restart(w)

    def poll(self, timeout_s: float = 1.0) -> list[Chunk]:
        """Whole chunks that arrived (waiting up to ``timeout_s`` for the first one)."""
        from multiprocessing.connection import wait

        chunks: list[Chunk] = []
        deadline = time.monotonic() + timeout_s
        while not chunks:
            ready = wait(
                [c for c in self._conns if c is not None],
                timeout=max(0.0, deadline - time.monotonic()),
            )
            for conn in ready:
                w = self._conns.index(conn)
                try:
                    chunk = pickle.loads(conn.recv_bytes())
                except (EOFError, OSError, pickle.UnpicklingError, ValueError):
                    self.dropped_messages += 1
                    self._restart(w)  # died (maybe mid-message): nothing of it reaches the buffer
                    continue
                if chunk.incarnation == self.incarnations[w]:
                    chunks.append(chunk)
                    self._delivered[w] = True
            for w, proc in enumerate(self._procs):
                if not proc.is_alive() and self._conns[w] is not None and not self._conns[w].poll():
                    self._restart(w)
            if time.monotonic() >= deadline:
                break
        return chunks

    def close(self) -> None:
        for conn in self._conns:
            try:
                conn.send(None)
            except (BrokenPipeError, OSError):
                pass
        for proc in self._procs:
            proc.join(timeout=5)
            if proc.is_alive():
                proc.kill()
                proc.join(timeout=5)
        for conn in self._conns:
            conn.close()


# -- Ray ----------------------------------------------------------------------------------------


class RayWorkerPool:
    """``n`` Ray actors (``max_restarts=-1``): on the local Ray or on a cluster.

    Each actor runs :meth:`RolloutWorker.collect` on request; the pool keeps one request in
    flight per actor and resubmits one that failed because its actor died (Ray restarts the
    actor, which then gets the latest weights with the request).
    """

    def __init__(self, spec: WorkerSpec, n_workers: int, address: str | None = None) -> None:
        try:
            import ray
        except ImportError as exc:
            raise ValueError(
                "Ray is not installed: pip install 'flightcombat[ray]' (or drop --ray)"
            ) from exc
        self.ray = ray
        if not ray.is_initialized():
            if address:
                ray.init(address=address, log_to_driver=False)
            else:
                ray.init(num_cpus=max(2, n_workers), log_to_driver=False, include_dashboard=False)

        @ray.remote(max_restarts=-1, max_task_retries=0, num_cpus=1)
        class _Actor:
            def __init__(self, spec: WorkerSpec, worker: int) -> None:
                # A restarted actor takes a new seed stream (a fault is not reproducible).
                reconstructed = ray.get_runtime_context().was_current_actor_reconstructed
                incarnation = 1 + os.getpid() % 10_007 if reconstructed else 0
                self.w = RolloutWorker(spec, worker, incarnation)

            def collect(self, weights: Weights) -> Chunk:
                if self.w.weights is None or self.w.weights.version != weights.version:
                    self.w.set_weights(weights)
                return self.w.collect()

            def pid(self) -> int:
                return os.getpid()

        self.spec, self.n = spec, n_workers
        self.actors = [_Actor.remote(spec, w) for w in range(n_workers)]
        self._inflight: dict[Any, int] = {}
        self._weights_ref = None
        self.restarts = 0
        self.dropped_messages = 0
        # Ray restarts a dead actor by itself; when it died between two tasks no task fails,
        # and only the new incarnation in its next chunk tells. Deaths seen as a failed task
        # are not counted twice when that new incarnation shows up.
        self._incarnation: dict[int, int] = {}
        self._death_counted: set[int] = set()

    @property
    def pids(self) -> list[int]:
        return self.ray.get([a.pid.remote() for a in self.actors])

    def broadcast(self, weights: Weights) -> None:
        self._weights_ref = self.ray.put(weights)
        if not self._inflight:
            for w, actor in enumerate(self.actors):
                self._inflight[actor.collect.remote(self._weights_ref)] = w

    def poll(self, timeout_s: float = 1.0) -> list[Chunk]:
        ray = self.ray
        ready, _ = ray.wait(list(self._inflight), num_returns=1, timeout=timeout_s)
        if ready:  # take everything else that is ready too, without waiting
            more, _ = ray.wait(
                [r for r in self._inflight if r not in ready],
                num_returns=len(self._inflight) - len(ready),
                timeout=0,
            )
            ready = ready + more
        chunks = []
        for ref in ready:
            w = self._inflight.pop(ref)
            try:
                chunk = ray.get(ref)
            except (
                ray.exceptions.RayActorError,
                ray.exceptions.ActorDiedError,
                ray.exceptions.ActorUnavailableError,
            ):
                self.restarts += 1
                self.dropped_messages += 1
                self._death_counted.add(w)
            else:
                chunks.append(chunk)
                last = self._incarnation.get(w)
                if last is not None and chunk.incarnation != last:
                    if w in self._death_counted:
                        self._death_counted.discard(w)
                    else:
                        self.restarts += 1
                self._incarnation[w] = chunk.incarnation
            self._inflight[self.actors[w].collect.remote(self._weights_ref)] = w
        return chunks

    def close(self) -> None:
        for a in self.actors:
            self.ray.kill(a)
