"""Residual control: a learned policy flies corrections on top of a scripted pilot's sticks.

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
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from flightcombat.config import ConfigError, check_range, from_dict
from flightcombat.jsbsim_env.actions import ACTION_DIM, ACTION_FIELDS, validate_action
from flightcombat.jsbsim_env.engagement import DogfightConfig
from flightcombat.jsbsim_env.seat import SeatView

#: The policy-file metadata key under which the residual's settings travel.
METADATA_KEY = "residual"
#: Names of the observation fields the residual appends (the base pilot's action).
BASE_ACTION_FIELDS = tuple(f"base_{name}" for name in ACTION_FIELDS)


@dataclass(frozen=True)
class ResidualConfig:
    """``[residual]``: the base pilot and the correction's authority.

    ``base``: a scripted pilot's name from ``flightcombat.envs.OPPONENTS`` (``ace``,
    ``autopilot``, ...); ``scale``: the largest correction per axis, in action units.
    """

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
    """The base pilot plus the learner's correction (see the module doc)."""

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
        return self.with_base_action(observation)

    def with_base_action(self, observation: np.ndarray) -> np.ndarray:
        """``observation`` with the last :meth:`observe`'s base action appended (float32)."""
        return np.concatenate([np.asarray(observation, dtype=np.float32),
                               self.base_action.astype(np.float32)])

    def combine(self, correction: Any, who: str = "residual action") -> np.ndarray:
        """What the seat flies: the last :meth:`observe`'s base action plus ``scale * u``."""
        u = np.asarray(validate_action(correction, who))
        return np.clip(self.base_action + self.scale * u, -1.0, 1.0)


def residual_from_metadata(metadata: Mapping[str, Any], config: DogfightConfig | None,
                           where: str) -> ResidualPilot | None:
    """The :class:`ResidualPilot` a policy file's metadata asks for, or None."""
    settings = metadata.get(METADATA_KEY)
    if settings is None:
        return None
    if not isinstance(settings, Mapping):
        raise ValueError(f"{where}: metadata {METADATA_KEY!r} must be a table, got {settings!r}")
    return ResidualPilot(ResidualConfig.from_dict(settings, f"{where}: metadata {METADATA_KEY}"),
                         config, f"{where}: metadata {METADATA_KEY}")
