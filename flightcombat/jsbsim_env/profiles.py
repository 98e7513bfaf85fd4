"""Airframe profiles: one TOML file per aircraft under ``aircraft/``.

A profile names the JSBSim model and holds the initial-condition envelope, the limits that
end an engagement, and the gun. Values are SI (units in the key names) and validated on load.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

from flightcombat.config import ConfigError, check_range, from_dict, load_toml

#: Where profiles live: ``aircraft/`` at the repository root, or $FLIGHTCOMBAT_AIRCRAFT_DIR.
AIRCRAFT_DIR_ENV = "FLIGHTCOMBAT_AIRCRAFT_DIR"


def aircraft_dir() -> Path:
    override = os.environ.get(AIRCRAFT_DIR_ENV)
    if override:
        return Path(override)
    return Path(__file__).resolve().parents[2] / "aircraft"


@dataclass(frozen=True)
class Envelope:
    altitude_min_m: float
    altitude_max_m: float
    speed_min_mps: float
    speed_max_mps: float
    #: Trim-table node spacing; see simulator.TrimTable for why it is this fine.
    trim_altitude_step_m: float = 250.0
    trim_speed_step_mps: float = 5.0

    def __post_init__(self) -> None:
        check_range("envelope.altitude_min_m", self.altitude_min_m, 0.0, 20000.0)
        check_range("envelope.altitude_max_m", self.altitude_max_m, self.altitude_min_m, 20000.0)
        check_range("envelope.speed_min_mps", self.speed_min_mps, 0.0, 1000.0, low_open=True)
        check_range("envelope.speed_max_mps", self.speed_max_mps, self.speed_min_mps, 1000.0)
        check_range("envelope.trim_altitude_step_m", self.trim_altitude_step_m, 1.0, 5000.0)
        check_range("envelope.trim_speed_step_mps", self.trim_speed_step_mps, 0.5, 100.0)


@dataclass(frozen=True)
class Limits:
    max_load_factor_g: float
    min_load_factor_g: float
    max_alpha_deg: float
    min_airspeed_mps: float
    altitude_floor_m: float
    crash_load_factor_g: float

    def __post_init__(self) -> None:
        check_range("limits.max_load_factor_g", self.max_load_factor_g, 1.0, 30.0)
        check_range("limits.min_load_factor_g", self.min_load_factor_g, -30.0, 0.0)
        check_range("limits.max_alpha_deg", self.max_alpha_deg, 5.0, 90.0)
        check_range("limits.min_airspeed_mps", self.min_airspeed_mps, 0.0, 500.0)
        check_range("limits.altitude_floor_m", self.altitude_floor_m, 0.0, 10000.0)
        check_range(
            "limits.crash_load_factor_g", self.crash_load_factor_g, self.max_load_factor_g, 100.0
        )


@dataclass(frozen=True)
class GunSpec:
    rounds: int
    rate_of_fire_rps: float
    cone_half_angle_deg: float
    min_range_m: float
    max_range_m: float
    effective_range_m: float
    hit_probability_max: float
    damage_per_hit: float

    def __post_init__(self) -> None:
        check_range("gun.rounds", self.rounds, 0, 100000)
        check_range("gun.rate_of_fire_rps", self.rate_of_fire_rps, 0.0, 1000.0, low_open=True)
        check_range("gun.cone_half_angle_deg", self.cone_half_angle_deg, 0.0, 45.0, low_open=True)
        check_range("gun.min_range_m", self.min_range_m, 0.0, 10000.0)
        check_range("gun.max_range_m", self.max_range_m, self.min_range_m, 10000.0, low_open=True)
        check_range(
            "gun.effective_range_m", self.effective_range_m, self.min_range_m, self.max_range_m
        )
        check_range("gun.hit_probability_max", self.hit_probability_max, 0.0, 1.0)
        check_range("gun.damage_per_hit", self.damage_per_hit, 0.0, 1.0, low_open=True)


@dataclass(frozen=True)
class AircraftProfile:
    name: str
    jsbsim_model: str
    envelope: Envelope
    limits: Limits
    gun: GunSpec
    trim: bool = True
    #: Free-form tables other rooms own (e.g. ``[autopilot]`` gains); kept, not interpreted.
    extra: dict = field(default_factory=dict)
    source: str = ""


_OWN_TABLES = {"name", "jsbsim_model", "trim", "envelope", "limits", "gun"}
#: Tables that belong to other rooms (the autopilot's gains): carried in ``extra``.
_FOREIGN_TABLES = {"autopilot"}


def available_profiles() -> list[str]:
    return sorted(p.stem for p in aircraft_dir().glob("*.toml"))


def load_profile(name_or_path: str | Path) -> AircraftProfile:
    """Load ``aircraft/<name>.toml`` (or a path to a TOML file) and validate it."""
    path = Path(name_or_path)
    if path.suffix != ".toml":
        path = aircraft_dir() / f"{name_or_path}.toml"
        if not path.is_file():
            raise ValueError(
                f"unknown aircraft {str(name_or_path)!r}: no profile {path}"
                f" (available: {', '.join(available_profiles()) or 'none'})"
            )
    data = load_toml(path)
    extra = {k: data.pop(k) for k in list(data) if k in _FOREIGN_TABLES}
    try:
        profile = from_dict(AircraftProfile, data)
    except ConfigError as exc:
        raise ConfigError(f"aircraft profile {path}: {exc}") from exc
    return AircraftProfile(**{**profile.__dict__, "extra": extra, "source": str(path)})
