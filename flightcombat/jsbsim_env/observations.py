"""Observations built from named fields, each clipped to a physical range and normalised.

A field is (name, unit, physical low, physical high, scale, getter). The observation value
is ``clip(getter(view), low, high) / scale``, so the ``Box`` bounds
``[low / scale, high / scale]`` are true by construction. Scales are named constants.

Presets:

- ``egocentric`` (default): the target in own body axes, the classic AA/ATA geometry and
  own flight state. Invariant to where the fight is in the arena and to its heading.
- ``extended``: ``egocentric`` plus body rates, sideslip, gun angle and the last action
  flown (what a memoryless clone of the autopilot needs; see :data:`EXTENDED`).
- ``gunnery``: ``extended`` plus the target's place off the nose at the gun's scale and the
  line of sight's rotation rate (what gun tracking acts on; see :data:`GUNNERY`).
- ``energy``: ``gunnery`` plus the target's calibrated airspeed and load factor (what an
  over-stressing opponent's failures follow; see :data:`ENERGY`).
- ``paper``: the study's 3D state: own and opponent Euler angles, horizontal and vertical
  speeds, ammunition, and both positions in the arena frame.

:func:`describe_preset` prints the table of a preset (index, field, unit, range).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from gymnasium import spaces

from flightcombat.jsbsim_env.geometry import line_of_sight_rate
from flightcombat.jsbsim_env.seat import SeatView

# Normalisation scales (chosen so that typical values of a WVR fight land within ~[-1, 1]).
#: Distances: WVR fights are fought within ~10 km.
DISTANCE_SCALE_M = 10_000.0
#: Speeds: ~Mach 1.5 at altitude.
SPEED_SCALE_MPS = 500.0
#: Altitude: the top of the combat envelope.
ALTITUDE_SCALE_M = 10_000.0
#: Load factor: the F-16's structural limit.
LOAD_FACTOR_SCALE_G = 9.0
#: Angle of attack: ~30 deg, the edge of the F-16's alpha limiter.
ALPHA_SCALE_RAD = 0.5
#: Unsigned angles (AA, ATA) in [0, pi] map to [0, 1]; signed ones to [-1, 1].
ANGLE_SCALE_RAD = math.pi

# Physical clip ranges (the Box bounds before scaling).
#: Farther than any arena the envs build (a 50 km box side).
MAX_DISTANCE_M = 100_000.0
#: Far faster than any fighter model flies (relative speeds double it).
MAX_SPEED_MPS = 1_500.0
MIN_ALTITUDE_M = -1_000.0
MAX_ALTITUDE_M = 30_000.0
MAX_LOAD_FACTOR_G = 30.0


@dataclass(frozen=True)
class Field:
    name: str
    unit: str
    low: float
    high: float
    scale: float
    get: Callable[[SeatView], float]


def _wrap_pi(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def _horizontal_speed(v_e: float, v_n: float) -> float:
    return math.hypot(v_e, v_n)


_D, _S = MAX_DISTANCE_M, MAX_SPEED_MPS

EGOCENTRIC: tuple[Field, ...] = (
    Field(
        "target_x_body", "m", -_D, _D, DISTANCE_SCALE_M, lambda v: v.geometry.rel_position_body_m[0]
    ),
    Field(
        "target_y_body", "m", -_D, _D, DISTANCE_SCALE_M, lambda v: v.geometry.rel_position_body_m[1]
    ),
    Field(
        "target_z_body", "m", -_D, _D, DISTANCE_SCALE_M, lambda v: v.geometry.rel_position_body_m[2]
    ),
    Field(
        "target_vx_body",
        "m/s",
        -_S,
        _S,
        SPEED_SCALE_MPS,
        lambda v: v.geometry.rel_velocity_body_mps[0],
    ),
    Field(
        "target_vy_body",
        "m/s",
        -_S,
        _S,
        SPEED_SCALE_MPS,
        lambda v: v.geometry.rel_velocity_body_mps[1],
    ),
    Field(
        "target_vz_body",
        "m/s",
        -_S,
        _S,
        SPEED_SCALE_MPS,
        lambda v: v.geometry.rel_velocity_body_mps[2],
    ),
    Field("range", "m", 0.0, _D, DISTANCE_SCALE_M, lambda v: v.geometry.range_m),
    Field("aspect_angle", "rad", 0.0, math.pi, ANGLE_SCALE_RAD, lambda v: v.geometry.aa_rad),
    Field(
        "antenna_train_angle", "rad", 0.0, math.pi, ANGLE_SCALE_RAD, lambda v: v.geometry.ata_rad
    ),
    Field("closure_rate", "m/s", -_S, _S, SPEED_SCALE_MPS, lambda v: v.geometry.closure_mps),
    Field("airspeed", "m/s", 0.0, _S, SPEED_SCALE_MPS, lambda v: v.own.airspeed_mps),
    Field(
        "altitude",
        "m",
        MIN_ALTITUDE_M,
        MAX_ALTITUDE_M,
        ALTITUDE_SCALE_M,
        lambda v: v.own.altitude_m,
    ),
    Field("vertical_speed", "m/s", -_S, _S, SPEED_SCALE_MPS, lambda v: v.own.v_up_mps),
    Field("alpha", "rad", -math.pi, math.pi, ALPHA_SCALE_RAD, lambda v: v.own.alpha_rad),
    Field(
        "load_factor",
        "g",
        -MAX_LOAD_FACTOR_G,
        MAX_LOAD_FACTOR_G,
        LOAD_FACTOR_SCALE_G,
        lambda v: v.own.load_factor_g,
    ),
    Field("sin_roll", "-", -1.0, 1.0, 1.0, lambda v: math.sin(v.own.roll_rad)),
    Field("cos_roll", "-", -1.0, 1.0, 1.0, lambda v: math.cos(v.own.roll_rad)),
    Field("sin_pitch", "-", -1.0, 1.0, 1.0, lambda v: math.sin(v.own.pitch_rad)),
    Field("cos_pitch", "-", -1.0, 1.0, 1.0, lambda v: math.cos(v.own.pitch_rad)),
    Field("own_rounds", "fraction", 0.0, 1.0, 1.0, lambda v: v.own_rounds_fraction),
    Field("own_health", "fraction", 0.0, 1.0, 1.0, lambda v: v.own_health),
    Field("target_rounds", "fraction", 0.0, 1.0, 1.0, lambda v: v.target_rounds_fraction),
    Field("target_health", "fraction", 0.0, 1.0, 1.0, lambda v: v.target_health),
)

PAPER: tuple[Field, ...] = (
    Field(
        "own_roll", "rad", -math.pi, math.pi, ANGLE_SCALE_RAD, lambda v: _wrap_pi(v.own.roll_rad)
    ),
    Field(
        "own_pitch",
        "rad",
        -0.5 * math.pi,
        0.5 * math.pi,
        ANGLE_SCALE_RAD,
        lambda v: v.own.pitch_rad,
    ),
    Field(
        "own_heading", "rad", -math.pi, math.pi, ANGLE_SCALE_RAD, lambda v: _wrap_pi(v.own.yaw_rad)
    ),
    Field(
        "target_roll",
        "rad",
        -math.pi,
        math.pi,
        ANGLE_SCALE_RAD,
        lambda v: _wrap_pi(v.target.roll_rad),
    ),
    Field(
        "target_pitch",
        "rad",
        -0.5 * math.pi,
        0.5 * math.pi,
        ANGLE_SCALE_RAD,
        lambda v: v.target.pitch_rad,
    ),
    Field(
        "target_heading",
        "rad",
        -math.pi,
        math.pi,
        ANGLE_SCALE_RAD,
        lambda v: _wrap_pi(v.target.yaw_rad),
    ),
    Field(
        "own_horizontal_speed",
        "m/s",
        0.0,
        _S,
        SPEED_SCALE_MPS,
        lambda v: _horizontal_speed(v.own.v_east_mps, v.own.v_north_mps),
    ),
    Field("own_vertical_speed", "m/s", -_S, _S, SPEED_SCALE_MPS, lambda v: v.own.v_up_mps),
    Field(
        "target_horizontal_speed",
        "m/s",
        0.0,
        _S,
        SPEED_SCALE_MPS,
        lambda v: _horizontal_speed(v.target.v_east_mps, v.target.v_north_mps),
    ),
    Field("target_vertical_speed", "m/s", -_S, _S, SPEED_SCALE_MPS, lambda v: v.target.v_up_mps),
    Field("own_rounds", "fraction", 0.0, 1.0, 1.0, lambda v: v.own_rounds_fraction),
    Field("own_east", "m", -_D, _D, DISTANCE_SCALE_M, lambda v: v.own.east_m),
    Field("own_north", "m", -_D, _D, DISTANCE_SCALE_M, lambda v: v.own.north_m),
    Field(
        "own_altitude",
        "m",
        MIN_ALTITUDE_M,
        MAX_ALTITUDE_M,
        ALTITUDE_SCALE_M,
        lambda v: v.own.altitude_m,
    ),
    Field("target_east", "m", -_D, _D, DISTANCE_SCALE_M, lambda v: v.target.east_m),
    Field("target_north", "m", -_D, _D, DISTANCE_SCALE_M, lambda v: v.target.north_m),
    Field(
        "target_altitude",
        "m",
        MIN_ALTITUDE_M,
        MAX_ALTITUDE_M,
        ALTITUDE_SCALE_M,
        lambda v: v.target.altitude_m,
    ),
)

#: Body rates: the F-16 rolls at up to ~5 rad/s; clipped far beyond any controlled flight.
MAX_BODY_RATE_RPS = 10.0
BODY_RATE_SCALE_RPS = math.pi
#: Sideslip: the same +-0.5 rad scale as alpha.
SIDESLIP_SCALE_RAD = ALPHA_SCALE_RAD


def _last_action(index: int) -> Callable[[SeatView], float]:
    return lambda v: v.own_last_action[index]


#: ``egocentric`` plus what the autopilot's inner loops act on and a memoryless policy cannot
#: infer from one frame: body rates (the roll loop is a roll-rate command), sideslip (the
#: rudder loop), the gun angle (nose, not velocity, against the LOS: where the gun points)
#: and the action flown last step (a proxy for the PID integrators and the stick position).
EXTENDED: tuple[Field, ...] = EGOCENTRIC + (
    Field("roll_rate", "rad/s", -MAX_BODY_RATE_RPS, MAX_BODY_RATE_RPS, BODY_RATE_SCALE_RPS,
          lambda v: v.own.roll_rate_rps),
    Field("pitch_rate", "rad/s", -MAX_BODY_RATE_RPS, MAX_BODY_RATE_RPS, BODY_RATE_SCALE_RPS,
          lambda v: v.own.pitch_rate_rps),
    Field("yaw_rate", "rad/s", -MAX_BODY_RATE_RPS, MAX_BODY_RATE_RPS, BODY_RATE_SCALE_RPS,
          lambda v: v.own.yaw_rate_rps),
    Field("sideslip", "rad", -math.pi, math.pi, SIDESLIP_SCALE_RAD, lambda v: v.own.beta_rad),
    Field("gun_angle", "rad", 0.0, math.pi, ANGLE_SCALE_RAD, lambda v: v.geometry.gun_angle_rad),
) + tuple(
    Field(f"last_{name}", "-", -1.0, 1.0, 1.0, _last_action(i))
    for i, name in enumerate(("throttle", "speedbrake", "elevator", "rudder", "aileron"))
)

#: Fine boresight angles are clipped here (rad, 20 deg): past it the coarse fields say enough.
MAX_BORESIGHT_RAD = 0.35
#: ... and scaled by the gun cone's half angle (2 deg): a degree off the nose is 0.5.
BORESIGHT_SCALE_RAD = 0.035
#: Line-of-sight rates (rad/s): a 9 g turn at 150 m/s is 0.6 rad/s; scaled by 0.1 rad/s.
MAX_LOS_RATE_RPS = 1.0
LOS_RATE_SCALE_RPS = 0.1


def _boresight_elevation(v: SeatView) -> float:
    """The target above the nose in the body's x-z plane (the pitch axis's error), + up;
    ``Geometry.los_elevation_rad`` is above the x-y plane instead (cos(azimuth) apart)."""
    x, _, z = v.geometry.rel_position_body_m
    return math.atan2(-z, max(x, 1e-6))  # body z is down


def _los_rate(axis: int) -> Callable[[SeatView], float]:
    """A body-axis component of the line of sight's inertial rotation, r x v / |r|^2."""
    def get(v: SeatView) -> float:
        g = v.geometry
        return line_of_sight_rate(g.rel_position_body_m, g.rel_velocity_body_mps)[axis]
    return get


#: ``extended`` plus what gun tracking acts on, at its scale: where the target sits off the
#: nose (degrees, where the egocentric fields give it in units of 10 km: at 500 m one degree
#: is 0.0009 of them) and how fast the line of sight turns about the body's pitch and yaw
#: axes (the nose must turn at that rate to stay on; the autopilot feeds it forward).
GUNNERY: tuple[Field, ...] = EXTENDED + (
    Field("boresight_elevation", "rad", -MAX_BORESIGHT_RAD, MAX_BORESIGHT_RAD,
          BORESIGHT_SCALE_RAD, _boresight_elevation),
    Field("boresight_azimuth", "rad", -MAX_BORESIGHT_RAD, MAX_BORESIGHT_RAD,
          BORESIGHT_SCALE_RAD, lambda v: v.geometry.los_azimuth_rad),
    Field("los_rate_pitch", "rad/s", -MAX_LOS_RATE_RPS, MAX_LOS_RATE_RPS, LOS_RATE_SCALE_RPS,
          _los_rate(1)),
    Field("los_rate_yaw", "rad/s", -MAX_LOS_RATE_RPS, MAX_LOS_RATE_RPS, LOS_RATE_SCALE_RPS,
          _los_rate(2)),
)

#: ``gunnery`` plus the target's energy: its calibrated airspeed and load factor. Why: an
#: opponent that pulls full aft stick fails mostly by over-stressing, when such a pull meets
#: a high calibrated airspeed (against the shipped clone, a clone above 220 m/s CAS failed
#: within 10 s 18-44 % of the time, one at 160-200 m/s 5 %), and neither is in ``gunnery``:
#: closure and aspect give the target's speed only together with the geometry, its load
#: factor not at all.
ENERGY: tuple[Field, ...] = GUNNERY + (
    Field("target_calibrated_airspeed", "m/s", 0.0, _S, SPEED_SCALE_MPS,
          lambda v: v.target.calibrated_airspeed_mps),
    Field("target_load_factor", "g", -MAX_LOAD_FACTOR_G, MAX_LOAD_FACTOR_G, LOAD_FACTOR_SCALE_G,
          lambda v: v.target.load_factor_g),
)

PRESETS: dict[str, tuple[Field, ...]] = {
    "egocentric": EGOCENTRIC, "extended": EXTENDED, "gunnery": GUNNERY, "energy": ENERGY,
    "paper": PAPER}


def get_preset(name: str) -> tuple[Field, ...]:
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(
            f"unknown observation preset {name!r} (available: {', '.join(PRESETS)})"
        ) from None


class ObservationBuilder:
    """Turns a :class:`SeatView` into a float32 vector for one preset."""

    def __init__(self, preset: str) -> None:
        self.preset = preset
        self.fields = get_preset(preset)
        self.names = tuple(f.name for f in self.fields)
        # (getter, low, high, 1 / scale) per field, as Python floats: for ~25 numbers a
        # Python loop and one array beats numpy's ufuncs on a small array, and the call
        # runs twice per env step (the env step's Python time also slows JSBSim's own).
        self._plan = tuple((f.get, float(f.low), float(f.high), 1.0 / f.scale)
                           for f in self.fields)
        low = np.array([f.low / f.scale for f in self.fields], dtype=np.float32)
        high = np.array([f.high / f.scale for f in self.fields], dtype=np.float32)
        self.space = spaces.Box(low=low, high=high, dtype=np.float32)

    def __call__(self, view: SeatView) -> np.ndarray:
        out = []
        for get, low, high, inv_scale in self._plan:
            x = get(view)
            if x != x:
                # NaN: the simulator flags a non-finite state and the engagement ends on it,
                # but the observation must stay inside its Box regardless (infinities clip).
                x = 0.0
            out.append((low if x < low else (high if x > high else x)) * inv_scale)
        return np.array(out, dtype=np.float32)


def describe_preset(name: str) -> str:
    """A Markdown table of a preset: index, field, unit, physical range, scale, Box range."""
    lines = [
        "| index | field | unit | physical range | scale | observation range |",
        "|---|---|---|---|---|---|",
    ]
    for i, f in enumerate(get_preset(name)):
        lines.append(
            f"| {i} | {f.name} | {f.unit} | [{f.low:g}, {f.high:g}] | {f.scale:g} |"
            f" [{f.low / f.scale:.4g}, {f.high / f.scale:.4g}] |"
        )
    return "\n".join(lines)


# -- policy files ------------------------------------------------------------------------------
#: Metadata keys a policy trained on these observations carries, so that whoever loads it can
#: check it sees what it was trained on (a mismatch is garbage in, garbage out).
OBSERVATION_PRESET_KEY = "observation_preset"
OBSERVATION_FIELDS_KEY = "observation_fields"
ACTION_FIELDS_KEY = "action_fields"


def observation_metadata(preset: str) -> dict:
    """The metadata a policy trained on ``preset`` observations must carry."""
    from flightcombat.jsbsim_env.actions import ACTION_FIELDS

    return {
        OBSERVATION_PRESET_KEY: preset,
        OBSERVATION_FIELDS_KEY: [f.name for f in get_preset(preset)],
        ACTION_FIELDS_KEY: list(ACTION_FIELDS),
    }


def check_observation_metadata(metadata: dict, preset: str, source: str) -> None:
    """Raise ``ValueError`` unless ``metadata`` says the policy was trained on ``preset``."""
    expected = observation_metadata(preset)
    missing = [k for k in expected if k not in metadata]
    if missing:
        raise ValueError(
            f"{source}: the policy's metadata lacks {', '.join(missing)}, so nothing says it"
            f" was trained on the {preset!r} observations; re-save it with"
            " flightcombat.jsbsim_env.observations.observation_metadata(preset)"
        )
    if metadata[OBSERVATION_PRESET_KEY] != preset:
        raise ValueError(
            f"{source}: the policy was trained on the {metadata[OBSERVATION_PRESET_KEY]!r}"
            f" observation preset, this env uses {preset!r}; set the env's observation to"
            f" {metadata[OBSERVATION_PRESET_KEY]!r} or use a policy trained on {preset!r}"
        )
    for key in (OBSERVATION_FIELDS_KEY, ACTION_FIELDS_KEY):
        if list(metadata[key]) != expected[key]:
            raise ValueError(
                f"{source}: the policy's {key} {list(metadata[key])} differ from this env's"
                f" {expected[key]}: it was trained on another version of the env"
            )
