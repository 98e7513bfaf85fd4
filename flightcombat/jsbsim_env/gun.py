"""The gun: automatic fire inside a cone and range band, expected-damage hits.

Fire is automatic: while the target sits inside the cone about the nose and inside the range
band, and rounds remain, the gun fires at its rate of fire. Damage is the *expected* damage
of the rounds fired (no dice), so an engagement is deterministic under its seed and the time
to kill a target held in the cone is predictable::

    damage per round = hit_probability(range, gun angle) * damage_per_hit
    hit_probability  = hit_probability_max * angle_factor * range_factor
    angle_factor     = 1 - gun_angle / cone_half_angle           (1 on the boresight, 0 at the edge)
    range_factor     = 1 up to effective_range_m, then linear to 0 at max_range_m

All parameters come from the airframe profile's ``[gun]`` table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from flightcombat.jsbsim_env.geometry import Geometry
from flightcombat.jsbsim_env.profiles import GunSpec
from flightcombat.jsbsim_env.units import DEG_TO_RAD


@dataclass(slots=True)
class GunShot:
    """What one aircraft's gun did during one decision step."""

    rounds_fired: int = 0
    damage: float = 0.0

    @property
    def fired(self) -> bool:
        return self.rounds_fired > 0


class Gun:
    def __init__(self, spec: GunSpec) -> None:
        self.spec = spec
        self.cone_half_angle_rad = spec.cone_half_angle_deg * DEG_TO_RAD
        self.rounds = spec.rounds
        self._round_budget = 0.0  # fractional rounds carried between steps

    def reset(self) -> None:
        self.rounds = self.spec.rounds
        self._round_budget = 0.0

    @property
    def rounds_fraction(self) -> float:
        return self.rounds / self.spec.rounds if self.spec.rounds else 0.0

    def in_envelope(self, geometry: Geometry) -> bool:
        s = self.spec
        return (
            geometry.gun_angle_rad <= self.cone_half_angle_rad
            and s.min_range_m <= geometry.range_m <= s.max_range_m
        )

    def hit_probability(self, range_m: float, gun_angle_rad: float) -> float:
        s = self.spec
        if (
            not (s.min_range_m <= range_m <= s.max_range_m)
            or gun_angle_rad > self.cone_half_angle_rad
        ):
            return 0.0
        angle_factor = 1.0 - gun_angle_rad / self.cone_half_angle_rad
        if range_m <= s.effective_range_m:
            range_factor = 1.0
        else:
            range_factor = (s.max_range_m - range_m) / (s.max_range_m - s.effective_range_m)
        return s.hit_probability_max * angle_factor * range_factor

    def fire(self, geometry: Geometry, duration_s: float) -> GunShot:
        """Fire for ``duration_s`` if the target is in the envelope; returns rounds and damage."""
        if self.rounds <= 0 or not self.in_envelope(geometry):
            self._round_budget = 0.0  # a burst ends when the trigger lets go
            return GunShot()
        self._round_budget += self.spec.rate_of_fire_rps * duration_s
        n = min(int(math.floor(self._round_budget + 1e-9)), self.rounds)
        self._round_budget -= n
        self.rounds -= n
        p = self.hit_probability(geometry.range_m, geometry.gun_angle_rad)
        return GunShot(rounds_fired=n, damage=n * p * self.spec.damage_per_hit)

    def time_to_kill_s(self, range_m: float, gun_angle_rad: float, health: float = 1.0) -> float:
        """Predicted firing time to remove ``health`` at a fixed range and angle (inf if never)."""
        rate = self.spec.rate_of_fire_rps * self.hit_probability(range_m, gun_angle_rad)
        rate *= self.spec.damage_per_hit
        return health / rate if rate > 0 else math.inf
