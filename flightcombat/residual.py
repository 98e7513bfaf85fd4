"""Learned layers on a scripted pilot: stick corrections (residual) or tactic choices.

Two ways for a learner to build on one of the autopilot's pilots instead of flying the five
axes from nothing; both live here so that training, ``policy:`` loading and evaluation fly
them through one class each, and a policy file says which under its metadata key.

**Residual** (``[residual]``, :class:`ResidualPilot`, metadata :data:`METADATA_KEY`).

Residual policy learning (Johannink et al. 2019, Silver et al. 2018): the learner does not
fly the five axes from nothing, it adds a bounded correction to what a hand-written
controller flies in the same state. Here the controller is one of the autopilot's pilots
(``ace`` by default, the expert that wins most):

    flown = clip(base(view) + scale * u, -1, 1)        u in [-1, 1]^5, the learner's action

so ``u = 0`` flies the base pilot exactly, and ``scale`` bounds how far the learner can take
each axis from it (0.5: half of the elevator's travel either way). The learner sees its usual
observation with the base pilot's action appended (5 fields, in [-1, 1]): the base's loops
carry memory (integrators, slew limits) that the observation does not, and the correction
that helps depends on what the base is about to fly.

The base pilot is never re-synced to what was flown (no ``track``): re-syncing would fold
each correction into the base's integrators and turn an offset into a drift.

:class:`ResidualPilot` is the one place this arithmetic lives; the training wrapper
(:class:`flightcombat.f16_td3.ResidualActions`) and the ``policy:`` loader
(:class:`flightcombat.bc.policy_opponent.PolicyOpponent`) both fly through it, and a policy
file carries its settings under :data:`METADATA_KEY`.

**Tactics** (``[tactics]``, :class:`TacticalPilot`, metadata :data:`TACTICS_KEY`). The learner
does not touch the sticks: it sets four offsets on a pursuit pilot's *tactics*
(:class:`~flightcombat.autopilot.maneuvers.TacticBias`), held for ``hold_steps`` decisions,
and the pilot flies them with its own loops, gun tracking and protections:

| u    | knob            | at u = -1 .. +1                                            |
|------|-----------------|------------------------------------------------------------|
| 0    | lead bias       | -``lead_bias_s`` .. +``lead_bias_s`` on the lead time (lag |
|      |                 | pursuit gets the opposite)                                 |
| 1    | climb           | the aim of lead, lag and break tilted -``climb_deg`` ..    |
|      |                 | +``climb_deg`` in its vertical plane (yo-yos, a vertical   |
|      |                 | break)                                                     |
| 2    | speed bias      | -``speed_bias_mps`` .. +``speed_bias_mps`` on the throttle's |
|      |                 | speed                                                      |
| 3    | pull limit      | u < 0: the load factor capped at a fraction of the pilot's |
|      |                 | limit, down to ``min_pull_fraction`` at -1; u >= 0: no cap |

``u = 0`` flies the base pilot bit for bit. Why a second layer: the residual on the ace
learned corrections that did not win more than the ace (``models/td3_f16_residual.json``), and
the ace's draws are turning fights that no stick correction of a step converts; the tactics
are choices over seconds (a yo-yo, a slower or faster circle, a lighter pull), which a
learner can explore by holding them, and which the ace never makes. The learner's observation
ends with the base's pursuit mode last step, one-hot (:data:`MODE_FIELDS`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from flightcombat.config import ConfigError, check_range, from_dict
from flightcombat.jsbsim_env.actions import ACTION_DIM, ACTION_FIELDS, validate_action
from flightcombat.jsbsim_env.engagement import DogfightConfig
from flightcombat.jsbsim_env.seat import SeatView
from flightcombat.jsbsim_env.units import DEG_TO_RAD

#: The policy-file metadata key under which the residual's settings travel.
METADATA_KEY = "residual"
#: Names of the observation fields the residual appends (the base pilot's action).
BASE_ACTION_FIELDS = tuple(f"base_{name}" for name in ACTION_FIELDS)
#: The policy-file metadata key under which a tactics layer's settings travel.
TACTICS_KEY = "tactics"
#: The tactics learner's action fields, in order (module table).
TACTIC_FIELDS = ("lead_bias", "climb", "speed_bias", "pull_limit")
#: The base pilot's pursuit modes the tactics learner sees (one-hot; none before its first
#: step), and their observation field names.
BASE_MODES = ("lead", "lag", "gun", "merge", "break", "recover")
MODE_FIELDS = tuple(f"base_mode_{m}" for m in BASE_MODES)


@dataclass(frozen=True)
class ResidualConfig:
    """``[residual]``: the base pilot and the correction's authority.

    ``base``: a scripted pilot's name from ``flightcombat.envs.OPPONENTS`` (``ace``,
    ``autopilot``, ...); ``scale``: the largest correction per axis, in action units.
    """

    #: The config table and policy-file metadata key of this layer.
    key: ClassVar[str] = METADATA_KEY

    base: str = "ace"
    scale: float = 0.5

    def __post_init__(self) -> None:
        if not isinstance(self.base, str) or not self.base:
            raise ConfigError(f"[residual] base must be a pilot's name, got {self.base!r}")
        check_range("residual.scale", self.scale, 0.0, 2.0, low_open=True)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = "residual") -> ResidualConfig:
        return from_dict(cls, dict(data), where)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def make_base_pilot(name: str, config: DogfightConfig | None = None, where: str = "[residual]"
                    ) -> Any:
    """The scripted pilot ``name``; saved policies and observation-reading pilots are refused
    (a residual on a policy would be a policy on a policy, its base unreproducible)."""
    from flightcombat.envs import OPPONENTS, POLICY_PREFIX, make_opponent

    if name.startswith(POLICY_PREFIX) or name not in OPPONENTS:
        raise ConfigError(
            f"{where} base {name!r} is not a scripted pilot; use one of"
            f" {', '.join(sorted(OPPONENTS))}"
        )
    pilot = make_opponent(name, config)
    if getattr(pilot, "uses_observation", False):
        raise ConfigError(
            f"{where} base {name!r} reads the env's observation; a residual base must fly from"
            " the seat's view alone (an autopilot pilot: ace, autopilot, ...)"
        )
    return pilot


class ResidualPilot:
    """The base pilot plus the learner's correction (see the module doc).

    The protocol both layers share: ``action_dim`` (the learner's action), ``extra_fields``
    (appended to its observation), ``hold_steps`` (env steps a decision is held),
    :meth:`reset`, :meth:`observe` (each env step, before :meth:`combine`),
    :meth:`with_extra`, :meth:`combine` (the seat's action), :meth:`describe`, ``kind``
    (its metadata key) and ``extra_low`` (the extra fields' lowest value). :func:`make_layer`
    builds the one a config asks for.
    """

    kind = "residual"
    action_dim = ACTION_DIM
    extra_fields = BASE_ACTION_FIELDS
    #: The lowest value of an extra field (a stick position).
    extra_low = -1.0
    hold_steps = 1

    def __init__(self, settings: ResidualConfig, config: DogfightConfig | None = None,
                 where: str = "[residual]") -> None:
        self.settings = settings
        self.base = make_base_pilot(settings.base, config, where)
        self.scale = float(settings.scale)
        #: The base pilot's last action, in float64 as it flew it (so that ``u = 0`` flies it
        #: bit for bit); the observation gets it as float32.
        self.base_action = np.zeros(ACTION_DIM)

    def reset(self, seed: int | None = None) -> None:
        self.base.reset(seed)
        self.base_action = np.zeros(ACTION_DIM)

    def observe(self, observation: np.ndarray, view: SeatView) -> np.ndarray:
        """Ask the base pilot what it flies now; the learner's observation, that appended."""
        self.base_action = np.asarray(self.base.act(None, view), dtype=np.float64)
        return self.with_extra(observation)

    def with_extra(self, observation: np.ndarray) -> np.ndarray:
        """``observation`` with the last :meth:`observe`'s base action appended (float32)."""
        return np.concatenate([np.asarray(observation, dtype=np.float32),
                               self.base_action.astype(np.float32)])

    def combine(self, correction: Any, who: str = "residual action") -> np.ndarray:
        """What the seat flies: the last :meth:`observe`'s base action plus ``scale * u``."""
        u = np.asarray(validate_action(correction, who))
        return np.clip(self.base_action + self.scale * u, -1.0, 1.0)

    def describe(self) -> str:
        return (f"corrections (up to {self.scale:g} per axis) on the {self.settings.base!r}"
                " pilot's sticks (a residual policy)")


@dataclass(frozen=True)
class TacticsConfig:
    """``[tactics]``: the base pursuit pilot, how long a choice is held, each knob's reach.

    ``base``: a pursuit pilot of ``flightcombat.envs.OPPONENTS`` (``ace``, ``autopilot``);
    ``hold_steps``: env decisions a tactic is held (10 at the default 10 Hz: 1 s); the
    others are the knobs' full scale (module table).
    """

    #: The config table and policy-file metadata key of this layer.
    key: ClassVar[str] = TACTICS_KEY

    base: str = "ace"
    hold_steps: int = 10
    lead_bias_s: float = 3.0
    climb_deg: float = 40.0
    speed_bias_mps: float = 80.0
    min_pull_fraction: float = 0.4

    def __post_init__(self) -> None:
        if not isinstance(self.base, str) or not self.base:
            raise ConfigError(f"[tactics] base must be a pilot's name, got {self.base!r}")
        if not isinstance(self.hold_steps, int) or isinstance(self.hold_steps, bool) \
                or not 1 <= self.hold_steps <= 1000:
            raise ConfigError(
                f"tactics.hold_steps must be an integer in [1, 1000], got {self.hold_steps!r}")
        check_range("tactics.lead_bias_s", self.lead_bias_s, 0.0, 30.0)
        check_range("tactics.climb_deg", self.climb_deg, 0.0, 80.0)
        check_range("tactics.speed_bias_mps", self.speed_bias_mps, 0.0, 300.0)
        check_range("tactics.min_pull_fraction", self.min_pull_fraction, 0.0, 1.0,
                    low_open=True)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = "tactics") -> TacticsConfig:
        return from_dict(cls, dict(data), where)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


class TacticalPilot:
    """A pursuit pilot flying the learner's tactic offsets (module doc; protocol as
    :class:`ResidualPilot`'s)."""

    kind = "tactics"
    action_dim = len(TACTIC_FIELDS)
    extra_fields = MODE_FIELDS
    #: The lowest value of an extra field (a one-hot mode).
    extra_low = 0.0

    def __init__(self, settings: TacticsConfig, config: DogfightConfig | None = None,
                 where: str = "[tactics]") -> None:
        from flightcombat.autopilot.maneuvers import TacticBias

        self.settings = settings
        self.hold_steps = settings.hold_steps
        self.base = make_base_pilot(settings.base, config, where)
        if not hasattr(self.base, "bias"):
            raise ConfigError(
                f"{where} base {settings.base!r} has no pursuit tactics to bias; use a pursuit"
                " pilot (ace, autopilot, break_turn)"
            )
        self._bias_type = TacticBias
        self._view: SeatView | None = None
        self.base_action = np.zeros(ACTION_DIM)

    def reset(self, seed: int | None = None) -> None:
        self.base.reset(seed)
        self.base.bias = None
        self._view = None
        self.base_action = np.zeros(ACTION_DIM)

    def observe(self, observation: np.ndarray, view: SeatView) -> np.ndarray:
        """Keep the view :meth:`combine` flies from; the observation with the base's mode."""
        self._view = view
        return self.with_extra(observation)

    def with_extra(self, observation: np.ndarray) -> np.ndarray:
        mode = getattr(self.base, "mode", None)
        one_hot = np.array([m == mode for m in BASE_MODES], dtype=np.float32)
        return np.concatenate([np.asarray(observation, dtype=np.float32), one_hot])

    def bias(self, tactic: Any, who: str = "tactic action") -> Any:
        """The :class:`TacticBias` of a learner action ``u`` (checked: 4 finite numbers)."""
        u = np.asarray(tactic, dtype=np.float64)
        if u.shape != (self.action_dim,):
            raise ValueError(f"{who}: expected {self.action_dim} values"
                             f" ({', '.join(TACTIC_FIELDS)}), got shape {u.shape}")
        bad = [f for f, x in zip(TACTIC_FIELDS, u, strict=True) if not np.isfinite(x)]
        if bad:
            raise ValueError(f"{who}: {', '.join(bad)} is not finite ({u.tolist()})")
        u = np.clip(u, -1.0, 1.0)
        c = self.settings
        pull = 1.0 if u[3] >= 0.0 else 1.0 + float(u[3]) * (1.0 - c.min_pull_fraction)
        return self._bias_type(
            lead_bias_s=float(u[0]) * c.lead_bias_s,
            climb_rad=float(u[1]) * c.climb_deg * DEG_TO_RAD,
            speed_bias_mps=float(u[2]) * c.speed_bias_mps,
            pull_fraction=pull,
        )

    def combine(self, tactic: Any, who: str = "tactic action") -> np.ndarray:
        """What the seat flies: the base pilot's action from the last :meth:`observe`'s view,
        with ``tactic`` set on its tactics."""
        if self._view is None:
            raise RuntimeError("TacticalPilot.combine before observe: no view to fly from")
        self.base.bias = self.bias(tactic, who)
        self.base_action = np.asarray(self.base.act(None, self._view), dtype=np.float64)
        return self.base_action.copy()

    def describe(self) -> str:
        hold = self.settings.hold_steps
        return (f"tactics (held {hold} step{'s' if hold != 1 else ''}) for the"
                f" {self.settings.base!r} pilot (a tactics policy)")


def make_layer(settings: ResidualConfig | TacticsConfig, config: DogfightConfig | None = None,
               where: str | None = None) -> ResidualPilot | TacticalPilot:
    """The layer a config asks for: a :class:`TacticalPilot` for a :class:`TacticsConfig`,
    else a :class:`ResidualPilot`; errors name ``where`` (default: the config's table)."""
    cls = TacticalPilot if isinstance(settings, TacticsConfig) else ResidualPilot
    return cls(settings, config, where or f"[{settings.key}]")


def residual_from_metadata(metadata: Mapping[str, Any], config: DogfightConfig | None,
                           where: str) -> ResidualPilot | TacticalPilot | None:
    """The layer (:class:`ResidualPilot` or :class:`TacticalPilot`) a policy file's metadata
    asks for, or None."""
    layers = {c.key: c for c in (ResidualConfig, TacticsConfig)}
    found = [k for k in layers if metadata.get(k) is not None]
    if not found:
        return None
    if len(found) > 1:
        raise ValueError(f"{where}: metadata has both {METADATA_KEY!r} and {TACTICS_KEY!r};"
                         " a policy builds on its base pilot one way")
    key = found[0]
    settings = metadata[key]
    if not isinstance(settings, Mapping):
        raise ValueError(f"{where}: metadata {key!r} must be a table, got {settings!r}")
    at = f"{where}: metadata {key}"
    return make_layer(layers[key].from_dict(settings, at), config, at)
