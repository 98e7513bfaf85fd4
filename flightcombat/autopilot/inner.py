"""Inner loops of the fly-by-wire F-16: they turn a bank error, a load factor and an airspeed
into the env's 5-axis action.

| loop          | command          | actuator           | law                                 |
|---------------|------------------|--------------------|-------------------------------------|
| bank hold     | bank error (rad) | aileron            | PI -> roll-rate command (braking    |
|               |                  |                    | curve, roll-g limit) -> aileron     |
| load factor   | Nz (g)           | elevator (aft =    | scheduled feedforward + scheduled   |
|               |                  | pull)              | PI; g limits and onset limit        |
| coordination  | sideslip -> 0    | rudder             | PI on beta                          |
| airspeed hold | TAS (m/s)        | throttle,          | PI about the trim throttle; brake   |
|               |                  | speedbrake         | when too fast at idle (hysteresis)  |

Why these commands: the f16 model's FCS already closes a roll-rate loop on the aileron
(~3 rad/s per unit of stick), a blended pitch-rate/g loop on the elevator and a yaw damper
on the rudder; the autopilot closes attitude, g and sideslip around them. The bank loop takes
an *error*, not an angle, so that guidance can compute it singularity-free in body axes
(the Euler roll angle is meaningless near the vertical).

The load factor is limited to ``[min_load_factor_g, max_load_factor_g]`` here, whatever an
outer loop asks: the g limit of every maneuver.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flightcombat.autopilot.config import InnerLoopConfig
from flightcombat.autopilot.pid import PID
from flightcombat.jsbsim_env.actions import throttle_action
from flightcombat.jsbsim_env.simulator import AircraftState

#: Below this calibrated airspeed (m/s) the g schedule is held at its lowest node.
_MIN_SCHEDULE_CAS_MPS = 1.0


@dataclass(slots=True)
class InnerCommand:
    """What the inner loops hold for one step.

    ``speed_mps`` is held by the throttle; ``throttle_cmd`` (0 idle, 0.5 military, 1 full
    burner) overrides it when given. ``speedbrake`` forces the brake open or shut; ``None``
    leaves it to the airspeed loop.
    """

    roll_error_rad: float
    load_factor_g: float
    speed_mps: float | None = None
    throttle_cmd: float | None = None
    speedbrake: bool | None = None
    #: Share (0-1] of the roll-rate limit available (gentle rolls while tracking).
    aileron_limit: float = 1.0


class InnerLoops:
    """The four inner loops at the env's fixed decision step ``dt_s``."""

    def __init__(self, config: InnerLoopConfig, dt_s: float) -> None:
        self.config = config
        self.dt_s = dt_s
        self.bank_pid = PID(config.bank, dt_s)
        self.load_factor_pid = PID(config.load_factor, dt_s)
        self.sideslip_pid = PID(config.sideslip, dt_s)
        self.airspeed_pid = PID(config.airspeed, dt_s)
        sched = config.load_factor_schedule
        self._cas = np.asarray(sched.cas_mps)
        self._per_g = np.asarray(sched.pull_per_g)
        self._per_g_ref = float(np.interp(sched.reference_cas_mps, self._cas, self._per_g))
        self._speedbrake_open = False
        self._last_aileron = 0.0
        self.last_roll_rate_cmd_rps = 0.0
        self.last_load_factor_cmd_g = 1.0

    def reset(self, trim_throttle_cmd: float = 0.0) -> None:
        """Forget the loops' history; the airspeed integrator starts at the trim throttle."""
        self.bank_pid.reset()
        self.load_factor_pid.reset()
        self.sideslip_pid.reset()
        self.airspeed_pid.reset(integral=trim_throttle_cmd)
        self._speedbrake_open = False
        self._last_aileron = 0.0
        self.last_load_factor_cmd_g = 1.0

    # -- the loops --------------------------------------------------------------------------
    def aileron(self, state: AircraftState, roll_error_rad: float, limit: float = 1.0) -> float:
        """Aileron that nulls a bank error (rad, positive = roll right).

        Two loops: the bank error -> a roll-rate command (PI, then held under the braking
        curve ``sqrt(2 * max_roll_accel * |error|)`` so that the roll stops where it
        should, and under the roll-rate limit, times ``limit`` and the roll-g
        interconnect); the roll-rate command -> aileron (the FCS's own rate gain fed
        forward, plus a proportional trim on the measured rate). The aileron then slews
        at most ``aileron_slew_per_s``.
        """
        c = self.config
        # The roll-g interconnect works on the larger of the g asked and the g flown: a g
        # command that has just been cut does not unload the aircraft at once.
        n = max(self.last_load_factor_cmd_g, state.load_factor_g)
        p_max = c.max_roll_rate_rps * self.roll_authority(n) * min(max(limit, 0.0), 1.0)
        # The integrator trims steady errors only: during a roll the braking curve below
        # caps the command, which the PID cannot see (it wound up and overshot 4 deg).
        p_cmd = self.bank_pid.update(0.0, 0.0, error=roll_error_rad,
                                     integrate=abs(roll_error_rad) < c.bank_integrate_within_rad)
        brake = math.sqrt(2.0 * c.max_roll_accel_rps2 * abs(roll_error_rad))
        bound = min(p_max, brake)
        p_cmd = min(max(p_cmd, -bound), bound)
        a = p_cmd / c.roll_rate_per_aileron_rps + c.roll_rate_gain * (p_cmd - state.roll_rate_rps)
        a = min(max(a, -1.0), 1.0)
        step = self.aileron_slew_per_s(n) * self.dt_s
        a = min(max(a, self._last_aileron - step), self._last_aileron + step)
        self._last_aileron = a
        self.last_roll_rate_cmd_rps = p_cmd
        return a

    def roll_authority(self, load_factor_g: float) -> float:
        """Share of the roll-rate limit at a load factor: a roll-g interconnect, as in the
        real F-16's FCS.

        Full authority up to ``roll_limit_start_g``, then linearly down to
        ``roll_authority_at_max_g`` at the g limit: on the f16 model, stopping a fast roll
        adds up to +2 g (measured: a 190 deg/s roll stopped at 8 g took Nz to 10.2 g).
        """
        c = self.config
        if load_factor_g <= c.roll_limit_start_g:
            return 1.0
        f = (load_factor_g - c.roll_limit_start_g) / max(
            c.max_load_factor_g - c.roll_limit_start_g, 1e-6)
        return 1.0 - min(f, 1.0) * (1.0 - c.roll_authority_at_max_g)

    def aileron_slew_per_s(self, load_factor_g: float) -> float:
        """Aileron slew-rate limit at a load factor (per s): ``aileron_slew_per_s`` up to
        ``roll_limit_start_g``, down linearly to ``aileron_slew_at_max_g_per_s`` at the g
        limit. On the f16 model a change of aileron moves the load factor by ~4.5 g per
        unit (its tailerons), until the FCS's pitch loop takes it out ~0.4 s later."""
        c = self.config
        if load_factor_g <= c.roll_limit_start_g:
            return c.aileron_slew_per_s
        f = min((load_factor_g - c.roll_limit_start_g)
                / max(c.max_load_factor_g - c.roll_limit_start_g, 1e-6), 1.0)
        return c.aileron_slew_per_s + f * (c.aileron_slew_at_max_g_per_s - c.aileron_slew_per_s)

    def pull_per_g(self, calibrated_airspeed_mps: float) -> float:
        """The scheduled aft stick per g at a calibrated airspeed."""
        cas = max(calibrated_airspeed_mps, _MIN_SCHEDULE_CAS_MPS)
        return float(np.interp(cas, self._cas, self._per_g))

    def clip_load_factor(self, load_factor_g: float, roll_rate_rps: float = 0.0) -> float:
        """The g limits, the upper one lowered while rolling fast (the other half of the
        roll-g interconnect: a roll stopped under g adds g)."""
        c = self.config
        high = max(c.max_load_factor_g - c.roll_rate_g_per_rps * abs(roll_rate_rps),
                   c.max_load_factor_g_rolling)
        return min(max(load_factor_g, c.min_load_factor_g), high)

    def elevator(self, state: AircraftState, load_factor_g: float) -> float:
        """Elevator action (negative = aft stick) that holds a load factor, g-limited."""
        n_cmd = self.clip_load_factor(load_factor_g, state.roll_rate_rps)
        # g onset limit: a step of several g overshoots by ~1 g at high dynamic pressure.
        onset = self.config.g_onset_per_s * self.dt_s
        last = self.last_load_factor_cmd_g
        n_cmd = min(max(n_cmd, last - onset), last + onset)
        self.last_load_factor_cmd_g = n_cmd
        per_g = self.pull_per_g(state.calibrated_airspeed_mps)
        scale = per_g / self._per_g_ref
        # The f16 FCS holds, at zero stick, the load factor that would fly level in the
        # present attitude (its fcs/n-pilot-z-correction = cos(pitch) cos(roll)): 1 g wings
        # level, 0 g at 90 deg of bank, -1 g inverted. The feedforward is the stick for the
        # g *beyond* that; without this term a fast roll through 90 deg dropped the g to
        # -1.4 g while 1 g was asked.
        fcs_g = math.cos(state.pitch_rad) * math.cos(state.roll_rad)
        pull = self.load_factor_pid.update(n_cmd * scale, state.load_factor_g * scale,
                                           feedforward=per_g * (n_cmd - fcs_g))
        return -pull

    def rudder(self, state: AircraftState) -> float:
        """Rudder that drives the sideslip to zero (rudder + raises beta on the f16)."""
        return self.sideslip_pid.update(0.0, state.beta_rad)

    def throttle(self, state: AircraftState, speed_mps: float) -> tuple[float, float]:
        """(throttle action, speedbrake action) that hold a true airspeed."""
        cmd = self.airspeed_pid.update(speed_mps, state.airspeed_mps)
        too_fast_mps = state.airspeed_mps - speed_mps
        c = self.config
        if self._speedbrake_open:
            self._speedbrake_open = too_fast_mps > c.speedbrake_close_error_mps
        else:
            self._speedbrake_open = (too_fast_mps > c.speedbrake_open_error_mps
                                     and cmd <= c.airspeed.output_min)
        return throttle_action(cmd), (1.0 if self._speedbrake_open else -1.0)

    # -- someone else flew ----------------------------------------------------------------
    def track(self, state: AircraftState, action: tuple[float, ...]) -> None:
        """The last step flew ``action`` (the env's 5 axes), not these loops' output: bring
        every memory that shapes the next output in line with what was flown (bumpless
        transfer), so that the loops act from the flight as it is. Each PID tracks its
        actuator; the aileron slew limit starts from the aileron flown, the g onset limit
        from the g flown, the speedbrake hysteresis from the brake flown. The bank loop's
        integrator is left alone: it only trims errors under ``bank_integrate_within_rad``
        and its output (a roll-rate command) is not an actuator."""
        throttle, speedbrake, elevator, rudder, aileron = (float(a) for a in action)
        self.airspeed_pid.track(0.5 * (throttle + 1.0))
        self._speedbrake_open = speedbrake > 0.0
        self.load_factor_pid.track(-elevator)
        self.sideslip_pid.track(rudder)
        self._last_aileron = aileron
        self.last_load_factor_cmd_g = state.load_factor_g

    # -- all together -------------------------------------------------------------------------
    def action(self, state: AircraftState, command: InnerCommand) -> np.ndarray:
        """The env action ``[throttle, speedbrake, elevator, rudder, aileron]``."""
        if command.throttle_cmd is not None:
            throttle = throttle_action(command.throttle_cmd)
            # Keep the airspeed integrator at the throttle in use: no bump on hand-back.
            self.airspeed_pid.reset(integral=command.throttle_cmd)
            speedbrake = -1.0
        elif command.speed_mps is not None:
            throttle, speedbrake = self.throttle(state, command.speed_mps)
        else:
            raise ValueError("an InnerCommand needs speed_mps or throttle_cmd")
        if command.speedbrake is not None:
            speedbrake = 1.0 if command.speedbrake else -1.0
        roll_error = command.roll_error_rad
        if not math.isfinite(roll_error) or not math.isfinite(command.load_factor_g):
            raise ValueError(f"non-finite inner command {command}")
        return np.array([
            throttle,
            speedbrake,
            self.elevator(state, command.load_factor_g),
            self.rudder(state),
            self.aileron(state, roll_error, command.aileron_limit),
        ])


def wrap_pi(angle_rad: float) -> float:
    """An angle wrapped to [-pi, pi]."""
    return math.remainder(angle_rad, 2.0 * math.pi)
