"""An opponent curriculum for the F-16 dogfight, plugged into the TD3 trainer as a hook.

The learner meets the opponents of ``stages`` in turn (e.g. ``straight``, ``level_turn``,
``autopilot``, ``policy:models/bc_opponent.pt``). After every validation round, whose
engagements are flown against the current stage's opponent, the curriculum advances when
the validation win rate reaches ``advance_win_rate``. Once the last stage is beaten, saved
copies of the learner itself (``policy:`` files under ``RUN_DIR/snapshots/``) join the
training opponents: a share ``snapshot_share`` of the training episodes is flown against a
past self drawn uniformly from the latest ``max_snapshots``, the rest against the last stage,
and a new snapshot is taken every ``snapshot_every_validations`` rounds. Validation stays
against the last stage, so the headline figure keeps meaning the same thing. With
``review_share`` above 0, that share of the training episodes from stage 2 on is flown
against the stages already beaten (drawn uniformly), so a learner moved on from an opponent
it is also evaluated against does not forget how it beat it.

Why a hook: :mod:`flightcombat.td3` knows Gymnasium spaces, not aircraft. The trainer calls
:class:`OpponentCurriculum` through the generic ``TrainingHook`` protocol, and the opponent
is switched by :class:`OpponentPool`, a wrapper around each env that picks the episode's
opponent at reset from the reset seed (so a resumed run draws the same opponents).
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from flightcombat.config import ConfigError, check_range, from_dict
from flightcombat.envs import POLICY_PREFIX, make_opponent
from flightcombat.jsbsim_env.engagement import DogfightConfig

#: Spawn key mixed into the reset seed to draw an episode's opponent (never aliases the env's).
_POOL_SEED_KEY = 0x6F70
#: Where the learner's past selves are saved, inside the run dir.
SNAPSHOT_DIR = "snapshots"


@dataclass(frozen=True)
class CurriculumConfig:
    """``[curriculum]``: the opponents in order and when to move on.

    Args:
        stages: opponent names (``flightcombat.envs.OPPONENTS``) or ``policy:PATH``.
        advance_win_rate: validation win rate that beats a stage.
        max_snapshots: past selves kept in the pool once the last stage is beaten (0: none).
        snapshot_every_validations: validation rounds between two snapshots.
        snapshot_share: share of training episodes flown against a past self.
        review_share: share of training episodes flown against the stages already beaten.
    """

    stages: tuple[str, ...] = ("policy:models/bc_opponent.pt",)
    advance_win_rate: float = 0.6
    max_snapshots: int = 5
    snapshot_every_validations: int = 2
    snapshot_share: float = 0.3
    review_share: float = 0.0

    def __post_init__(self) -> None:
        if not self.stages:
            raise ConfigError("curriculum.stages must name at least one opponent")
        check_range("curriculum.advance_win_rate", self.advance_win_rate, 0.0, 1.0, low_open=True)
        check_range("curriculum.max_snapshots", self.max_snapshots, 0, 1000)
        check_range("curriculum.snapshot_every_validations", self.snapshot_every_validations, 1)
        check_range("curriculum.snapshot_share", self.snapshot_share, 0.0, 1.0)
        check_range("curriculum.review_share", self.review_share, 0.0, 1.0)
        if self.snapshot_share + self.review_share >= 1.0:
            raise ConfigError(
                f"curriculum: snapshot_share ({self.snapshot_share}) + review_share"
                f" ({self.review_share}) must leave a share for the current stage (< 1)")

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> CurriculumConfig:
        return from_dict(cls, dict(data), "curriculum")

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["stages"] = list(self.stages)
        return d


def check_opponents(names: Sequence[str], config: DogfightConfig, where: str) -> None:
    """Build each named opponent once, so a typo or a wrong policy file fails before training."""
    for name in names:
        try:
            make_opponent(name, config)
        except (ValueError, TypeError, FileNotFoundError) as exc:
            raise ConfigError(f"{where}: opponent {name!r}: {exc}") from exc


class OpponentPool(gym.Wrapper):
    """Flies each episode against an opponent drawn from a weighted pool of names.

    The draw uses the reset seed (episode seeds are fixed per episode index), so the same
    episode meets the same opponent in a resumed run. Opponents are built once per name and
    reused (``reset(seed)`` restarts them). Also sets ``info["is_success"]``: 1.0 when the
    learner won, which is what the trainer's validation averages into a win rate.
    """

    def __init__(self, env: gym.Env, names: Sequence[str] = (), weights: Sequence[float] = ()):
        super().__init__(env)
        self._cache: dict[str, Any] = {}
        self.names: list[str] = []
        self.weights = np.ones(0)
        self.current: str | None = None
        if names:
            self.set_opponents(list(names), list(weights) or [1.0] * len(names))

    def set_opponents(self, names: list[str], weights: list[float]) -> None:
        if not names or len(names) != len(weights):
            raise ValueError(
                f"OpponentPool: need names and as many weights, got {names}, {weights}"
            )
        w = np.asarray(weights, dtype=np.float64)
        if (w < 0).any() or w.sum() <= 0:
            raise ValueError(f"OpponentPool: weights must be >= 0 and not all 0, got {weights}")
        self.names, self.weights = list(names), w / w.sum()

    def _opponent(self, name: str) -> Any:
        if name not in self._cache:
            self._cache[name] = make_opponent(name, self.env.unwrapped.config)
        return self._cache[name]

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if self.names:
            if len(self.names) == 1:
                name = self.names[0]
            else:
                rng = np.random.default_rng(None if seed is None else [seed, _POOL_SEED_KEY])
                name = self.names[int(rng.choice(len(self.names), p=self.weights))]
            self.env.unwrapped.opponent = self._opponent(name)
            self.current = name
        obs, info = self.env.reset(seed=seed, options=options)
        info["opponent"] = self.current
        info["is_success"] = 0.0
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        info["is_success"] = float(info.get("winner") == "agent")
        return obs, reward, terminated, truncated, info


class OpponentCurriculum:
    """The ``TrainingHook`` that moves the learner through the stages (module doc).

    Args:
        config: the ``[curriculum]`` table.
        env_config: the env's config (policy opponents are checked against its preset).
        run_dir: where snapshots are written (``RUN_DIR/snapshots/``).
        log: where stage changes are announced (default: stderr).
    """

    def __init__(
        self,
        config: CurriculumConfig,
        env_config: DogfightConfig,
        run_dir: str | Path,
        log: Callable[[str], None] | None = None,
    ) -> None:
        check_opponents(config.stages, env_config, "curriculum.stages")
        self.config = config
        self.env_config = env_config
        self.run_dir = Path(run_dir)
        self.stage = 0
        #: True once the last stage is beaten (past selves then join the pool).
        self.graduated = False
        #: Snapshot files, relative to the run dir, oldest first (only the latest kept in use).
        self.snapshots: list[str] = []
        self.rounds_since_snapshot = 0
        #: (step, stage, win rate) of every validation round.
        self.history: list[list[float]] = []
        self._log = log or (lambda msg: print(msg, file=sys.stderr))
        self._envs: gym.vector.VectorEnv | None = None
        self._eval_env: gym.Env | None = None

    # --- what the envs fly against
    @property
    def stage_opponent(self) -> str:
        return self.config.stages[self.stage]

    def active_snapshots(self) -> list[str]:
        if self.config.max_snapshots == 0:
            return []
        latest = self.snapshots[-self.config.max_snapshots :]
        return [POLICY_PREFIX + str(self.run_dir / p) for p in latest]

    def training_pool(self) -> tuple[list[str], list[float]]:
        """(names, weights) of the training opponents now."""
        past = self.active_snapshots() if self.graduated else []
        share = self.config.snapshot_share if past else 0.0
        beaten = list(self.config.stages[: self.stage])
        review = self.config.review_share if beaten else 0.0
        if share == 1.0:
            return past, [1.0] * len(past)
        names, weights = [self.stage_opponent], [1.0 - share - review]
        if review > 0.0:
            names += beaten
            weights += [review / len(beaten)] * len(beaten)
        if share > 0.0:
            names += past
            weights += [share / len(past)] * len(past)
        return names, weights

    def _apply(self) -> None:
        names, weights = self.training_pool()
        if self._envs is not None:
            self._envs.call("set_opponents", names, weights)
        if self._eval_env is not None:
            self._eval_env.get_wrapper_attr("set_opponents")([self.stage_opponent], [1.0])

    # --- TrainingHook
    def attach(self, envs: gym.vector.VectorEnv, eval_env: gym.Env | None) -> None:
        self._envs, self._eval_env = envs, eval_env
        self._apply()

    def after_validation(
        self,
        mean_return: float,
        success_rate: float | None,
        save_policy: Callable[[Path], Path],
        step: int,
    ) -> bool:
        if success_rate is None:
            raise ValueError(
                "the curriculum needs a validation win rate (info['is_success']); wrap the"
                " envs in OpponentPool"
            )
        self.history.append([int(step), int(self.stage), float(success_rate)])
        cfg = self.config
        last = len(cfg.stages) - 1
        if not self.graduated and success_rate >= cfg.advance_win_rate:
            if self.stage < last:
                self.stage += 1
                self._log(
                    f"curriculum: won {success_rate:.0%} of validation vs"
                    f" {cfg.stages[self.stage - 1]} at step {step}; next stage"
                    f" {self.stage}: {self.stage_opponent}"
                )
            else:
                self.graduated = True
                self._log(
                    f"curriculum: won {success_rate:.0%} of validation vs the last stage"
                    f" ({self.stage_opponent}) at step {step}"
                    + ("; past selves join the opponents" if cfg.max_snapshots else "")
                )
                if cfg.max_snapshots:
                    self._snapshot(save_policy, step)
            self._apply()
            return True
        if self.graduated and cfg.max_snapshots:
            self.rounds_since_snapshot += 1
            if self.rounds_since_snapshot >= cfg.snapshot_every_validations:
                self._snapshot(save_policy, step)
                self._apply()
                return True
        return False

    def _snapshot(self, save_policy: Callable[[Path], Path], step: int) -> None:
        rel = Path(SNAPSHOT_DIR) / f"policy_step{step:09d}.pt"
        save_policy(self.run_dir / rel)
        if str(rel) not in self.snapshots:
            self.snapshots.append(str(rel))
        self.rounds_since_snapshot = 0

    def validation_id(self) -> str:
        return self.stage_opponent

    def log_fields(self) -> dict[str, float]:
        # Stage len(stages) means "graduated": the last stage plus past selves.
        return {
            "curriculum_stage": float(len(self.config.stages) if self.graduated else self.stage),
            "opponent_pool_size": float(len(self.training_pool()[0])),
        }

    def state_dict(self) -> dict[str, Any]:
        return {
            "stages": list(self.config.stages),
            "stage": self.stage,
            "graduated": self.graduated,
            "snapshots": list(self.snapshots),
            "rounds_since_snapshot": self.rounds_since_snapshot,
            "history": [list(h) for h in self.history],
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        if list(state["stages"]) != list(self.config.stages):
            raise ValueError(
                f"the checkpoint's curriculum stages {list(state['stages'])} differ from the"
                f" config's {list(self.config.stages)}"
            )
        missing = [p for p in state["snapshots"] if not (self.run_dir / p).is_file()]
        if missing:
            raise ValueError(f"snapshot policy file(s) missing from {self.run_dir}: {missing}")
        self.stage = int(state["stage"])
        self.graduated = bool(state["graduated"])
        self.snapshots = [str(p) for p in state["snapshots"]]
        self.rounds_since_snapshot = int(state["rounds_since_snapshot"])
        self.history = [list(h) for h in state["history"]]
