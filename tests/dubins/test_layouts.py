"""Obstacle layouts are data: TOML files load, and bad files raise ValueErrors naming the fault."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from flightcombat.dubins.envs import DEFAULT_OBSTACLE_LAYOUT, DubinsObstaclesEnv
from flightcombat.dubins.geometry import LAYOUT_DIR, ObstacleLayout, load_layout

REPO = Path(__file__).resolve().parents[2]
GOOD = """
name = "one"
target_m = [3500.0, 3500.0]
[[obstacle]]
x_min_m = 100.0
y_min_m = 200.0
x_max_m = 300.0
y_max_m = 400.0
"""


def write(tmp_path, text, name="layout.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_shipped_default_file_equals_the_builtin_layout():
    assert LAYOUT_DIR == REPO / "configs" / "obstacles"
    f = load_layout(REPO / "configs" / "obstacles" / "four_blocks.toml")
    np.testing.assert_array_equal(f.rects_m, DEFAULT_OBSTACLE_LAYOUT.rects_m)
    assert f.target_m == DEFAULT_OBSTACLE_LAYOUT.target_m
    assert (f.width_m, f.height_m) == (DEFAULT_OBSTACLE_LAYOUT.width_m,
                                       DEFAULT_OBSTACLE_LAYOUT.height_m)


@pytest.mark.parametrize("path", sorted((REPO / "configs" / "obstacles").glob("*.toml")))
def test_every_shipped_layout_loads_and_runs(path):
    layout = load_layout(path)
    assert layout.n_obstacles >= 1
    env = DubinsObstaclesEnv(layout=str(path))
    env.reset(seed=0)
    env.step(np.zeros(2, np.float32))


def test_load_by_name_and_path(tmp_path):
    assert load_layout("corridor").name == "corridor"
    layout = load_layout(write(tmp_path, GOOD))
    assert layout.name == "one" and layout.target_m == (3500.0, 3500.0)
    np.testing.assert_array_equal(layout.rects_m, [[100, 200, 300, 400]])
    env = DubinsObstaclesEnv(layout=str(tmp_path / "layout.toml"))
    _, info = env.reset(seed=1)
    assert env.task.target_m == (3500.0, 3500.0)
    assert load_layout(None).n_obstacles == 0


RECT = "[[obstacle]]\nx_min_m = 1.0\ny_min_m = 1.0\nx_max_m = 2.0\ny_max_m = 9.0\n"


@pytest.mark.parametrize("text,match", [
    ("name = 'x'\n" + RECT.replace("y_max_m = 9.0\n", ""), "missing key 'y_max_m'"),
    (RECT.replace("x_min_m = 1.0", "x_min_m = 5.0"), "x_min_m < x_max_m"),
    ("[[obstacle]]\nx_min_m = 1.0\ny_min_m = 1.0\nx_max_m = 4200.0\ny_max_m = 9.0\n", "not inside"),
    (RECT + "z = 1\n", "unknown key 'z'"),
    ("[[obstacle]]\nx_min_m = 'a'\ny_min_m = 1.0\nx_max_m = 2.0\ny_max_m = 9.0\n", "finite number"),
    ("[[obstacle]]\nx_min_m = nan\ny_min_m = 1.0\nx_max_m = 2.0\ny_max_m = 9.0\n", "finite number"),
    ("obstacles = []\n", "unknown key 'obstacles'"),
    ("target_m = [1.0]\n", "two numbers"),
    ("target_m = [150.0, 150.0]\n[[obstacle]]\nx_min_m = 100.0\ny_min_m = 100.0\n"
     "x_max_m = 200.0\ny_max_m = 200.0\n", "inside an obstacle"),
    ("arena_size_m = [-1.0, 10.0]\n", "width"),
    ("this is = not toml", "not valid TOML"),
])
def test_bad_layout_files(tmp_path, text, match):
    with pytest.raises(ValueError, match=match):
        load_layout(write(tmp_path, text))


def test_missing_layout_names_the_known_ones():
    with pytest.raises(FileNotFoundError, match="four_blocks"):
        load_layout("no_such_layout")


def test_layout_object_validation():
    with pytest.raises(ValueError, match="not inside"):
        ObstacleLayout(rects_m=[[-5, 0, 10, 10]])
    layout = ObstacleLayout(rects_m=[[100, 100, 200, 200]])
    np.testing.assert_array_equal(
        layout.inside_obstacle(np.array([150.0, 50.0, 95.0]), np.array([150.0, 50.0, 150.0]),
                               margin_m=10.0), [True, False, True])


def test_target_in_obstacle_is_rejected_by_the_env():
    with pytest.raises(ValueError, match="inside an obstacle"):
        DubinsObstaclesEnv(target_m=(1900.0, 1900.0))
