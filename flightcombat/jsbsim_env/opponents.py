"""The ``Opponent`` protocol and two scripted opponents that need no autopilot.

An opponent flies the second seat of :class:`~flightcombat.jsbsim_env.dogfight.F16DogfightEnv`.
It gets the observation from its own seat (in the env's preset, for learned policies) and the
:class:`SeatView` of its seat (the full state, for scripted and autopilot pilots, who need
more than a normalised vector), and returns a 5-axis action in [-1, 1].

The autopilot's maneuvers and behavioural-cloning policies implement the same protocol in
their own rooms; ``flightcombat.envs`` turns opponent names into objects.
"""

from __future__ import annotations

import math
from typing import Protocol, runtime_checkable

import numpy as np

from flightcombat.jsbsim_env.actions import throttle_action
from flightcombat.jsbsim_env.seat import SeatView
from flightcombat.jsbsim_env.units import DEG_TO_RAD, STANDARD_GRAVITY_MPS2


@runtime_checkable
class Opponent(Protocol):
    """Flies one seat. ``reset`` is called at every env reset with a derived seed.

    An opponent that reads only the ``SeatView`` may set ``uses_observation = False``; the
    env then skips building its observation vector and passes ``None``. One that was trained
    on a particular observation preset may name it as ``observation_preset``; the env then
    builds that preset for it, whatever preset the learner's seat uses.
    """

    def reset(self, seed: int | None = None) -> None: ...

    def act(self, observation: np.ndarray, view: SeatView) -> np.ndarray: ...


# Gains of the scripted pilots' proportional laws, tuned by hand on the f16 model at
# 3-8 km and 200-280 m/s (see tests/jsbsim_env/test_opponents.py).
#: Aileron per radian of bank error, and per rad/s of roll rate (damping).
BANK_GAIN = 2.0
ROLL_RATE_DAMPING = 0.4
#: Vertical-speed command per metre of altitude error (1/s), and its limit (m/s).
ALTITUDE_GAIN_PER_S = 0.1
MAX_CLIMB_RATE_MPS = 20.0
#: Elevator per m/s of vertical-speed error, and per g of extra load (the f16 FCS commands g).
VERTICAL_SPEED_GAIN = 0.01
LOAD_FACTOR_GAIN = 0.12
#: Throttle command per m/s of airspeed error, about the trimmed throttle.
SPEED_GAIN_PER_MPS = 0.02


def _hold_speed(view: SeatView, speed_mps: float) -> float:
    """Throttle action holding an airspeed, proportionally about the trimmed throttle."""
    cmd = view.own_trim_throttle_cmd + SPEED_GAIN_PER_MPS * (speed_mps - view.own.airspeed_mps)
    return throttle_action(cmd)


def _hold_bank_and_altitude(
    view: SeatView, bank_rad: float, altitude_m: float
) -> tuple[float, float]:
    """(elevator, aileron) that hold a bank angle and an altitude, proportionally."""
    s = view.own
    roll_err = math.remainder(bank_rad - s.roll_rad, 2.0 * math.pi)
    aileron = BANK_GAIN * roll_err - ROLL_RATE_DAMPING * s.roll_rate_rps
    vs_cmd = max(
        -MAX_CLIMB_RATE_MPS,
        min(MAX_CLIMB_RATE_MPS, ALTITUDE_GAIN_PER_S * (altitude_m - s.altitude_m)),
    )
    # In a bank the wings must carry 1/cos(bank) g to hold altitude.
    extra_g = 1.0 / max(math.cos(s.roll_rad), 0.2) - 1.0
    pull = LOAD_FACTOR_GAIN * extra_g + VERTICAL_SPEED_GAIN * (vs_cmd - s.v_up_mps)
    elevator = -pull  # negative elevator command is aft stick
    return max(-1.0, min(1.0, elevator)), max(-1.0, min(1.0, aileron))


class StraightOpponent:
    """Straight and level at its start altitude and trimmed throttle. Never fights back;
    the easiest target, and the first rung of the opponent curriculum."""

    name = "straight"
    uses_observation = False

    def __init__(self) -> None:
        self._altitude_m: float | None = None
        self._speed_mps = 0.0

    def reset(self, seed: int | None = None) -> None:
        self._altitude_m = None

    def act(self, observation: np.ndarray, view: SeatView) -> np.ndarray:
        if self._altitude_m is None:
            self._altitude_m, self._speed_mps = view.own.altitude_m, view.own.airspeed_mps
        elevator, aileron = _hold_bank_and_altitude(view, 0.0, self._altitude_m)
        return np.array([_hold_speed(view, self._speed_mps), -1.0, elevator, 0.0, aileron])


class LevelTurnOpponent:
    """A sustained level turn at a fixed bank (default 60 deg, 2 g) at its start speed, in a
    direction drawn at each reset. Harder to track than ``straight``; still never shoots
    back on purpose."""

    name = "level_turn"
    uses_observation = False

    def __init__(self, bank_deg: float = 60.0) -> None:
        if not 0.0 < bank_deg < 85.0:
            raise ValueError(f"bank_deg = {bank_deg} must be in (0, 85) degrees")
        self.bank_rad = bank_deg * DEG_TO_RAD
        self._direction = 1.0
        self._altitude_m: float | None = None
        self._speed_mps = 0.0
        self._rng = np.random.default_rng()

    @property
    def load_factor_g(self) -> float:
        return 1.0 / math.cos(self.bank_rad)

    def turn_rate_rps(self, speed_mps: float) -> float:
        n = self.load_factor_g
        return STANDARD_GRAVITY_MPS2 * math.sqrt(n * n - 1.0) / speed_mps

    def reset(self, seed: int | None = None) -> None:
        self._rng = np.random.default_rng(seed)
        self._direction = 1.0 if self._rng.random() < 0.5 else -1.0
        self._altitude_m = None

    def act(self, observation: np.ndarray, view: SeatView) -> np.ndarray:
        if self._altitude_m is None:
            self._altitude_m, self._speed_mps = view.own.altitude_m, view.own.airspeed_mps
        elevator, aileron = _hold_bank_and_altitude(
            view, self._direction * self.bank_rad, self._altitude_m
        )
        return np.array([_hold_speed(view, self._speed_mps), -1.0, elevator, 0.0, aileron])
