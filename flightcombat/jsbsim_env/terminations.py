"""Termination conditions, checked per aircraft after every decision step.

Each condition is a small class that says whether it ends the engagement for one aircraft,
with a reason string. The first condition that fires for an aircraft is its reason; an
aircraft whose condition fires has lost, and both failing on the same step is a draw.

| reason         | when                                                              |
|----------------|-------------------------------------------------------------------|
| `crash`        | a non-finite state, ground contact (AGL <= 0) or a load factor     |
|                | beyond the profile's `crash_load_factor_g` (structure or impact)   |
| `altitude_floor` | below the profile's hard deck `altitude_floor_m`                 |
| `over_g`       | load factor outside [`min_load_factor_g`, `max_load_factor_g`]     |
| `stall`        | calibrated airspeed below `min_airspeed_mps` or alpha beyond      |
|                | `max_alpha_deg`                                                    |
| `out_of_arena` | beyond the arena's half-width or ceiling                           |
| `killed`       | health reached 0 (the other aircraft's gun)                        |
| `time_limit`   | the engagement's duration ran out: a truncation, a draw            |
"""

from __future__ import annotations

from dataclasses import dataclass

from flightcombat.jsbsim_env.profiles import Limits
from flightcombat.jsbsim_env.simulator import AircraftState
from flightcombat.jsbsim_env.units import DEG_TO_RAD

#: Health at or below this counts as destroyed (guards float round-off of the damage sum).
DESTROYED_HEALTH = 1e-9


@dataclass(frozen=True)
class Arena:
    half_width_m: float = 50_000.0
    ceiling_m: float = 15_000.0


class Crash:
    reason = "crash"

    def __init__(self, limits: Limits) -> None:
        self.max_g = limits.crash_load_factor_g

    def __call__(self, s: AircraftState, health: float) -> bool:
        return (not s.finite) or s.altitude_agl_m <= 0.0 or abs(s.load_factor_g) > self.max_g


class AltitudeFloor:
    reason = "altitude_floor"

    def __init__(self, limits: Limits) -> None:
        self.floor_m = limits.altitude_floor_m

    def __call__(self, s: AircraftState, health: float) -> bool:
        return s.altitude_m < self.floor_m


class OverG:
    reason = "over_g"

    def __init__(self, limits: Limits) -> None:
        self.lo, self.hi = limits.min_load_factor_g, limits.max_load_factor_g

    def __call__(self, s: AircraftState, health: float) -> bool:
        return not (self.lo <= s.load_factor_g <= self.hi)


class Stall:
    reason = "stall"

    def __init__(self, limits: Limits) -> None:
        self.min_speed = limits.min_airspeed_mps
        self.max_alpha = limits.max_alpha_deg * DEG_TO_RAD

    def __call__(self, s: AircraftState, health: float) -> bool:
        return s.calibrated_airspeed_mps < self.min_speed or abs(s.alpha_rad) > self.max_alpha


class OutOfArena:
    reason = "out_of_arena"

    def __init__(self, arena: Arena) -> None:
        self.arena = arena

    def __call__(self, s: AircraftState, health: float) -> bool:
        w = self.arena.half_width_m
        return abs(s.east_m) > w or abs(s.north_m) > w or s.altitude_m > self.arena.ceiling_m


class Killed:
    reason = "killed"

    def __call__(self, s: AircraftState, health: float) -> bool:
        return health <= DESTROYED_HEALTH


def default_conditions(limits: Limits, arena: Arena) -> tuple:
    """In priority order: a crash outranks a floor violation outranks the rest."""
    return (
        Crash(limits),
        AltitudeFloor(limits),
        OverG(limits),
        Stall(limits),
        OutOfArena(arena),
        Killed(),
    )


def first_reason(conditions: tuple, state: AircraftState, health: float) -> str | None:
    for c in conditions:
        if c(state, health):
            return c.reason
    return None
