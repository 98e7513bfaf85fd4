"""Fixtures for the autopilot tests: one reusable JSBSim F-16 and a loop runner."""

import math

import numpy as np
import pytest

from flightcombat.autopilot.outer import Autopilot
from flightcombat.jsbsim_env.actions import action_to_controls, validate_action
from flightcombat.jsbsim_env.geodesy import EnuFrame
from flightcombat.jsbsim_env.profiles import load_profile
from flightcombat.jsbsim_env.simulator import InitialCondition, Simulator

DECISION_DT_S = 0.1
SUBSTEPS = 12  # 10 Hz decisions at JSBSim's 120 Hz


@pytest.fixture(scope="session")
def f16():
    """One simulator for the session (tests reset it, as the envs do)."""
    return Simulator(load_profile("f16"), EnuFrame(math.radians(37.0), math.radians(-116.0)))


@pytest.fixture
def fly(f16):
    """fly(ic, law, seconds) -> list of states: ``law(autopilot, state, step)`` returns the
    action each 0.1 s; the autopilot is built fresh and reset at the trimmed throttle."""

    def run(ic: InitialCondition, law, seconds: float, autopilot: Autopilot | None = None):
        state = f16.reset(ic)
        ap = autopilot or Autopilot(dt_s=DECISION_DT_S)
        ap.reset(f16.trim_throttle_cmd)
        states = []
        for k in range(int(round(seconds / DECISION_DT_S))):
            action = law(ap, state, k)
            f16.set_controls(*action_to_controls(validate_action(np.asarray(action))))
            f16.run(SUBSTEPS)
            state = f16.read_state()
            states.append(state.copy())
        return states

    return run
