"""Scripted pilots for the 2D dogfight, flying from their own observation (batched).

Every pilot maps a batch of observations ``(G, n_obs)`` (the layout of
:class:`~flightcombat.dubins.dogfight.Dubins2DDogfightEnv`, "study" or "extended") to
actions ``(G, 2)``, the same protocol a trained actor follows, so either can fly either side.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from flightcombat.dubins.dogfight import DogfightTask, Opponent
from flightcombat.dubins.vehicle import MAX_SPEED_MPS, wrap_angle_rad

#: Observation indices of the fields the pilots use (the same in both layouts).
_VX, _VY, _ATA = 3, 4, 8
#: Indices used by the standoff pilot (the "extended" layout only).
_X, _Y, _HEADING, _OPP_X, _OPP_Y = 0, 1, 2, 5, 6
_OPP_HEADING, _OPP_VX, _OPP_VY, _OWN_HOLD, _OWN_SPEED = 9, 10, 11, 15, 18
_EXTENDED_N_OBS = 20
#: Below this speed the pure-pursuit pilot steers fully towards the target (the turn rate
#: of a kinematic bicycle is proportional to speed, so a gentle command would do nothing).
_MIN_SPEED_MPS = 1.0
#: The standoff pilot's steering law divides by the step's arc; below this (near rest) it
#: steers as if moving this far, i.e. fully towards its aim.
_MIN_ARC_M = 0.05


class PurePursuit:
    """Full throttle, nose on the target: the steering that would null the bearing error in
    one step, ``atan(error * wheelbase / (speed * dt))``, clipped to the wheel's range.

    It knows nothing of walls (pure pursuit), so it can be led into one. Errors under the
    steering dead zone (3.6 deg at full speed) are left alone, as the vehicle forces.
    """

    def __init__(self, task: DogfightTask, throttle: float = 1.0) -> None:
        self.params = task.vehicle
        self.throttle = float(throttle)

    def act(self, obs: np.ndarray) -> np.ndarray:
        obs = np.atleast_2d(np.asarray(obs, dtype=np.float64))
        error = obs[:, _ATA] * math.pi
        speed = np.hypot(obs[:, _VX], obs[:, _VY]) * MAX_SPEED_MPS
        p = self.params
        step_m = np.maximum(speed, _MIN_SPEED_MPS) * p.dt_s
        steer_rad = np.arctan(error * p.wheelbase_m / step_m)
        steering = np.clip(steer_rad / p.max_steer_rad, -1.0, 1.0)
        return np.stack([np.full_like(steering, self.throttle), steering], axis=1)


class PrecisePursuit(PurePursuit):
    """Pure pursuit at a chosen cruise speed (default 150 m/s) instead of full throttle.

    Slower, the same dead-band steering command turns the nose by less per step (3.6 deg at
    300 m/s, 1.8 deg at 150 m/s), so the nose settles nearer the target: a scripted baseline
    for the skill the narrow gun cone rewards.
    """

    def __init__(self, task: DogfightTask, speed_mps: float = 150.0) -> None:
        super().__init__(task)
        self.speed_mps = float(speed_mps)

    def act(self, obs: np.ndarray) -> np.ndarray:
        out = super().act(obs)
        obs = np.atleast_2d(np.asarray(obs, dtype=np.float64))
        # Own speed (positive: this pilot never reverses) from the velocity fields.
        speed = np.hypot(obs[:, _VX], obs[:, _VY]) * MAX_SPEED_MPS
        p = self.params
        throttle = np.clip((self.speed_mps - speed) / (p.accel_per_throttle_mps2 * p.dt_s),
                           -1.0, 1.0)
        out[:, 0] = np.where(np.abs(throttle) < p.throttle_dead_zone, 0.0, throttle)
        return out


class Standoff:
    """A gun-aware pilot that exploits pure pursuit's dead-banded aim (extended layout only).

    The kill rule is symmetric: whoever holds the other 10 steps first inside 500 m wins,
    and two pilots nose-on at the merge kill each other in the same step (a draw: most of
    precise pursuit's non-wins). A pursuer whose steering has a dead zone does not correct an
    aim error below it (3.6 deg at full speed), so its error can sit just outside the 2.9 deg
    cone for several steps. This pilot

    * closes at full speed from afar;
    * inside ``wait_start_m`` holds the range at ``wait_range_m`` (just outside the gun
      range), braking on a ``brake_mps2`` profile, its nose ``offset_deg`` off the line of
      sight on the side that turns the sight line away from the opponent's nose;
    * when the opponent's error leaves the cone (or once it holds the opponent itself),
      comes in to ``hold_range_m`` at no more than ``attack_speed_mps`` either way (slow, its
      steering is fine: at 60 m/s the wheel's dead zone is 0.7 deg of heading a step),
      its nose on the opponent's position one step ahead, and so starts its 10 steps first.

    Against pure pursuit it won all of 200 + 200 training-side starts (seeds 0..199 and
    5000..5199) and all of the 100 evaluation starts (10000..10099); the parameters were
    chosen on the first 200. (Precise pursuit: 53%, 52%, 67%.) It flies from its own
    observation, as a trained actor does.
    """

    def __init__(self, task: DogfightTask, wait_range_m: float = 530.0,
                 hold_range_m: float = 380.0, commit_range_m: float = 560.0,
                 wait_start_m: float = 1200.0, offset_deg: float = 10.0,
                 brake_mps2: float = 480.0, attack_speed_mps: float = 60.0) -> None:
        if task.observation != "extended":
            raise ValueError("the standoff pilot needs the 'extended' observation (the"
                             f" opponent's heading and velocity), not {task.observation!r}")
        self.task = task
        self.params = task.vehicle
        self.wait_range_m, self.hold_range_m = float(wait_range_m), float(hold_range_m)
        self.commit_range_m, self.wait_start_m = float(commit_range_m), float(wait_start_m)
        self.offset_rad = math.radians(offset_deg)
        self.brake_mps2 = float(brake_mps2)
        self.attack_speed_mps = float(attack_speed_mps)

    def act(self, obs: np.ndarray) -> np.ndarray:
        from flightcombat.dubins.dogfight import POSITION_SCALE_M

        obs = np.atleast_2d(np.asarray(obs, dtype=np.float64))
        if obs.shape[1] != _EXTENDED_N_OBS:
            raise ValueError(f"the standoff pilot reads the extended observation"
                             f" ({_EXTENDED_N_OBS} fields), got {obs.shape[1]}")
        p, cone = self.params, self.task.gun_cone_half_angle_rad
        px, py = obs[:, _X] * POSITION_SCALE_M, obs[:, _Y] * POSITION_SCALE_M
        ox, oy = obs[:, _OPP_X] * POSITION_SCALE_M, obs[:, _OPP_Y] * POSITION_SCALE_M
        h, ho = obs[:, _HEADING] * math.pi, obs[:, _OPP_HEADING] * math.pi
        ovx, ovy = obs[:, _OPP_VX] * MAX_SPEED_MPS, obs[:, _OPP_VY] * MAX_SPEED_MPS
        v = obs[:, _OWN_SPEED] * MAX_SPEED_MPS
        dx, dy = ox - px, oy - py
        rng = np.maximum(np.hypot(dx, dy), 1e-6)
        opp_ata = wrap_angle_rad(np.arctan2(-dy, -dx) - ho)
        opp_closing_mps = -(ovx * dx + ovy * dy) / rng
        attack = (obs[:, _OWN_HOLD] > 0) | ((np.abs(opp_ata) > cone)
                                            & (rng < self.commit_range_m))
        wait = ~attack & (rng < self.wait_start_m)
        gap = rng - np.where(attack, self.hold_range_m, self.wait_range_m)
        # The closure that still stops at the wanted range braking at brake_mps2.
        closure = np.sign(gap) * np.sqrt(2.0 * self.brake_mps2 * np.abs(gap))
        cap = np.where(attack, self.attack_speed_mps, p.max_speed_mps)
        v_des = np.where(attack | wait, np.clip(closure - opp_closing_mps, -cap, cap),
                         p.max_speed_mps)
        throttle = np.clip((v_des - v) / (p.accel_per_throttle_mps2 * p.dt_s), -1.0, 1.0)
        throttle = np.where(np.abs(throttle) < p.throttle_dead_zone, 0.0, throttle)
        # This step's arc (dead-zone drag included), to aim from where the step will end.
        accel = np.where(throttle == 0.0, -np.sign(v) * np.minimum(p.drag_mps2,
                                                                   np.abs(v) / p.dt_s),
                         throttle * p.accel_per_throttle_mps2)
        v1 = np.clip(v + accel * p.dt_s, -p.max_speed_mps, p.max_speed_mps)
        arc_m = 0.5 * (v + v1) * p.dt_s
        los = np.arctan2(oy + ovy * p.dt_s - (py + arc_m * np.sin(h)),
                         ox + ovx * p.dt_s - (px + arc_m * np.cos(h)))
        offset = np.where(wait, np.sign(opp_ata) * self.offset_rad, 0.0)
        error = wrap_angle_rad(los + offset - h)
        arc_m = np.where(np.abs(arc_m) < _MIN_ARC_M, np.where(arc_m < 0, -_MIN_ARC_M,
                                                              _MIN_ARC_M), arc_m)
        steering = np.clip(np.arctan(error * p.wheelbase_m / arc_m) / p.max_steer_rad,
                           -1.0, 1.0)
        return np.stack([throttle, steering], axis=1)


class Straight:
    """Full throttle, wheel straight: flies into a wall and pushes against it."""

    def act(self, obs: np.ndarray) -> np.ndarray:
        n = np.atleast_2d(obs).shape[0]
        return np.tile([1.0, 0.0], (n, 1))


class RandomPilot:
    """Uniform random actions from its own generator."""

    def __init__(self, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(seed)

    def act(self, obs: np.ndarray) -> np.ndarray:
        n = np.atleast_2d(obs).shape[0]
        return self.rng.uniform(-1.0, 1.0, (n, 2))


SCRIPTED = ("pure_pursuit", "precise_pursuit", "standoff", "straight", "random")


def make_opponent(spec: Any, task: DogfightTask, seed: int | None = None) -> Opponent:
    """A pilot from a name in :data:`SCRIPTED` or an object with ``act`` (returned as is)."""
    if hasattr(spec, "act"):
        return spec
    if spec == "pure_pursuit":
        return PurePursuit(task)
    if spec == "precise_pursuit":
        return PrecisePursuit(task)
    if spec == "standoff":
        return Standoff(task)
    if spec == "straight":
        return Straight()
    if spec == "random":
        return RandomPilot(seed)
    raise ValueError(f"unknown opponent {spec!r}: use one of {', '.join(SCRIPTED)}, or pass an"
                     " object with act(obs) -> actions")
