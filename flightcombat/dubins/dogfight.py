"""The 2D dogfight: two Dubins UAVs in the walled arena, a zero-sum AA/ATA reward and a gun cone.

:class:`DogfightWorld` steps G independent engagements (2G vehicles) as arrays;
:class:`Dubins2DDogfightEnv` is the two-agent PettingZoo ``ParallelEnv`` over one engagement
and :class:`DubinsDogfightEnv` (``flightcombat/DubinsDogfight-v0``) the single-agent
Gymnasium view in which ``uav_0`` flies against a given opponent (by default the scripted
pure-pursuit one of :mod:`flightcombat.dubins.opponents`).

Geometry (2D analogues of the within-visual-range angles), for a shooter ``i`` and target
``j`` with line of sight ``los = p_j - p_i``:

* ``ATA_i`` (antenna-train angle): the signed angle from ``i``'s nose to ``los``; 0 means
  ``i`` points straight at ``j``.
* ``AA_i`` (aspect angle): the angle between ``j``'s nose and ``los``; 0 means ``j`` flies
  straight away from ``i`` (``i`` sits on its tail), pi means head-on.

Since ``ATA_j = pi - AA_i`` and ``AA_j = pi - ATA_i`` (in magnitude), the geometry score
``g_i = 1 - (|AA_i| + |ATA_i|) / pi`` in [-1, 1] satisfies ``g_j = -g_i``: a reward built on
it is zero-sum by construction.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv

from flightcombat.dubins.geometry import ObstacleLayout, load_layout, resolve_collisions
from flightcombat.dubins.vehicle import (
    MAX_SPEED_MPS,
    WHEELBASE_M,
    VehicleParams,
    VehicleState,
    check_actions,
    step_kinematics,
    wrap_angle_rad,
)
from flightcombat.dubins.world import MAX_EPISODE_STEPS, sample_free_point

AGENTS: tuple[str, str] = ("uav_0", "uav_1")

#: Gun range. The study gives none; 500 m is ten vehicle lengths, under two seconds of
#: closure at full speed.
GUN_RANGE_M = 500.0
#: Gun cone half-angle around the nose: the half-angle a 50 m vehicle subtends at the gun
#: range, atan(25 / 500) = 2.9 deg, i.e. at its range the gun must be on the target's body.
#: (Our choice. With a first, generous 15 deg no scripted pilot we tried, pure, lead or
#: slowed pursuit, won more than 2% against pure pursuit: see the README.)
GUN_CONE_HALF_ANGLE_RAD = math.atan(0.5 * WHEELBASE_M / GUN_RANGE_M)
#: The target must be this long in the cone, in consecutive steps, to be killed (our choice:
#: 1 s, so a head-on pass at 600 m/s closure cannot kill).
GUN_HOLD_STEPS = 10
#: Largest aspect angle at which the gun counts (pi: any aspect, head-on included).
GUN_MAX_ASPECT_RAD = math.pi
#: A kill: +KILL_REWARD to the shooter, -KILL_REWARD to the target (our choice).
KILL_REWARD = 100.0
#: Weight of the per-step geometry term ``w * g_i * f(range)`` (our choice: at most 0.1 a
#: step, 100 over a whole episode at best, so one kill outweighs a fight of good geometry).
GEOMETRY_REWARD_WEIGHT = 0.1
#: Reward per step with the opponent in one's gun cone (within the gun range), zero-sum:
#: ``w * (in_cone_i - in_cone_j)``. Default 0: the study's reward has no such term. A
#: training config may switch it on as shaping (configs/dubins_dogfight.toml does, and says
#: why: the kill needs 10 such steps in a row, and the geometry term hardly tells 1 deg from 5).
TRACKING_REWARD = 0.0
#: Beyond the gun range the geometry term fades as ``exp(-(range - GUN_RANGE_M) / this)``.
GEOMETRY_RANGE_SCALE_M = 1000.0
#: A wall hit costs the hitter this and pays the other as much (zero-sum). Default 0: walls
#: still block (a vehicle stops at them), but a transferred penalty let a self-play agent
#: farm its wall-blind opponent's hits instead of killing it (measured with 1.0: a mean
#: return of +278 per engagement against pure pursuit, and no kill).
WALL_PENALTY = 0.0
#: Random starts: at least this far apart (and 100 m from the walls), at rest.
MIN_START_SEPARATION_M = 1000.0
START_CLEARANCE_M = 100.0
#: Position normalisation: (x - 2000 m) / 2000 m, as the reach envs' goals.
POSITION_SCALE_M = 2000.0

#: Observation layouts: "study" is the study's 9 fields; "extended" adds what the study's
#: state lacks: the opponent's heading and velocity (its tail), aspect angle, range, both
#: sides' aim at gunsight resolution, both gun-hold counters (the kill rule's hidden state),
#: own signed speed and the range rate.
OBSERVATIONS = ("study", "extended")
#: The opponent's ATA is shown over twice the gun cone, so that a policy sees the band just
#: outside the opponent's cone (where a dead-banded pursuer does not correct its aim).
OPP_SIGHT_CONES = 2.0
#: Range-rate normalisation: the largest closure, two vehicles head-on at 300 m/s.
RANGE_RATE_SCALE_MPS = 2.0 * MAX_SPEED_MPS


def _obs_fields(kind: str) -> list[tuple[str, str, str, float, float]]:
    """(name, meaning, unit, low, high) of each observation field, after scaling."""
    study = [
        ("own_x", "own x, (x - 2000) / 2000", "m", -1.0, 1.0),
        ("own_y", "own y, (y - 2000) / 2000", "m", -1.0, 1.0),
        ("own_heading", "own heading / pi", "rad", -1.0, 1.0),
        ("own_vx", "own velocity x / 300", "m/s", -1.0, 1.0),
        ("own_vy", "own velocity y / 300", "m/s", -1.0, 1.0),
        ("opp_x", "opponent x, (x - 2000) / 2000", "m", -1.0, 1.0),
        ("opp_y", "opponent y, (y - 2000) / 2000", "m", -1.0, 1.0),
        ("own_steer", "own steering angle / 60 deg", "rad", -1.0, 1.0),
        ("ata", "angle from own nose to the opponent (signed ATA) / pi", "rad", -1.0, 1.0),
    ]
    if kind == "study":
        return study
    return study + [
        ("opp_heading", "opponent heading / pi", "rad", -1.0, 1.0),
        ("opp_vx", "opponent velocity x / 300", "m/s", -1.0, 1.0),
        ("opp_vy", "opponent velocity y / 300", "m/s", -1.0, 1.0),
        ("aa", "aspect angle (0: on its tail) / pi", "rad", 0.0, 1.0),
        ("range", "range / 2000", "m", 0.0, 3.0),
        ("ata_sight", "signed ATA / gun cone half-angle, clipped to [-1, 1]", "rad", -1.0, 1.0),
        ("own_hold", "own gun-hold counter / hold steps", "-", 0.0, 1.0),
        ("opp_hold", "opponent's gun-hold counter / hold steps", "-", 0.0, 1.0),
        ("opp_ata_sight", "opponent's signed ATA / (2 gun cone half-angles), clipped", "rad",
         -1.0, 1.0),
        ("own_speed", "own signed speed / 300 (negative: reversing)", "m/s", -1.0, 1.0),
        ("range_rate", "rate of change of the range / 600", "m/s", -1.0, 1.0),
    ]


@dataclass(frozen=True)
class DogfightTask:
    """Everything that defines a 2D dogfight; the defaults are documented at the constants."""

    layout: ObstacleLayout = field(default_factory=ObstacleLayout)
    max_episode_steps: int = MAX_EPISODE_STEPS
    gun_range_m: float = GUN_RANGE_M
    gun_cone_half_angle_rad: float = GUN_CONE_HALF_ANGLE_RAD
    gun_hold_steps: int = GUN_HOLD_STEPS
    gun_max_aspect_rad: float = GUN_MAX_ASPECT_RAD
    kill_reward: float = KILL_REWARD
    geometry_reward_weight: float = GEOMETRY_REWARD_WEIGHT
    tracking_reward: float = TRACKING_REWARD
    wall_penalty: float = WALL_PENALTY
    min_start_separation_m: float = MIN_START_SEPARATION_M
    observation: str = "study"
    vehicle: VehicleParams = field(default_factory=VehicleParams)

    def __post_init__(self) -> None:
        object.__setattr__(self, "layout", load_layout(self.layout))
        if self.observation not in OBSERVATIONS:
            raise ValueError(f"observation must be one of {OBSERVATIONS}, got {self.observation!r}")
        for name in ("gun_range_m", "gun_cone_half_angle_rad", "gun_max_aspect_rad"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
        for name in ("kill_reward", "geometry_reward_weight", "tracking_reward", "wall_penalty",
                     "min_start_separation_m"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
        for name in ("max_episode_steps", "gun_hold_steps"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {v!r}")

    @property
    def n_obs(self) -> int:
        return len(_obs_fields(self.observation))

    def observation_space(self) -> spaces.Box:
        f = _obs_fields(self.observation)
        return spaces.Box(np.array([x[3] for x in f], np.float32),
                          np.array([x[4] for x in f], np.float32), dtype=np.float32)


def geometry(state: VehicleState, g: int) -> dict[str, np.ndarray]:
    """Range, signed ATA and AA of each side, shapes ``(G, 2)`` (column k: side k shoots)."""
    x = state.x_m.reshape(2, g).T
    y = state.y_m.reshape(2, g).T
    h = state.heading_rad.reshape(2, g).T
    dx = x[:, ::-1] - x  # line of sight from side k to the other side
    dy = y[:, ::-1] - y
    los = np.arctan2(dy, dx)
    ata = wrap_angle_rad(los - h)
    aa = np.abs(wrap_angle_rad(los - h[:, ::-1]))
    return {"range_m": np.hypot(dx, dy), "ata_rad": ata, "aa_rad": aa}


class DogfightWorld:
    """G engagements of two vehicles each, stepped with array operations only.

    Vehicle rows ``[0, G)`` are ``uav_0`` of every engagement, rows ``[G, 2G)`` ``uav_1``.
    """

    def __init__(self, n_games: int, task: DogfightTask) -> None:
        if n_games < 1:
            raise ValueError(f"the number of engagements must be >= 1, got {n_games}")
        self.g = n_games
        self.task = task
        self.state = VehicleState.zeros(2 * n_games)
        self.steps = np.zeros(n_games, dtype=np.int64)
        self.hold = np.zeros((n_games, 2), dtype=np.int64)
        self.killed = np.zeros((n_games, 2), dtype=bool)  # column k: side k was killed
        self.wall_hit = np.zeros((n_games, 2), dtype=bool)
        self.geo = geometry(self.state, n_games)

    def reset_games(self, games: np.ndarray, rngs: list[np.random.Generator]) -> None:
        games = np.asarray(games, dtype=np.int64)
        if games.size == 0:
            return
        t = self.task
        for k, (gi, rng) in enumerate(zip(games, rngs, strict=True)):
            del k
            p0 = sample_free_point(rng, t.layout, START_CLEARANCE_M)
            p1 = sample_free_point(rng, t.layout, START_CLEARANCE_M, p0, t.min_start_separation_m)
            h0, h1 = rng.uniform(-np.pi, np.pi, 2)
            for row, (x, y), h in ((gi, p0, h0), (gi + self.g, p1, h1)):
                self.state.x_m[row], self.state.y_m[row] = x, y
                self.state.heading_rad[row] = h
                self.state.speed_mps[row] = 0.0
                self.state.steer_rad[row] = 0.0
                self.state.accel_mps2[row] = 0.0
        self.steps[games] = 0
        self.hold[games] = 0
        self.killed[games] = False
        self.wall_hit[games] = False
        self.geo = geometry(self.state, self.g)

    def step(self, actions: np.ndarray) -> np.ndarray:
        """``actions``: ``(G, 2, 2)`` (engagement, side, (throttle, steering)); returns the
        rewards ``(G, 2)``, zero-sum: ``r[:, 0] == -r[:, 1]``."""
        a = np.asarray(actions)
        if a.shape != (self.g, 2, 2):
            raise ValueError(f"actions have shape {a.shape}, expected ({self.g}, 2, 2):"
                             " (engagement, side, (throttle, steering))")
        flat = check_actions(np.concatenate([a[:, 0], a[:, 1]], axis=0), 2 * self.g)
        t = self.task
        old = self.state
        new, dpsi = step_kinematics(old, flat, t.vehicle)
        x, y, hit, frac = resolve_collisions(old.x_m, old.y_m, new.x_m, new.y_m, t.layout)
        new.x_m, new.y_m = x, y
        new.heading_rad = np.where(hit, wrap_angle_rad(old.heading_rad + frac * dpsi),
                                   new.heading_rad)
        new.speed_mps = np.where(hit, 0.0, new.speed_mps)
        self.state = new
        self.steps += 1
        self.wall_hit = hit.reshape(2, self.g).T
        geo = geometry(new, self.g)
        self.geo = geo
        in_cone = ((geo["range_m"] <= t.gun_range_m)
                   & (np.abs(geo["ata_rad"]) <= t.gun_cone_half_angle_rad)
                   & (geo["aa_rad"] <= t.gun_max_aspect_rad))
        self.hold = np.where(in_cone, self.hold + 1, 0)
        kills = self.hold >= t.gun_hold_steps  # column k: side k kills the other
        self.killed = kills[:, ::-1]
        score = 1.0 - (geo["aa_rad"] + np.abs(geo["ata_rad"])) / np.pi
        fade = np.exp(-np.maximum(geo["range_m"] - t.gun_range_m, 0.0) / GEOMETRY_RANGE_SCALE_M)
        tracking = in_cone.astype(float)
        reward = (t.geometry_reward_weight * score * fade
                  + t.tracking_reward * (tracking - tracking[:, ::-1])
                  + t.kill_reward * (kills.astype(float) - self.killed)
                  - t.wall_penalty * (self.wall_hit.astype(float)
                                      - self.wall_hit[:, ::-1]))
        return reward

    def terminated(self) -> np.ndarray:
        """``(G,)``: a side was killed (both at once is a draw)."""
        return self.killed.any(axis=1)

    def truncated(self) -> np.ndarray:
        return (self.steps >= self.task.max_episode_steps) & ~self.terminated()

    def observations(self) -> np.ndarray:
        """``(G, 2, n_obs)`` float32: each side's observation (see the env docstring)."""
        s, g, geo = self.state, self.g, self.geo
        pos_x = ((s.x_m - 0.5 * self.task.layout.width_m) / POSITION_SCALE_M).reshape(2, g).T
        pos_y = ((s.y_m - 0.5 * self.task.layout.height_m) / POSITION_SCALE_M).reshape(2, g).T
        h = s.heading_rad.reshape(2, g).T
        vx, vy = s.velocity_mps()
        vx, vy = vx.reshape(2, g).T / MAX_SPEED_MPS, vy.reshape(2, g).T / MAX_SPEED_MPS
        steer = s.steer_rad.reshape(2, g).T / self.task.vehicle.max_steer_rad
        cols = [pos_x, pos_y, h / np.pi, vx, vy, pos_x[:, ::-1], pos_y[:, ::-1], steer,
                geo["ata_rad"] / np.pi]
        if self.task.observation == "extended":
            t = self.task
            hold = np.minimum(self.hold, t.gun_hold_steps) / t.gun_hold_steps
            cone = t.gun_cone_half_angle_rad
            speed = s.speed_mps.reshape(2, g).T
            # d(range)/dt = (v_j - v_i) . los_unit, the same for both sides
            rx = (s.x_m[g:] - s.x_m[:g])
            ry = (s.y_m[g:] - s.y_m[:g])
            rng = np.maximum(np.hypot(rx, ry), 1e-9)
            dvx = (vx[:, 1] - vx[:, 0]) * MAX_SPEED_MPS
            dvy = (vy[:, 1] - vy[:, 0]) * MAX_SPEED_MPS
            rate = ((dvx * rx + dvy * ry) / rng / RANGE_RATE_SCALE_MPS)[:, None]
            cols += [h[:, ::-1] / np.pi, vx[:, ::-1], vy[:, ::-1], geo["aa_rad"] / np.pi,
                     np.minimum(geo["range_m"] / POSITION_SCALE_M, 3.0),
                     np.clip(geo["ata_rad"] / cone, -1.0, 1.0),
                     hold, hold[:, ::-1],
                     np.clip(geo["ata_rad"][:, ::-1] / (OPP_SIGHT_CONES * cone), -1.0, 1.0),
                     speed / MAX_SPEED_MPS, np.repeat(rate, 2, axis=1)]
        return np.stack(cols, axis=-1).astype(np.float32)

    def outcome(self) -> np.ndarray:
        """``(G,)`` int: +1 ``uav_0`` killed ``uav_1``, -1 the reverse, 0 neither or both."""
        return self.killed[:, 1].astype(int) - self.killed[:, 0].astype(int)


def _make_task(layout: Any = None, vehicle: VehicleParams | Mapping[str, float] | None = None,
               **kwargs: Any) -> DogfightTask:
    if isinstance(vehicle, Mapping):
        vehicle = VehicleParams(**vehicle)
    return DogfightTask(layout=load_layout(layout), vehicle=vehicle or VehicleParams(), **kwargs)


_DOC_TABLES = """
    ## Action Space
    Per agent ``Box(-1, 1, (2,), float32)``: (throttle, steering), exactly as in
    :class:`~flightcombat.dubins.envs.DubinsReachEnv` (500 m/s^2 per unit throttle, dead
    zones 0.15 and 0.1, 60 deg wheel, 300 m/s). NaN/inf or a wrong shape raise ValueError.

    ## Observation Space
    Per agent ``Box(n, float32)``, every field scaled. ``observation="study"`` (default) is
    the study's 9; ``"extended"`` appends fields 9-19 (what the study's state lacks: the
    opponent's heading, so its tail; both sides' aim at gunsight resolution; the gun-hold
    counters, without which the kill rule is hidden state; own signed speed, range rate):

    | index | meaning                                            | unit | range    |
    |-------|----------------------------------------------------|------|----------|
    | 0     | own x, ``(x - 2000) / 2000``                       | m    | [-1, 1]  |
    | 1     | own y, ``(y - 2000) / 2000``                       | m    | [-1, 1]  |
    | 2     | own heading / pi                                   | rad  | [-1, 1]  |
    | 3     | own velocity x / 300                               | m/s  | [-1, 1]  |
    | 4     | own velocity y / 300                               | m/s  | [-1, 1]  |
    | 5     | opponent x, ``(x - 2000) / 2000``                  | m    | [-1, 1]  |
    | 6     | opponent y, ``(y - 2000) / 2000``                  | m    | [-1, 1]  |
    | 7     | own steering angle / 60 deg                        | rad  | [-1, 1]  |
    | 8     | signed angle from own nose to the opponent / pi    | rad  | [-1, 1]  |
    | 9     | opponent heading / pi (extended)                   | rad  | [-1, 1]  |
    | 10    | opponent velocity x / 300 (extended)               | m/s  | [-1, 1]  |
    | 11    | opponent velocity y / 300 (extended)               | m/s  | [-1, 1]  |
    | 12    | aspect angle / pi, 0 on its tail (extended)        | rad  | [0, 1]   |
    | 13    | range / 2000, capped at 3 (extended)               | m    | [0, 3]   |
    | 14    | signed ATA / 2.9 deg gun cone, clipped (extended)  | rad  | [-1, 1]  |
    | 15    | own gun-hold counter / 10 (extended)               | -    | [0, 1]   |
    | 16    | opponent's gun-hold counter / 10 (extended)        | -    | [0, 1]   |
    | 17    | opponent's signed ATA / 5.8 deg, clipped (ext.)    | rad  | [-1, 1]  |
    | 18    | own signed speed / 300 (extended)                  | m/s  | [-1, 1]  |
    | 19    | range rate / 600, < 0 closing (extended)           | m/s  | [-1, 1]  |

    The study lists "steering angle" after the opponent's position without saying whose; we
    read it as the agent's own (the one it controls).

    ## Rewards
    Zero-sum, per step, for agent ``i`` against ``j``:
    ``0.1 * g_i * fade(range) + c * (cone_i - cone_j) + 100 * (kill_i - kill_j)
    - w * (wall_i - wall_j)`` with
    ``g_i = 1 - (|AA_i| + |ATA_i|) / pi`` (``g_j = -g_i``, see the module docstring),
    ``fade = exp(-max(range - 500, 0) / 1000)``, ``cone_i`` when ``j`` is within 500 m and
    2.9 deg of ``i``'s nose (the angle the 50 m vehicle subtends at 500 m), ``kill_i`` when
    ``i`` has held ``j`` there for 10 consecutive steps (1 s), and ``wall_i`` when ``i`` hit
    a wall in the step (it stops there, as in the reach task; ``w = wall_penalty``, default
    0: see the constant). ``c = tracking_reward``, default 0 (a training-shaping term, not
    the study's).

    ## Starting State
    Both at rest, headings uniform, positions uniform in the arena 100 m from the walls and at
    least 1000 m apart.

    ## Episode End
    Terminated at a kill (both in the same step: a draw); truncated after 1000 steps (100 s).
"""


class Dubins2DDogfightEnv(ParallelEnv):
    """Two Dubins UAVs dogfight in the walled arena (PettingZoo ParallelEnv).

    ## Description
    The study's 2D dogfight: agents ``uav_0`` and ``uav_1`` fly the reach task's vehicle in
    the 4000 m x 4000 m arena; each tries to hold the other in its gun cone. Both act every
    step; the reward is zero-sum (the two rewards of a step sum to 0).
    """ + _DOC_TABLES + """
    ## Arguments
    ``layout`` (default: no obstacles), ``max_episode_steps`` (1000), ``gun_range_m`` (500),
    ``gun_cone_half_angle_rad`` (2.9 deg), ``gun_hold_steps`` (10), ``kill_reward`` (100),
    ``geometry_reward_weight`` (0.1), ``tracking_reward`` (0), ``wall_penalty`` (0),
    ``min_start_separation_m``
    (1000), ``observation`` ("study" or "extended"), ``vehicle``.

    ``infos[agent]``: ``range_m``, ``ata_rad``, ``aa_rad``, ``wall_hit``, ``killed`` (this
    agent was killed), ``kill`` (this agent killed the other), ``outcome`` (+1 won, -1 lost,
    0 otherwise).
    """

    metadata = {"name": "dubins_dogfight_v0", "render_modes": [], "is_parallelizable": True}

    def __init__(self, **kwargs: Any) -> None:
        self.task = _make_task(**kwargs)
        self.world = DogfightWorld(1, self.task)
        self.possible_agents = list(AGENTS)
        self.agents: list[str] = []
        self._obs_space = self.task.observation_space()
        self._act_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self._np_random, _ = seeding.np_random()

    @functools.cache  # noqa: B019  (PettingZoo's documented pattern)
    def observation_space(self, agent: str) -> spaces.Box:
        return self._obs_space

    @functools.cache  # noqa: B019
    def action_space(self, agent: str) -> spaces.Box:
        return self._act_space

    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._np_random, _ = seeding.np_random(seed)
        self.world.reset_games(np.array([0]), [self._np_random])
        self.agents = list(self.possible_agents)
        return self._obs(), self._infos()

    def step(self, actions: dict[str, np.ndarray]):
        if not self.agents:
            raise RuntimeError("call reset() before step() (and after an engagement ends)")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"step() needs an action for every live agent; missing {missing}")
        a = []
        for agent in self.possible_agents:
            act = np.asarray(actions[agent])
            if act.shape != (2,):
                raise ValueError(f"action of {agent} has shape {act.shape}, expected (2,)")
            a.append(act)
        reward = self.world.step(np.stack(a)[None])[0]
        term = bool(self.world.terminated()[0])
        trunc = bool(self.world.truncated()[0])
        obs, infos = self._obs(), self._infos()
        rewards = {ag: float(reward[k]) for k, ag in enumerate(self.possible_agents)}
        terms = {ag: term for ag in self.possible_agents}
        truncs = {ag: trunc for ag in self.possible_agents}
        if term or trunc:
            self.agents = []
        return obs, rewards, terms, truncs, infos

    def _obs(self) -> dict[str, np.ndarray]:
        o = self.world.observations()[0]
        return {ag: o[k] for k, ag in enumerate(self.possible_agents)}

    def _infos(self) -> dict[str, dict[str, Any]]:
        w, geo = self.world, self.world.geo
        out = int(w.outcome()[0])
        infos = {}
        for k, ag in enumerate(self.possible_agents):
            infos[ag] = {"range_m": float(geo["range_m"][0, k]),
                         "ata_rad": float(geo["ata_rad"][0, k]),
                         "aa_rad": float(geo["aa_rad"][0, k]),
                         "wall_hit": bool(w.wall_hit[0, k]),
                         "killed": bool(w.killed[0, k]),
                         "kill": bool(w.killed[0, 1 - k]),
                         "outcome": out if k == 0 else -out}
        return infos

    def render(self) -> None:
        return None

    def close(self) -> None:
        pass


class Opponent(Protocol):
    """A policy for the other side: batched observations ``(G, n_obs)`` to actions ``(G, 2)``."""

    def act(self, obs: np.ndarray) -> np.ndarray: ...


class DubinsDogfightEnv(gym.Env):
    """``uav_0`` of the 2D dogfight against a fixed opponent (single-agent Gymnasium view).

    ## Description
    The engagement of :class:`Dubins2DDogfightEnv` seen from ``uav_0``; ``uav_1`` is flown by
    ``opponent`` (default: the scripted pure-pursuit pilot). Useful for training against a
    scripted pilot with the ordinary trainer and for evaluation.
    """ + _DOC_TABLES + """
    ## Arguments
    ``opponent``: an object with ``act(obs) -> actions`` (batched), or a name:
    ``"pure_pursuit"`` (default), ``"precise_pursuit"``, ``"straight"``, ``"random"``.
    Every keyword of :class:`Dubins2DDogfightEnv` is accepted.

    ``info``: as the PettingZoo env's ``infos["uav_0"]``, plus ``is_success`` (``uav_0``
    won).
    """

    metadata = {"render_modes": []}

    def __init__(self, opponent: str | Opponent = "pure_pursuit", **kwargs: Any) -> None:
        self.task = _make_task(**kwargs)
        self.world = DogfightWorld(1, self.task)
        self.observation_space = self.task.observation_space()
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.opponent_name = opponent if isinstance(opponent, str) else type(opponent).__name__
        self._opponent_spec = opponent
        self.opponent: Opponent | None = None
        self._needs_reset = True

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        # The start first, so that a seed gives the same start as batched_engagements.
        self.world.reset_games(np.array([0]), [self.np_random])
        if self.opponent is None or seed is not None:
            from flightcombat.dubins.opponents import make_opponent

            self.opponent = make_opponent(self._opponent_spec, self.task,
                                          seed=int(self.np_random.integers(2**31)))
        self._needs_reset = False
        return self.world.observations()[0, 0], self._info()

    def step(self, action):
        if self._needs_reset:
            raise RuntimeError("call reset() before step() (and after an episode ends)")
        a = np.asarray(action)
        if a.shape != (2,):
            raise ValueError(f"action has shape {a.shape}, expected (2,): (throttle, steering)")
        assert self.opponent is not None
        opp = np.asarray(self.opponent.act(self.world.observations()[:, 1]), dtype=np.float64)
        reward = self.world.step(np.stack([a.astype(np.float64), opp[0]])[None])[0, 0]
        term = bool(self.world.terminated()[0])
        trunc = bool(self.world.truncated()[0])
        self._needs_reset = term or trunc
        return self.world.observations()[0, 0], float(reward), term, trunc, self._info()

    def _info(self) -> dict[str, Any]:
        w, geo = self.world, self.world.geo
        out = int(w.outcome()[0])
        return {"range_m": float(geo["range_m"][0, 0]), "ata_rad": float(geo["ata_rad"][0, 0]),
                "aa_rad": float(geo["aa_rad"][0, 0]), "wall_hit": bool(w.wall_hit[0, 0]),
                "killed": bool(w.killed[0, 0]), "kill": bool(w.killed[0, 1]), "outcome": out,
                "is_success": out == 1}


def batched_engagements(task: DogfightTask, agent: Callable[[np.ndarray], np.ndarray],
                        opponent: Opponent, seeds: list[int],
                        record: bool = False) -> dict[str, Any]:
    """Fly ``len(seeds)`` engagements at once, ``agent`` as ``uav_0``; one per seed.

    Each engagement's start is drawn from its own generator seeded with its seed (the same
    start as ``DubinsDogfightEnv.reset(seed=s)`` gives). Returns per-engagement arrays:
    ``outcome`` (+1 agent won, -1 lost, 0 draw), ``steps``, ``agent_wall_hits``,
    ``opponent_wall_hits`` and ``return`` (the agent's summed reward); with ``record``, also
    ``paths_m``: per engagement a ``(T + 1, 2, 2)`` array (step, side, x/y) up to its end.
    """
    g = len(seeds)
    world = DogfightWorld(g, task)
    world.reset_games(np.arange(g), [seeding.np_random(s)[0] for s in seeds])
    live = np.ones(g, dtype=bool)
    outcome = np.zeros(g, dtype=int)
    steps = np.zeros(g, dtype=int)
    hits = np.zeros((g, 2), dtype=int)
    ret = np.zeros(g)
    frames = [np.stack([world.state.x_m, world.state.y_m], axis=1).reshape(2, g, 2)] if record \
        else None
    while live.any():
        obs = world.observations()
        a = np.asarray(agent(obs[:, 0]), dtype=np.float64)
        b = np.asarray(opponent.act(obs[:, 1]), dtype=np.float64)
        r = world.step(np.stack([a, b], axis=1))
        if frames is not None:
            frames.append(np.stack([world.state.x_m, world.state.y_m], axis=1).reshape(2, g, 2))
        ret += np.where(live, r[:, 0], 0.0)
        hits += world.wall_hit & live[:, None]
        done = (world.terminated() | world.truncated()) & live
        outcome[done] = world.outcome()[done]
        steps[done] = world.steps[done]
        live &= ~done
    out: dict[str, Any] = {"outcome": outcome, "steps": steps, "agent_wall_hits": hits[:, 0],
                           "opponent_wall_hits": hits[:, 1], "return": ret}
    if frames is not None:
        allf = np.stack(frames, axis=0).transpose(2, 0, 1, 3)  # (G, T + 1, side, xy)
        out["paths_m"] = [allf[i, : steps[i] + 1] for i in range(g)]
    return out
