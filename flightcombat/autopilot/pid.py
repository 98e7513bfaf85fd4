"""A discrete PID controller for a fixed time step, the building block of every autopilot loop.

The law, per step of ``dt_s`` (the env's decision step, 0.1 s at 10 Hz)::

    e      = setpoint - measurement                    (or an error passed in: wrapped angles)
    P      = kp * e
    D      = filtered(-kd * d(measurement)/dt)          derivative on the measurement
    u_raw  = feedforward + P + I + D
    u      = clip(u_raw, output_min, output_max)
    I     += ki * e * dt, unless u saturates and e pushes further into the limit

Why each piece:

- **Derivative on the measurement**, not on the error: a setpoint step then gives no
  derivative kick (a heading command that jumps 90 deg must not slam the stick).
- **Low-pass on the derivative** (first order, time constant ``derivative_filter_s``, the
  backward-Euler form that is stable for any ``dt``): a raw difference of a noisy or
  quantised measurement amplifies noise by ``1/dt``. A loop that measures the rate directly
  (roll rate for a bank loop) passes it as ``measurement_rate`` and skips the difference.
- **Anti-windup by conditional integration** ("clamping"; Astrom & Hagglund, *Advanced PID
  Control*, 2006, sec. 3.5): while the output saturates, the integrator stops integrating an
  error that would drive it further into the limit, and keeps integrating one that brings it
  back. It is also clamped to the output range (or a tighter ``integral_limit``), so it
  never holds more authority than the actuator has. Back-calculation was tried first: with
  a proportional term that alone saturates (a 120 deg bank reversal), it drove the
  integrator to the opposite limit and the F-16 stalled its roll 25 deg short of the
  target for seconds.
- **Feedforward** adds to the output inside the saturation, so a trimmed or modelled part of
  the command (the trim throttle, the elevator per g) does not have to be integrated up.
- **Fixed step**: ``dt_s`` is given once, from the env, so that a loop tuned at 10 Hz is
  exactly the loop that runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class PIDGains:
    """Gains and limits of one loop. Units: output per unit of error (``kp``), per unit of
    error-second (``ki``), per unit of measurement rate (``kd``)."""

    kp: float
    ki: float = 0.0
    kd: float = 0.0
    output_min: float = -1.0
    output_max: float = 1.0
    #: Time constant of the derivative's first-order low-pass (s); 0 = unfiltered.
    derivative_filter_s: float = 0.0
    #: Bound on the integrator's share of the output (same units); ``None`` = the output
    #: range. A loop whose integrator only trims a small steady error keeps it small.
    integral_limit: float | None = None

    def __post_init__(self) -> None:
        for name in ("kp", "ki", "kd", "output_min", "output_max", "derivative_filter_s"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ValueError(f"PID gain {name} = {value} must be a finite number")
        for name in ("ki", "kd", "derivative_filter_s"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"PID gain {name} = {getattr(self, name)} must be >= 0")
        if self.integral_limit is not None and not (
                self.integral_limit >= 0.0 and math.isfinite(self.integral_limit)):
            raise ValueError(f"PID integral_limit = {self.integral_limit} must be >= 0 or None")
        if self.output_min >= self.output_max:
            raise ValueError(
                f"PID output_min = {self.output_min} must be below output_max = {self.output_max}"
            )


class PID:
    """One PID loop at a fixed time step; see the module docstring for the law.

    Args:
        gains: the loop's :class:`PIDGains`.
        dt_s: the fixed time step (s) between :meth:`update` calls.
    """

    __slots__ = ("gains", "dt_s", "integral", "_derivative", "_last_measurement", "_i_min",
                 "_i_max", "_d_alpha", "_d_gain", "last_output", "saturated")

    def __init__(self, gains: PIDGains, dt_s: float) -> None:
        if not (dt_s > 0.0 and math.isfinite(dt_s)):
            raise ValueError(f"PID dt_s = {dt_s} must be a positive number of seconds")
        self.gains = gains
        self.dt_s = dt_s
        # Backward-Euler first-order filter of the derivative: D_k = a D_{k-1} + b * rate.
        tf = gains.derivative_filter_s
        self._d_alpha = tf / (tf + dt_s)
        self._d_gain = dt_s / (tf + dt_s)
        lim = gains.integral_limit
        self._i_min = gains.output_min if lim is None else max(gains.output_min, -lim)
        self._i_max = gains.output_max if lim is None else min(gains.output_max, lim)
        self.reset()

    def reset(self, integral: float = 0.0) -> None:
        """Forget the history; ``integral`` preloads the integrator (a bumpless start)."""
        self.integral = min(max(integral, self._i_min), self._i_max)
        self._derivative = 0.0
        self._last_measurement: float | None = None
        self.last_output = 0.0
        self.saturated = False

    def track(self, output: float) -> None:
        """Bumpless transfer: the actuator flew ``output`` instead of this loop's last output
        (someone else had the controls). The integrator moves by the difference, so that
        the errors of the last step would have given the output flown ("tracking mode",
        Astrom & Hagglund 2006, sec. 3.5): a loop that merely watched would otherwise wind
        its integrator up against an error it never acted on."""
        integral = self.integral + (output - self.last_output)
        self.integral = min(max(integral, self._i_min), self._i_max)
        self.last_output = output

    def update(self, setpoint: float, measurement: float, *, feedforward: float = 0.0,
               error: float | None = None, measurement_rate: float | None = None,
               integrate: bool = True) -> float:
        """One step: returns the saturated output.

        Args:
            setpoint, measurement: the error is ``setpoint - measurement`` unless ``error``
                is given (pass a wrapped angle difference for headings and bank angles).
            feedforward: added to the output before saturation.
            error: overrides the error (the derivative still acts on the measurement).
            measurement_rate: the measurement's time derivative if the loop measures it
                (then no finite difference is taken).
            integrate: False holds the integrator this step (an integrator zone, or a
                limit applied outside the PID that it cannot see).
        """
        g, dt = self.gains, self.dt_s
        e = setpoint - measurement if error is None else error
        if measurement_rate is None:
            last = self._last_measurement
            rate = 0.0 if last is None else (measurement - last) / dt
            self._last_measurement = measurement
        else:
            rate = measurement_rate
        self._derivative = self._d_alpha * self._derivative + self._d_gain * rate
        raw = feedforward + g.kp * e + self.integral - g.kd * self._derivative
        out = min(max(raw, g.output_min), g.output_max)
        self.saturated = out != raw
        # Conditional integration: no integrating into a limit the output already sits at.
        if integrate and g.ki > 0.0 and not ((raw > out and e > 0.0) or (raw < out and e < 0.0)):
            integral = self.integral + g.ki * e * dt
            self.integral = min(max(integral, self._i_min), self._i_max)
        self.last_output = out
        return out
