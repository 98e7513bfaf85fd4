"""The 5-axis action of a JSBSim fighter: throttle, speedbrake, elevator, rudder, aileron.

| index | field      | JSBSim command          | mapping of the action a in [-1, 1]           |
|-------|------------|-------------------------|----------------------------------------------|
| 0     | throttle   | fcs/throttle-cmd-norm   | (a + 1) / 2 in [0, 1]; on the f16 model 0.5  |
|       |            |                         | is military power, 1.0 full afterburner      |
| 1     | speedbrake | fcs/speedbrake-cmd-norm | a > 0: 1 (open), else 0: the f16 model only  |
|       |            |                         | deploys at exactly 1                         |
| 2     | elevator   | fcs/elevator-cmd-norm   | a; +1 full forward stick (nose down), -1     |
|       |            |                         | full aft stick (pull)                        |
| 3     | rudder     | fcs/rudder-cmd-norm     | a; +1 yaws the nose left (JSBSim's sign)     |
| 4     | aileron    | fcs/aileron-cmd-norm    | a; +1 rolls right                            |

Values outside [-1, 1] are clipped; NaN or infinity raises ``ValueError`` naming the index.
The elevator command adds to the profile's trimmed pitch-trim command, so a zero action
(with the trimmed throttle) flies level at the start condition.
"""

from __future__ import annotations

import math

import numpy as np

ACTION_FIELDS: tuple[str, ...] = ("throttle", "speedbrake", "elevator", "rudder", "aileron")
ACTION_DIM = len(ACTION_FIELDS)
#: A speedbrake action above this opens the brake fully (the model ignores partial commands).
SPEEDBRAKE_OPEN_ABOVE = 0.0


def validate_action(action: object, who: str = "action") -> tuple[float, ...]:
    """Return ``action`` as a tuple of 5 floats clipped to [-1, 1], or raise ``ValueError``.

    Pure Python on purpose: for 5 numbers it is ~5x cheaper than numpy, and it runs twice
    per env step.
    """
    if type(action) is np.ndarray and action.dtype.kind == "f" and action.shape == (ACTION_DIM,):
        # The common case (a finite float vector of the right shape), unrolled: 0.6 us
        # instead of 1.4. Anything else, or a sum that is not finite, takes the checks below.
        t, b, e, r, a = action.tolist()
        if math.isfinite(t + b + e + r + a):
            return (-1.0 if t < -1.0 else (1.0 if t > 1.0 else t),  # inline: calls cost 0.1 us
                    -1.0 if b < -1.0 else (1.0 if b > 1.0 else b),
                    -1.0 if e < -1.0 else (1.0 if e > 1.0 else e),
                    -1.0 if r < -1.0 else (1.0 if r > 1.0 else r),
                    -1.0 if a < -1.0 else (1.0 if a > 1.0 else a))
    if isinstance(action, np.ndarray) and action.dtype.kind == "f":
        if action.shape != (ACTION_DIM,):
            raise ValueError(
                f"{who} must have shape ({ACTION_DIM},) = {ACTION_FIELDS}, got shape {action.shape}"
            )
        values = action.tolist()
    else:
        try:
            a = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{who} must be {ACTION_DIM} numbers {ACTION_FIELDS}: {exc}") from exc
        if a.shape != (ACTION_DIM,):
            raise ValueError(
                f"{who} must have shape ({ACTION_DIM},) = {ACTION_FIELDS}, got shape {a.shape}"
            )
        values = a.tolist()
    for i, x in enumerate(values):
        if not math.isfinite(x):
            raise ValueError(
                f"{who}[{i}] ({ACTION_FIELDS[i]}) is {x}: actions must be finite numbers in [-1, 1]"
            )
    return tuple(-1.0 if x < -1.0 else (1.0 if x > 1.0 else x) for x in values)


def action_to_controls(a: tuple[float, ...]) -> tuple[float, float, float, float, float]:
    """Map a validated action to the five JSBSim command values (see the module table)."""
    throttle, speedbrake, elevator, rudder, aileron = a
    return (
        0.5 * (throttle + 1.0),
        1.0 if speedbrake > SPEEDBRAKE_OPEN_ABOVE else 0.0,
        elevator,
        rudder,
        aileron,
    )


def throttle_action(throttle_cmd_norm: float) -> float:
    """Inverse of the throttle mapping: the action that commands ``throttle_cmd_norm``."""
    return 2.0 * min(max(throttle_cmd_norm, 0.0), 1.0) - 1.0
