import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from flightcombat.jsbsim_env.geodesy import WGS84_A_M, EnuFrame, ecef_to_geodetic, geodetic_to_ecef


def test_equator_prime_meridian_is_on_the_x_axis():
    assert geodetic_to_ecef(0.0, 0.0, 0.0) == pytest.approx((WGS84_A_M, 0.0, 0.0))


def test_pole_uses_the_semi_minor_axis():
    x, y, z = geodetic_to_ecef(math.pi / 2, 0.0, 0.0)
    assert z == pytest.approx(6356752.314245, abs=1e-3)  # WGS84 b
    assert abs(x) < 1e-6 and abs(y) < 1e-6


def test_origin_maps_to_zero_and_up_is_up():
    f = EnuFrame(math.radians(37.0), math.radians(-116.0))
    assert f.geodetic_to_enu(f.lat0_rad, f.lon0_rad, 0.0) == pytest.approx((0, 0, 0), abs=1e-6)
    assert f.geodetic_to_enu(f.lat0_rad, f.lon0_rad, 1000.0) == pytest.approx(
        (0, 0, 1000), abs=1e-6
    )


def test_a_point_north_is_north_and_below_the_tangent_plane():
    f = EnuFrame(math.radians(37.0), math.radians(-116.0))
    # 10 km north along the meridian: the tangent plane lies above the ellipsoid there by
    # ~d^2 / (2 R) = 7.9 m, so the point's "up" is negative. A flat-earth guess says 0.
    e, n, u = f.enu_to_geodetic(0.0, 10_000.0, 0.0)
    east, north, up = f.geodetic_to_enu(e, n, 0.0)
    assert east == pytest.approx(0.0, abs=1e-6)
    assert north == pytest.approx(10_000.0, abs=0.1)
    assert up == pytest.approx(-7.85, abs=0.1)


@given(st.floats(-20_000, 20_000), st.floats(-20_000, 20_000), st.floats(0, 15_000))
def test_enu_round_trip(e, n, u):
    f = EnuFrame(math.radians(37.0), math.radians(-116.0))
    lat, lon, alt = f.enu_to_geodetic(e, n, u)
    assert f.geodetic_to_enu(lat, lon, alt) == pytest.approx((e, n, u), abs=1e-4)


@given(st.floats(-1.5, 1.5), st.floats(-3.1, 3.1), st.floats(-500, 20_000))
def test_ecef_round_trip(lat, lon, alt):
    back = ecef_to_geodetic(*geodetic_to_ecef(lat, lon, alt))
    assert back[0] == pytest.approx(lat, abs=1e-10)
    assert back[1] == pytest.approx(lon, abs=1e-10)
    assert back[2] == pytest.approx(alt, abs=1e-4)


def test_velocity_rotation_is_identity_at_the_origin_and_small_far_away():
    f = EnuFrame(math.radians(37.0), math.radians(-116.0))
    assert f.ned_velocity_to_enu(f.lat0_rad, f.lon0_rad, 100.0, 50.0, -10.0) == pytest.approx(
        (50.0, 100.0, 10.0), abs=1e-9
    )
    lat, lon, _ = f.enu_to_geodetic(0.0, 20_000.0, 0.0)
    e, n, u = f.ned_velocity_to_enu(lat, lon, 300.0, 0.0, 0.0)
    # 20 km north the local north tilts down by 20 km / R ~ 3.1 mrad in the origin frame.
    assert n == pytest.approx(300.0, abs=1e-2)
    assert u == pytest.approx(-300.0 * 20_000 / 6.37e6, rel=0.02)


@given(st.floats(-20_000, 20_000), st.floats(-20_000, 20_000), st.floats(0, 15_000),
       st.floats(-600, 600), st.floats(-600, 600), st.floats(-600, 600))
def test_position_and_velocity_at_once_equal_the_two_conversions_bit_for_bit(e, n, u, vn, ve, vd):
    f = EnuFrame(math.radians(37.0), math.radians(-116.0))
    lat, lon, alt = f.enu_to_geodetic(e, n, u)
    both = f.position_velocity_to_enu(lat, lon, alt, vn, ve, vd)
    assert both == f.geodetic_to_enu(lat, lon, alt) + f.ned_velocity_to_enu(lat, lon, vn, ve, vd)
