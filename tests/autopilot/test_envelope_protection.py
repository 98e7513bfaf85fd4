"""Envelope protection keeps a raw-stick pilot inside the over-g and floor terminations, and
leaves it alone inside the envelope (real JSBSim F-16 flights)."""

import numpy as np
import pytest

from flightcombat.autopilot.envelope import (
    EnvelopeProtection,
    EnvelopeProtectionConfig,
    ProtectedPilot,
)
from flightcombat.config import ConfigError
from flightcombat.jsbsim_env.engagement import DogfightConfig, Engagement
from flightcombat.jsbsim_env.opponents import StraightOpponent
from flightcombat.jsbsim_env.simulator import InitialCondition

FAR_AWAY = InitialCondition(-20000.0, -20000.0, 6000.0, 0.0, 240.0)


class StickPilot:
    """Holds one action, whatever happens."""

    name = "stick"
    uses_observation = False

    def __init__(self, action):
        self.action = np.asarray(action, dtype=np.float64)

    def reset(self, seed=None):
        pass

    def act(self, observation, view):
        return self.action.copy()


@pytest.fixture(scope="module")
def eng():
    return Engagement(DogfightConfig(max_duration_s=180.0))


def fly(eng, pilot, start, seconds):
    """Blue flies ``pilot`` from ``start`` (red far away, straight); returns the blue load
    factors, altitudes and the engagement's last step outcome."""
    eng.reset(np.random.default_rng(0), starts=(start, FAR_AWAY))
    red = StraightOpponent()
    pilot.reset(1)
    red.reset(2)
    g, alt, out = [], [], None
    for _ in range(int(seconds * 10)):
        out = eng.step(pilot.act(None, eng.views[0]), red.act(None, eng.views[1]))
        s = eng.fighters[0].sim.state
        g.append(s.load_factor_g)
        alt.append(s.altitude_m)
        if out.terminated or out.truncated:
            break
    return np.array(g), np.array(alt), out


class AileronSwing(StickPilot):
    """Holds throttle, brake and elevator; full aileron, reversed every ``period`` steps."""

    def __init__(self, throttle, brake, elevator, period):
        self.fixed, self.period, self.k = (throttle, brake, elevator), period, 0

    def reset(self, seed=None):
        self.k = 0

    def act(self, observation, view):
        self.k += 1
        aileron = 1.0 if (self.k // self.period) % 2 == 0 else -1.0
        return np.array([*self.fixed, 0.0, aileron])


def RollingPull():
    """Full aft stick, full aileron reversed every second: a roll stopped under g adds g."""
    return AileronSwing(0.0, -1.0, -1.0, 10)


FAST = InitialCondition(0.0, 0.0, 4000.0, 0.0, 370.0)


def test_a_rolling_pull_over_gs_bare_and_stays_inside_the_limit_protected(eng):
    _, _, out_bare = fly(eng, RollingPull(), FAST, 10.0)
    assert out_bare.reason == "over_g", out_bare  # the hazard is real without the limiter
    pilot = ProtectedPilot(RollingPull())
    g, _, out = fly(eng, pilot, FAST, 10.0)
    assert not out.terminated, out
    assert g.max() < 9.3, g.max()  # measured 8.0 g; the termination is at 10 g
    assert g.max() > 6.0  # still a hard pull: the limiter bounds it, it does not stop it
    assert pilot.envelope.engaged_steps["g_limit"] > 0


def test_full_aft_stick_inside_the_limit_is_left_alone(eng):
    # 1 -> ~6.7 g at 300 m/s (bare, measured): the limiter must not take the pull away.
    full_aft = [0.0, -1.0, -1.0, 0.0, 0.0]
    start = InitialCondition(0.0, 0.0, 4000.0, 0.0, 300.0)
    g_bare, _, _ = fly(eng, StickPilot(full_aft), start, 5.0)
    g, _, _ = fly(eng, ProtectedPilot(StickPilot(full_aft)), start, 5.0)
    assert g.max() > 0.95 * g_bare.max(), (g.max(), g_bare.max())


def test_a_full_push_over_gs_bare_and_stops_at_the_push_limit_protected(eng):
    push = [0.0, -1.0, 1.0, 0.0, 0.0]
    start = InitialCondition(0.0, 0.0, 4000.0, 0.0, 250.0)
    _, _, out_bare = fly(eng, StickPilot(push), start, 10.0)
    assert out_bare.reason == "over_g", out_bare
    g, _, out = fly(eng, ProtectedPilot(StickPilot(push)), start, 10.0)
    assert not out.terminated, out
    assert g.min() > -2.0, g.min()  # measured -1.2 g; the termination is at -4 g


PUSH_INTO_DIVE = [0.0, -1.0, 0.15, 0.0, 0.0]
LOW = InitialCondition(0.0, 0.0, 2500.0, 0.0, 250.0)


def test_a_pilot_pushing_into_the_ground_hits_the_floor_bare_and_is_recovered_protected(eng):
    _, _, out_bare = fly(eng, StickPilot(PUSH_INTO_DIVE), LOW, 60.0)
    assert out_bare.reason in ("altitude_floor", "crash"), out_bare
    pilot = ProtectedPilot(StickPilot(PUSH_INTO_DIVE))
    _, alt, out = fly(eng, pilot, LOW, 60.0)
    assert not out.terminated, out
    assert alt.min() > 300.0  # the hard deck
    assert pilot.envelope.engaged_steps["ground"] > 0


def RollingPush():
    """Half forward stick, speedbrake out, the aileron swung every 0.3 s: the tailerons add
    negative g."""
    return AileronSwing(-1.0, 1.0, 0.6, 3)


def test_aileron_swings_under_negative_g_are_slewed(eng):
    start = InitialCondition(0.0, 0.0, 6000.0, 0.0, 250.0)
    _, _, out_bare = fly(eng, RollingPush(), start, 10.0)
    assert out_bare.reason == "over_g", out_bare
    g, _, out = fly(eng, ProtectedPilot(RollingPush()), start, 10.0)
    assert not out.terminated, out
    assert g.min() > -2.5, g.min()


class HoldClimb(StickPilot):
    """Idle power, the nose pulled up to a 60 deg climb and held there."""

    def __init__(self):
        pass

    def act(self, observation, view):
        error = np.radians(60.0) - view.own.pitch_rad
        return np.array([-1.0, -1.0, float(np.clip(-2.0 * error, -1.0, 1.0)), 0.0, 0.0])


def test_slow_and_nose_high_the_pull_is_capped_and_the_throttle_floored(eng):
    # Bare, the held climb stalls in ~14 s (measured); behind the protection the nose falls
    # and the throttle comes up before the speed is gone.
    start = InitialCondition(0.0, 0.0, 4000.0, 0.0, 200.0)
    _, _, out_bare = fly(eng, HoldClimb(), start, 40.0)
    assert out_bare.reason == "stall", out_bare
    pilot = ProtectedPilot(HoldClimb())
    _, _, out = fly(eng, pilot, start, 40.0)
    assert not out.terminated, out
    assert pilot.envelope.engaged_steps["low_speed"] > 0


def test_inside_the_envelope_the_action_passes_through_unchanged(eng):
    eng.reset(np.random.default_rng(0), starts=(FAST, FAR_AWAY))
    envelope = EnvelopeProtection()
    envelope.reset(0)
    red = StraightOpponent()
    red.reset(0)
    gentle = np.array([0.2, -1.0, -0.05, 0.01, 0.1])
    for _ in range(30):
        flown = envelope.filter(eng.views[0], gentle)
        np.testing.assert_array_equal(flown, gentle)
        assert envelope.last_engaged is None
        eng.step(flown, red.act(None, eng.views[1]))


def test_low_speed_keeps_at_least_military_power(eng):
    slow = InitialCondition(0.0, 0.0, 5000.0, 0.0, 120.0)  # ~95 m/s CAS at 5 km
    eng.reset(np.random.default_rng(0), starts=(slow, FAR_AWAY))
    envelope = EnvelopeProtection()
    envelope.reset(0)
    flown = envelope.filter(eng.views[0], np.array([-1.0, 1.0, 0.0, 0.0, 0.0]))
    assert flown[0] >= 0.0 and flown[1] < 0.0  # military power, brake shut
    assert envelope.last_engaged == "low_speed"


def test_config_errors_name_the_key():
    with pytest.raises(ConfigError, match="protection.g_limt"):
        EnvelopeProtectionConfig.from_dict({"g_limt": True})
    with pytest.raises(ConfigError, match="min_load_factor_g"):
        EnvelopeProtectionConfig(min_load_factor_g=2.0)
    with pytest.raises(ConfigError, match="ground_margin_m"):
        EnvelopeProtectionConfig(ground_margin_m=-1.0)
    with pytest.raises(ConfigError, match="zoom_recovery_g"):
        EnvelopeProtectionConfig.from_dict({"zoom_recovery_g": 0.0})
    cfg = EnvelopeProtectionConfig.from_dict({"ground": False})
    assert EnvelopeProtectionConfig.from_dict(cfg.to_dict()) == cfg
