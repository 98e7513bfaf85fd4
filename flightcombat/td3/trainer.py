"""The TD3 training loop: envs, warm-up, updates, validation, logs, checkpoints, resume.

``train(env, config, run_dir, ...)`` works with any Gymnasium env whose action space is a
bounded ``Box``: a registered id, a factory, a single env or a vector env; flat ``Box``
observations or goal dicts (``observation`` / ``achieved_goal`` / ``desired_goal``), which the
actor sees flattened as ``[observation, desired_goal]`` and which HER relabels.

Determinism and resume. Every episode of env ``i`` is reset with a seed drawn from
``(seed, i, episode index)``, so an episode's start does not depend on what ran before it.
With a single env the periodic checkpoint waits for the episode in progress to end; a run
killed and resumed from it then continues with exactly the numbers an uninterrupted run
would have (same batches, same losses). With several envs the checkpoint is taken at once
and the episodes in flight are restarted on resume (their steps already in a uniform buffer
stay; HER drops the unfinished ones).
"""

from __future__ import annotations

import copy
import dataclasses
import json
import os
import random
import signal
import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, Protocol

import gymnasium as gym
import numpy as np
import torch

from flightcombat.td3.agent import TD3Agent
from flightcombat.td3.buffers import (
    GOAL_OBS_KEYS,
    BatchSampler,
    DemoSeededReplayBuffer,
    HerReplayBuffer,
    ReplayBuffer,
    flatten_goal_obs,
)
from flightcombat.td3.checkpoint import (
    CHECKPOINT_NAME,
    CheckpointError,
    read_checkpoint,
    restore,
    save_checkpoint,
)
from flightcombat.td3.config import TD3Config, TrainConfig
from flightcombat.td3.networks import save_policy
from flightcombat.td3.run_log import RunLog

#: Episodes behind the "last 100 episodes" figures.
RECENT_EPISODES = 100
#: Run-dir files.
CONFIG_NAME = "config.json"
POLICY_NAME = "policy.pt"
BEST_POLICY_NAME = "policy_best.pt"
#: Where ``[train] keep_policies`` puts each checkpoint's actor.
KEPT_POLICIES_DIR = "policies"
#: Keys that may change when a run is resumed (everything else must match): the budget, the
#: progress bar, and how the update is executed (compiled or not: the same numbers).
RESUMABLE_CHANGES = {"train": frozenset({"total_steps", "progress"}), "td3": frozenset({"compile"})}

EnvSpec = str | Callable[..., gym.Env] | gym.Env | gym.vector.VectorEnv


class TrainingHook(Protocol):
    """Something that reconfigures the envs as training goes, e.g. an opponent curriculum.

    The trainer stays env-agnostic: it calls :meth:`attach` once the envs exist (and after a
    resume has restored the hook's state), :meth:`after_validation` after every validation
    round, puts :meth:`state_dict` into each checkpoint and :meth:`log_fields` into each log
    row. A change of the envs takes effect at each env's next reset; the trainer re-resets
    envs whose episode has not started yet, so a resumed run sees the same episodes.
    """

    def attach(self, envs: gym.vector.VectorEnv, eval_env: gym.Env | None) -> None: ...

    def after_validation(
        self,
        mean_return: float,
        success_rate: float | None,
        save_policy: Callable[[Path], Path],
        step: int,
    ) -> bool:
        """React to a validation round; True if the envs were changed."""
        ...

    def log_fields(self) -> dict[str, float]: ...

    def validation_id(self) -> str:
        """What validation is measured against now (``policy_best.pt`` is the best per id)."""
        ...

    def state_dict(self) -> dict[str, Any]: ...

    def load_state_dict(self, state: Mapping[str, Any]) -> None: ...


def default_torch_threads() -> int:
    """The CPUs this process may use, capped at 8 (a TD3 update gains nothing from more)."""
    try:
        n = len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        n = os.cpu_count() or 1
    return max(1, min(n, 8))


def episode_seed(seed: int, stream: int, index: int) -> int:
    """A reset seed for episode ``index`` of stream ``stream`` (an env index, or validation)."""
    return int(np.random.SeedSequence([seed, stream, index]).generate_state(1)[0])


#: Stream id of the validation episodes' seeds (training envs use 0..num_envs-1).
VALIDATION_STREAM = 1_000_000


@dataclasses.dataclass
class TrainResult:
    run_dir: Path
    steps: int
    episodes: int
    updates: int
    validation_reward: float | None
    validation_success_rate: float | None
    policy_path: Path


# --------------------------------------------------------------------------------------------
# Envs
# --------------------------------------------------------------------------------------------


def _factory(env: EnvSpec, env_kwargs: Mapping[str, Any] | None) -> Callable[[], gym.Env] | None:
    kwargs = dict(env_kwargs or {})
    if isinstance(env, str):
        return lambda: gym.make(env, **kwargs)
    if isinstance(env, gym.Env | gym.vector.VectorEnv):
        return None
    if callable(env):
        return lambda: env(**kwargs)
    raise ValueError(
        f"env must be a registered id, a factory or an env instance, got {type(env).__name__}"
    )


def make_envs(
    env: EnvSpec,
    num_envs: int,
    vector_mode: str = "sync",
    env_kwargs: Mapping[str, Any] | None = None,
) -> tuple[gym.vector.VectorEnv, gym.Env | None]:
    """The training vector env (autoreset disabled: the trainer resets each finished env with
    its own seed) and, where it can be built, a separate single env for validation."""
    make = _factory(env, env_kwargs)
    if make is None:  # an instance
        if isinstance(env, gym.vector.VectorEnv):
            mode = env.metadata.get("autoreset_mode")
            if mode not in (gym.vector.AutoresetMode.DISABLED, gym.vector.AutoresetMode.SAME_STEP):
                raise ValueError(
                    "a vector env given to train() needs autoreset_mode DISABLED or "
                    f"SAME_STEP, got {mode}; "
                    "or pass a factory and set [train] num_envs"
                )
            return env, None
        return gym.vector.SyncVectorEnv(
            [lambda: env], autoreset_mode=gym.vector.AutoresetMode.DISABLED
        ), None
    try:
        probe = make()
    except (TypeError, gym.error.Error) as exc:  # e.g. an env_kwargs key the env does not take
        raise ValueError(
            f"could not build env {env!r} with env_kwargs {dict(env_kwargs or {})}: {exc}"
        ) from exc
    if isinstance(probe, gym.vector.VectorEnv):
        raise ValueError("the env factory returned a vector env; pass the instance itself instead")
    fns = [make] * num_envs
    if vector_mode == "async" and num_envs > 1:
        vec: gym.vector.VectorEnv = gym.vector.AsyncVectorEnv(
            fns, autoreset_mode=gym.vector.AutoresetMode.DISABLED
        )
    else:
        vec = gym.vector.SyncVectorEnv(fns, autoreset_mode=gym.vector.AutoresetMode.DISABLED)
    return vec, probe


@dataclasses.dataclass(frozen=True)
class SpaceInfo:
    """What the learner needs to know about the env's spaces."""

    obs_dim: int  # what the actor sees (goal envs: observation + desired_goal)
    act_dim: int
    action_low: np.ndarray
    action_high: np.ndarray
    goal_env: bool
    observation_dim: int = 0  # goal envs only
    goal_dim: int = 0

    def flatten(self, obs: Any) -> np.ndarray:
        return (
            flatten_goal_obs(obs)
            if self.goal_env
            else np.asarray(obs, dtype=np.float32).reshape(len(obs), -1)
        )


def inspect_spaces(observation_space: gym.Space, action_space: gym.Space) -> SpaceInfo:
    """Check the spaces TD3 can learn on; raise ``ValueError`` saying what is wrong otherwise."""
    if not isinstance(action_space, gym.spaces.Box):
        raise ValueError(f"TD3 needs a Box action space, got {action_space}")
    low, high = (
        np.asarray(action_space.low, np.float32).ravel(),
        np.asarray(action_space.high, np.float32).ravel(),
    )
    if not (np.isfinite(low).all() and np.isfinite(high).all()):
        raise ValueError(f"TD3 needs finite action bounds (tanh actor), got low={low}, high={high}")
    if isinstance(observation_space, gym.spaces.Dict):
        keys = set(observation_space.spaces)
        need = {"observation", "achieved_goal", "desired_goal"}
        if not need <= keys:
            raise ValueError(
                "a Dict observation space must be a goal space with keys "
                f"{sorted(need)}, got {sorted(keys)}"
            )
        o = int(np.prod(observation_space["observation"].shape))
        g = int(np.prod(observation_space["desired_goal"].shape))
        if int(np.prod(observation_space["achieved_goal"].shape)) != g:
            raise ValueError("achieved_goal and desired_goal must have the same size")
        return SpaceInfo(o + g, low.size, low, high, True, o, g)
    if not isinstance(observation_space, gym.spaces.Box):
        raise ValueError(f"TD3 needs a Box or goal-Dict observation space, got {observation_space}")
    return SpaceInfo(int(np.prod(observation_space.shape)), low.size, low, high, False)


def evaluate(
    actor_fn: Callable[[np.ndarray], np.ndarray],
    env: gym.Env,
    episodes: int,
    seed: int,
    spaces: SpaceInfo,
    success_key: str = "is_success",
) -> tuple[float, float | None]:
    """Mean return and success rate (None if the env reports none) over noiseless episodes.

    Episode ``i`` starts from ``episode_seed(seed, VALIDATION_STREAM, i)``: every validation
    round sees the same starts, so rounds compare like with like.
    """
    returns, successes = [], []
    for i in range(episodes):
        obs, _ = env.reset(seed=episode_seed(seed, VALIDATION_STREAM, i))
        total, done, info = 0.0, False, {}
        while not done:
            flat = flatten_goal_obs(obs) if spaces.goal_env else np.asarray(obs, np.float32).ravel()
            action = actor_fn(flat).reshape(env.action_space.shape)
            obs, reward, terminated, truncated, info = env.step(action)
            total += float(reward)
            done = bool(terminated or truncated)
        returns.append(total)
        if success_key in info:
            successes.append(float(info[success_key]))
    return float(np.mean(returns)), (float(np.mean(successes)) if successes else None)


# --------------------------------------------------------------------------------------------
# The loop
# --------------------------------------------------------------------------------------------


class _StopRequest:
    """SIGINT / SIGTERM ask the loop to stop at the next episode end and finish the run as
    usual (final checkpoint, ``policy.pt``); a second signal stops at once (the last periodic
    checkpoint then stands). Only in the main thread, where Python delivers signals."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.requested = False
        self._previous: dict[int, Any] = {}
        if threading.current_thread() is threading.main_thread():
            for sig in self.SIGNALS:
                self._previous[sig] = signal.signal(sig, self._handle)

    def _handle(self, signum: int, frame: Any) -> None:
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True
        print(
            f"\n{signal.Signals(signum).name}: stopping at the end of this episode and writing"
            " the checkpoint and policy (again to stop now)",
            file=sys.stderr,
        )

    def restore(self) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)


class _Trainer:
    """State of one run; :func:`train` is the public entry point."""

    def __init__(
        self,
        env: EnvSpec,
        config: TD3Config,
        run_dir: str | os.PathLike[str],
        train_config: TrainConfig,
        resume: bool,
        device: str,
        env_kwargs: Mapping[str, Any] | None,
        eval_env: gym.Env | None,
        demos: ReplayBuffer | None,
        env_name: str | None,
        init_policy: Any = None,
        policy_metadata: Mapping[str, Any] | None = None,
        hook: TrainingHook | None = None,
        extra_config: Mapping[str, Any] | None = None,
    ) -> None:
        self.cfg, self.tcfg = config, train_config
        self.policy_metadata = dict(policy_metadata or {})
        self.hook = hook
        self.extra_config = dict(extra_config or {})
        self.run_dir = Path(run_dir)
        self.ckpt_path = self.run_dir / CHECKPOINT_NAME
        self.device = torch.device(device)
        if self.device.type == "cuda" and not torch.cuda.is_available():
            raise ValueError("device 'cuda' asked for, but torch sees no CUDA device")
        checkpoint = None
        if resume:
            checkpoint = read_checkpoint(self.ckpt_path)
            self._check_same_config(checkpoint)
        elif self.ckpt_path.exists():
            raise ValueError(
                f"{self.run_dir} already holds a run ({CHECKPOINT_NAME}); resume it or "
                "pick another run dir"
            )
        self.run_dir.mkdir(parents=True, exist_ok=True)
        torch.set_num_threads(train_config.torch_threads or default_torch_threads())
        seed = train_config.seed
        random.seed(seed)
        np.random.seed(seed % 2**32)
        torch.manual_seed(seed)

        self.vec, probe = make_envs(
            env, train_config.num_envs, train_config.vector_mode, env_kwargs
        )
        self.eval_env = eval_env or probe
        self.n_envs = self.vec.num_envs
        self.autoreset = self.vec.metadata.get("autoreset_mode")
        self.spaces = inspect_spaces(
            self.vec.single_observation_space, self.vec.single_action_space
        )
        self.env_name = env_name or (
            env
            if isinstance(env, str)
            else getattr(getattr(self.eval_env, "spec", None), "id", None)
        )
        self.agent = TD3Agent(
            self.spaces.obs_dim,
            self.spaces.act_dim,
            self.spaces.action_low,
            self.spaces.action_high,
            config,
            self.device,
            seed=seed,
        )
        if init_policy is not None and not resume:  # a resumed run has its actor already
            self._init_actor(init_policy)
        self.buffer = self._make_buffer(demos, seed)
        self.sample_batch = BatchSampler(self.buffer, config.batch_size)

        # Counters (all in the checkpoint).
        self.step = 0
        self.episodes = 0
        self.env_episodes = [0] * self.n_envs  # per env: index of the episode in progress
        self.learning_step = 0  # transitions collected since warm-up ended
        self.next_log = train_config.log_every_steps
        self.next_checkpoint = train_config.checkpoint_every_steps
        self.next_validation = train_config.validation_every_episodes
        self.update_credit = 0.0  # fractional updates owed (updates_per_step != 1)
        self.recent_returns: deque[float] = deque(maxlen=RECENT_EPISODES)
        self.recent_success: deque[float] = deque(maxlen=RECENT_EPISODES)
        self.best_validation = -float("inf")
        self.best_validation_id: str | None = None  # the hook's validation_id of that best
        self.last_validation: tuple[float, float | None] | None = None
        self._reset_accumulators()
        self.elapsed_s = 0.0
        self.last_logged_step = -1
        if checkpoint is not None:
            self._restore(checkpoint)
        else:
            self._write_config()
        if self.hook is not None:
            self.hook.attach(self.vec, self.eval_env)
        self._envs_changed = False
        self.log = RunLog(self.run_dir, resume_step=self.step if checkpoint is not None else None)

    # --- construction helpers
    def _init_actor(self, init_policy: Any) -> None:
        from flightcombat.td3.networks import Policy, PolicyFileError, load_policy

        if isinstance(init_policy, str | os.PathLike):
            source = str(init_policy)
            policy = load_policy(init_policy, self.device)
        elif isinstance(init_policy, Policy):
            source = "the init policy"
            policy = init_policy
        else:
            raise TypeError(f"init_policy must be a policy file or a Policy, got {init_policy!r}")
        try:
            self.agent.load_actor(policy, source)
        except ValueError as exc:
            raise PolicyFileError(str(exc)) from exc
        if policy.normaliser is not None and self.cfg.freeze_obs_normaliser:
            # The frozen statistics hold these at 0 for the whole run (OBS_VAR_EPS).
            names = policy.metadata.get("observation_fields") or []
            constant = [names[i] if i < len(names) else f"#{i}"
                        for i in policy.normaliser.constant_features()]
            if constant:
                print(f"note: {source}'s frozen normaliser holds {', '.join(constant)} at 0"
                      " (constant in the data it was made from): the learner will not see"
                      " them; set [td3] freeze_obs_normaliser = false to let them in",
                      file=sys.stderr)

    def _make_buffer(self, demos: ReplayBuffer | None, seed: int) -> Any:
        cfg, sp = self.cfg, self.spaces
        if cfg.her:
            if not sp.goal_env:
                raise ValueError(
                    "[td3] her = true needs a goal env (Dict observation with observation/"
                    "achieved_goal/desired_goal)"
                )
            fn_env = self.eval_env.unwrapped if self.eval_env is not None else None
            if fn_env is None and hasattr(self.vec, "envs"):
                fn_env = self.vec.envs[0].unwrapped
            reward_fn = getattr(fn_env, "compute_reward", None)
            term_fn = getattr(fn_env, "compute_terminated", None)
            if reward_fn is None or term_fn is None:
                raise ValueError(
                    "HER needs the env's vectorised compute_reward(achieved_goal, desired_goal, "
                    "info) and compute_terminated(achieved_goal, desired_goal, info) (the "
                    "Gymnasium-Robotics GoalEnv API) to recompute rewards and terminations of "
                    "relabelled transitions; this env lacks "
                    + ("compute_reward" if reward_fn is None else "compute_terminated")
                    + " (an env that never ends on reaching its goal returns zeros)"
                )
            online: Any = HerReplayBuffer(
                cfg.buffer_size,
                sp.observation_dim,
                sp.goal_dim,
                sp.act_dim,
                reward_fn,
                term_fn,
                cfg.her_strategy,
                cfg.her_k,
                self.n_envs,
                device=self.device,
                seed=seed + 1,
            )
        else:
            online = ReplayBuffer(
                cfg.buffer_size, sp.obs_dim, sp.act_dim, self.device, seed=seed + 1
            )
        if demos is not None:
            demos.device = self.device
            return DemoSeededReplayBuffer(online, demos, cfg.demo_share)
        if cfg.bc != "none":
            raise ValueError(f"[td3] bc = {cfg.bc!r} needs demonstrations (pass demos= to train)")
        return online

    def _configs(self) -> dict[str, Any]:
        out = {
            "env": self.env_name if isinstance(self.env_name, str) else None,
            "td3": self.cfg.to_dict(),
            "train": self.tcfg.to_dict(),
        }
        if self.extra_config:
            out["extra"] = self.extra_config
        return out

    def _write_config(self) -> None:
        tmp = self.run_dir / f".{CONFIG_NAME}.tmp"
        tmp.write_text(json.dumps(self._configs(), indent=2) + "\n")
        os.replace(tmp, self.run_dir / CONFIG_NAME)

    def _check_same_config(self, checkpoint: Mapping[str, Any]) -> None:
        saved = checkpoint.get("config", {})
        diffs = []
        sections: list[tuple[str, dict[str, Any], dict[str, Any]]] = [
            (name, cfg.to_dict(), type(cfg)().to_dict())
            for name, cfg in (("td3", self.cfg), ("train", self.tcfg))
        ]
        sections.append(("extra", self.extra_config, {}))
        for section, mine, defaults in sections:
            theirs = dict(saved.get(section, {}))
            for key in sorted(set(mine) | set(theirs)):
                if key in RESUMABLE_CHANGES.get(section, ()):
                    continue
                # A key added since the checkpoint was written, at its default, is no change.
                if key not in theirs and key in defaults and mine.get(key) == defaults[key]:
                    continue
                if mine.get(key) != theirs.get(key):
                    diffs.append(
                        f"[{section}] {key}: checkpoint {theirs.get(key)!r}, now {mine.get(key)!r}"
                    )
        if diffs:
            raise CheckpointError(
                f"{self.ckpt_path}: the config differs from the one the run was started with: "
                + "; ".join(diffs)
            )

    def _reset_accumulators(self) -> None:
        zero = torch.zeros((), device=self.device)
        self.acc = {
            "critic_loss": zero.clone(),
            "q": zero.clone(),
            "actor_loss": zero.clone(),
            "bc_loss": zero.clone(),
        }
        self.acc_n = {"critic": 0, "actor": 0}
        self.interval_start = (time.perf_counter(), self.step)

    # --- checkpoints
    def _state(self) -> dict[str, Any]:
        np_state = np.random.get_state(legacy=False)
        np_state["state"] = {
            k: (v.tolist() if isinstance(v, np.ndarray) else v)
            for k, v in np_state["state"].items()
        }
        return {
            "config": self._configs(),
            "spaces": {"obs_dim": self.spaces.obs_dim, "act_dim": self.spaces.act_dim},
            "agent": self.agent.state_dict(),
            "buffer": self.buffer.state_dict() if self.tcfg.save_buffer else None,
            "hook": self.hook.state_dict() if self.hook is not None else None,
            "counters": {
                "step": self.step,
                "episodes": self.episodes,
                "env_episodes": list(self.env_episodes),
                "learning_step": self.learning_step,
                "next_log": self.next_log,
                "next_checkpoint": self.next_checkpoint,
                "next_validation": self.next_validation,
                "update_credit": self.update_credit,
                "best_validation": self.best_validation,
                "best_validation_id": self.best_validation_id,
                "elapsed_s": self.elapsed_s + time.perf_counter() - self._t0,
            },
            "recent": {"returns": list(self.recent_returns), "success": list(self.recent_success)},
            "accumulators": {
                "values": dict(self.acc),
                "counts": dict(self.acc_n),
                "interval_step": self.interval_start[1],
            },
            "rng": {
                "python": random.getstate(),
                "numpy": np_state,
                "torch": torch.get_rng_state(),
                "cuda": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else [],
            },
        }

    def save(self) -> None:
        if self.tcfg.keep_policies:
            self._save_policy(self.run_dir / KEPT_POLICIES_DIR / f"policy_step{self.step}.pt")
        save_checkpoint(self.ckpt_path, self._state())

    def _restore(self, ck: Mapping[str, Any]) -> None:
        path = self.ckpt_path
        sp = ck.get("spaces", {})
        if (sp.get("obs_dim"), sp.get("act_dim")) != (self.spaces.obs_dim, self.spaces.act_dim):
            raise CheckpointError(
                f"{path}: checkpoint is for obs/act dims ({sp.get('obs_dim')}, "
                f"{sp.get('act_dim')}), "
                f"this env has ({self.spaces.obs_dim}, {self.spaces.act_dim})"
            )
        try:
            restore(path, "agent", self.agent, ck["agent"])
            if ck.get("buffer") is not None:
                restore(path, "replay buffer", self.buffer, ck["buffer"])
            if self.hook is not None:
                if ck.get("hook") is None:
                    raise CheckpointError(f"{path}: checkpoint has no curriculum/hook state")
                restore(path, "training hook (curriculum)", self.hook, ck["hook"])
            c = ck["counters"]
            self.step, self.episodes = int(c["step"]), int(c["episodes"])
            if len(c["env_episodes"]) != self.n_envs:
                raise CheckpointError(
                    f"{path}: checkpoint has {len(c['env_episodes'])} envs, this run {self.n_envs}"
                )
            self.env_episodes = [int(e) for e in c["env_episodes"]]
            self.learning_step, self.next_log = int(c["learning_step"]), int(c["next_log"])
            self.next_checkpoint, self.next_validation = (
                int(c["next_checkpoint"]),
                int(c["next_validation"]),
            )
            self.update_credit, self.best_validation = (
                float(c["update_credit"]),
                float(c["best_validation"]),
            )
            self.best_validation_id = c.get("best_validation_id")
            self.elapsed_s = float(c["elapsed_s"])
            self.recent_returns.extend(ck["recent"]["returns"])
            self.recent_success.extend(ck["recent"]["success"])
            acc = ck["accumulators"]
            self.acc = {k: v.to(self.device) for k, v in acc["values"].items()}
            self.acc_n = dict(acc["counts"])
            self.interval_start = (time.perf_counter(), int(acc["interval_step"]))
            rng = ck["rng"]
            random.setstate(rng["python"])
            np_state = dict(rng["numpy"])
            np_state["state"] = {
                k: (np.asarray(v, dtype=np.uint32) if isinstance(v, list) else v)
                for k, v in np_state["state"].items()
            }
            np.random.set_state(np_state)
            torch.set_rng_state(rng["torch"])
            if rng.get("cuda") and torch.cuda.is_available():
                torch.cuda.set_rng_state_all(rng["cuda"])
        except CheckpointError:
            raise
        except (KeyError, TypeError, ValueError) as exc:
            raise CheckpointError(
                f"{path}: checkpoint is incomplete or malformed ({type(exc).__name__}: {exc})"
            ) from exc

    # --- the loop
    def _reset_envs(self, mask: np.ndarray | None) -> Any:
        seeds = [episode_seed(self.tcfg.seed, i, e) for i, e in enumerate(self.env_episodes)]
        if mask is None:
            obs, _ = self.vec.reset(seed=seeds)
        else:
            obs, _ = self.vec.reset(seed=seeds, options={"reset_mask": mask})
        return obs

    def _in_warmup(self) -> bool:
        done = self.episodes if self.cfg.warmup_unit == "episodes" else self.step
        return done < self.cfg.warmup

    def _final_obs(self, next_obs: Any, done: np.ndarray, infos: Mapping[str, Any]) -> Any:
        """The true last observation of each finished env (SAME_STEP vector envs reset in step)."""
        if self.autoreset != gym.vector.AutoresetMode.SAME_STEP or not done.any():
            return next_obs
        real = copy.deepcopy(next_obs)
        for i in np.flatnonzero(done):
            final = infos["final_obs"][i]
            if self.spaces.goal_env:
                for k in real:
                    real[k][i] = final[k]
            else:
                real[i] = final
        return real

    def _success(self, infos: Mapping[str, Any], i: int) -> float | None:
        key = self.tcfg.success_key
        src = infos
        if self.autoreset == gym.vector.AutoresetMode.SAME_STEP:
            src = infos.get("final_info", {})
        if key in src and src.get(f"_{key}", np.ones(self.n_envs, bool))[i]:
            return float(src[key][i])
        return None

    def run(self) -> TrainResult:
        from tqdm.auto import tqdm

        cfg, tcfg = self.cfg, self.tcfg
        self._t0 = time.perf_counter()
        self.interval_start = (time.perf_counter(), self.interval_start[1])
        obs = self._reset_envs(None)
        ep_return = np.zeros(self.n_envs)
        ep_steps = np.zeros(self.n_envs, dtype=np.int64)  # steps into each env's episode
        bar = tqdm(
            total=tcfg.total_steps,
            initial=self.step,
            disable=not tcfg.progress,
            unit="step",
            dynamic_ncols=True,
            desc="td3",
        )
        metrics: dict[str, torch.Tensor] = {}
        checkpoint_due = False
        stop = _StopRequest()
        try:
            while self.step < tcfg.total_steps:
                flat = self.spaces.flatten(obs)
                warm = self._in_warmup()
                noise = cfg.exploration_std(self.learning_step)
                actions = (
                    self.agent.random_action(self.n_envs) if warm else self.agent.act(flat, noise)
                )
                next_obs, rewards, terminated, truncated, infos = self.vec.step(actions)
                done = np.logical_or(terminated, truncated)
                real_next = self._final_obs(next_obs, done, infos)
                if self.spaces.goal_env and cfg.her:
                    self.buffer.add(obs, actions, rewards, real_next, terminated, truncated)
                else:
                    self.buffer.add(
                        flat, actions, rewards, self.spaces.flatten(real_next), terminated
                    )
                if self.agent.normaliser is not None and not cfg.freeze_obs_normaliser:
                    self.agent.normaliser.update(flat)
                self.step += self.n_envs
                if not warm:
                    self.learning_step += self.n_envs
                ep_return += rewards
                ep_steps += 1
                for i in np.flatnonzero(done):
                    self.episodes += 1
                    self.env_episodes[i] += 1
                    self.recent_returns.append(float(ep_return[i]))
                    s = self._success(infos, i)
                    if s is not None:
                        self.recent_success.append(s)
                    ep_return[i] = 0.0
                    ep_steps[i] = 0
                if done.any() and self.autoreset == gym.vector.AutoresetMode.DISABLED:
                    next_obs = self._reset_envs(done)
                obs = next_obs

                # --- learn
                if not warm and len(self.buffer) > 0:
                    self.update_credit += cfg.updates_per_step * self.n_envs
                    while self.update_credit >= 1.0:
                        self.update_credit -= 1.0
                        metrics = self.agent.update(self.sample_batch())
                        self._accumulate(metrics)
                bar.update(self.n_envs)

                # --- validate, log, checkpoint
                self._validate_and_log(bar)
                if self._envs_changed:
                    # The hook changed the envs (e.g. the opponent): episodes that have not
                    # begun restart under the change, as they would on a resume from here.
                    self._envs_changed = False
                    fresh = ep_steps == 0
                    if fresh.any():
                        if self.autoreset == gym.vector.AutoresetMode.SAME_STEP:
                            raise ValueError("a training hook needs a vector env without autoreset")
                        obs = self._reset_envs(fresh)
                if self.step >= self.next_checkpoint:
                    checkpoint_due = True
                # One env: wait for the episode's end so that resuming is exact.
                if checkpoint_due and (self.n_envs > 1 or done.all()):
                    while self.next_checkpoint <= self.step:
                        self.next_checkpoint += tcfg.checkpoint_every_steps
                    self.save()
                    checkpoint_due = False
                # Ctrl-C: finish the episode (one env), so the final checkpoint resumes exactly.
                if stop.requested and (self.n_envs > 1 or done.all()):
                    break
        finally:
            stop.restore()
            bar.close()
        self.vec.close()
        return self._finish(bar)

    def _validate_and_log(self, bar: Any) -> None:
        """Validation every K episodes, and a log row every N steps (or after a validation)."""
        tcfg = self.tcfg
        validated = False
        if tcfg.validation_every_episodes and self.episodes >= self.next_validation:
            while self.next_validation <= self.episodes:
                self.next_validation += tcfg.validation_every_episodes
            self._validate()
            validated = True
        if self.step >= self.next_log or validated:
            while self.next_log <= self.step:
                self.next_log += tcfg.log_every_steps
            self._log_row(bar, validated)

    def _finish(self, bar: Any) -> TrainResult:
        """Last validation and log row, final checkpoint and policy file."""
        if self.last_validation is None and self.tcfg.validation_every_episodes:
            self._validate()
        if self.last_logged_step != self.step:
            self._log_row(bar, self.last_validation is not None)
        self.save()
        self.log.close()
        policy_path = self._save_policy(self.run_dir / POLICY_NAME)
        val = self.last_validation
        return TrainResult(
            self.run_dir,
            self.step,
            self.episodes,
            self.agent.n_updates,
            val[0] if val else None,
            val[1] if val else None,
            policy_path,
        )

    def _accumulate(self, metrics: Mapping[str, torch.Tensor]) -> None:
        # Device-side sums: no host sync until a row is logged.
        self.acc["critic_loss"] += metrics["critic_loss"]
        self.acc["q"] += metrics["q"]
        self.acc_n["critic"] += 1
        if "actor_loss" in metrics:
            self.acc["actor_loss"] += metrics["actor_loss"]
            self.acc_n["actor"] += 1
            if "bc_loss" in metrics:
                self.acc["bc_loss"] += metrics["bc_loss"]

    def _validate(self) -> None:
        if self.eval_env is None:
            return

        def actor_fn(x: np.ndarray) -> np.ndarray:
            return self.agent.act(x, noise=0.0)

        self.last_validation = evaluate(
            actor_fn,
            self.eval_env,
            self.tcfg.validation_episodes,
            self.tcfg.seed,
            self.spaces,
            self.tcfg.success_key,
        )
        if self.hook is not None:
            # Returns against another opponent do not compare: the best starts over.
            vid = self.hook.validation_id()
            if vid != self.best_validation_id:
                self.best_validation, self.best_validation_id = -float("inf"), vid
        if self.last_validation[0] > self.best_validation:
            self.best_validation = self.last_validation[0]
            self._save_policy(self.run_dir / BEST_POLICY_NAME)
        if self.hook is not None:
            val_return, val_success = self.last_validation
            if self.hook.after_validation(val_return, val_success, self._save_policy, self.step):
                self._envs_changed = True

    def _save_policy(self, path: Path) -> Path:
        meta: dict[str, Any] = {
            **self.policy_metadata,
            "env": self.env_name if isinstance(self.env_name, str) else None,
            "step": self.step,
            "td3": self.cfg.to_dict(),
        }
        if self.spaces.goal_env:
            meta["obs_keys"] = list(GOAL_OBS_KEYS)
        stats = self.agent.normaliser.stats() if self.agent.normaliser is not None else None
        return save_policy(path, self.agent.actor, stats, meta)

    def _log_row(self, bar: Any, validated: bool) -> None:
        now = time.perf_counter()
        t_start, s_start = self.interval_start
        nc, na = self.acc_n["critic"], self.acc_n["actor"]
        values = {k: float(v) for k, v in self.acc.items()}  # the one host sync per row
        row = {
            "step": self.step,
            "episodes": self.episodes,
            "updates": self.agent.n_updates,
            "time_s": round(self.elapsed_s + now - self._t0, 3),
            "steps_per_s": round((self.step - s_start) / max(now - t_start, 1e-9), 2),
            "critic_loss": values["critic_loss"] / nc if nc else None,
            "q": values["q"] / nc if nc else None,
            "actor_loss": values["actor_loss"] / na if na else None,
            "bc_loss": values["bc_loss"] / na if (na and self.cfg.bc != "none") else None,
            "mean_reward_100": float(np.mean(self.recent_returns)) if self.recent_returns else None,
            "success_rate_100": float(np.mean(self.recent_success))
            if self.recent_success
            else None,
            "validation_reward": self.last_validation[0]
            if validated and self.last_validation
            else None,
            "validation_success_rate": self.last_validation[1]
            if validated and self.last_validation
            else None,
            "exploration_noise": self.cfg.exploration_std(self.learning_step),
            "bc_weight": self.cfg.bc_weight_at(self.agent.n_updates)
            if self.cfg.bc != "none"
            else None,
            **(self.hook.log_fields() if self.hook is not None else {}),
        }
        self.log.write(row)
        self.last_logged_step = self.step
        self._reset_accumulators()
        figures = {
            "R100": row["mean_reward_100"],
            "val": self.last_validation[0] if self.last_validation else None,
            "succ": row["success_rate_100"],
            "Lc": row["critic_loss"],
            "La": row["actor_loss"],
            "sps": row["steps_per_s"],
        }
        bar.set_postfix({k: f"{v:.4g}" for k, v in figures.items() if v is not None}, refresh=False)


def train(
    env: EnvSpec,
    config: TD3Config | None = None,
    run_dir: str | os.PathLike[str] = "runs/td3",
    resume: bool = False,
    *,
    train_config: TrainConfig | None = None,
    device: str = "cpu",
    env_kwargs: Mapping[str, Any] | None = None,
    eval_env: gym.Env | None = None,
    demos: ReplayBuffer | None = None,
    env_name: str | None = None,
    init_policy: Any = None,
    policy_metadata: Mapping[str, Any] | None = None,
    hook: TrainingHook | None = None,
    extra_config: Mapping[str, Any] | None = None,
) -> TrainResult:
    """Train TD3 on ``env`` and write the run to ``run_dir``.

    Args:
        env: a registered env id, a factory (called with ``env_kwargs``), an env, or a vector
            env (autoreset mode DISABLED or SAME_STEP).
        config: TD3 hyper-parameters (defaults: the reference ones).
        run_dir: where ``config.json``, ``progress.csv``, ``tb/``, ``checkpoint.pt``,
            ``policy.pt`` and ``policy_best.pt`` go.
        resume: continue from ``run_dir/checkpoint.pt``; the configs must match the saved
            ones except ``[train] total_steps`` / ``progress``.
        train_config: the schedule (:class:`TrainConfig`).
        device: ``"cpu"`` or ``"cuda"`` (or ``"cuda:N"``).
        eval_env: a single env for validation (default: one more env from the factory).
        demos: expert transitions (flat obs); turns on the demo-seeded buffer with
            ``config.demo_share`` and allows ``config.bc``.
        init_policy: a policy file (or loaded ``Policy``) whose actor, and observation
            normaliser, start the actor (ignored on resume); a mismatch with the env or the
            config raises ``PolicyFileError`` saying what differs.
        policy_metadata: extra metadata written into every policy file of the run (e.g. the
            observation preset an env-side loader checks).
        hook: a :class:`TrainingHook` (e.g. an opponent curriculum) that may change the envs
            after each validation; its state goes into the checkpoints.
        extra_config: further settings of the run (JSON-friendly), kept in ``config.json``
            and the checkpoint, and required to match on resume.

    Returns a :class:`TrainResult`.
    """
    trainer = _Trainer(
        env,
        config or TD3Config(),
        run_dir,
        train_config or TrainConfig(),
        resume,
        device,
        env_kwargs,
        eval_env,
        demos,
        env_name,
        init_policy,
        policy_metadata,
        hook,
        extra_config,
    )
    return trainer.run()
