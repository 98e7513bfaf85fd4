"""Within-visual-range geometry between two aircraft.

Definitions (angles unsigned, in [0, pi], unless said otherwise):

- line of sight (LOS): the vector from own aircraft to the target, ``r = p_target - p_own``.
- antenna-train angle (ATA): angle between own velocity and the LOS. 0 = pointing at the
  target, pi = pointing away.
- aspect angle (AA): angle between the target's tail direction and the LOS from the target
  back to own aircraft; equivalently the angle between the target's velocity and ``r``.
  0 = own aircraft sits right behind the target, pi = the target points straight at it.
- gun angle: angle between own *nose* (body x axis) and the LOS; the gun fires along the nose.
- closure rate: ``-d|r|/dt``, positive while the range shrinks.
- LOS in the body frame: the unit LOS in own body axes (x forward, y right, z down), and its
  azimuth (positive right) and elevation (positive up), signed.

Everything is scalar ``math``: for two aircraft it is ~10x faster than numpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from flightcombat.jsbsim_env.simulator import AircraftState

#: Below this range (m) the LOS direction is undefined; angles are reported as 0.
_MIN_RANGE_M = 1e-6
#: Below this speed (m/s) a velocity direction is undefined; angles against it are pi/2.
_MIN_SPEED_MPS = 1e-6


@dataclass(slots=True)
class Geometry:
    range_m: float
    closure_mps: float
    ata_rad: float
    aa_rad: float
    gun_angle_rad: float
    los_azimuth_rad: float
    los_elevation_rad: float
    #: Target position relative to own aircraft, in own body axes (x fwd, y right, z down).
    rel_position_body_m: tuple[float, float, float]
    #: Target velocity relative to own aircraft, in own body axes.
    rel_velocity_body_mps: tuple[float, float, float]


#: Below this squared range (m^2) the line of sight has no direction, hence no rotation.
_MIN_LOS_RATE_RANGE2_M2 = 1.0


def line_of_sight_rate(
    r: tuple[float, float, float], v: tuple[float, float, float]
) -> tuple[float, float, float]:
    """Angular velocity (rad/s) of the direction of ``r`` moving at ``v``: ``r x v / |r|^2``,
    in whatever axes ``r`` and ``v`` share; zero closer than 1 m."""
    (x, y, z), (u, w, q) = r, v
    d2 = x * x + y * y + z * z
    if d2 < _MIN_LOS_RATE_RANGE2_M2:
        return (0.0, 0.0, 0.0)
    return ((y * q - z * w) / d2, (z * u - x * q) / d2, (x * w - y * u) / d2)


def body_dcm(state: AircraftState) -> tuple[float, ...]:
    """Rows of the NED -> body rotation (3-2-1 yaw, pitch, roll Euler sequence), flat."""
    cphi, sphi = math.cos(state.roll_rad), math.sin(state.roll_rad)
    cth, sth = math.cos(state.pitch_rad), math.sin(state.pitch_rad)
    cpsi, spsi = math.cos(state.yaw_rad), math.sin(state.yaw_rad)
    return (
        cth * cpsi,
        cth * spsi,
        -sth,
        sphi * sth * cpsi - cphi * spsi,
        sphi * sth * spsi + cphi * cpsi,
        sphi * cth,
        cphi * sth * cpsi + sphi * spsi,
        cphi * sth * spsi - sphi * cpsi,
        cphi * cth,
    )


def _to_body(
    m: tuple[float, ...], east: float, north: float, up: float
) -> tuple[float, float, float]:
    n, e, d = north, east, -up
    return (
        m[0] * n + m[1] * e + m[2] * d,
        m[3] * n + m[4] * e + m[5] * d,
        m[6] * n + m[7] * e + m[8] * d,
    )


def enu_to_body(
    state: AircraftState, east: float, north: float, up: float
) -> tuple[float, float, float]:
    """Rotate an ENU vector into the aircraft's body axes (x forward, y right, z down)."""
    return _to_body(body_dcm(state), east, north, up)


def nose_enu(state: AircraftState) -> tuple[float, float, float]:
    """Unit vector of the body x axis (the nose, the gun line) in ENU."""
    cth = math.cos(state.pitch_rad)
    return (cth * math.sin(state.yaw_rad), cth * math.cos(state.yaw_rad), math.sin(state.pitch_rad))


def _cos_angle(
    ax: float, ay: float, az: float, an: float, bx: float, by: float, bz: float, bn: float
) -> float:
    """Angle between two vectors given their norms; pi/2 when either is degenerate."""
    if an < _MIN_SPEED_MPS or bn < _MIN_RANGE_M:
        return 0.5 * math.pi
    c = (ax * bx + ay * by + az * bz) / (an * bn)
    return math.acos(1.0 if c > 1.0 else (-1.0 if c < -1.0 else c))


def _one_way(
    own: AircraftState,
    m: tuple[float, ...],
    rx: float,
    ry: float,
    rz: float,
    rng: float,
    vx: float,
    vy: float,
    vz: float,
    own_speed: float,
    target_speed: float,
    tv: tuple[float, float, float],
    closure: float,
) -> Geometry:
    ata = _cos_angle(own.v_east_mps, own.v_north_mps, own.v_up_mps, own_speed, rx, ry, rz, rng)
    aa = _cos_angle(tv[0], tv[1], tv[2], target_speed, rx, ry, rz, rng)
    # The nose is the first row of the DCM, expressed back in ENU (n, e, d) -> (e, n, -d).
    gun = _cos_angle(m[1], m[0], -m[2], 1.0, rx, ry, rz, rng)
    bx, by, bz = _to_body(m, rx, ry, rz)
    if rng > _MIN_RANGE_M:
        az = math.atan2(by, bx)
        el = math.atan2(-bz, math.hypot(bx, by))
    else:
        az = el = 0.0
    return Geometry(rng, closure, ata, aa, gun, az, el, (bx, by, bz), _to_body(m, vx, vy, vz))


def pair_geometry(a: AircraftState, b: AircraftState) -> tuple[Geometry, Geometry]:
    """(b seen from a, a seen from b), sharing the work both directions have in common."""
    rx, ry, rz = b.east_m - a.east_m, b.north_m - a.north_m, b.up_m - a.up_m
    rng = math.sqrt(rx * rx + ry * ry + rz * rz)
    vx, vy, vz = b.v_east_mps - a.v_east_mps, b.v_north_mps - a.v_north_mps, b.v_up_mps - a.v_up_mps
    closure = -(rx * vx + ry * vy + rz * vz) / rng if rng > _MIN_RANGE_M else 0.0
    va = (a.v_east_mps, a.v_north_mps, a.v_up_mps)
    vb = (b.v_east_mps, b.v_north_mps, b.v_up_mps)
    sa = math.sqrt(va[0] * va[0] + va[1] * va[1] + va[2] * va[2])
    sb = math.sqrt(vb[0] * vb[0] + vb[1] * vb[1] + vb[2] * vb[2])
    g_ab = _one_way(a, body_dcm(a), rx, ry, rz, rng, vx, vy, vz, sa, sb, vb, closure)
    g_ba = _one_way(b, body_dcm(b), -rx, -ry, -rz, rng, -vx, -vy, -vz, sb, sa, va, closure)
    return g_ab, g_ba


def relative_geometry(own: AircraftState, target: AircraftState) -> Geometry:
    """Geometry of ``target`` as seen from ``own`` (see the module docstring)."""
    return pair_geometry(own, target)[0]
