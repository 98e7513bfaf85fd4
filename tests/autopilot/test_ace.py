"""The ace: the pursuit expert with sharper gun tracking, a pilot of its own."""

import dataclasses

from flightcombat.autopilot.config import autopilot_config
from flightcombat.autopilot.maneuvers import AcePilot, PursuitExpert
from flightcombat.envs import make_opponent
from flightcombat.jsbsim_env.engagement import DogfightConfig, Engagement
from flightcombat.jsbsim_env.profiles import load_profile
from flightcombat.jsbsim_env.runner import fly_engagement

#: Held-out starts of ``flightcombat eval`` (seeds 10000.., the four geometries in turn).
STARTS = ("offensive", "neutral", "defensive", "head_on")
FIGHTS = 8


def test_ace_changes_the_tracking_gains_only():
    base = autopilot_config(load_profile("f16"))
    ace = AcePilot().configure(base)
    assert ace.pursuit.tracking_aileron_limit == AcePilot.TRACKING_AILERON_LIMIT
    assert ace.guidance.pitch_pointing_gain_per_s == AcePilot.PITCH_POINTING_GAIN_PER_S
    assert ace.guidance.pointing.kp == AcePilot.LATERAL_POINTING_GAIN_PER_S
    assert ace.guidance.fine_plane_bank_deg == AcePilot.FINE_PLANE_BANK_DEG > 0.0
    # Everything else is the expert's: the same tactics, limits and protections.
    assert dataclasses.replace(
        ace.pursuit, tracking_aileron_limit=base.pursuit.tracking_aileron_limit) == base.pursuit
    assert dataclasses.replace(
        ace.guidance, pitch_pointing_gain_per_s=base.guidance.pitch_pointing_gain_per_s,
        fine_plane_bank_deg=base.guidance.fine_plane_bank_deg,
        pointing=base.guidance.pointing) == base.guidance
    assert ace.inner == base.inner and ace.outer == base.outer
    assert isinstance(make_opponent("ace"), AcePilot)


def _wins(blue_cls, red_cls) -> tuple[int, int]:
    eng = Engagement(DogfightConfig(max_duration_s=180.0))
    blue, red = blue_cls(), red_cls()
    won = lost = 0
    for i in range(FIGHTS):
        r = fly_engagement(blue, red, seed=10_000 + i, start=STARTS[i % 4], engagement=eng)
        won += r.winner == "blue"
        lost += r.winner == "red"
    return won, lost


def test_ace_shoots_the_expert_down_where_the_expert_cannot():
    """From the same starts the expert against itself decides few fights; the ace wins
    most of them, by the gun (measured on these 8: the ace 8 won, 0 lost; the expert
    against itself 1 won, 2 lost)."""
    ace_won, ace_lost = _wins(AcePilot, PursuitExpert)
    expert_won, _ = _wins(PursuitExpert, PursuitExpert)
    assert ace_won >= FIGHTS // 2 + 1, (ace_won, ace_lost)
    assert ace_lost <= 2
    assert ace_won > expert_won + 2
