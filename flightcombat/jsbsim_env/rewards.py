"""Reward terms, composed: the step reward of a seat is the sum of its terms.

Each term is a small class built from its own config table; the default composition is the
study's AA/ATA reward plus terminal events. Terms see a :class:`SeatView` (after the step) and
the step's :class:`Outcome` from this seat's point of view.

| term        | default | what it pays                                                    |
|-------------|---------|-----------------------------------------------------------------|
| `advantage` | on      | the study: range < 0.1 km: -10; 0.1-2 km with AA < 60 deg and    |
|             |         | ATA < 30 deg: +1; ATA > 120 deg and AA > 150 deg: -1; else 0     |
| `events`    | on      | kill +100, killed -100, own crash or limit violation -100         |
| `posture`   | off     | potential-based shaping ``gamma * phi(s') - phi(s)`` with          |
|             |         | ``phi = -(AA + ATA) / pi`` (Ng et al. 1999: leaves optima alone)  |
| `altitude`  | off     | ``-scale * (1 - h / safe_altitude)`` below ``safe_altitude_m``     |
| `damage`    | off     | ``dealt * (target health lost this step) + taken * (own health    |
|             |         | lost)``: the gun's hits as they land, a kill paid by the round     |
| `target_energy` | off | potential-based shaping ``gamma * phi(s') - phi(s)`` with          |
|             |         | ``phi`` = the target's calibrated airspeed, 0 at ``low_cas_mps``,  |
|             |         | 1 from ``high_cas_mps`` (an over-stressing opponent's failures     |
|             |         | follow it), times ``scale``                                       |
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Protocol

from flightcombat.config import ConfigError, check_range
from flightcombat.jsbsim_env.seat import SeatView
from flightcombat.jsbsim_env.units import DEG_TO_RAD


@dataclass(frozen=True, slots=True)
class SeatOutcome:
    """How the step ended for one seat (all False while the fight goes on)."""

    killed_target: bool = False
    was_killed: bool = False
    #: Own aircraft crashed or left its envelope (floor, over-g, stall, out of arena).
    own_failure: bool = False
    target_failure: bool = False
    done: bool = False


class RewardTerm(Protocol):
    def reset(self, view: SeatView) -> None: ...

    def __call__(self, view: SeatView, outcome: SeatOutcome) -> float: ...


@dataclass
class AdvantageConfig:
    """The study's AA/ATA reward; angles in degrees, ranges in metres."""

    enabled: bool = True
    scale: float = 1.0
    too_close_range_m: float = 100.0
    too_close_reward: float = -10.0
    advantage_max_range_m: float = 2000.0
    advantage_max_aa_deg: float = 60.0
    advantage_max_ata_deg: float = 30.0
    advantage_reward: float = 1.0
    disadvantage_min_ata_deg: float = 120.0
    disadvantage_min_aa_deg: float = 150.0
    disadvantage_reward: float = -1.0


class AdvantageReward:
    def __init__(self, cfg: AdvantageConfig) -> None:
        self.cfg = cfg
        self._aa_max = cfg.advantage_max_aa_deg * DEG_TO_RAD
        self._ata_max = cfg.advantage_max_ata_deg * DEG_TO_RAD
        self._dis_ata = cfg.disadvantage_min_ata_deg * DEG_TO_RAD
        self._dis_aa = cfg.disadvantage_min_aa_deg * DEG_TO_RAD

    def reset(self, view: SeatView) -> None:
        pass

    def __call__(self, view: SeatView, outcome: SeatOutcome) -> float:
        c, g = self.cfg, view.geometry
        if g.range_m < c.too_close_range_m:
            r = c.too_close_reward
        elif (
            g.range_m <= c.advantage_max_range_m
            and g.aa_rad < self._aa_max
            and g.ata_rad < self._ata_max
        ):
            r = c.advantage_reward
        elif g.ata_rad > self._dis_ata and g.aa_rad > self._dis_aa:
            r = c.disadvantage_reward
        else:
            r = 0.0
        return c.scale * r


@dataclass
class EventsConfig:
    enabled: bool = True
    kill: float = 100.0
    killed: float = -100.0
    #: Own crash, floor, over-g, stall or leaving the arena.
    own_failure: float = -100.0
    #: The opponent crashing on its own; 0 by default so luck is not rewarded.
    target_failure: float = 0.0


class EventReward:
    def __init__(self, cfg: EventsConfig) -> None:
        self.cfg = cfg

    def reset(self, view: SeatView) -> None:
        pass

    def __call__(self, view: SeatView, outcome: SeatOutcome) -> float:
        c = self.cfg
        return (
            c.kill * outcome.killed_target
            + c.killed * outcome.was_killed
            + c.own_failure * outcome.own_failure
            + c.target_failure * outcome.target_failure
        )


@dataclass
class PostureConfig:
    enabled: bool = False
    scale: float = 1.0
    #: Must equal the learner's discount for the shaping to be policy-invariant.
    gamma: float = 0.99


class PotentialShaping(ABC):
    """``scale * (gamma * phi(s') - phi(s))`` for a subclass's ``potential``, with the
    terminal potential 0 so that an episode's discounted shaping telescopes to
    ``-scale * phi(s0)`` (Ng et al. 1999): it changes no policy's ranking. ``cfg`` carries
    ``scale`` and ``gamma``."""

    def __init__(self, cfg: PostureConfig | TargetEnergyConfig) -> None:
        self.cfg = cfg
        self._phi = 0.0

    @abstractmethod
    def potential(self, view: SeatView) -> float:
        """phi(s): the shaping term's own potential."""

    def reset(self, view: SeatView) -> None:
        self._phi = self.potential(view)

    def __call__(self, view: SeatView, outcome: SeatOutcome) -> float:
        phi = 0.0 if outcome.done else self.potential(view)
        r = self.cfg.gamma * phi - self._phi
        self._phi = phi
        return self.cfg.scale * r


class PostureShaping(PotentialShaping):
    def potential(self, view: SeatView) -> float:
        return -(view.geometry.aa_rad + view.geometry.ata_rad) / math.pi


@dataclass
class AltitudeConfig:
    enabled: bool = False
    scale: float = 1.0
    safe_altitude_m: float = 1500.0


class AltitudeSafety:
    def __init__(self, cfg: AltitudeConfig) -> None:
        self.cfg = cfg

    def reset(self, view: SeatView) -> None:
        pass

    def __call__(self, view: SeatView, outcome: SeatOutcome) -> float:
        h, safe = view.own.altitude_m, self.cfg.safe_altitude_m
        return -self.cfg.scale * (1.0 - h / safe) if h < safe else 0.0


@dataclass
class DamageConfig:
    """Health is 1.0 intact and 0 destroyed, so ``dealt`` is what a whole kill pays in hits."""

    enabled: bool = False
    dealt: float = 100.0
    taken: float = -100.0


class DamageReward:
    """Pays each step's hits: the kill event alone pays only the last round of a burst, and a
    burst that leaves the target at 0.1 health is worth nothing to a learner without it."""

    def __init__(self, cfg: DamageConfig) -> None:
        self.cfg = cfg
        self._own_health = 1.0
        self._target_health = 1.0

    def reset(self, view: SeatView) -> None:
        self._own_health, self._target_health = view.own_health, view.target_health

    def __call__(self, view: SeatView, outcome: SeatOutcome) -> float:
        dealt = self._target_health - view.target_health
        taken = self._own_health - view.own_health
        self._own_health, self._target_health = view.own_health, view.target_health
        return self.cfg.dealt * dealt + self.cfg.taken * taken


@dataclass
class TargetEnergyConfig:
    """The potential rises linearly from 0 at ``low_cas_mps`` to 1 at ``high_cas_mps``.

    Why: a full-aft-stick opponent (the shipped clone) fails mostly by over-stressing, when
    its pull meets a high calibrated airspeed; a fight that makes it fast is a fight it is
    close to losing long before the +100 of the event. Potential-based, so the optimal policy
    is the one without it (Ng et al. 1999); ``gamma`` must be the discount per env step.
    """

    enabled: bool = False
    scale: float = 30.0
    low_cas_mps: float = 180.0
    high_cas_mps: float = 240.0
    gamma: float = 0.99


class TargetEnergyShaping(PotentialShaping):
    def potential(self, view: SeatView) -> float:
        c = self.cfg
        x = (view.target.calibrated_airspeed_mps - c.low_cas_mps) / (c.high_cas_mps - c.low_cas_mps)
        return min(max(x, 0.0), 1.0)


@dataclass
class RewardConfig:
    advantage: AdvantageConfig = field(default_factory=AdvantageConfig)
    events: EventsConfig = field(default_factory=EventsConfig)
    posture: PostureConfig = field(default_factory=PostureConfig)
    altitude: AltitudeConfig = field(default_factory=AltitudeConfig)
    damage: DamageConfig = field(default_factory=DamageConfig)
    target_energy: TargetEnergyConfig = field(default_factory=TargetEnergyConfig)

    def __post_init__(self) -> None:
        check_range("reward.posture.gamma", self.posture.gamma, 0.0, 1.0)
        e = self.target_energy
        check_range("reward.target_energy.gamma", e.gamma, 0.0, 1.0)
        check_range("reward.target_energy.low_cas_mps", e.low_cas_mps, 0.0, 1000.0)
        if not e.high_cas_mps > e.low_cas_mps:
            raise ConfigError(
                f"reward.target_energy.high_cas_mps ({e.high_cas_mps}) must be above"
                f" low_cas_mps ({e.low_cas_mps}): the potential rises between them"
            )
        check_range(
            "reward.altitude.safe_altitude_m",
            self.altitude.safe_altitude_m,
            0.0,
            30000.0,
            low_open=True,
        )


def build_reward_terms(cfg: RewardConfig) -> list[RewardTerm]:
    terms: list[RewardTerm] = []
    if cfg.advantage.enabled:
        terms.append(AdvantageReward(cfg.advantage))
    if cfg.events.enabled:
        terms.append(EventReward(cfg.events))
    if cfg.posture.enabled:
        terms.append(PostureShaping(cfg.posture))
    if cfg.altitude.enabled:
        terms.append(AltitudeSafety(cfg.altitude))
    if cfg.damage.enabled:
        terms.append(DamageReward(cfg.damage))
    if cfg.target_energy.enabled:
        terms.append(TargetEnergyShaping(cfg.target_energy))
    return terms
