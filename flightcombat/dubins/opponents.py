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
from flightcombat.dubins.vehicle import MAX_SPEED_MPS

#: Observation indices of the fields the pilots use (the same in both layouts).
_VX, _VY, _ATA = 3, 4, 8
#: Below this speed the pure-pursuit pilot steers fully towards the target (the turn rate
#: of a kinematic bicycle is proportional to speed, so a gentle command would do nothing).
_MIN_SPEED_MPS = 1.0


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


SCRIPTED = ("pure_pursuit", "precise_pursuit", "straight", "random")


def make_opponent(spec: Any, task: DogfightTask, seed: int | None = None) -> Opponent:
    """A pilot from a name in :data:`SCRIPTED` or an object with ``act`` (returned as is)."""
    if hasattr(spec, "act"):
        return spec
    if spec == "pure_pursuit":
        return PurePursuit(task)
    if spec == "precise_pursuit":
        return PrecisePursuit(task)
    if spec == "straight":
        return Straight()
    if spec == "random":
        return RandomPilot(seed)
    raise ValueError(f"unknown opponent {spec!r}: use one of {', '.join(SCRIPTED)}, or pass an"
                     " object with act(obs) -> actions")
