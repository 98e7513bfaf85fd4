"""Bumpless transfer: a PID expert that watches someone else fly re-syncs to what was flown."""

import numpy as np
import pytest

from flightcombat.autopilot.maneuvers import PursuitExpert
from flightcombat.autopilot.pid import PID, PIDGains
from flightcombat.jsbsim_env.engagement import DogfightConfig, Engagement
from flightcombat.jsbsim_env.opponents import StraightOpponent


def test_track_moves_the_integrator_to_the_output_flown():
    pid = PID(PIDGains(kp=1.0, ki=0.5), dt_s=0.1)
    u = pid.update(0.0, 0.0, error=0.2)  # 0.2 P, integral then 0.01
    assert u == pytest.approx(0.2)
    pid.track(-0.3)  # someone else flew -0.3
    assert pid.integral == pytest.approx(0.01 + (-0.3 - 0.2))
    # The same error again gives the output flown, plus the one new step of integration.
    assert pid.update(0.0, 0.0, error=0.2) == pytest.approx(-0.3 + 0.01)
    pid.track(5.0)
    assert pid.integral == 1.0  # clamped to the output range, as ever


def test_track_of_its_own_output_changes_nothing():
    pid = PID(PIDGains(kp=0.3, ki=0.2), dt_s=0.1)
    for e in (0.5, 0.2, -0.1):
        u = pid.update(0.0, 0.0, error=e)
        before = pid.integral
        pid.track(u)
        assert pid.integral == pytest.approx(before)


def _shadow(sync: bool, seconds: float = 20.0):
    """StraightOpponent flies blue from a neutral start; the pursuit expert only watches
    (labels) while it wants to turn after the target."""
    eng = Engagement(DogfightConfig(max_duration_s=seconds))
    eng.reset(np.random.default_rng(7), kind="neutral")
    pilot, red, expert = StraightOpponent(), StraightOpponent(), PursuitExpert()
    for p in (pilot, red, expert):
        p.reset(0)
    labels, flown = [], []
    step = 0
    while True:
        if sync and step > 0:
            expert.track(eng.views[0])
        labels.append(expert.act(None, eng.views[0]))
        a = pilot.act(None, eng.views[0])
        flown.append(a)
        out = eng.step(a, red.act(None, eng.views[1]))
        step += 1
        if out.terminated or out.truncated:
            break
    return expert, np.array(labels), np.array(flown)


ELEVATOR, AILERON = 2, 4


def test_a_synced_shadow_expert_labels_from_the_flight_as_flown():
    _, free_labels, flown = _shadow(sync=False)
    _, synced_labels, _ = _shadow(sync=True)
    free_gap = np.mean(np.abs(free_labels - flown), axis=0)
    synced_gap = np.mean(np.abs(synced_labels - flown), axis=0)
    # A pure shadow's stick and ailerons run to full deflection against a turn it never
    # flies (slew and g-onset limits measured from its own, unflown, commands).
    assert free_gap[ELEVATOR] > 0.5 and free_gap[AILERON] > 0.5
    # Re-synced, each label is the first step the expert would take from the controls as
    # flown: within one aileron slew step (1.2 /s x 0.1 s) and one g-onset step.
    assert synced_gap[AILERON] <= 0.12 + 1e-6
    assert synced_gap[ELEVATOR] < 0.1


def test_track_before_the_first_action_is_a_no_op():
    eng = Engagement(DogfightConfig(max_duration_s=5.0))
    eng.reset(np.random.default_rng(1), kind="neutral")
    expert = PursuitExpert()
    expert.reset(0)
    expert.track(eng.views[0])  # nothing built yet: nothing to re-sync
    assert np.all(np.isfinite(expert.act(None, eng.views[0])))
