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


def enu_to_body(state: AircraftState, east: float, north: float, up: float
                ) -> tuple[float, float, float]:
    """Rotate an ENU vector into the aircraft's body axes (x forward, y right, z down).

    Uses the 3-2-1 (yaw, pitch, roll) Euler sequence from the local NED frame.
    """
    n, e, d = north, east, -up
    cphi, sphi = math.cos(state.roll_rad), math.sin(state.roll_rad)
    cth, sth = math.cos(state.pitch_rad), math.sin(state.pitch_rad)
    cpsi, spsi = math.cos(state.yaw_rad), math.sin(state.yaw_rad)
    # Rotate by yaw, then pitch, then roll (DCM rows of NED -> body).
    x = cth * cpsi * n + cth * spsi * e - sth * d
    y = ((sphi * sth * cpsi - cphi * spsi) * n + (sphi * sth * spsi + cphi * cpsi) * e
         + sphi * cth * d)
    z = ((cphi * sth * cpsi + sphi * spsi) * n + (cphi * sth * spsi - sphi * cpsi) * e
         + cphi * cth * d)
    return x, y, z


def nose_enu(state: AircraftState) -> tuple[float, float, float]:
    """Unit vector of the body x axis (the nose, the gun line) in ENU."""
    cth = math.cos(state.pitch_rad)
    return (cth * math.sin(state.yaw_rad), cth * math.cos(state.yaw_rad),
            math.sin(state.pitch_rad))


def _angle(ax: float, ay: float, az: float, an: float, bx: float, by: float, bz: float,
           bn: float) -> float:
    if an < _MIN_SPEED_MPS or bn < _MIN_RANGE_M:
        return 0.5 * math.pi
    c = (ax * bx + ay * by + az * bz) / (an * bn)
    return math.acos(min(1.0, max(-1.0, c)))


def relative_geometry(own: AircraftState, target: AircraftState) -> Geometry:
    """Geometry of ``target`` as seen from ``own`` (see the module docstring)."""
    rx, ry, rz = target.east_m - own.east_m, target.north_m - own.north_m, target.up_m - own.up_m
    rng = math.sqrt(rx * rx + ry * ry + rz * rz)
    vx, vy, vz = (target.v_east_mps - own.v_east_mps, target.v_north_mps - own.v_north_mps,
                  target.v_up_mps - own.v_up_mps)
    closure = -(rx * vx + ry * vy + rz * vz) / rng if rng > _MIN_RANGE_M else 0.0
    ov = (own.v_east_mps, own.v_north_mps, own.v_up_mps)
    tv = (target.v_east_mps, target.v_north_mps, target.v_up_mps)
    ov_n = math.sqrt(ov[0] ** 2 + ov[1] ** 2 + ov[2] ** 2)
    tv_n = math.sqrt(tv[0] ** 2 + tv[1] ** 2 + tv[2] ** 2)
    ata = _angle(*ov, ov_n, rx, ry, rz, rng)
    aa = _angle(*tv, tv_n, rx, ry, rz, rng)
    nx, ny, nz = nose_enu(own)
    gun = _angle(nx, ny, nz, 1.0, rx, ry, rz, rng)
    bx, by, bz = enu_to_body(own, rx, ry, rz)
    if rng > _MIN_RANGE_M:
        az = math.atan2(by, bx)
        el = math.atan2(-bz, math.hypot(bx, by))
    else:
        az = el = 0.0
    return Geometry(
        range_m=rng,
        closure_mps=closure,
        ata_rad=ata,
        aa_rad=aa,
        gun_angle_rad=gun,
        los_azimuth_rad=az,
        los_elevation_rad=el,
        rel_position_body_m=(bx, by, bz),
        rel_velocity_body_mps=enu_to_body(own, vx, vy, vz),
    )
