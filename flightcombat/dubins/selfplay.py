"""Self-play TD3 for the 2D dogfight: two agents, one shared replay buffer (as the study did).

Composed from :mod:`flightcombat.td3`'s pieces: two :class:`~flightcombat.td3.TD3Agent`
(agent A flies ``uav_0``, agent B ``uav_1``) learn from one
:class:`~flightcombat.td3.ReplayBuffer` into which every step of every engagement puts both
sides' transitions, each seen from its own side (the game is symmetric, so a transition of
either side is a valid experience for both learners).

In a share ``scripted_share`` of the engagements ``uav_1`` is flown by the scripted
pure-pursuit pilot instead of agent B; its transitions go into the buffer too (TD3 learns
off-policy, so they are demonstrations of what that pilot does). Agent A is validated
against pure pursuit every ``validation_every_episodes`` engagements over a fixed set of
starts; the best such policy is ``policy_best.pt``.

Run-dir layout as the TD3 trainer's (``progress.csv`` readable by ``flightcombat plot``):
``config.json``, ``progress.csv``, ``tb/``, ``checkpoint.pt``, ``policy.pt`` (agent A, last),
``policy_best.pt`` (agent A at its best win rate against pure pursuit), ``policy_b.pt``.
The CSV's ``validation_success_rate`` is that win rate, ``validation_reward`` the mean return
of those engagements, ``success_rate_100`` agent A's win rate over its last 100 engagements
(whoever flew ``uav_1``).

Resume: checkpoints are taken between engagements (every game of the batch finished, or
with several games at once, at any step, the games in flight being restarted on resume).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import random
import time
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from gymnasium.utils import seeding

from flightcombat.dubins.dogfight import DogfightTask, DogfightWorld, batched_engagements
from flightcombat.dubins.opponents import PurePursuit

#: Episodes behind the "last 100" figures.
RECENT = 100
#: Seed stream of the validation engagements (training games use streams 0..num_games-1).
VALIDATION_STREAM = 1_000_000
#: Seed stream of the demonstration engagements.
DEMO_STREAM = 2_000_000
#: Seed stream of the DAgger engagements (round r, engagement i: index r * 100_000 + i).
DAGGER_STREAM = 3_000_000
ENV_ID = "flightcombat/DubinsDogfight-v0"


@dataclass(frozen=True)
class SelfPlayConfig:
    """The self-play schedule ([selfplay] table); every field is checked on construction."""

    #: Engagement steps to collect (each gives two transitions).
    total_steps: int = 300_000
    #: Engagements flown side by side (one batched world).
    num_games: int = 1
    #: Share of engagements in which the scripted pure-pursuit pilot flies uav_1.
    scripted_share: float = 0.5
    validation_every_episodes: int = 100
    validation_engagements: int = 50
    log_every_steps: int = 2000
    checkpoint_every_steps: int = 20_000
    seed: int = 0
    #: Torch intra-op threads (1: a second thread on two shared cores made updates slower).
    torch_threads: int = 1
    progress: bool = True
    #: Keep the replay buffer in the checkpoint (exact resume; large).
    save_buffer: bool = True
    #: Optional demonstrations: a scripted pilot (e.g. "precise_pursuit") flies this many
    #: engagements against pure pursuit before training; its side's transitions become the
    #: expert set of a DemoSeededReplayBuffer ([td3] demo_share of every batch, [td3] bc
    #: for a behaviour-cloning term), pure pursuit's side goes into the online buffer.
    demo_pilot: str = ""
    demo_engagements: int = 0
    #: Std of Gaussian noise added to the demo pilot's actions as flown (clipped to [-1, 1]),
    #: so that the demonstrations also show its recoveries from states a little off its own
    #: path (DART, Laskey et al. 2017); the stored action is the one flown.
    demo_noise: float = 0.0
    #: Behaviour-cloning updates (MSE to the demonstrated actions, batches of [td3]
    #: batch_size) of both actors before self-play starts; 0: none.
    bc_pretrain_updates: int = 0
    bc_pretrain_lr: float = 1e-3
    #: DAgger (Ross et al. 2011) after the first clone: this many rounds in which the clone
    #: (with Gaussian noise ``bc_dagger_noise``) flies ``bc_dagger_engagements`` against pure
    #: pursuit, the demo pilot labels every state it visited, and the clone is refitted
    #: (``bc_pretrain_updates`` more) on all labels so far. 0: none.
    bc_dagger_rounds: int = 0
    bc_dagger_engagements: int = 300
    bc_dagger_noise: float = 0.05

    def __post_init__(self) -> None:
        ints = {"total_steps": 1, "num_games": 1, "validation_every_episodes": 0,
                "validation_engagements": 1, "log_every_steps": 1, "checkpoint_every_steps": 1,
                "seed": 0, "torch_threads": 1, "demo_engagements": 0,
                "bc_pretrain_updates": 0, "bc_dagger_rounds": 0, "bc_dagger_engagements": 1}
        for name, lo in ints.items():
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < lo:
                raise ValueError(f"[selfplay] {name} must be an integer >= {lo}, got {v!r}")
        s = self.scripted_share
        if isinstance(s, bool) or not isinstance(s, int | float) or not (0.0 <= s <= 1.0):
            raise ValueError(f"[selfplay] scripted_share must be a number in [0, 1], got {s!r}")
        for name, lo, hi in (("demo_noise", 0.0, 1.0), ("bc_pretrain_lr", 0.0, 1.0),
                             ("bc_dagger_noise", 0.0, 1.0)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not (lo <= v <= hi):
                raise ValueError(f"[selfplay] {name} must be a number in [{lo}, {hi}], got {v!r}")
        if self.bc_dagger_rounds and not self.bc_pretrain_updates:
            raise ValueError("[selfplay] bc_dagger_rounds needs bc_pretrain_updates >= 1")
        if self.bc_pretrain_updates and not self.demo_pilot:
            raise ValueError("[selfplay] bc_pretrain_updates needs demonstrations: set"
                             " demo_pilot and demo_engagements")
        for name in ("progress", "save_buffer"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"[selfplay] {name} must be true or false")
        from flightcombat.dubins.opponents import SCRIPTED

        if self.demo_pilot not in ("", *SCRIPTED):
            raise ValueError(f"[selfplay] demo_pilot must be one of {list(SCRIPTED)} (or empty),"
                             f" got {self.demo_pilot!r}")
        if bool(self.demo_pilot) != (self.demo_engagements > 0):
            raise ValueError("[selfplay] demo_pilot and demo_engagements go together: name a"
                             " pilot and give demo_engagements >= 1, or neither")

    @classmethod
    def from_dict(cls, table: Mapping[str, Any] | None) -> SelfPlayConfig:
        table = dict(table or {})
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(table) - known)
        if unknown:
            raise ValueError(f"[selfplay] unknown key {unknown[0]!r}; known keys:"
                             f" {', '.join(sorted(known))}")
        return cls(**table)

    def to_dict(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


def episode_seed(seed: int, stream: int, index: int) -> int:
    return int(np.random.SeedSequence([seed, stream, index]).generate_state(1)[0])


def validation_seeds(seed: int, n: int) -> list[int]:
    return [episode_seed(seed, VALIDATION_STREAM, i) for i in range(n)]


class SelfPlayTrainer:
    """State of one self-play run; :func:`train_selfplay` is the entry point."""

    def __init__(self, task: DogfightTask, td3_config: Any, cfg: SelfPlayConfig,
                 run_dir: str | os.PathLike[str], resume: bool = False, device: str = "cpu",
                 env_kwargs: Mapping[str, Any] | None = None) -> None:
        from flightcombat.td3 import ReplayBuffer, TD3Agent
        from flightcombat.td3.buffers import BatchSampler
        from flightcombat.td3.checkpoint import CHECKPOINT_NAME, read_checkpoint
        from flightcombat.td3.run_log import RunLog

        self.task, self.td3, self.cfg = task, td3_config, cfg
        self.env_kwargs = dict(env_kwargs or {})
        self.run_dir = Path(run_dir)
        self.ckpt_path = self.run_dir / CHECKPOINT_NAME
        self.device = torch.device(device)
        checkpoint = None
        if resume:
            checkpoint = read_checkpoint(self.ckpt_path)
            self._check_same_config(checkpoint)
        elif self.ckpt_path.exists():
            raise ValueError(f"{self.run_dir} already holds a run ({CHECKPOINT_NAME}); resume it"
                             " or pick another run dir")
        self.run_dir.mkdir(parents=True, exist_ok=True)
        torch.set_num_threads(cfg.torch_threads)
        random.seed(cfg.seed)
        np.random.seed(cfg.seed % 2**32)
        torch.manual_seed(cfg.seed)
        self.obs_dim = task.n_obs
        low, high = -np.ones(2, np.float32), np.ones(2, np.float32)
        self.agents = [TD3Agent(self.obs_dim, 2, low, high, td3_config, self.device,
                                seed=cfg.seed + 17 * k) for k in range(2)]
        self.pursuit = PurePursuit(task)
        online = ReplayBuffer(td3_config.buffer_size, self.obs_dim, 2, self.device,
                              seed=cfg.seed + 1)
        if cfg.demo_pilot:
            from flightcombat.td3 import DemoSeededReplayBuffer

            demos = self._collect_demos(online)
            self.buffer: Any = DemoSeededReplayBuffer(online, demos, td3_config.demo_share)
        elif td3_config.bc != "none":
            raise ValueError(f"[td3] bc = {td3_config.bc!r} needs demonstrations: set [selfplay]"
                             " demo_pilot and demo_engagements")
        else:
            self.buffer = online
        self.sample_batch = BatchSampler(self.buffer, td3_config.batch_size)
        self.world = DogfightWorld(cfg.num_games, task)
        self.schedule_rng = np.random.default_rng(cfg.seed + 2)
        self.val_seeds = validation_seeds(cfg.seed, cfg.validation_engagements)
        # Counters (all in the checkpoint).
        self.step = 0
        self.episodes = 0
        self.game_episodes = [0] * cfg.num_games
        self.learning_step = 0
        self.update_credit = 0.0
        self.next_log = cfg.log_every_steps
        self.next_checkpoint = cfg.checkpoint_every_steps
        self.next_validation = cfg.validation_every_episodes
        self.best_win_rate = -math.inf
        self.best_return = -math.inf
        self.recent_returns: deque[float] = deque(maxlen=RECENT)
        self.recent_wins: deque[float] = deque(maxlen=RECENT)
        self.last_validation: tuple[float, float] | None = None
        self.elapsed_s = 0.0
        self._reset_acc()
        self.pretrain: dict[str, Any] = {}
        if checkpoint is not None:
            self._restore(checkpoint)
        else:
            self._write_config()
            if cfg.bc_pretrain_updates:
                self._pretrain_actors(demos)
        self.log = RunLog(self.run_dir, resume_step=self.step if checkpoint is not None else None)

    def _collect_demos(self, online: Any) -> Any:
        """Fly the demo pilot (uav_0) against pure pursuit; return its transitions."""
        from flightcombat.dubins.opponents import make_opponent
        from flightcombat.td3 import ReplayBuffer

        cfg = self.cfg
        n = cfg.demo_engagements
        pilot = make_opponent(cfg.demo_pilot, self.task, seed=cfg.seed + 3)
        noise_rng = np.random.default_rng(cfg.seed + 5)
        world = DogfightWorld(n, self.task)
        world.reset_games(np.arange(n), [seeding.np_random(episode_seed(cfg.seed, DEMO_STREAM,
                                                                         i))[0]
                                         for i in range(n)])
        live = np.ones(n, dtype=bool)
        outcome = np.zeros(n, dtype=int)
        rows: list[tuple[np.ndarray, ...]] = []
        labels: list[np.ndarray] = []
        self._demo_pilot = pilot
        while live.any():
            obs = world.observations()
            a = np.stack([pilot.act(obs[:, 0]), self.pursuit.act(obs[:, 1])], axis=1)
            labels.append(a[live, 0].copy())  # the pilot's own action (before any noise)
            if cfg.demo_noise > 0:
                a[:, 0] = np.clip(a[:, 0] + noise_rng.normal(0.0, cfg.demo_noise, (n, 2)),
                                  -1.0, 1.0)
            r = world.step(a)
            term = world.terminated()
            nxt = world.observations()
            idx = np.flatnonzero(live)
            rows.append((obs[idx, 0], a[idx, 0], r[idx, 0], nxt[idx, 0], term[idx]))
            online.add(obs[idx, 1], a[idx, 1], r[idx, 1], nxt[idx, 1], term[idx])
            done = live & (term | world.truncated())
            outcome[done] = world.outcome()[done]
            live &= ~done
        cols = [np.concatenate(c) for c in zip(*rows, strict=True)]
        #: (observations, the pilot's noiseless actions): what behaviour cloning fits.
        self._bc_set = (cols[0], np.concatenate(labels))
        #: +1 / -1 / 0 per demonstration engagement (the demo pilot's view).
        self.demo_outcomes = outcome
        return ReplayBuffer.from_arrays(*cols, device=self.device, seed=cfg.seed + 4)

    def _pretrain_actors(self, demos: Any) -> None:
        """Behaviour cloning of agent A's actor on the demo pilot's (noiseless) actions at the
        demonstrations' states (MSE), then the DAgger rounds; the clone is copied to B and to
        both target actors. Its figures go to ``pretrain.json`` in the run dir."""
        cfg, agent = self.cfg, self.agents[0]
        gen = torch.Generator(device=self.device).manual_seed(cfg.seed + 6)
        obs, labels = self._bc_set
        t0 = time.perf_counter()
        rounds = []
        for r in range(cfg.bc_dagger_rounds + 1):
            if r > 0:
                new_obs, new_labels = self._dagger_states(r)
                obs, labels = np.concatenate([obs, new_obs]), np.concatenate([labels, new_labels])
            mse = self._fit_actor(agent.actor, obs, labels, gen)
            res = batched_engagements(self.task, lambda o: agent.act(o, 0.0), self.pursuit,
                                      self.val_seeds)
            rounds.append({"round": r, "states": int(obs.shape[0]), "final_mse": mse,
                           "validation_win_rate": float(np.mean(res["outcome"] == 1)),
                           "validation_loss_rate": float(np.mean(res["outcome"] == -1))})
            print(f"behaviour cloning round {r}: {obs.shape[0]} labelled states, mse {mse:.4f},"
                  f" {rounds[-1]['validation_win_rate']:.0%} wins against pure pursuit",
                  flush=True)
        state = agent.actor.state_dict()
        for a in self.agents:
            a.actor.load_state_dict(state)
            a.actor_target.load_state_dict(state)
        self.pretrain = {
            "updates_per_round": cfg.bc_pretrain_updates, "rounds": rounds,
            "seconds": round(time.perf_counter() - t0, 1), "demo_rows": len(demos),
            "demo_pilot_win_rate": float(np.mean(self.demo_outcomes == 1)),
            "validation_win_rate": rounds[-1]["validation_win_rate"],
        }
        tmp = self.run_dir / ".pretrain.json.tmp"
        tmp.write_text(json.dumps(self.pretrain, indent=2) + "\n")
        os.replace(tmp, self.run_dir / "pretrain.json")

    def _fit_actor(self, actor: torch.nn.Module, obs: np.ndarray, labels: np.ndarray,
                   gen: torch.Generator) -> float:
        cfg = self.cfg
        x = torch.as_tensor(obs, dtype=torch.float32, device=self.device)
        y = torch.as_tensor(labels, dtype=torch.float32, device=self.device)
        opt = torch.optim.Adam(actor.parameters(), lr=cfg.bc_pretrain_lr)
        sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, cfg.bc_pretrain_updates)
        loss = torch.zeros(())
        for _ in range(cfg.bc_pretrain_updates):
            idx = torch.randint(0, x.shape[0], (self.td3.batch_size,), generator=gen,
                                device=self.device)
            loss = (actor(x[idx]) - y[idx]).square().mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
        return float(loss.detach())

    def _dagger_states(self, r: int) -> tuple[np.ndarray, np.ndarray]:
        """The clone (noisy) flies against pure pursuit; the demo pilot labels its states."""
        cfg, agent = self.cfg, self.agents[0]
        n = cfg.bc_dagger_engagements
        rng = np.random.default_rng([cfg.seed, 7, r])
        world = DogfightWorld(n, self.task)
        world.reset_games(np.arange(n), [seeding.np_random(
            episode_seed(cfg.seed, DAGGER_STREAM, r * 100_000 + i))[0] for i in range(n)])
        live = np.ones(n, dtype=bool)
        seen, labels = [], []
        while live.any():
            obs = world.observations()
            a = np.clip(agent.act(obs[:, 0], 0.0) + rng.normal(0.0, cfg.bc_dagger_noise, (n, 2)),
                        -1.0, 1.0)
            seen.append(obs[live, 0])
            labels.append(self._demo_pilot.act(obs[live, 0]))
            world.step(np.stack([a, self.pursuit.act(obs[:, 1])], axis=1))
            live &= ~(world.terminated() | world.truncated())
        return np.concatenate(seen), np.concatenate(labels)

    # ---------------------------------------------------------------- bookkeeping
    def _configs(self) -> dict[str, Any]:
        return {"trainer": "dubins_selfplay", "env": ENV_ID, "env_kwargs": self.env_kwargs,
                "td3": self.td3.to_dict(), "selfplay": self.cfg.to_dict()}

    def _write_config(self) -> None:
        tmp = self.run_dir / ".config.json.tmp"
        tmp.write_text(json.dumps(self._configs(), indent=2) + "\n")
        os.replace(tmp, self.run_dir / "config.json")

    def _check_same_config(self, ck: Mapping[str, Any]) -> None:
        from flightcombat.td3.checkpoint import CheckpointError

        saved, mine = ck.get("config", {}), self._configs()
        diffs = []
        for section in ("env_kwargs", "td3", "selfplay"):
            a, b = dict(saved.get(section, {})), dict(mine.get(section, {}))
            for key in sorted(set(a) | set(b)):
                if section == "selfplay" and key in ("total_steps", "progress"):
                    continue
                if a.get(key) != b.get(key):
                    diffs.append(f"[{section}] {key}: checkpoint {a.get(key)!r},"
                                 f" now {b.get(key)!r}")
        if diffs:
            raise CheckpointError(f"{self.ckpt_path}: the config differs from the run's: "
                                  + "; ".join(diffs))

    def _reset_acc(self) -> None:
        self.acc = {"critic_loss": 0.0, "q": 0.0, "actor_loss": 0.0}
        self.acc_n = {"critic": 0, "actor": 0}
        self.interval = (time.perf_counter(), self.step)

    def _state(self) -> dict[str, Any]:
        np_state = np.random.get_state(legacy=False)
        np_state["state"] = {k: (v.tolist() if isinstance(v, np.ndarray) else v)
                             for k, v in np_state["state"].items()}
        return {
            "config": self._configs(),
            "agents": [a.state_dict() for a in self.agents],
            "buffer": self.buffer.state_dict() if self.cfg.save_buffer else None,
            "counters": {"step": self.step, "episodes": self.episodes,
                         "game_episodes": list(self.game_episodes),
                         "learning_step": self.learning_step, "next_log": self.next_log,
                         "update_credit": self.update_credit,
                         "next_checkpoint": self.next_checkpoint,
                         "next_validation": self.next_validation,
                         "best_win_rate": self.best_win_rate, "best_return": self.best_return,
                         "elapsed_s": self.elapsed_s + time.perf_counter() - self._t0},
            "recent": {"returns": list(self.recent_returns), "wins": list(self.recent_wins)},
            "rng": {"python": random.getstate(), "numpy": np_state,
                    "torch": torch.get_rng_state(),
                    "schedule": self.schedule_rng.bit_generator.state},
        }

    def save(self) -> None:
        from flightcombat.td3.checkpoint import save_checkpoint

        save_checkpoint(self.ckpt_path, self._state())

    def _restore(self, ck: Mapping[str, Any]) -> None:
        from flightcombat.td3.checkpoint import CheckpointError, restore

        try:
            for k, agent in enumerate(self.agents):
                restore(self.ckpt_path, f"agent {k}", agent, ck["agents"][k])
            if ck.get("buffer") is not None:
                restore(self.ckpt_path, "replay buffer", self.buffer, ck["buffer"])
            c = ck["counters"]
            if len(c["game_episodes"]) != self.cfg.num_games:
                raise CheckpointError(f"{self.ckpt_path}: checkpoint has"
                                      f" {len(c['game_episodes'])} games, this run"
                                      f" {self.cfg.num_games}")
            self.step, self.episodes = int(c["step"]), int(c["episodes"])
            self.game_episodes = [int(e) for e in c["game_episodes"]]
            self.learning_step = int(c["learning_step"])
            self.update_credit = float(c["update_credit"])
            self.next_log, self.next_checkpoint = int(c["next_log"]), int(c["next_checkpoint"])
            self.next_validation = int(c["next_validation"])
            self.best_win_rate, self.best_return = (float(c["best_win_rate"]),
                                                    float(c["best_return"]))
            self.elapsed_s = float(c["elapsed_s"])
            self.recent_returns.extend(ck["recent"]["returns"])
            self.recent_wins.extend(ck["recent"]["wins"])
            rng = ck["rng"]
            random.setstate(rng["python"])
            np_state = dict(rng["numpy"])
            np_state["state"] = {k: (np.asarray(v, dtype=np.uint32) if isinstance(v, list) else v)
                                 for k, v in np_state["state"].items()}
            np.random.set_state(np_state)
            torch.set_rng_state(rng["torch"])
            self.schedule_rng.bit_generator.state = rng["schedule"]
        except CheckpointError:
            raise
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            raise CheckpointError(f"{self.ckpt_path}: checkpoint is incomplete or malformed"
                                  f" ({type(exc).__name__}: {exc})") from exc

    def _save_policy(self, path: Path, k: int = 0) -> Path:
        from flightcombat.td3 import save_policy

        agent = self.agents[k]
        meta = {"env": ENV_ID, "env_kwargs": self.env_kwargs, "side": f"uav_{k}",
                "trainer": "dubins_selfplay", "step": self.step, "td3": self.td3.to_dict()}
        stats = agent.normaliser.stats() if agent.normaliser is not None else None
        return save_policy(path, agent.actor, stats, meta)

    # ---------------------------------------------------------------------- loop
    def _start_games(self, games: np.ndarray) -> None:
        rngs = [seeding.np_random(episode_seed(self.cfg.seed, int(g),
                                               self.game_episodes[int(g)]))[0] for g in games]
        self.world.reset_games(games, rngs)
        self.scripted[games] = self.schedule_rng.random(games.size) < self.cfg.scripted_share
        self.ep_return[games] = 0.0

    def _warm(self) -> bool:
        done = self.episodes if self.td3.warmup_unit == "episodes" else self.step
        return done < self.td3.warmup

    def _actions(self, obs: np.ndarray, warm: bool) -> np.ndarray:
        g = self.cfg.num_games
        noise = self.td3.exploration_std(self.learning_step)
        out = np.empty((g, 2, 2), dtype=np.float32)
        for side in (0, 1):
            if warm:
                out[:, side] = self.agents[side].random_action(g)
            else:
                out[:, side] = self.agents[side].act(obs[:, side], noise)
        if self.scripted.any():
            rows = np.flatnonzero(self.scripted)
            out[rows, 1] = self.pursuit.act(obs[rows, 1])
        return out

    def validate(self) -> tuple[float, float]:
        """Agent A (noiseless) against pure pursuit over the fixed validation starts."""
        agent = self.agents[0]
        res = batched_engagements(self.task, lambda o: agent.act(o, 0.0), self.pursuit,
                                  self.val_seeds)
        win = float(np.mean(res["outcome"] == 1))
        ret = float(np.mean(res["return"]))
        self.last_validation = (ret, win)
        if (win, ret) > (self.best_win_rate, self.best_return):
            self.best_win_rate, self.best_return = win, ret
            self._save_policy(self.run_dir / "policy_best.pt", 0)
        return ret, win

    def run(self) -> dict[str, Any]:
        from tqdm.auto import tqdm

        cfg, td3 = self.cfg, self.td3
        g = cfg.num_games
        self._t0 = time.perf_counter()
        self.interval = (self._t0, self.step)
        self.scripted = np.zeros(g, dtype=bool)
        self.ep_return = np.zeros(g)
        self._start_games(np.arange(g))
        bar = tqdm(total=cfg.total_steps, initial=self.step, disable=not cfg.progress,
                   unit="step", dynamic_ncols=True, desc="selfplay")
        checkpoint_due = False
        try:
            while self.step < cfg.total_steps:
                obs = self.world.observations()
                warm = self._warm()
                actions = self._actions(obs, warm)
                rewards = self.world.step(actions)
                term = self.world.terminated()
                done = term | self.world.truncated()
                nxt = self.world.observations()
                for side in (0, 1):  # both sides' experience, one buffer
                    self.buffer.add(obs[:, side], actions[:, side], rewards[:, side],
                                    nxt[:, side], term)
                self.ep_return += rewards[:, 0]
                self.step += g
                if not warm:
                    self.learning_step += g
                for i in np.flatnonzero(done):
                    self.episodes += 1
                    self.game_episodes[i] += 1
                    self.recent_returns.append(float(self.ep_return[i]))
                    self.recent_wins.append(float(self.world.outcome()[i] == 1))
                if done.any():
                    self._start_games(np.flatnonzero(done))
                if not warm and len(self.buffer) >= td3.batch_size:
                    # updates_per_step per agent and engagement step (fractions accumulate)
                    self.update_credit += td3.updates_per_step * g
                    while self.update_credit >= 1.0:
                        self.update_credit -= 1.0
                        for agent in self.agents:
                            self._accumulate(agent.update(self.sample_batch()))
                bar.update(g)
                validated = False
                if cfg.validation_every_episodes and self.episodes >= self.next_validation:
                    while self.next_validation <= self.episodes:
                        self.next_validation += cfg.validation_every_episodes
                    self.validate()
                    validated = True
                if self.step >= self.next_log or validated:
                    while self.next_log <= self.step:
                        self.next_log += cfg.log_every_steps
                    self._log_row(bar, validated)
                if self.step >= self.next_checkpoint:
                    checkpoint_due = True
                if checkpoint_due and (g > 1 or done.all()):
                    while self.next_checkpoint <= self.step:
                        self.next_checkpoint += cfg.checkpoint_every_steps
                    self.save()
                    checkpoint_due = False
        finally:
            bar.close()
        if self.last_validation is None:
            self.validate()
        self._log_row(bar, True)
        self.save()
        self.log.close()
        self._save_policy(self.run_dir / "policy_b.pt", 1)
        policy = self._save_policy(self.run_dir / "policy.pt", 0)
        return {"steps": self.step, "episodes": self.episodes,
                "updates": sum(a.n_updates for a in self.agents),
                "validation_return": self.last_validation[0] if self.last_validation else None,
                "validation_win_rate": self.last_validation[1] if self.last_validation else None,
                "best_win_rate": self.best_win_rate, "policy": policy}

    def _accumulate(self, m: Mapping[str, torch.Tensor]) -> None:
        self.acc["critic_loss"] += float(m["critic_loss"])
        self.acc["q"] += float(m["q"])
        self.acc_n["critic"] += 1
        if "actor_loss" in m:
            self.acc["actor_loss"] += float(m["actor_loss"])
            self.acc_n["actor"] += 1

    def _log_row(self, bar: Any, validated: bool) -> None:
        now = time.perf_counter()
        t0, s0 = self.interval
        nc, na = self.acc_n["critic"], self.acc_n["actor"]
        row = {
            "step": self.step, "episodes": self.episodes,
            "updates": sum(a.n_updates for a in self.agents),
            "time_s": round(self.elapsed_s + now - self._t0, 3),
            "steps_per_s": round((self.step - s0) / max(now - t0, 1e-9), 2),
            "critic_loss": self.acc["critic_loss"] / nc if nc else None,
            "q": self.acc["q"] / nc if nc else None,
            "actor_loss": self.acc["actor_loss"] / na if na else None,
            "mean_reward_100": float(np.mean(self.recent_returns)) if self.recent_returns
            else None,
            "success_rate_100": float(np.mean(self.recent_wins)) if self.recent_wins else None,
            "validation_reward": self.last_validation[0] if validated and self.last_validation
            else None,
            "validation_success_rate": self.last_validation[1]
            if validated and self.last_validation else None,
            "exploration_noise": self.td3.exploration_std(self.learning_step),
        }
        self.log.write(row)
        self._reset_acc()
        shown = {"R100": row["mean_reward_100"], "win": row["success_rate_100"],
                 "val_win": self.last_validation[1] if self.last_validation else None}
        bar.set_postfix({k: f"{v:.3g}" for k, v in shown.items() if v is not None},
                        refresh=False)


def train_selfplay(task_kwargs: Mapping[str, Any], td3_config: Any, cfg: SelfPlayConfig,
                   run_dir: str | os.PathLike[str], resume: bool = False,
                   device: str = "cpu") -> dict[str, Any]:
    """Train two TD3 agents by self-play on the 2D dogfight; returns the run's summary."""
    from flightcombat.dubins.dogfight import _make_task

    task = _make_task(**dict(task_kwargs))
    return SelfPlayTrainer(task, td3_config, cfg, run_dir, resume, device,
                           env_kwargs=task_kwargs).run()


def run_from_config(doc: Mapping[str, Any], args: Any, source: Path, run_dir: Path,
                    resume: bool) -> int:
    """The ``trainer = "dubins_selfplay"`` branch of ``flightcombat train``.

    Top-level keys: ``env_kwargs`` (the dogfight's arguments), ``td3`` (TD3Config, shared by
    both agents), ``selfplay`` (:class:`SelfPlayConfig`).
    """
    from flightcombat.td3 import TD3Config

    def table(key: str) -> dict[str, Any]:
        value = doc.get(key, {})
        if not isinstance(value, dict):
            raise ValueError(f"{source}: {key} must be a table ([{key}])")
        return dict(value)

    td3_cfg = TD3Config.from_dict(table("td3"))
    if td3_cfg.her:
        raise ValueError(f"{source}: [td3] her = true does not apply to the dogfight (no goals)")
    sp = table("selfplay")
    if getattr(args, "seed", None) is not None:
        sp["seed"] = args.seed
    if getattr(args, "no_progress", False):
        sp["progress"] = False
    cfg = SelfPlayConfig.from_dict(sp)
    env_kwargs = table("env_kwargs")
    out = train_selfplay(env_kwargs, td3_cfg, cfg, run_dir, resume,
                         getattr(args, "device", "cpu"))
    print(f"{ENV_ID} self-play: {out['steps']} steps, {out['episodes']} engagements,"
          f" {out['updates']} updates; win rate against pure pursuit"
          f" {out['validation_win_rate']:.0%} (best {out['best_win_rate']:.0%});"
          f" policy {out['policy']}")
    return 0
