"""``trainer = "f16_td3"``: TD3 in ``flightcombat/F16Dogfight-v0`` with an opponent curriculum.

The room above the env, the clone and the learner: it builds the envs (each wrapped in
:class:`~flightcombat.curriculum.OpponentPool`), checks a policy that initialises the actor
and demonstrations that seed the replay against the env's observation preset, and hands
everything to the generic :func:`flightcombat.td3.train` with the curriculum as its hook.

Config (see ``configs/f16_vs_bc.toml``)::

    trainer = "f16_td3"
    [env]          # flightcombat.jsbsim_env.engagement.DogfightConfig (observation preset, ...)
    [init]         # policy = "models/bc_opponent.pt": the actor starts as this policy (a
                   # [tactics] run: a tactics policy with the run's knobs, any base)
    [demos]        # path = "demos.npz" (flightcombat demos): expert transitions in every batch
    [curriculum]   # flightcombat.curriculum.CurriculumConfig (stages, advance_win_rate, ...)
    [protection]   # optional: the learner flies behind envelope protection (g limiter,
                   # ground collision avoidance), flightcombat.autopilot.envelope
    [residual]     # optional: the learner flies corrections on a scripted pilot's sticks
                   # (base = "ace", scale = 0.5), flightcombat.residual
    [tactics]      # optional, instead: the learner sets a pursuit pilot's tactic offsets
                   # (base = "ace", hold_steps = 10), flightcombat.residual
    [td3]          # flightcombat.td3.TD3Config (bc, bc_weight, bc_anneal_updates, ...)
    [train]        # flightcombat.td3.TrainConfig

The observation preset is whatever ``[env] observation`` says; the init policy and the
demonstrations must have been made with the same preset and fields, or training refuses to
start with a one-line error naming the file.

With a ``[protection]`` table (its keys: :class:`EnvelopeProtectionConfig`; an empty table
takes the defaults) every action the learner proposes goes through
:class:`~flightcombat.autopilot.envelope.EnvelopeProtection` before the env flies it, in
training and validation alike. The replay keeps the *proposed* action: the protection is a
deterministic part of the aircraft the learner flies, as the F-16's flight-control system is
to its pilot. The policy file carries the settings in its metadata, so ``policy:`` loaders
and ``flightcombat eval`` fly it behind the same protection.

With a ``[residual]`` table (:class:`~flightcombat.residual.ResidualConfig`) the learner's
action is a correction ``u`` in [-1, 1]^5 to what the base pilot flies, ``flown = clip(base +
scale * u)``, and its observation ends with the base's action (see :mod:`flightcombat.residual`);
the protection, if any, filters the sum. The replay keeps ``u``. Demonstrations cannot seed such
a run (their actions are whole sticks, not corrections), and an actor started from nothing
starts with a zero output layer (``[td3] actor_init = "zero_output"`` is implied), so that the
run begins by flying the base pilot exactly. A ``[tactics]`` table
(:class:`~flightcombat.residual.TacticsConfig`) is the same with the learner's action four
tactic offsets held for ``hold_steps`` env steps (one learner step, rewards summed), and its
observation ending with the base's pursuit mode.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from flightcombat.autopilot.envelope import (
    METADATA_KEY,
    EnvelopeProtection,
    EnvelopeProtectionConfig,
)
from flightcombat.config import ConfigError, check_top_level_keys, config_table, from_dict
from flightcombat.curriculum import CurriculumConfig, OpponentCurriculum, OpponentPool
from flightcombat.jsbsim_env.engagement import DogfightConfig
from flightcombat.jsbsim_env.observations import get_preset
from flightcombat.residual import ResidualConfig, TacticsConfig, make_layer

ENV_ID = "flightcombat/F16Dogfight-v0"
#: Top-level keys of an ``f16_td3`` config besides ``trainer``.
TOP_LEVEL_KEYS = frozenset(
    {"env", "init", "demos", "curriculum", "protection", "residual", "tactics", "td3",
     "train"}
)


@dataclass(frozen=True)
class InitConfig:
    """``[init]``: where the actor starts. ``policy``: a policy file ("" = random init)."""

    policy: str = ""

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> InitConfig:
        return from_dict(cls, dict(data), "init")


@dataclass(frozen=True)
class DemosConfig:
    """``[demos]``: expert transitions mixed into every batch. ``path``: a demos ``.npz``.

    The buffer gets the *executed* actions (what the env flew, noise included), because the
    recorded rewards and next observations follow from those; a BC term then pulls the actor
    towards what the expert flew in those states.
    """

    path: str = ""

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> DemosConfig:
        return from_dict(cls, dict(data), "demos")


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    return value


def env_config_dict(config: DogfightConfig) -> dict[str, Any]:
    return _jsonable(dataclasses.asdict(config))


def policy_metadata(config: DogfightConfig,
                    protection: EnvelopeProtectionConfig | None = None,
                    residual: ResidualConfig | TacticsConfig | None = None) -> dict[str, Any]:
    """What every policy file of an F-16 run carries, so ``policy:`` loaders accept it."""
    from flightcombat.jsbsim_env.observations import observation_metadata

    meta = {
        **observation_metadata(config.observation),
        "kind": "td3",
        "env_config": env_config_dict(config),
    }
    if protection is not None:
        meta[METADATA_KEY] = protection.to_dict()
    if residual is not None:
        meta[residual.key] = residual.to_dict()
    return meta


def load_init_policy(
    path: str | Path, config: DogfightConfig, layer: ResidualConfig | TacticsConfig | None = None
) -> Any:
    """The policy that starts the actor, checked against the env's observation preset and
    the run's layer.

    A ``[tactics]`` run starts only from a tactics policy whose knobs (hold and scales) are
    the run's: an offset means what its scale makes of it. Its ``base`` may differ, which is
    how a policy learned on one pursuit pilot goes on learning on another. A stick policy
    cannot start a tactics run, nor a tactics policy a stick run. Shapes, hidden sizes and
    normalisation are checked by the trainer against ``[td3]``.
    """
    from flightcombat.jsbsim_env.observations import check_observation_metadata
    from flightcombat.residual import TACTICS_KEY
    from flightcombat.td3 import PolicyFileError, load_policy

    policy = load_policy(path)
    where = f"[init] policy {path}"
    try:
        check_observation_metadata(policy.metadata, config.observation, where)
    except ValueError as exc:
        raise PolicyFileError(str(exc)) from exc
    theirs = policy.metadata.get(TACTICS_KEY)
    if isinstance(layer, TacticsConfig):
        if not isinstance(theirs, Mapping):
            raise PolicyFileError(
                f"{where} flies sticks, a [tactics] learner chooses tactic offsets: start from"
                " a tactics policy (metadata 'tactics') or drop [init]")
        mine = {k: v for k, v in layer.to_dict().items() if k != "base"}
        differ = sorted(k for k in mine if theirs.get(k) != mine[k])
        if differ:
            raise PolicyFileError(
                f"{where} was trained with other tactics knobs: "
                + ", ".join(f"{k} {theirs.get(k)!r} (this run's {mine[k]!r})" for k in differ)
                + "; set [tactics] to the policy's, or start from nothing")
    elif theirs is not None:
        raise PolicyFileError(
            f"{where} chooses tactic offsets, this run's learner flies sticks: add its"
            " [tactics] table or start from another policy")
    return policy


def load_demo_buffer(path: str | Path, config: DogfightConfig, observation_fields: Any) -> Any:
    """A replay buffer of the demonstrations' transitions, checked against the env."""
    from flightcombat.bc.dataset import DatasetError, load_demos
    from flightcombat.td3 import ReplayBuffer

    ds = load_demos(
        path, observation_preset=config.observation, observation_fields=list(observation_fields)
    )
    env_cfg = ds.metadata.get("env_config") or {}
    # Rewards are replayed as recorded: a different reward or decision rate would teach the
    # critic values of another task.
    mine = env_config_dict(config)
    for key in ("reward", "decision_rate_hz"):
        if key in env_cfg and env_cfg[key] != mine[key]:
            raise DatasetError(
                f"{path}: recorded with env {key} {env_cfg[key]!r}, this run's is {mine[key]!r};"
                " re-record the demonstrations with this env config"
            )
    return ReplayBuffer.from_arrays(
        ds.observations,
        ds.executed_actions,
        ds.rewards,
        ds.next_observations,
        ds.terminated.astype(np.float32),
        seed=0,
    )


class ProtectedActions(gym.Wrapper):
    """The learner's actions through :class:`EnvelopeProtection` (the blue seat's view).

    ``info["protection"]`` names the protection that changed the step's action (or None).
    """

    def __init__(self, env: gym.Env, protection: EnvelopeProtectionConfig) -> None:
        super().__init__(env)
        dt_s = 1.0 / env.unwrapped.config.decision_rate_hz
        self.envelope = EnvelopeProtection(protection, dt_s=dt_s)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self.envelope.reset(seed)
        return obs, info

    def step(self, action):
        from flightcombat.jsbsim_env.actions import validate_action

        proposed = np.asarray(validate_action(action, "learner action"))
        flown = self.envelope.filter(self.env.unwrapped.engagement.views[0], proposed)
        obs, reward, terminated, truncated, info = self.env.step(flown)
        info["protection"] = self.envelope.last_engaged
        return obs, reward, terminated, truncated, info


class ResidualActions(gym.Wrapper):
    """The learner's action through a layer on a scripted pilot (:mod:`flightcombat.residual`):
    a correction to its sticks (``[residual]``) or its tactics (``[tactics]``).

    Action space ``[-1, 1]^layer.action_dim``; observation space the env's with the layer's
    ``extra_fields`` appended. A tactics decision is held for ``hold_steps`` env steps (their
    rewards summed: one learner step); ``info["base_action"]`` is what the base flew last.
    """

    def __init__(self, env: gym.Env, residual: ResidualConfig | TacticsConfig) -> None:
        super().__init__(env)
        self.pilot = make_layer(residual, env.unwrapped.config)
        inner = env.observation_space
        n = len(self.pilot.extra_fields)
        self.observation_space = gym.spaces.Box(
            np.concatenate([inner.low, np.full(n, self.pilot.extra_low)]).astype(np.float32),
            np.concatenate([inner.high, np.ones(n)]).astype(np.float32),
            dtype=np.float32,
        )
        self.action_space = gym.spaces.Box(-1.0, 1.0, (self.pilot.action_dim,), dtype=np.float32)

    def _view(self) -> Any:
        return self.env.unwrapped.engagement.views[0]

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self.pilot.reset(seed)
        return self.pilot.observe(obs, self._view()), info

    def step(self, action):
        total, k = 0.0, 0
        while True:
            flown = self.pilot.combine(action, "learner residual action")
            info_base = self.pilot.base_action.copy()
            obs, reward, terminated, truncated, info = self.env.step(flown)
            total += float(reward)
            k += 1
            if terminated or truncated or k == self.pilot.hold_steps:
                break
            self.pilot.observe(obs, self._view())  # the held decision's next env step
        info["base_action"] = info_base
        if terminated or truncated:  # no next decision: the base pilot is not asked again
            obs = self.pilot.with_extra(obs)
        else:
            obs = self.pilot.observe(obs, self._view())
        return obs, total, terminated, truncated, info


def make_env_factory(config: DogfightConfig, first_opponent: str,
                     protection: EnvelopeProtectionConfig | None = None,
                     residual: ResidualConfig | TacticsConfig | None = None
                     ) -> Callable[[], Any]:
    def make() -> OpponentPool:
        import flightcombat  # noqa: F401  (registers the envs)

        env = gym.make(ENV_ID, opponent=first_opponent, config=config)
        if protection is not None:
            env = ProtectedActions(env, protection)
        if residual is not None:  # outside the protection: it filters base + correction
            env = ResidualActions(env, residual)
        return OpponentPool(env, [first_opponent], [1.0])

    return make


@dataclass
class F16Setup:
    """Everything :func:`flightcombat.td3.train` needs for an F-16 run, built from a config."""

    env_config: DogfightConfig
    init: InitConfig
    demos: DemosConfig
    curriculum: CurriculumConfig
    td3: Any
    train: Any
    #: None: the learner flies bare.
    protection: EnvelopeProtectionConfig | None = None
    #: None: the learner flies the sticks itself; else the layer it flies on a base pilot
    #: (``[residual]``: stick corrections, ``[tactics]``: tactic offsets).
    residual: ResidualConfig | TacticsConfig | None = None

    def extra_config(self) -> dict[str, Any]:
        extra = {
            "env": env_config_dict(self.env_config),
            "init": dataclasses.asdict(self.init),
            "demos": dataclasses.asdict(self.demos),
            "curriculum": self.curriculum.to_dict(),
        }
        if self.protection is not None:
            extra["protection"] = self.protection.to_dict()
        if self.residual is not None:
            extra[self.residual.key] = self.residual.to_dict()
        return extra


def setup_from_doc(
    doc: Mapping[str, Any], train_overrides: Mapping[str, Any] | None = None
) -> F16Setup:
    """Parse and validate an ``f16_td3`` config document (unknown keys name themselves)."""
    from flightcombat.td3 import TD3Config, TrainConfig

    check_top_level_keys(doc, TOP_LEVEL_KEYS, "f16_td3")
    if "residual" in doc and "tactics" in doc:
        raise ConfigError("[residual] and [tactics] cannot both be given: the learner builds on"
                          " its base pilot one way (stick corrections or tactic offsets)")
    train_table = {**config_table(doc, "train"), **dict(train_overrides or {})}
    setup = F16Setup(
        env_config=DogfightConfig.from_dict(config_table(doc, "env")),
        init=InitConfig.from_dict(config_table(doc, "init")),
        demos=DemosConfig.from_dict(config_table(doc, "demos")),
        curriculum=CurriculumConfig.from_dict(config_table(doc, "curriculum")),
        td3=TD3Config.from_dict(config_table(doc, "td3")),
        train=TrainConfig.from_dict(train_table),
        protection=(EnvelopeProtectionConfig.from_dict(config_table(doc, "protection"))
                    if "protection" in doc else None),
        residual=(ResidualConfig.from_dict(config_table(doc, "residual"))
                  if "residual" in doc else
                  TacticsConfig.from_dict(config_table(doc, "tactics"))
                  if "tactics" in doc else None),
    )
    if setup.residual is not None:
        table = setup.residual.key
        # The base must exist before anything trains (names the bad key at once).
        make_layer(setup.residual, setup.env_config)
        if setup.demos.path:
            raise ConfigError(
                f"[demos] cannot seed a [{table}] run: demonstrations record whole stick"
                f" positions, the {table} learner's actions are offsets on the base pilot's;"
                " drop [demos] (the base pilot is the expert)"
            )
        if setup.td3.actor_init == "default" and not setup.init.policy:
            setup.td3 = dataclasses.replace(setup.td3, actor_init="zero_output")
    if setup.train.validation_every_episodes == 0:
        raise ConfigError(
            "[train] validation_every_episodes must be > 0: the curriculum advances on"
            " validation win rates"
        )
    return setup


def train_f16(
    setup: F16Setup, run_dir: str | Path, resume: bool = False, device: str = "cpu"
) -> Any:
    """Train; returns the :class:`flightcombat.td3.TrainResult`."""
    from flightcombat.td3 import train

    run_dir = Path(run_dir)
    curriculum = OpponentCurriculum(setup.curriculum, setup.env_config, run_dir)
    init_policy = None
    if setup.init.policy and not resume:
        # the preset and the layer, before anything
        load_init_policy(setup.init.policy, setup.env_config, setup.residual)
        init_policy = setup.init.policy  # the trainer checks shapes, naming the file
    demos = None
    if setup.demos.path:
        fields = [f.name for f in get_preset(setup.env_config.observation)]
        demos = load_demo_buffer(setup.demos.path, setup.env_config, fields)
    return train(
        make_env_factory(setup.env_config, setup.curriculum.stages[0], setup.protection,
                         setup.residual),
        setup.td3,
        run_dir,
        resume,
        train_config=setup.train,
        device=device,
        demos=demos,
        env_name=ENV_ID,
        init_policy=init_policy,
        policy_metadata=policy_metadata(setup.env_config, setup.protection, setup.residual),
        hook=curriculum,
        extra_config=setup.extra_config(),
    )
