"""LIDAR ranges against known geometry and against an independent edge-by-edge reference."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flightcombat.dubins.geometry import (
    ObstacleLayout,
    beam_angles_rad,
    beams_are_paired,
    lidar_ranges_m,
)

EMPTY = ObstacleLayout()
BEAMS = beam_angles_rad(8)
FAR = 10_000.0  # a range cap beyond the arena diagonal, so that nothing is capped


def ranges(x, y, heading, layout=EMPTY, offsets=BEAMS, max_range=FAR):
    return lidar_ranges_m(np.array([x], float), np.array([y], float), np.array([heading], float),
                          layout, offsets, max_range)[0]


def reference_ranges(x, y, heading, layout, offsets, max_range):
    """Ray against every wall and rectangle edge as a segment: the smallest hit distance."""
    w, h = layout.width_m, layout.height_m
    edges = [((0, 0), (w, 0)), ((w, 0), (w, h)), ((w, h), (0, h)), ((0, h), (0, 0))]
    for x0, y0, x1, y1 in layout.rects_m:
        edges += [((x0, y0), (x1, y0)), ((x1, y0), (x1, y1)), ((x1, y1), (x0, y1)),
                  ((x0, y1), (x0, y0))]
    out = []
    for off in offsets:
        dx, dy = math.cos(heading + off), math.sin(heading + off)
        best = max_range
        for (ax, ay), (bx, by) in edges:
            ex, ey = bx - ax, by - ay
            den = dx * ey - dy * ex
            if abs(den) < 1e-15:
                continue
            # Solve p + t d = a + u e for t >= 0, u in [0, 1].
            t = ((ax - x) * ey - (ay - y) * ex) / den
            u = ((ax - x) * dy - (ay - y) * dx) / den
            if t >= 0 and -1e-12 <= u <= 1 + 1e-12:
                best = min(best, t)
        out.append(best)
    return np.array(out)


def test_empty_arena_from_the_centre():
    r = ranges(2000.0, 2000.0, 0.0)
    diag = 2000.0 * math.sqrt(2.0)
    np.testing.assert_allclose(r, [2000, diag, 2000, diag, 2000, diag, 2000, diag], rtol=1e-5)


def test_beams_turn_with_the_heading():
    # Heading north from (1000, 500): beam 0 north (3500 m), beam 2 west (1000 m),
    # beam 4 south (500 m), beam 6 east (3000 m), beam 1 north-west (1000 / cos 45).
    r = ranges(1000.0, 500.0, math.pi / 2)
    assert r[0] == pytest.approx(3500.0, rel=1e-5)
    assert r[2] == pytest.approx(1000.0, rel=1e-5)
    assert r[4] == pytest.approx(500.0, rel=1e-5)
    assert r[6] == pytest.approx(3000.0, rel=1e-5)
    assert r[1] == pytest.approx(1000.0 * math.sqrt(2.0), rel=1e-5)
    assert r[5] == pytest.approx(500.0 * math.sqrt(2.0), rel=1e-5)


def test_obstacle_in_front_and_behind():
    layout = ObstacleLayout(rects_m=[[1500, 1900, 1700, 2100], [300, 1950, 400, 2050]])
    r = ranges(1000.0, 2000.0, 0.0, layout)
    assert r[0] == pytest.approx(500.0, rel=1e-5)  # east: the face at x = 1500
    assert r[4] == pytest.approx(600.0, rel=1e-5)  # west: the face at x = 400
    assert r[1] == pytest.approx(2000.0 * math.sqrt(2.0), rel=1e-5)  # north-east misses it


def test_range_is_capped():
    r = ranges(2000.0, 2000.0, 0.3, max_range=1000.0)
    np.testing.assert_allclose(r, 1000.0)
    assert r.dtype == np.float32
    near = ranges(50.0, 2000.0, math.pi, max_range=1000.0)
    assert near[0] == pytest.approx(50.0, rel=1e-5)


def test_beam_pairing_detection():
    assert beams_are_paired(beam_angles_rad(8))
    assert beams_are_paired(beam_angles_rad(2))
    assert not beams_are_paired(beam_angles_rad(3))
    assert not beams_are_paired(np.array([0.0, 0.5, 1.0, 1.5]))


@settings(max_examples=60, deadline=None)
@given(x=st.floats(1.0, 3999.0), y=st.floats(1.0, 3999.0), heading=st.floats(-math.pi, math.pi),
       n_beams=st.sampled_from([8, 7, 4, 1]), seed=st.integers(0, 2**16))
def test_matches_the_reference_anywhere(x, y, heading, n_beams, seed):
    rng = np.random.default_rng(seed)
    lo = rng.uniform(0, 3600, (6, 2))
    rects = np.concatenate([lo, lo + rng.uniform(20, 400, (6, 2))], axis=1)
    layout = ObstacleLayout(rects_m=rects)
    if layout.inside_obstacle(np.array([x]), np.array([y]))[0]:
        return  # vehicles are never inside an obstacle
    offsets = beam_angles_rad(n_beams)
    got = ranges(x, y, heading, layout, offsets, 1000.0)
    want = reference_ranges(x, y, heading, layout, offsets, 1000.0)
    np.testing.assert_allclose(got, want, atol=0.05)  # float32 at arena scale: < 1 mm


def test_batch_equals_one_by_one():
    rng = np.random.default_rng(0)
    layout = ObstacleLayout(rects_m=[[1000, 1000, 1500, 1500], [2500, 600, 2600, 3000]])
    n = 200
    x, y = rng.uniform(0, 4000, n), rng.uniform(0, 4000, n)
    keep = ~layout.inside_obstacle(x, y)
    x, y, h = x[keep], y[keep], rng.uniform(-math.pi, math.pi, keep.sum())
    batch = lidar_ranges_m(x, y, h, layout, BEAMS, 1000.0)
    for i in range(x.size):
        np.testing.assert_array_equal(batch[i], ranges(x[i], y[i], h[i], layout, BEAMS, 1000.0))
