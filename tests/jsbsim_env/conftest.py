import math

import pytest

from flightcombat.jsbsim_env.geodesy import EnuFrame
from flightcombat.jsbsim_env.profiles import load_profile
from flightcombat.jsbsim_env.simulator import Simulator

ORIGIN = EnuFrame(math.radians(37.0), math.radians(-116.0))


@pytest.fixture(scope="session")
def f16_profile():
    return load_profile("f16")


@pytest.fixture(scope="session")
def f16_sim(f16_profile):
    """One simulator for the whole session: tests reset it, as the envs do."""
    return Simulator(f16_profile, ORIGIN)
