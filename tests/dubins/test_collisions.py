"""Walls and obstacles block the vehicle: it stops at the surface, is penalised, and goes on."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flightcombat.dubins.envs import DubinsObstaclesEnv, DubinsReachEnv
from flightcombat.dubins.geometry import BACKOFF_M, ObstacleLayout, resolve_collisions
from flightcombat.dubins.world import ReachTask, ReachWorld


def world_at(x, y, heading, speed, layout=None, target=(200.0, 200.0)):
    w = ReachWorld(1, ReachTask(layout=layout, target_m=target))
    w.reset_rows([0], [np.random.default_rng(0)], {"start_m": (x, y), "heading_rad": heading})
    w.state.speed_mps[:] = speed
    return w


def test_wall_stops_the_vehicle_and_the_episode_goes_on():
    w = world_at(3990.0, 2000.0, 0.0, 300.0)
    r = w.step(np.array([[1.0, 0.0]]))
    assert w.wall_hit[0]
    assert w.state.x_m[0] == pytest.approx(4000.0 - BACKOFF_M, abs=1e-9)
    assert w.state.y_m[0] == pytest.approx(2000.0)
    assert w.state.speed_mps[0] == 0.0
    dist = math.hypot(4000.0 - BACKOFF_M - 200.0, 1800.0)
    assert r[0] == pytest.approx(-100.0 - 1e-5 * dist)
    assert not w.terminated()[0] and not w.truncated()[0]
    # Pushing on: blocked again, penalised again, never through.
    for _ in range(5):
        r = w.step(np.array([[1.0, 0.0]]))
        assert w.wall_hit[0] and r[0] < -100.0
        assert w.state.x_m[0] < 4000.0
    # Backing off works and is not a hit.
    r = w.step(np.array([[-1.0, 0.0]]))
    assert not w.wall_hit[0] and w.state.x_m[0] < 4000.0 - 1.0
    assert r[0] > -1.0


@pytest.mark.parametrize("heading,x,y", [(math.pi, 8.0, 2000.0), (math.pi / 2, 2000.0, 3995.0),
                                         (-math.pi / 2, 2000.0, 3.0)])
def test_every_wall_blocks(heading, x, y):
    w = world_at(x, y, heading, 200.0)
    w.step(np.array([[1.0, 0.0]]))
    assert w.wall_hit[0]
    assert 0.0 < w.state.x_m[0] < 4000.0 and 0.0 < w.state.y_m[0] < 4000.0


def test_obstacle_face_blocks():
    layout = ObstacleLayout(rects_m=[[2000, 1000, 2500, 3000]])
    w = world_at(1990.0, 2000.0, 0.0, 300.0, layout)
    w.step(np.array([[1.0, 0.0]]))
    assert w.wall_hit[0]
    assert w.state.x_m[0] == pytest.approx(2000.0 - BACKOFF_M, abs=1e-9)
    assert w.state.speed_mps[0] == 0.0
    # A glancing approach along the face is not a hit; a corner cut is.
    w = world_at(1990.0, 900.0, math.pi / 2, 50.0, layout)
    w.step(np.array([[0.0, 0.0]]))
    assert not w.wall_hit[0]
    w = world_at(1990.0, 990.0, math.pi / 4, 300.0, layout)
    w.step(np.array([[1.0, 0.0]]))
    assert w.wall_hit[0]
    assert not layout.inside_obstacle(w.state.x_m, w.state.y_m)[0]


def test_segment_resolution_in_batch():
    layout = ObstacleLayout(rects_m=[[100, 100, 200, 200]])
    x0 = np.array([50.0, 50.0, 150.0, 3990.0])
    y0 = np.array([150.0, 50.0, 50.0, 10.0])
    x1 = np.array([150.0, 60.0, 150.0, 4010.0])
    y1 = np.array([150.0, 60.0, 150.0, 10.0])
    x, y, hit, frac = resolve_collisions(x0, y0, x1, y1, layout)
    np.testing.assert_array_equal(hit, [True, False, True, True])
    np.testing.assert_allclose(x, [100 - BACKOFF_M, 60.0, 150.0, 4000 - BACKOFF_M])
    np.testing.assert_allclose(y, [150.0, 60.0, 100 - BACKOFF_M, 10.0])
    np.testing.assert_allclose(frac[1], 1.0)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_random_driving_never_enters_an_obstacle_or_leaves_the_arena(seed):
    env = DubinsObstaclesEnv(max_episode_steps=300)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    rects = env.task.layout.rects_m
    hold = rng.uniform(-1, 1, 2)
    for t in range(300):
        if t % 10 == 0:  # hold each action a while: long runs at walls and corners
            hold = rng.uniform(-1, 1, 2)
        _, _, term, trunc, info = env.step(hold.astype(np.float32))
        x, y = env.world.state.x_m[0], env.world.state.y_m[0]
        assert 0.0 <= x <= 4000.0 and 0.0 <= y <= 4000.0
        inside = (x > rects[:, 0]) & (x < rects[:, 2]) & (y > rects[:, 1]) & (y < rects[:, 3])
        assert not inside.any(), (t, x, y)
        if term or trunc:
            break


def test_hits_are_counted_in_info_and_reward():
    env = DubinsReachEnv()
    env.reset(seed=0, options={"start_m": (3950.0, 2000.0), "heading_rad": 0.0})
    hits = 0
    for _ in range(20):
        _, r, _, _, info = env.step(np.array([1.0, 0.0], np.float32))
        hits += info["wall_hit"]
        assert (r < -99.0) == info["wall_hit"]
    assert hits >= 15  # at 50 m from the wall it hits within a few steps, then every step
