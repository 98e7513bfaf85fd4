"""Real engagements, recorded once per session, and what the env said at every frame.

``EnvLog`` is the reference the recordings are checked against: an independent ``on_step``
that copies the values straight from the engagement, next to the recorder.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pytest

from flightcombat.jsbsim_env.engagement import DogfightConfig, Engagement
from flightcombat.jsbsim_env.simulator import InitialCondition
from flightcombat.replay import EngagementRecorder
from flightcombat.replay.scenarios import fly_gun_pass


@dataclass
class EnvLog:
    """Per seat, per frame: ENU position, altitude, lat/lon, Euler angles, health, rounds."""

    position: tuple[list, list] = field(default_factory=lambda: ([], []))
    altitude_m: tuple[list, list] = field(default_factory=lambda: ([], []))
    lat_lon_rad: tuple[list, list] = field(default_factory=lambda: ([], []))
    euler_rad: tuple[list, list] = field(default_factory=lambda: ([], []))
    health: tuple[list, list] = field(default_factory=lambda: ([], []))
    rounds: tuple[list, list] = field(default_factory=lambda: ([], []))
    steps: int = 0

    def __call__(self, eng: Engagement) -> None:
        for i, f in enumerate(eng.fighters):
            s = f.sim.state
            self.position[i].append((s.east_m, s.north_m, s.up_m))
            self.altitude_m[i].append(s.altitude_m)
            self.lat_lon_rad[i].append((s.lat_rad, s.lon_rad))
            self.euler_rad[i].append((s.roll_rad, s.pitch_rad, s.yaw_rad))
            self.health[i].append(f.health)
            self.rounds[i].append(f.gun.rounds)
        self.steps = eng.step_count


@dataclass
class Recorded:
    track: object
    env: EnvLog
    steps: int


def both(*callbacks):
    def on_step(eng):
        for c in callbacks:
            c(eng)
    return on_step


@pytest.fixture(scope="session")
def engagement() -> Engagement:
    """One engagement for the session (60 s limit): tests reset it, as the envs do."""
    return Engagement(DogfightConfig(max_duration_s=60.0))


@pytest.fixture(scope="session")
def short_engagement() -> Engagement:
    """A 10 s engagement, for tests that fly scripted pilots several times."""
    return Engagement(DogfightConfig(max_duration_s=10.0))


@pytest.fixture(scope="session")
def gun_kill(engagement) -> Recorded:
    """Blue shoots red down from 500 m astern (38 steps): shots, hits, a kill."""
    rec, env = EngagementRecorder(("straight", "straight"), seed=0), EnvLog()
    eng = fly_gun_pass(both(rec, env), engagement=engagement)
    return Recorded(rec.track(), env, eng.step_count)


@pytest.fixture(scope="session")
def over_g(engagement) -> Recorded:
    """Blue pushes the stick forward until it exceeds -4 g (15 steps): a loss on its own."""
    rec, env = EngagementRecorder(("pusher", "straight"), seed=0), EnvLog()
    on_step = both(rec, env)
    engagement.reset(np.random.default_rng(0), starts=(
        InitialCondition(0.0, 0.0, 3000.0, 0.0, 240.0),
        InitialCondition(0.0, 3000.0, 5000.0, 0.0, 240.0)))
    on_step(engagement)
    while True:
        out = engagement.step(np.array([0.0, -1.0, 0.6, 0.0, 0.0]),
                              np.array([0.0, -1.0, 0.0, 0.0, 0.0]))
        on_step(engagement)
        if out.terminated or out.truncated:
            break
    return Recorded(rec.track(), env, engagement.step_count)


@pytest.fixture(scope="session")
def out_of_arena() -> Recorded:
    """Red starts 700 m inside the edge of a 1 km arena, flying out east: ``out_of_arena``."""
    eng = Engagement(DogfightConfig(max_duration_s=30.0, arena_half_width_m=1000.0))
    rec, env = EngagementRecorder(("straight", "straight"), seed=0), EnvLog()
    on_step = both(rec, env)
    eng.reset(np.random.default_rng(0), starts=(
        InitialCondition(0.0, 0.0, 5000.0, 0.0, 240.0),
        InitialCondition(300.0, 0.0, 5000.0, math.pi / 2, 240.0)))
    on_step(eng)
    while True:
        out = eng.step(np.zeros(5), np.zeros(5))
        on_step(eng)
        if out.terminated or out.truncated:
            break
    return Recorded(rec.track(), env, eng.step_count)


@pytest.fixture(scope="session")
def rrd_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("replay")


@pytest.fixture(scope="session")
def kill_rrd_path(gun_kill, tmp_path_factory):
    from flightcombat.replay import write_rrd

    return write_rrd(gun_kill.track, tmp_path_factory.mktemp("kill") / "kill.rrd")
