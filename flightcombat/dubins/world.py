"""The batched reach-target world: N independent episodes stepped together.

This is the engine under both :class:`~flightcombat.dubins.envs.DubinsReachEnv` (N = 1) and
:class:`~flightcombat.dubins.envs.DubinsVectorEnv` (N sub-environments), so that the two are
the same computation. Each episode has its own random generator, used only when that episode
is reset (start and target sampling); stepping draws no random numbers.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from flightcombat.dubins.geometry import (
    LIDAR_RANGE_M,
    N_BEAMS,
    ObstacleLayout,
    beam_angles_rad,
    beams_are_paired,
    lidar_ranges_m,
    load_layout,
    resolve_collisions,
)
from flightcombat.dubins.vehicle import (
    MAX_ACCEL_MPS2,
    VehicleParams,
    VehicleState,
    check_actions,
    step_kinematics,
    wrap_angle_rad,
)

#: Reward per metre of distance to the target, every step (study: -1e-5 * distance).
DISTANCE_PENALTY_PER_M = 1e-5
#: Reward for reaching the target (study: +10,000).
SUCCESS_REWARD = 10_000.0
#: Reward for each step in which the vehicle hits a wall or an obstacle (study: -100).
WALL_PENALTY = 100.0
#: Episode length (study: 1000 steps; 100 s at the 0.1 s step).
MAX_EPISODE_STEPS = 1000
#: Distance at which the target counts as reached. The study does not give it; 100 m is two
#: vehicle lengths and more than three full-speed steps (30 m), so a pass cannot skip it.
TARGET_RADIUS_M = 100.0
#: Fixed target of DubinsReach-v0 (the study fixes the target but gives no position).
DEFAULT_TARGET_M = (3000.0, 3000.0)
#: Random starts (and random targets) keep at least this far from walls and obstacles.
START_CLEARANCE_M = 100.0
#: A random start is at least this far from the target (five target radii).
MIN_START_DISTANCE_M = 500.0
#: Rejection-sampling budget for a start or target in free space.
_MAX_SAMPLE_TRIES = 10_000

# Observation scales: each raw field is divided by its scale (see ``OBSERVATION_FIELDS``).
#: Velocity components scale: the speed limit (300 m/s), giving [-1, 1].
VELOCITY_SCALE_MPS = 300.0
#: Acceleration components scale: the study's acceleration cap (600 m/s^2).
ACCEL_SCALE_MPS2 = MAX_ACCEL_MPS2
#: Steering-angle scale: the steering limit (60 deg), giving [-1, 1].
STEER_SCALE_RAD = math.radians(60.0)
#: Heading scale: pi, giving [-1, 1).
HEADING_SCALE_RAD = math.pi


@dataclass(frozen=True)
class ReachTask:
    """Everything that defines a reach-target world; defaults are the study's values.

    ``reward_scale`` multiplies every reward term (the study's scale is 1; a learner whose
    critic struggles with +10,000 can use e.g. 1e-3 and the success bonus becomes +10).
    ``position_in_observation`` appends the vehicle position (the achieved goal) to the
    study's 14 fields: a goal-conditioned policy sees ``[observation, desired_goal]``
    (the Gymnasium-Robotics convention), so without it the policy could not tell where it is.
    """

    layout: ObstacleLayout = field(default_factory=ObstacleLayout)
    target_m: tuple[float, float] | None = None
    random_target: bool = False
    target_radius_m: float = TARGET_RADIUS_M
    max_episode_steps: int = MAX_EPISODE_STEPS
    n_beams: int = N_BEAMS
    lidar_range_m: float = LIDAR_RANGE_M
    reward_scale: float = 1.0
    distance_penalty_per_m: float = DISTANCE_PENALTY_PER_M
    success_reward: float = SUCCESS_REWARD
    wall_penalty: float = WALL_PENALTY
    start_clearance_m: float = START_CLEARANCE_M
    min_start_distance_m: float = MIN_START_DISTANCE_M
    position_in_observation: bool = True
    vehicle: VehicleParams = field(default_factory=VehicleParams)

    def __post_init__(self) -> None:
        object.__setattr__(self, "layout", load_layout(self.layout))
        for name in ("target_radius_m", "lidar_range_m", "reward_scale"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
        for name in ("distance_penalty_per_m", "success_reward", "wall_penalty",
                     "start_clearance_m", "min_start_distance_m"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
        for name in ("max_episode_steps", "n_beams"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {v!r}")
        if self.target_m is None and not self.random_target:
            object.__setattr__(self, "target_m", self.layout.target_m or DEFAULT_TARGET_M)
        if self.target_m is not None:
            t = _check_point("target_m", self.target_m, self.layout)
            object.__setattr__(self, "target_m", t)

    @property
    def n_obs(self) -> int:
        return self.n_beams + 6 + (2 if self.position_in_observation else 0)

    @property
    def goal_scale_m(self) -> float:
        """Goals are positions relative to the arena centre divided by this (half the side)."""
        return 0.5 * max(self.layout.width_m, self.layout.height_m)

    @property
    def centre_m(self) -> np.ndarray:
        return np.array([0.5 * self.layout.width_m, 0.5 * self.layout.height_m])


def observation_fields(n_beams: int = N_BEAMS, lidar_range_m: float = LIDAR_RANGE_M
                       ) -> list[tuple[str, str, float]]:
    """The study's 14 observation fields as (name, unit, scale): observation = raw / scale.

    (The optional position fields that follow them are ``(x - centre) / goal_scale_m``.)
    """
    beams = [(f"lidar_{k}", "m", lidar_range_m) for k in range(n_beams)]
    return beams + [
        ("velocity_x", "m/s", VELOCITY_SCALE_MPS),
        ("velocity_y", "m/s", VELOCITY_SCALE_MPS),
        ("accel_x", "m/s^2", ACCEL_SCALE_MPS2),
        ("accel_y", "m/s^2", ACCEL_SCALE_MPS2),
        ("steer_angle", "rad", STEER_SCALE_RAD),
        ("heading", "rad", HEADING_SCALE_RAD),
    ]


def _check_point(name: str, value: Any, layout: ObstacleLayout) -> tuple[float, float]:
    try:
        x, y = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair of numbers (x_m, y_m), got {value!r}") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if not (0.0 < x < layout.width_m and 0.0 < y < layout.height_m):
        raise ValueError(f"{name} {value!r} lies outside the {layout.width_m:g} m x"
                         f" {layout.height_m:g} m arena")
    if layout.inside_obstacle(np.array([x]), np.array([y]))[0]:
        raise ValueError(f"{name} {value!r} lies inside an obstacle of layout {layout.name!r}")
    return x, y


def sample_free_point(rng: np.random.Generator, layout: ObstacleLayout, clearance_m: float,
                      avoid_xy_m: tuple[float, float] | None = None,
                      min_distance_m: float = 0.0) -> tuple[float, float]:
    """A uniform random point in free space, ``clearance_m`` from walls and obstacles."""
    for _ in range(_MAX_SAMPLE_TRIES):
        x = float(rng.uniform(clearance_m, layout.width_m - clearance_m))
        y = float(rng.uniform(clearance_m, layout.height_m - clearance_m))
        if layout.inside_obstacle(np.array([x]), np.array([y]), clearance_m)[0]:
            continue
        if avoid_xy_m is not None and math.hypot(x - avoid_xy_m[0],
                                                 y - avoid_xy_m[1]) < min_distance_m:
            continue
        return x, y
    raise ValueError(f"layout {layout.name!r} leaves no free space for a start"
                     f" {clearance_m:g} m from walls and obstacles")


def sample_episode(rng: np.random.Generator, task: ReachTask,
                   options: Mapping[str, Any] | None = None
                   ) -> tuple[float, float, float, float, float]:
    """Draw one episode's ``(x_m, y_m, heading_rad, target_x_m, target_y_m)``.

    ``options`` may fix any of ``start_m`` (x, y), ``heading_rad`` and ``target_m``; the rest
    are drawn from ``rng`` in a fixed order (target, start, heading), so that a given seed
    always gives the same episode.
    """
    options = dict(options or {})
    unknown = sorted(set(options) - {"start_m", "heading_rad", "target_m"})
    if unknown:
        raise ValueError(f"unknown reset option {unknown[0]!r}"
                         " (allowed: start_m, heading_rad, target_m)")
    if options.get("target_m") is not None:
        target = _check_point("options['target_m']", options["target_m"], task.layout)
    elif task.random_target:
        target = sample_free_point(rng, task.layout, task.start_clearance_m)
    else:
        assert task.target_m is not None
        target = task.target_m
    if options.get("start_m") is not None:
        start = _check_point("options['start_m']", options["start_m"], task.layout)
    else:
        start = sample_free_point(rng, task.layout, task.start_clearance_m, target,
                                  task.min_start_distance_m)
    heading = options.get("heading_rad")
    if heading is None:
        heading = float(rng.uniform(-np.pi, np.pi))
    elif not (isinstance(heading, int | float) and math.isfinite(heading)):
        raise ValueError(f"options['heading_rad'] must be a finite number, got {heading!r}")
    return start[0], start[1], float(wrap_angle_rad(heading)), target[0], target[1]


class ReachWorld:
    """N reach-target episodes, stepped together with array operations only."""

    def __init__(self, n: int, task: ReachTask) -> None:
        if n < 1:
            raise ValueError(f"the number of vehicles must be >= 1, got {n}")
        self.n = n
        self.task = task
        self.state = VehicleState.zeros(n)
        self.target_m = np.zeros((n, 2))
        self.steps = np.zeros(n, dtype=np.int64)
        self.wall_hit = np.zeros(n, dtype=bool)
        self.success = np.zeros(n, dtype=bool)
        self.beam_offsets_rad = beam_angles_rad(task.n_beams)
        self._beams_paired = beams_are_paired(self.beam_offsets_rad)
        f = observation_fields(task.n_beams, task.lidar_range_m)
        self.obs_scale = np.array([s for _, _, s in f])
        self._inv_obs_scale = 1.0 / self.obs_scale
        self._inv_goal_scale = 1.0 / task.goal_scale_m
        self._centre_m = task.centre_m
        self._dist_cache: np.ndarray | None = None

    # ---------------------------------------------------------------- episodes
    def reset_rows(self, rows: Sequence[int] | np.ndarray, rngs: Sequence[np.random.Generator],
                   options: Mapping[str, Any] | None = None) -> None:
        """Start new episodes at ``rows``, drawing each from its own generator (in order)."""
        rows = np.asarray(rows, dtype=np.int64)
        if rows.size == 0:
            return
        draws = np.array([sample_episode(rng, self.task, options) for rng in rngs])
        fresh = VehicleState.zeros(rows.size)
        fresh.x_m[:], fresh.y_m[:], fresh.heading_rad[:] = draws[:, 0], draws[:, 1], draws[:, 2]
        self.state.set_rows(rows, fresh)
        self._dist_cache = None
        self.target_m[rows] = draws[:, 3:5]
        self.steps[rows] = 0
        self.wall_hit[rows] = False
        self.success[rows] = False

    def step(self, actions: np.ndarray, active: np.ndarray | None = None) -> np.ndarray:
        """Advance every vehicle (or those where ``active``) by one step; return the rewards.

        Inactive rows (vector-env rows waiting for their autoreset) are left untouched and
        get reward 0.
        """
        a = check_actions(actions, self.n)
        old = self.state
        new, dpsi = step_kinematics(old, a, self.task.vehicle)
        x, y, hit, frac = resolve_collisions(old.x_m, old.y_m, new.x_m, new.y_m,
                                             self.task.layout)
        new.x_m, new.y_m = x, y
        # A blocked vehicle stops at the surface, its heading part-way along its arc.
        new.heading_rad = np.where(hit, wrap_angle_rad(old.heading_rad + frac * dpsi),
                                   new.heading_rad)
        new.speed_mps = np.where(hit, 0.0, new.speed_mps)
        if active is not None and not active.all():
            for mine, stepped in zip(old.arrays(), new.arrays(), strict=True):
                np.copyto(mine, stepped, where=active)
            hit = hit & active
            self.steps += active
        else:
            self.state = new
            self.steps += 1
        self.wall_hit = hit
        self._dist_cache = None
        dist = self.distance_m()
        self.success = dist <= self.task.target_radius_m
        reward = self._reward(dist, self.success, hit)
        if active is not None:
            reward = np.where(active, reward, 0.0)
        return reward

    def _reward(self, dist_m: np.ndarray, success: np.ndarray, hit: np.ndarray) -> np.ndarray:
        t = self.task
        return t.reward_scale * (-t.distance_penalty_per_m * dist_m
                                 + t.success_reward * success - t.wall_penalty * hit)

    def terminated(self) -> np.ndarray:
        return self.success.copy()

    def truncated(self) -> np.ndarray:
        return (self.steps >= self.task.max_episode_steps) & ~self.success

    # ------------------------------------------------------------ observation
    def distance_m(self) -> np.ndarray:
        """Distance to the target (cached until the next step or reset)."""
        if self._dist_cache is None:
            s = self.state
            self._dist_cache = np.hypot(s.x_m - self.target_m[:, 0],
                                        s.y_m - self.target_m[:, 1])
        return self._dist_cache

    def position_m(self) -> np.ndarray:
        return np.stack([self.state.x_m, self.state.y_m], axis=1)

    def lidar_m(self, cos_sin_heading: tuple[np.ndarray, np.ndarray] | None = None
                ) -> np.ndarray:
        s = self.state
        return lidar_ranges_m(s.x_m, s.y_m, s.heading_rad, self.task.layout,
                              self.beam_offsets_rad, self.task.lidar_range_m,
                              paired=self._beams_paired, cos_sin_heading=cos_sin_heading)

    def raw_observation(self) -> np.ndarray:
        """The 14 raw fields (metres, m/s, m/s^2, rad), shape ``(N, n_beams + 6)``."""
        s = self.state
        c, sn = np.cos(s.heading_rad), np.sin(s.heading_rad)
        return np.concatenate([
            self.lidar_m((c, sn)),
            np.stack([s.speed_mps * c, s.speed_mps * sn, s.accel_mps2 * c, s.accel_mps2 * sn,
                      s.steer_rad, s.heading_rad], axis=1),
        ], axis=1)

    def observation(self) -> dict[str, np.ndarray]:
        """Goal-conditioned observation dict, float32, every field scaled (see the env).

        Filled column by column into one float32 array (no intermediate concatenations).
        """
        s, b = self.state, self.task.n_beams
        c, sn = np.cos(s.heading_rad), np.sin(s.heading_rad)
        obs = np.empty((self.n, self.task.n_obs), dtype=np.float32)
        inv = self._inv_obs_scale
        np.multiply(self.lidar_m((c, sn)), np.float32(inv[0]), out=obs[:, :b])
        obs[:, b] = s.speed_mps * c * inv[b]
        obs[:, b + 1] = s.speed_mps * sn * inv[b + 1]
        obs[:, b + 2] = s.accel_mps2 * c * inv[b + 2]
        obs[:, b + 3] = s.accel_mps2 * sn * inv[b + 3]
        obs[:, b + 4] = s.steer_rad * inv[b + 4]
        obs[:, b + 5] = s.heading_rad * inv[b + 5]
        achieved = np.empty((self.n, 2), dtype=np.float32)
        achieved[:, 0] = (s.x_m - self._centre_m[0]) * self._inv_goal_scale
        achieved[:, 1] = (s.y_m - self._centre_m[1]) * self._inv_goal_scale
        if self.task.position_in_observation:
            obs[:, b + 6:] = achieved
        return {
            "observation": obs,
            "achieved_goal": achieved,
            "desired_goal": ((self.target_m - self._centre_m)
                             * self._inv_goal_scale).astype(np.float32),
        }

    def info_arrays(self) -> dict[str, np.ndarray]:
        return {
            "distance_m": self.distance_m().copy(),
            "is_success": self.success.copy(),
            "wall_hit": self.wall_hit.copy(),
            "steps": self.steps.copy(),
        }

    # --------------------------------------------------------------- rewards
    def compute_reward(self, achieved_goal: np.ndarray, desired_goal: np.ndarray,
                       info: Any) -> np.ndarray:
        """The step reward recomputed for (relabelled) goals, vectorised over leading axes."""
        ag = np.asarray(achieved_goal, dtype=np.float64)
        dg = np.asarray(desired_goal, dtype=np.float64)
        if ag.shape != dg.shape or ag.shape[-1:] != (2,):
            raise ValueError(f"achieved_goal {ag.shape} and desired_goal {dg.shape} must have the"
                             " same shape, ending in 2 (a normalised x, y position)")
        dist = np.linalg.norm(ag - dg, axis=-1) * self.task.goal_scale_m
        hit = wall_hits_from_info(info, dist.shape)
        return self._reward(dist, dist <= self.task.target_radius_m, hit)

    def compute_terminated(self, achieved_goal: np.ndarray, desired_goal: np.ndarray,
                           info: Any) -> np.ndarray:
        """Whether (relabelled) goals count as reached: the episode's termination rule."""
        ag = np.asarray(achieved_goal, dtype=np.float64)
        dg = np.asarray(desired_goal, dtype=np.float64)
        dist = np.linalg.norm(ag - dg, axis=-1) * self.task.goal_scale_m
        return dist <= self.task.target_radius_m


def wall_hits_from_info(info: Any, shape: tuple[int, ...]) -> np.ndarray:
    """The ``wall_hit`` flags of one info dict, a dict of arrays, or a sequence of dicts.

    ``None`` (or infos without the key) means no hits.
    """
    if info is None:
        return np.zeros(shape, dtype=bool)
    if isinstance(info, Mapping):
        value = info.get("wall_hit", False)
        return np.broadcast_to(np.asarray(value, dtype=bool), shape)
    flat = np.asarray(info, dtype=object).reshape(-1)
    hits = np.array([bool(i.get("wall_hit", False)) if isinstance(i, Mapping) else False
                     for i in flat], dtype=bool)
    return np.broadcast_to(hits.reshape(np.shape(info)), shape)
