"""The JSBSim side of flightcombat: simulator wrapper, geometry, gun, and the 1v1 envs.

Nothing here imports the learners or the autopilot; opponents are passed in (see
:mod:`flightcombat.envs` for turning opponent names into objects).
"""

from flightcombat.jsbsim_env.actions import ACTION_FIELDS, validate_action
from flightcombat.jsbsim_env.dogfight import F16DogfightEnv
from flightcombat.jsbsim_env.engagement import DogfightConfig, Engagement, StepOutcome
from flightcombat.jsbsim_env.geometry import Geometry, relative_geometry
from flightcombat.jsbsim_env.gun import Gun
from flightcombat.jsbsim_env.opponents import LevelTurnOpponent, Opponent, StraightOpponent
from flightcombat.jsbsim_env.parallel import F16DogfightParallelEnv
from flightcombat.jsbsim_env.profiles import AircraftProfile, available_profiles, load_profile
from flightcombat.jsbsim_env.seat import SeatView
from flightcombat.jsbsim_env.simulator import AircraftState, InitialCondition, Simulator

__all__ = [
    "ACTION_FIELDS",
    "AircraftProfile",
    "AircraftState",
    "DogfightConfig",
    "Engagement",
    "F16DogfightEnv",
    "F16DogfightParallelEnv",
    "Geometry",
    "Gun",
    "InitialCondition",
    "LevelTurnOpponent",
    "Opponent",
    "SeatView",
    "Simulator",
    "StepOutcome",
    "StraightOpponent",
    "available_profiles",
    "load_profile",
    "relative_geometry",
    "validate_action",
]
