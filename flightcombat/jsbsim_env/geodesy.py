"""WGS84 geodetic -> ECEF -> local East-North-Up, exactly (no flat-earth approximation).

The arena has a geodetic origin; every aircraft position is expressed in the ENU frame tangent
to the ellipsoid at that origin. Velocities come out of JSBSim in the local North-East-Down
frame *at the aircraft*, which is rotated from the origin's frame by the arc between them
(about 0.16 mrad per km); :meth:`EnuFrame.ned_velocity_to_enu` applies that rotation too.

Scalar ``math`` is used on purpose: for one point at a time it is ~10x faster than numpy.
"""

from __future__ import annotations

import math

#: WGS84 semi-major axis (m) and flattening, from NIMA TR8350.2.
WGS84_A_M = 6378137.0
WGS84_F = 1.0 / 298.257223563
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)


def geodetic_to_ecef(lat_rad: float, lon_rad: float, alt_m: float) -> tuple[float, float, float]:
    """ECEF coordinates (m) of a WGS84 geodetic point (altitude above the ellipsoid)."""
    sin_lat = math.sin(lat_rad)
    cos_lat = math.cos(lat_rad)
    n = WGS84_A_M / math.sqrt(1.0 - WGS84_E2 * sin_lat * sin_lat)
    return (
        (n + alt_m) * cos_lat * math.cos(lon_rad),
        (n + alt_m) * cos_lat * math.sin(lon_rad),
        (n * (1.0 - WGS84_E2) + alt_m) * sin_lat,
    )


def ecef_to_geodetic(x_m: float, y_m: float, z_m: float) -> tuple[float, float, float]:
    """Inverse of :func:`geodetic_to_ecef` (Bowring's iteration, converged to < 1 mm)."""
    lon = math.atan2(y_m, x_m)
    p = math.hypot(x_m, y_m)
    lat = math.atan2(z_m, p * (1.0 - WGS84_E2))
    alt = 0.0
    for _ in range(6):
        sin_lat = math.sin(lat)
        n = WGS84_A_M / math.sqrt(1.0 - WGS84_E2 * sin_lat * sin_lat)
        alt = p / math.cos(lat) - n
        lat = math.atan2(z_m, p * (1.0 - WGS84_E2 * n / (n + alt)))
    return lat, lon, alt


def _enu_rotation(lat_rad: float, lon_rad: float) -> tuple[tuple[float, float, float], ...]:
    """Rows of the ECEF -> ENU rotation at a geodetic point."""
    sl, cl = math.sin(lat_rad), math.cos(lat_rad)
    so, co = math.sin(lon_rad), math.cos(lon_rad)
    return (
        (-so, co, 0.0),
        (-sl * co, -sl * so, cl),
        (cl * co, cl * so, sl),
    )


class EnuFrame:
    """A local East-North-Up frame tangent to WGS84 at a geodetic origin."""

    __slots__ = ("lat0_rad", "lon0_rad", "alt0_m", "_origin_ecef", "_rot")

    def __init__(self, lat0_rad: float, lon0_rad: float, alt0_m: float = 0.0) -> None:
        self.lat0_rad = lat0_rad
        self.lon0_rad = lon0_rad
        self.alt0_m = alt0_m
        self._origin_ecef = geodetic_to_ecef(lat0_rad, lon0_rad, alt0_m)
        self._rot = _enu_rotation(lat0_rad, lon0_rad)

    def geodetic_to_enu(
        self, lat_rad: float, lon_rad: float, alt_m: float
    ) -> tuple[float, float, float]:
        x, y, z = geodetic_to_ecef(lat_rad, lon_rad, alt_m)
        ox, oy, oz = self._origin_ecef
        dx, dy, dz = x - ox, y - oy, z - oz
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = self._rot
        return (
            r00 * dx + r01 * dy + r02 * dz,
            r10 * dx + r11 * dy + r12 * dz,
            r20 * dx + r21 * dy + r22 * dz,
        )

    def enu_to_geodetic(
        self, east_m: float, north_m: float, up_m: float
    ) -> tuple[float, float, float]:
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = self._rot
        ox, oy, oz = self._origin_ecef
        # The rotation is orthonormal: its inverse is its transpose.
        x = ox + r00 * east_m + r10 * north_m + r20 * up_m
        y = oy + r01 * east_m + r11 * north_m + r21 * up_m
        z = oz + r02 * east_m + r12 * north_m + r22 * up_m
        return ecef_to_geodetic(x, y, z)

    def position_velocity_to_enu(
        self, lat_rad: float, lon_rad: float, alt_m: float,
        v_north: float, v_east: float, v_down: float,
    ) -> tuple[float, float, float, float, float, float]:
        """:meth:`geodetic_to_enu` and :meth:`ned_velocity_to_enu` of one point at once, bit
        for bit: the simulator reads both every step, and they share their trigonometry."""
        sl, cl = math.sin(lat_rad), math.cos(lat_rad)
        so, co = math.sin(lon_rad), math.cos(lon_rad)
        n = WGS84_A_M / math.sqrt(1.0 - WGS84_E2 * sl * sl)
        ox, oy, oz = self._origin_ecef
        dx = (n + alt_m) * cl * co - ox
        dy = (n + alt_m) * cl * so - oy
        dz = (n * (1.0 - WGS84_E2) + alt_m) * sl - oz
        e, nn, u = v_east, v_north, -v_down
        x = -so * e + (-sl * co) * nn + (cl * co) * u
        y = co * e + (-sl * so) * nn + (cl * so) * u
        z = 0.0 * e + cl * nn + sl * u
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = self._rot
        return (
            r00 * dx + r01 * dy + r02 * dz,
            r10 * dx + r11 * dy + r12 * dz,
            r20 * dx + r21 * dy + r22 * dz,
            r00 * x + r01 * y + r02 * z,
            r10 * x + r11 * y + r12 * z,
            r20 * x + r21 * y + r22 * z,
        )

    def ned_velocity_to_enu(
        self, lat_rad: float, lon_rad: float, v_north: float, v_east: float, v_down: float
    ) -> tuple[float, float, float]:
        """Rotate a velocity given in the local NED frame at (lat, lon) into this frame."""
        # local ENU -> ECEF (transpose of the local rotation), then ECEF -> origin ENU.
        e, n, u = v_east, v_north, -v_down
        (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = _enu_rotation(lat_rad, lon_rad)
        x = a00 * e + a10 * n + a20 * u
        y = a01 * e + a11 * n + a21 * u
        z = a02 * e + a12 * n + a22 * u
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = self._rot
        return (
            r00 * x + r01 * y + r02 * z,
            r10 * x + r11 * y + r12 * z,
            r20 * x + r21 * y + r22 * z,
        )
