"""Batched Dubins-vehicle (kinematic bicycle) model: N vehicles per call, no loop over them.

Every function here takes arrays of shape ``(N,)`` (or ``(N, 2)`` for actions) and works on
all N vehicles at once with numpy. The model is the study's UAV: a car-like vehicle that
accelerates along its heading and steers with a front-wheel angle.

Kinematics of one step of length ``dt_s`` (all per vehicle):

1. Throttle ``a`` in [-1, 1]. Inside the dead zone ``|a| < 0.15`` the vehicle coasts and a
   50 m/s^2 drag opposes its motion (it slows down to rest, never reverses). Outside it the
   longitudinal acceleration is ``500 * a`` m/s^2, capped at +-600 m/s^2. A negative throttle
   therefore brakes a forward-moving vehicle and, once it has stopped, drives it backwards.
2. The signed speed is clipped to [-300, 300] m/s.
3. Steering ``s`` in [-1, 1]: inside the dead zone ``|s| < 0.1`` the wheel angle is 0,
   otherwise it is ``s * 60 deg`` (the wheel is set instantly; there is no steering rate).
4. Kinematic bicycle with the vehicle length (50 m) as wheelbase: the path curvature is
   ``tan(steer) / wheelbase``, so the turn radius is ``wheelbase / tan(steer)`` whatever the
   speed (28.9 m at full steering). The step moves the vehicle along an exact circular arc of
   signed length ``(v_old + v_new) / 2 * dt`` (exact for a constant acceleration; a step in
   which the speed saturates or drag stops the vehicle is approximated by that average).

Collisions are not handled here (see :mod:`flightcombat.dubins.geometry`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Time step. The study does not give one; 0.1 s makes a 1000-step episode 100 s long, enough
#: to cross the 5.7 km arena diagonal five times at full speed, and a full-speed step 30 m long.
DT_S = 0.1
#: Vehicle length, used as the wheelbase of the kinematic bicycle (study: 50 m).
WHEELBASE_M = 50.0
#: Speed limit, forwards and backwards (study: maximum speed 300 m/s).
MAX_SPEED_MPS = 300.0
#: Longitudinal acceleration per unit throttle (study: acceleration = 500 * action).
ACCEL_PER_THROTTLE_MPS2 = 500.0
#: Acceleration cap (study: maximum 600 m/s^2; with |throttle| <= 1 the cap is never reached).
MAX_ACCEL_MPS2 = 600.0
#: Throttle dead zone (study: |a| < 0.15 means no thrust).
THROTTLE_DEAD_ZONE = 0.15
#: Drag that opposes the motion inside the throttle dead zone (study: 50 m/s^2).
DRAG_MPS2 = 50.0
#: Largest wheel angle (study: steering maps to at most 60 deg).
MAX_STEER_RAD = math.radians(60.0)
#: Steering dead zone (study: |s| < 0.1 means straight ahead).
STEER_DEAD_ZONE = 0.1


@dataclass(frozen=True)
class VehicleParams:
    """The vehicle's limits; the defaults are the study's values (see the module constants)."""

    dt_s: float = DT_S
    wheelbase_m: float = WHEELBASE_M
    max_speed_mps: float = MAX_SPEED_MPS
    accel_per_throttle_mps2: float = ACCEL_PER_THROTTLE_MPS2
    max_accel_mps2: float = MAX_ACCEL_MPS2
    throttle_dead_zone: float = THROTTLE_DEAD_ZONE
    drag_mps2: float = DRAG_MPS2
    max_steer_rad: float = MAX_STEER_RAD
    steer_dead_zone: float = STEER_DEAD_ZONE

    def __post_init__(self) -> None:
        positive = ("dt_s", "wheelbase_m", "max_speed_mps", "accel_per_throttle_mps2",
                    "max_accel_mps2", "max_steer_rad")
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"VehicleParams.{name} must be a finite number > 0, got {value!r}")
        for name in ("throttle_dead_zone", "steer_dead_zone"):
            value = getattr(self, name)
            if not (0.0 <= value < 1.0):
                raise ValueError(f"VehicleParams.{name} must be in [0, 1), got {value!r}")
        if not (math.isfinite(self.drag_mps2) and self.drag_mps2 >= 0):
            raise ValueError(f"VehicleParams.drag_mps2 must be >= 0, got {self.drag_mps2!r}")
        if not self.max_steer_rad < math.pi / 2:
            raise ValueError("VehicleParams.max_steer_rad must be below 90 deg (pi/2)")

    @property
    def min_turn_radius_m(self) -> float:
        """Radius of the tightest turn: ``wheelbase / tan(max steer)`` (28.9 m by default)."""
        return self.wheelbase_m / math.tan(self.max_steer_rad)


@dataclass
class VehicleState:
    """State of N vehicles, one float64 array of shape ``(N,)`` per field (struct of arrays).

    ``speed_mps`` is signed (negative: driving backwards); ``heading_rad`` is the nose
    direction, counter-clockwise from +x, wrapped to [-pi, pi); ``steer_rad`` is the wheel
    angle applied in the last step; ``accel_mps2`` the longitudinal acceleration applied in
    the last step (thrust or drag, after the speed limit; a collision stop is not included).
    """

    x_m: np.ndarray
    y_m: np.ndarray
    heading_rad: np.ndarray
    speed_mps: np.ndarray
    steer_rad: np.ndarray
    accel_mps2: np.ndarray

    @classmethod
    def zeros(cls, n: int) -> VehicleState:
        return cls(*(np.zeros(n) for _ in range(6)))

    @property
    def n(self) -> int:
        return self.x_m.shape[0]

    def copy(self) -> VehicleState:
        return VehicleState(*(np.array(a, copy=True) for a in self.arrays()))

    def arrays(self) -> tuple[np.ndarray, ...]:
        return (self.x_m, self.y_m, self.heading_rad, self.speed_mps, self.steer_rad,
                self.accel_mps2)

    def set_rows(self, rows: np.ndarray, other: VehicleState) -> None:
        """Overwrite the vehicles at indices ``rows`` with the vehicles of ``other`` (in order)."""
        for mine, theirs in zip(self.arrays(), other.arrays(), strict=True):
            mine[rows] = theirs

    def velocity_mps(self) -> tuple[np.ndarray, np.ndarray]:
        c, s = np.cos(self.heading_rad), np.sin(self.heading_rad)
        return self.speed_mps * c, self.speed_mps * s


def wrap_angle_rad(angle_rad: np.ndarray | float) -> np.ndarray:
    """Wrap angles to [-pi, pi)."""
    return np.mod(np.asarray(angle_rad) + np.pi, 2.0 * np.pi) - np.pi


def check_actions(actions: np.ndarray, n: int, width: int = 2) -> np.ndarray:
    """``actions`` as a float64 ``(n, width)`` array, or a ValueError naming the problem.

    Finite values outside [-1, 1] are clipped (as Gymnasium's continuous envs do); NaN or
    infinite values and wrong shapes are errors.
    """
    a = np.asarray(actions, dtype=np.float64)
    if a.shape != (n, width):
        if n == 1 and a.shape == (width,):
            a = a.reshape(1, width)
        else:
            raise ValueError(
                f"action has shape {a.shape}, expected ({n}, {width})"
                + (f" or ({width},)" if n == 1 else "")
                + ": one (throttle, steering) pair per vehicle"
            )
    if not np.isfinite(a).all():
        bad = np.argwhere(~np.isfinite(a))[0]
        raise ValueError(
            f"action contains a non-finite value ({a[tuple(bad)]!r} at index"
            f" {tuple(bad.tolist())}):"
            " throttle and steering must be finite numbers in [-1, 1]"
        )
    return np.clip(a, -1.0, 1.0)


def throttle_to_accel_mps2(throttle: np.ndarray, speed_mps: np.ndarray,
                           params: VehicleParams) -> np.ndarray:
    """Longitudinal acceleration commanded by ``throttle`` (before the speed limit).

    Inside the dead zone it is the drag, opposing the motion, sized so that it stops the
    vehicle at rest within the step rather than reversing it.
    """
    thrust = np.clip(params.accel_per_throttle_mps2 * throttle,
                     -params.max_accel_mps2, params.max_accel_mps2)
    drag = -np.sign(speed_mps) * np.minimum(params.drag_mps2, np.abs(speed_mps) / params.dt_s)
    return np.where(np.abs(throttle) < params.throttle_dead_zone, drag, thrust)


def steering_to_angle_rad(steering: np.ndarray, params: VehicleParams) -> np.ndarray:
    """Wheel angle for steering commands in [-1, 1], with the dead zone."""
    return np.where(np.abs(steering) < params.steer_dead_zone, 0.0,
                    steering * params.max_steer_rad)


def step_kinematics(state: VehicleState, actions: np.ndarray,
                    params: VehicleParams) -> tuple[VehicleState, np.ndarray]:
    """Advance N vehicles by one step, ignoring obstacles.

    ``actions`` is a checked ``(N, 2)`` array of (throttle, steering). Returns the new state
    and the signed heading change of the step (radians; the collision code uses it to place a
    blocked vehicle part-way along its arc).
    """
    throttle, steering = actions[:, 0], actions[:, 1]
    v0 = state.speed_mps
    accel = throttle_to_accel_mps2(throttle, v0, params)
    v1 = np.clip(v0 + accel * params.dt_s, -params.max_speed_mps, params.max_speed_mps)
    steer = steering_to_angle_rad(steering, params)
    arc_m = 0.5 * (v0 + v1) * params.dt_s
    dpsi = arc_m * np.tan(steer) / params.wheelbase_m
    # Exact arc: the chord has length arc * sinc(dpsi / 2) and points along the mid heading.
    chord_m = arc_m * np.sinc(dpsi / (2.0 * np.pi))
    mid = state.heading_rad + 0.5 * dpsi
    new = VehicleState(
        x_m=state.x_m + chord_m * np.cos(mid),
        y_m=state.y_m + chord_m * np.sin(mid),
        heading_rad=wrap_angle_rad(state.heading_rad + dpsi),
        speed_mps=v1,
        steer_rad=steer,
        accel_mps2=(v1 - v0) / params.dt_s,
    )
    return new, dpsi
