"""Hand-checked AA/ATA geometry: tail chase, head-on, beam, and both sides."""

import math

import pytest

from flightcombat.jsbsim_env.geometry import pair_geometry, relative_geometry
from flightcombat.jsbsim_env.simulator import AircraftState

D = math.degrees


def aircraft(e, n, u, heading_deg, speed=250.0, pitch_deg=0.0, roll_deg=0.0):
    h = math.radians(heading_deg)
    p = math.radians(pitch_deg)
    return AircraftState(
        east_m=e,
        north_m=n,
        up_m=u,
        v_east_mps=speed * math.cos(p) * math.sin(h),
        v_north_mps=speed * math.cos(p) * math.cos(h),
        v_up_mps=speed * math.sin(p),
        roll_rad=math.radians(roll_deg),
        pitch_rad=p,
        yaw_rad=h,
        altitude_m=u,
    )


def test_tail_chase():
    own = aircraft(0, 0, 5000, 0, speed=300)
    tgt = aircraft(0, 1000, 5000, 0, speed=250)
    g = relative_geometry(own, tgt)
    assert g.range_m == pytest.approx(1000)
    assert D(g.ata_rad) == pytest.approx(0, abs=1e-6)
    assert D(g.aa_rad) == pytest.approx(0, abs=1e-6)
    assert g.closure_mps == pytest.approx(50)
    assert g.rel_position_body_m == pytest.approx((1000, 0, 0), abs=1e-6)
    assert g.rel_velocity_body_mps == pytest.approx((-50, 0, 0), abs=1e-6)
    # ... and the target sees us dead astern, pointing at it.
    back = relative_geometry(tgt, own)
    assert D(back.ata_rad) == pytest.approx(180, abs=1e-6)
    assert D(back.aa_rad) == pytest.approx(180, abs=1e-6)


def test_head_on():
    own = aircraft(0, 0, 5000, 90)
    tgt = aircraft(2000, 0, 5000, 270)
    g = relative_geometry(own, tgt)
    assert D(g.ata_rad) == pytest.approx(0, abs=1e-6)
    assert D(g.aa_rad) == pytest.approx(180, abs=1e-6)
    assert g.closure_mps == pytest.approx(500)


@pytest.mark.parametrize("side, azimuth_deg", [(1, 90), (-1, -90)])
def test_beam_on_both_sides(side, azimuth_deg):
    # Line abreast, same heading: the target sits on our wing.
    own = aircraft(0, 0, 5000, 0)
    tgt = aircraft(side * 1500, 0, 5000, 0)  # line abreast, same heading
    g = relative_geometry(own, tgt)
    assert D(g.ata_rad) == pytest.approx(90, abs=1e-6)
    assert D(g.aa_rad) == pytest.approx(90, abs=1e-6)
    assert D(g.los_azimuth_rad) == pytest.approx(azimuth_deg, abs=1e-6)
    assert g.rel_position_body_m[1] == pytest.approx(side * 1500, abs=1e-6)


@pytest.mark.parametrize("side", [1, -1])
def test_beam_aspect_target_crossing(side):
    # Target 2 km ahead, crossing at right angles: ATA 0, AA 90 whichever way it crosses.
    own = aircraft(0, 0, 5000, 0)
    tgt = aircraft(0, 2000, 5000, 90 if side > 0 else 270)
    g = relative_geometry(own, tgt)
    assert D(g.ata_rad) == pytest.approx(0, abs=1e-6)
    assert D(g.aa_rad) == pytest.approx(90, abs=1e-6)
    assert g.closure_mps == pytest.approx(250)  # we close at our own speed


def test_target_above_in_a_bank():
    # Own aircraft banked 90 deg right: a target straight "up" in the world is on its left wing.
    own = aircraft(0, 0, 5000, 0, roll_deg=90)
    tgt = aircraft(0, 0, 6000, 0)
    g = relative_geometry(own, tgt)
    x, y, z = g.rel_position_body_m
    assert x == pytest.approx(0, abs=1e-6)
    assert y == pytest.approx(-1000, abs=1e-6)
    assert z == pytest.approx(0, abs=1e-6)
    assert D(g.gun_angle_rad) == pytest.approx(90, abs=1e-6)


def test_gun_angle_follows_the_nose_not_the_velocity():
    own = aircraft(0, 0, 5000, 0, pitch_deg=0)
    own.pitch_rad = math.radians(10)  # nose 10 deg up, velocity level (alpha)
    tgt = aircraft(0, 1000, 5000, 0)
    g = relative_geometry(own, tgt)
    assert D(g.ata_rad) == pytest.approx(0, abs=1e-6)
    assert D(g.gun_angle_rad) == pytest.approx(10, abs=1e-6)
    assert D(g.los_elevation_rad) == pytest.approx(-10, abs=1e-6)


def test_pair_geometry_is_symmetric():
    a = aircraft(100, -300, 4000, 30, pitch_deg=5, roll_deg=20)
    b = aircraft(2100, 900, 4500, 200, pitch_deg=-3, roll_deg=-40)
    g_ab, g_ba = pair_geometry(a, b)
    assert g_ab == relative_geometry(a, b)
    assert g_ba == relative_geometry(b, a)
    assert g_ab.range_m == g_ba.range_m
    assert g_ab.closure_mps == pytest.approx(g_ba.closure_mps)
