"""TD3 with parallel rollout workers: the learner learns while N workers act.

``train_distributed(env_id, config, run_dir, workers=WorkersConfig(workers=2))`` is
``td3.train`` with the env stepping moved into worker processes (or Ray actors): each worker
has ``envs_per_worker`` envs and a copy of the actor; the learner adds their chunks to its
replay buffer, runs ``updates_per_step`` updates per transition received, and sends the
actor's weights back every ``weights_every_updates`` updates. Validation, logs, checkpoints
and resume are those of the single-process trainer (the learner validates on its own env).

What changes with workers. Acting runs on a policy up to ``weights_every_updates`` updates
old (the usual actor-learner lag), and a resumed run continues with the right counters and
buffer but not bit-for-bit the numbers of an uninterrupted one (the workers' timing decides
which chunk arrives first). HER needs whole episodes in order and is not offered here.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch

from flightcombat.td3.config import TD3Config, TrainConfig
from flightcombat.td3.trainer import TrainResult, _Trainer
from flightcombat.td3.workers import LocalWorkerPool, RayWorkerPool, Weights, WorkerSpec

BACKENDS = ("local", "ray")


@dataclasses.dataclass(frozen=True)
class WorkersConfig:
    """How acting is spread out (the ``[workers]`` table of a training config)."""

    workers: int = 2
    backend: str = "local"
    #: Ray cluster address (``ray start --head`` prints it); None starts a local Ray.
    ray_address: str | None = None
    envs_per_worker: int = 1
    #: Env steps per env in one message from a worker.
    chunk_steps: int = 50
    weights_every_updates: int = 100

    def __post_init__(self) -> None:
        if not 1 <= self.workers <= 1024:
            raise ValueError(f"workers.workers = {self.workers} is out of range [1, 1024]")
        if self.backend not in BACKENDS:
            raise ValueError(f"workers.backend = {self.backend!r}: choose one of {BACKENDS}")
        for name in ("envs_per_worker", "chunk_steps", "weights_every_updates"):
            if getattr(self, name) < 1:
                raise ValueError(f"workers.{name} = {getattr(self, name)} must be >= 1")

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> WorkersConfig:
        fields = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - fields)
        if unknown:
            raise ValueError(
                f"unknown key 'workers.{unknown[0]}' (allowed: {', '.join(sorted(fields))})"
            )
        return cls(**dict(data))


class _DistributedTrainer(_Trainer):
    def __init__(self, env_id: str, workers: WorkersConfig, on_pool=None, **kwargs: Any) -> None:
        if not isinstance(env_id, str):
            raise ValueError(
                "training with workers needs a registered env id (workers build their own envs)"
            )
        super().__init__(env_id, **kwargs)
        if self.cfg.her:
            raise ValueError(
                "[td3] her = true needs whole episodes in order: train it without workers"
            )
        self.workers_cfg = workers
        self.env_id = env_id
        self.on_pool = on_pool
        self.weights_version = 0
        self.updates_since_weights = 0
        self.restarts = 0
        self.spec = WorkerSpec(
            env_id,
            dict(kwargs.get("env_kwargs") or {}),
            workers.envs_per_worker,
            dict(self.agent.actor.init_kwargs),
            seed=self.tcfg.seed + 1_000_000 * (self.step + 1),
            chunk_steps=workers.chunk_steps,
            success_key=self.tcfg.success_key,
        )

    def _weights(self) -> Weights:
        self.weights_version += 1
        state = {k: v.detach().cpu().numpy() for k, v in self.agent.actor.state_dict().items()}
        norm = self.agent.normaliser.state_dict() if self.agent.normaliser is not None else None
        return Weights(
            self.weights_version,
            state,
            norm,
            float(self.cfg.exploration_std(self.learning_step)),
            self._in_warmup(),
        )

    def _pool(self):
        w = self.workers_cfg
        if w.backend == "ray" or w.ray_address:
            return RayWorkerPool(self.spec, w.workers, w.ray_address)
        return LocalWorkerPool(self.spec, w.workers)

    def run(self) -> TrainResult:
        from tqdm.auto import tqdm

        cfg, tcfg = self.cfg, self.tcfg
        self._t0 = time.perf_counter()
        self.interval_start = (time.perf_counter(), self.interval_start[1])
        self.vec.close()  # the learner acts only in validation (self.eval_env)
        pool = self._pool()
        if self.on_pool is not None:
            self.on_pool(pool)  # an observer (tests kill a worker through it)
        warm = self._in_warmup()
        pool.broadcast(self._weights())
        bar = tqdm(
            total=tcfg.total_steps,
            initial=self.step,
            disable=not tcfg.progress,
            unit="step",
            dynamic_ncols=True,
            desc=f"td3 x{self.workers_cfg.workers}",
        )
        try:
            while self.step < tcfg.total_steps:
                for chunk in pool.poll(1.0):
                    n = min(chunk.steps, tcfg.total_steps - self.step)
                    if n <= 0:
                        break
                    self.buffer.add(
                        chunk.obs[:n],
                        chunk.actions[:n],
                        chunk.rewards[:n],
                        chunk.next_obs[:n],
                        chunk.terminated[:n],
                    )
                    if self.agent.normaliser is not None and not cfg.freeze_obs_normaliser:
                        self.agent.normaliser.update(chunk.obs[:n])
                    self.step += n
                    if not warm:
                        self.learning_step += n
                    self.episodes += len(chunk.episode_returns)
                    self.recent_returns.extend(chunk.episode_returns)
                    self.recent_success.extend(chunk.episode_successes)
                    bar.update(n)
                    if not warm and len(self.buffer) > 0:
                        self.update_credit += cfg.updates_per_step * n
                        while self.update_credit >= 1.0:
                            self.update_credit -= 1.0
                            self._accumulate(self.agent.update(self.sample_batch()))
                            self.updates_since_weights += 1
                    now_warm = self._in_warmup()
                    if (
                        now_warm != warm
                        or self.updates_since_weights >= self.workers_cfg.weights_every_updates
                    ):
                        warm = now_warm
                        self.updates_since_weights = 0
                        pool.broadcast(self._weights())
                self.restarts = pool.restarts
                self._validate_and_log(bar)
                if self.step >= self.next_checkpoint:
                    while self.next_checkpoint <= self.step:
                        self.next_checkpoint += tcfg.checkpoint_every_steps
                    self.save()
        finally:
            bar.close()
            pool.close()
        return self._finish(bar)


def train_distributed(
    env_id: str,
    config: TD3Config | None = None,
    run_dir: str | Path = "runs/td3",
    resume: bool = False,
    *,
    workers: WorkersConfig | None = None,
    train_config: TrainConfig | None = None,
    device: str = "cpu",
    env_kwargs: Mapping[str, Any] | None = None,
    on_pool=None,
) -> TrainResult:
    """TD3 with rollout workers (module doc); the learner's own process runs one env only
    for validation. ``on_pool(pool)`` is called once the worker pool is up."""
    tcfg = dataclasses.replace(train_config or TrainConfig(), num_envs=1)
    torch.set_num_threads(max(1, tcfg.torch_threads or 1))
    trainer = _DistributedTrainer(
        env_id,
        workers or WorkersConfig(),
        config=config or TD3Config(),
        run_dir=run_dir,
        train_config=tcfg,
        resume=resume,
        device=device,
        env_kwargs=env_kwargs,
        eval_env=None,
        demos=None,
        env_name=env_id,
        on_pool=on_pool,
    )
    return trainer.run()
