"""Outer loops: heading hold, altitude hold, speed hold and a level turn at a commanded g.

They command the inner loops (:mod:`flightcombat.autopilot.inner`) with a bank error and a
load factor:

| loop          | measures           | commands            | law                               |
|---------------|--------------------|---------------------|-----------------------------------|
| heading hold  | course error       | bank                | turn rate = k * error, bank =     |
|               |                    |                     | atan(rate * V / g), limited       |
| altitude hold | altitude, vertical | vertical lift (g)   | vs = k * error (limited); PI on   |
|               | speed              |                     | vs -> lift; n = lift / cos(bank)  |
| speed hold    | true airspeed      | throttle,           | the inner airspeed loop           |
|               |                    | speedbrake          |                                   |
| level turn    | altitude, vertical | bank at a fixed g   | n = commanded g; the bank sets    |
|               | speed              |                     | the vertical lift: cos(bank) =    |
|               |                    |                     | lift / n                          |

The level turn holds the *g* and flies the altitude with the bank, not the other way round:
at 5 g (78 deg of bank) one degree of bank moves the vertical lift by 0.09 g, so a loop that
held the bank and flew the altitude with g would have to chase a steep, touchy gain.
"""

from __future__ import annotations

import math

import numpy as np

from flightcombat.autopilot.config import AutopilotConfig, OuterLoopConfig
from flightcombat.autopilot.inner import InnerCommand, InnerLoops, wrap_pi
from flightcombat.autopilot.pid import PID
from flightcombat.jsbsim_env.simulator import AircraftState
from flightcombat.jsbsim_env.units import DEG_TO_RAD, STANDARD_GRAVITY_MPS2

#: A bank beyond which 1 / cos(bank) is not used to size the pull (it would ask > 5 g).
_MAX_COMPENSATED_BANK_RAD = math.acos(0.2)
#: Speeds below this (m/s) are treated as this in the kinematics (no division by ~0).
_MIN_SPEED_MPS = 30.0


def flight_path_angle_rad(state: AircraftState) -> float:
    """Climb angle of the velocity vector (rad, + up)."""
    horizontal = math.hypot(state.v_east_mps, state.v_north_mps)
    return math.atan2(state.v_up_mps, horizontal)


def course_rad(state: AircraftState) -> float:
    """Heading of the velocity vector, clockwise from north (rad)."""
    if math.hypot(state.v_east_mps, state.v_north_mps) < 1.0:
        return state.yaw_rad
    return math.atan2(state.v_east_mps, state.v_north_mps)


class OuterLoops:
    """Heading, altitude and level-turn laws; they return (bank error, load factor)."""

    def __init__(self, config: OuterLoopConfig, dt_s: float) -> None:
        self.config = config
        self.dt_s = dt_s
        self.vertical_speed_pid = PID(config.vertical_speed, dt_s)
        self.max_bank_rad = config.max_bank_deg * DEG_TO_RAD

    def reset(self) -> None:
        self.vertical_speed_pid.reset()

    def bank_for_heading(self, state: AircraftState, heading_rad: float) -> float:
        """Bank (rad) that turns onto ``heading_rad``: a turn rate proportional to the error.

        The error is taken on the course (the velocity's heading), not the nose's: the
        nose yaws with every roll (adverse and proverse yaw), and at 390 m/s that coupling,
        through a bank gain of V / g per radian, kept the roll loop in a 0.2 s limit cycle.
        """
        error = wrap_pi(heading_rad - course_rad(state))
        rate = self.config.heading_gain_per_s * error
        speed = max(state.airspeed_mps, _MIN_SPEED_MPS)
        bank = math.atan(rate * speed / STANDARD_GRAVITY_MPS2)
        return min(max(bank, -self.max_bank_rad), self.max_bank_rad)

    def vertical_speed_for_altitude(self, state: AircraftState, altitude_m: float) -> float:
        c = self.config
        vs = c.altitude_gain_per_s * (altitude_m - state.altitude_m)
        return min(max(vs, -c.max_vertical_speed_mps), c.max_vertical_speed_mps)

    def vertical_lift_g(self, state: AircraftState, vertical_speed_mps: float) -> float:
        """Vertical component of the load factor (g) that flies a vertical speed."""
        gamma = flight_path_angle_rad(state)
        return math.cos(gamma) + self.vertical_speed_pid.update(vertical_speed_mps,
                                                                state.v_up_mps)

    def hold(self, state: AircraftState, bank_rad: float, altitude_m: float
             ) -> tuple[float, float]:
        """(bank error, load factor) that hold a bank angle and an altitude."""
        lift = self.vertical_lift_g(state, self.vertical_speed_for_altitude(state, altitude_m))
        bank_for_pull = min(abs(state.roll_rad), _MAX_COMPENSATED_BANK_RAD)
        return wrap_pi(bank_rad - state.roll_rad), lift / math.cos(bank_for_pull)

    def level_turn(self, state: AircraftState, load_factor_g: float, direction: float,
                   altitude_m: float) -> tuple[float, float]:
        """(bank error, load factor) of a level turn at ``load_factor_g`` (direction +1 right)."""
        lift = self.vertical_lift_g(state, self.vertical_speed_for_altitude(state, altitude_m))
        n = max(load_factor_g, 1.0)
        bank = math.acos(min(max(lift / n, 0.0), 1.0))
        return wrap_pi(math.copysign(bank, direction) - state.roll_rad), n


class Autopilot:
    """Inner and outer loops together, for one aircraft at the env's decision step.

    Every method returns the env action ``[throttle, speedbrake, elevator, rudder, aileron]``.
    Speeds are held by the throttle unless a ``throttle_cmd`` (0 idle ... 1 full burner) is
    given.
    """

    def __init__(self, config: AutopilotConfig | None = None, dt_s: float = 0.1) -> None:
        self.config = config or AutopilotConfig()
        self.dt_s = dt_s
        self.inner = InnerLoops(self.config.inner, dt_s)
        self.outer = OuterLoops(self.config.outer, dt_s)

    def reset(self, trim_throttle_cmd: float = 0.0) -> None:
        self.inner.reset(trim_throttle_cmd)
        self.outer.reset()

    def fly(self, state: AircraftState, roll_error_rad: float, load_factor_g: float,
            speed_mps: float | None = None, throttle_cmd: float | None = None,
            speedbrake: bool | None = None, aileron_limit: float = 1.0) -> np.ndarray:
        """Inner loops only: null a bank error, hold a load factor and a speed or throttle."""
        return self.inner.action(state, InnerCommand(roll_error_rad, load_factor_g, speed_mps,
                                                     throttle_cmd, speedbrake, aileron_limit))

    def hold(self, state: AircraftState, heading_rad: float, altitude_m: float,
             speed_mps: float | None = None, throttle_cmd: float | None = None) -> np.ndarray:
        """Heading, altitude and speed hold (a heading change is flown as a banked turn)."""
        bank = self.outer.bank_for_heading(state, heading_rad)
        roll_error, n = self.outer.hold(state, bank, altitude_m)
        return self.fly(state, roll_error, n, speed_mps, throttle_cmd)

    def hold_bank(self, state: AircraftState, bank_rad: float, altitude_m: float,
                  speed_mps: float | None = None, throttle_cmd: float | None = None
                  ) -> np.ndarray:
        """Bank, altitude and speed hold."""
        roll_error, n = self.outer.hold(state, bank_rad, altitude_m)
        return self.fly(state, roll_error, n, speed_mps, throttle_cmd)

    def level_turn(self, state: AircraftState, load_factor_g: float, direction: float,
                   altitude_m: float, speed_mps: float | None = None,
                   throttle_cmd: float | None = None) -> np.ndarray:
        """A level turn at ``load_factor_g`` (direction +1 right, -1 left) at an altitude."""
        roll_error, n = self.outer.level_turn(state, load_factor_g, direction, altitude_m)
        return self.fly(state, roll_error, n, speed_mps, throttle_cmd)
