"""PID autopilot for the JSBSim fighters: the expert of the pipeline.

Rooms, bottom up (each imports only the ones above it and :mod:`flightcombat.jsbsim_env`;
nothing here knows about datasets or learners):

- :mod:`~flightcombat.autopilot.pid`: the PID block (fixed step, anti-windup, filtered
  derivative on the measurement, feedforward).
- :mod:`~flightcombat.autopilot.config`: gains and limits, from the airframe profile's
  ``[autopilot]`` table.
- :mod:`~flightcombat.autopilot.inner`: bank, load factor, sideslip and airspeed loops.
- :mod:`~flightcombat.autopilot.outer`: heading, altitude, speed hold, level turn; the
  :class:`Autopilot` that bundles inner and outer loops.
- :mod:`~flightcombat.autopilot.guidance`: pure, lead and lag pursuit, the gun solution,
  lift-vector steering, ground avoidance.
- :mod:`~flightcombat.autopilot.maneuvers`: the maneuver library as ``Opponent`` pilots
  (``straight``, ``level_turn``, ``climb``, ``break_turn``, ``autopilot``, ``ace``).
- :mod:`~flightcombat.autopilot.envelope`: envelope protection (g limiter, low-speed
  throttle floor, ground-collision recovery) between any raw-stick pilot and the env.
"""

from flightcombat.autopilot.config import AutopilotConfig, autopilot_config
from flightcombat.autopilot.envelope import (
    EnvelopeProtection,
    EnvelopeProtectionConfig,
    ProtectedPilot,
)
from flightcombat.autopilot.guidance import (
    Aim,
    Protections,
    Steering,
    gun_solution,
    lag_pursuit,
    lead_pursuit,
    pure_pursuit,
)
from flightcombat.autopilot.inner import InnerCommand, InnerLoops
from flightcombat.autopilot.maneuvers import (
    MANEUVERS,
    AcePilot,
    AutopilotPilot,
    BreakTurnPilot,
    ClimbPilot,
    LevelTurnPilot,
    PursuitExpert,
    StraightPilot,
)
from flightcombat.autopilot.outer import Autopilot, OuterLoops
from flightcombat.autopilot.pid import PID, PIDGains

__all__ = [
    "MANEUVERS",
    "PID",
    "AcePilot",
    "Aim",
    "Autopilot",
    "AutopilotConfig",
    "AutopilotPilot",
    "BreakTurnPilot",
    "ClimbPilot",
    "EnvelopeProtection",
    "EnvelopeProtectionConfig",
    "InnerCommand",
    "InnerLoops",
    "LevelTurnPilot",
    "OuterLoops",
    "PIDGains",
    "ProtectedPilot",
    "Protections",
    "PursuitExpert",
    "Steering",
    "StraightPilot",
    "autopilot_config",
    "gun_solution",
    "lag_pursuit",
    "lead_pursuit",
    "pure_pursuit",
]
