"""The ace: the pursuit expert with sharper gun tracking, a pilot of its own."""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from flightcombat.autopilot.config import autopilot_config
from flightcombat.autopilot.maneuvers import (
    FULL_BURNER_CMD,
    AcePilot,
    AdaptiveAcePilot,
    CloseThreatAcePilot,
    DeepDragAcePilot,
    DownhillAcePilot,
    DragAcePilot,
    EarlyTellAcePilot,
    ExtendingAcePilot,
    LowAcePilot,
    PursuitExpert,
    SplitSAcePilot,
    SustainedPullAcePilot,
)
from flightcombat.envs import make_opponent
from flightcombat.jsbsim_env.engagement import DogfightConfig, Engagement
from flightcombat.jsbsim_env.profiles import load_profile
from flightcombat.jsbsim_env.runner import fly_engagement

CLONE = Path(__file__).resolve().parents[2] / "models" / "bc_opponent.pt"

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


def test_ace_extend_extends_out_of_a_defensive_circle():
    """Held for 8 s in a defensive circle (the opponent inside 1.5 km, behind the wing line,
    its nose within 60 deg of us) ``ace_extend`` extends for 18 s on full burner, then flies
    the ace's rules again; the ace itself never does (measured here: from step 84)."""
    config = DogfightConfig(max_duration_s=40.0)
    step_s = 1.0 / config.decision_rate_hz
    ace = ExtendingAcePilot()
    steps = []

    def on_step(e):
        g, tg = e.views[0].geometry, e.views[1].geometry
        circle = (g.range_m < ExtendingAcePilot.CIRCLE_RANGE_M and g.gun_angle_rad > 0.5 * math.pi
                  and tg.ata_rad < math.radians(ExtendingAcePilot.CIRCLE_MAX_ATTACKER_ATA_DEG))
        steps.append((ace.mode, circle, float(e.views[0].own_last_action[0])))

    fly_engagement(ace, PursuitExpert(), config, seed=10_010, start="defensive",
                   on_step=on_step)
    modes = [m for m, _, _ in steps]
    first = modes.index("extend")
    held = round(ExtendingAcePilot.CIRCLE_ESCAPE_AFTER_S / step_s)
    # The circle lasted the whole wait before the extension, and the extension its length.
    assert all(circle for _, circle, _ in steps[first - held:first])
    extend = next(k for k, m in enumerate(modes[first:]) if m != "extend")
    # Its length, within one step of the round-off of summed 0.1 s steps.
    assert abs(extend - ExtendingAcePilot.EXTEND_S / step_s) <= 1
    # Full burner: the action of each step is flown in the mode the step shows.
    assert all(t == 1.0 for _, _, t in steps[first:first + extend])
    plain = AcePilot()
    plain_modes = []
    fly_engagement(plain, PursuitExpert(), config, seed=10_010, start="defensive",
                   on_step=lambda e: plain_modes.append(plain.mode))
    assert "extend" not in plain_modes
    assert isinstance(make_opponent("ace_extend"), ExtendingAcePilot)


def _elevation_deg(aim) -> float:
    x, y, z = aim.rel_position_m
    return math.degrees(math.atan2(z, math.hypot(x, y)))


def _along_our_track(aim, view) -> bool:
    """Whether ``aim`` points along our ground track (a dive's or a run's, not the target's)."""
    own = view.own
    track_deg = math.degrees(math.atan2(own.v_east_mps, own.v_north_mps))
    aim_deg = math.degrees(math.atan2(aim.rel_position_m[0], aim.rel_position_m[1]))
    return math.isclose(aim_deg, track_deg, abs_tol=1e-6)


def _at_altitudes(view, own_m: float, target_m: float):
    """``view`` with own and target altitudes replaced (the geometry left as it is)."""
    return dataclasses.replace(view, own=dataclasses.replace(view.own, altitude_m=own_m),
                               target=dataclasses.replace(view.target, altitude_m=target_m))


def _prepared(view, *pilot_types):
    """Fresh pilots of ``pilot_types``, reset and with their loops built for ``view``."""
    pilots = [t() for t in pilot_types]
    for pilot in pilots:
        pilot.reset(0)
        pilot._prepare(view)
    return pilots


def _downhill_and_extend_aims(view):
    """(mode, aim) of a fresh ``ace_downhill`` and of a fresh ``ace_extend`` on ``view``."""
    return [p._expert_aim(view) for p in _prepared(view, DownhillAcePilot, ExtendingAcePilot)]


def test_ace_downhill_tilts_lead_and_lag_down_by_altitude_only():
    """The same view at three altitudes: above 3.5 km the lead aim is 25 deg under
    ``ace_extend``'s, above 2 km 10 deg, lower the same aim; with the target more than
    300 m above us, or in the merge, the same aim as ``ace_extend``'s."""
    eng = Engagement(DogfightConfig())
    eng.reset(np.random.default_rng(10_000), kind="offensive")
    view = eng.views[0]
    tilts = {}
    limit_m = DownhillAcePilot.TARGET_ABOVE_LIMIT_M
    for altitude_m, target_above_m, want_deg in (
            (5_000.0, 0.0, -25.0), (3_000.0, limit_m - 1.0, -10.0), (1_500.0, -500.0, 0.0),
            (5_000.0, limit_m + 1.0, 0.0), (3_000.0, 1_000.0, 0.0)):
        (mode, aim), (extend_mode, extend_aim) = _downhill_and_extend_aims(
            _at_altitudes(view, altitude_m, altitude_m + target_above_m))
        assert mode == extend_mode == "lead"
        key = (altitude_m, target_above_m)
        tilts[key] = _elevation_deg(aim) - _elevation_deg(extend_aim)
        assert math.isclose(tilts[key], want_deg, abs_tol=1e-6), tilts
    # A head-on start inside merge range: the merge's aim is the gun's, at any altitude.
    eng.reset(np.random.default_rng(10_031), kind="head_on")
    (mode, aim), (_, extend_aim) = _downhill_and_extend_aims(
        _at_altitudes(eng.views[0], 6_000.0, 6_000.0))
    assert mode == "merge"
    assert aim == extend_aim
    assert isinstance(make_opponent("ace_downhill"), DownhillAcePilot)


def test_ace_downhill_fights_lower_than_ace_extend():
    """The same two fights against the expert: the downhill pilot's mean altitude over the
    first minute is well under ``ace_extend``'s (measured here: 2.7 and 1.3 km lower)."""
    config = DogfightConfig(max_duration_s=60.0)

    def mean_altitude_m(pilot_cls, seed, start):
        altitudes = []
        fly_engagement(pilot_cls(), PursuitExpert(), config, seed=seed, start=start,
                       on_step=lambda e: altitudes.append(e.views[0].own.altitude_m))
        return sum(altitudes) / len(altitudes)

    for seed, start in ((10_000, "offensive"), (10_005, "neutral")):
        extend = mean_altitude_m(ExtendingAcePilot, seed, start)
        downhill = mean_altitude_m(DownhillAcePilot, seed, start)
        assert downhill < extend - 1_000.0, (seed, extend, downhill)


def test_ace_adaptive_is_the_ace_until_the_target_over_stresses():
    """The ace's aim until the target is seen past 8.8 g; from then on, to the next reset,
    ``ace_downhill``'s (25 deg down at 5 km), even once the target unloads."""
    eng = Engagement(DogfightConfig())
    eng.reset(np.random.default_rng(10_000), kind="offensive")
    level = _at_altitudes(eng.views[0], 5_000.0, 5_000.0)

    def pulling(view, load_factor_g):
        return dataclasses.replace(
            view, target=dataclasses.replace(view.target, load_factor_g=load_factor_g))

    adaptive, ace = _prepared(level, AdaptiveAcePilot, AcePilot)
    limit_g = AdaptiveAcePilot.OVERSTRESS_SEEN_G
    ace_aim = ace._expert_aim(level)[1]
    assert adaptive._expert_aim(pulling(level, limit_g))[1] == ace_aim
    tilts = []
    for g in (limit_g + 0.1, 1.0):
        mode, aim = adaptive._expert_aim(pulling(level, g))
        assert mode == "lead"
        tilts.append(_elevation_deg(aim) - _elevation_deg(ace_aim))
    assert all(math.isclose(t, -25.0, abs_tol=1e-6) for t in tilts), tilts
    adaptive.reset(0)
    assert adaptive._expert_aim(level)[1] == ace_aim
    assert isinstance(make_opponent("ace_adaptive"), AdaptiveAcePilot)


def test_ace_split_s_dives_away_from_a_threat_only_after_the_switch_and_high_up():
    """Threatened (a defensive start: the opponent close behind, its nose on us), the break's aim
    (the attacker) until the target is seen over-stressing; from then on, above
    ``SPLIT_S_MIN_ALTITUDE_M``, an aim along our track ``SPLIT_S_DIVE_DEG`` down; below it,
    the break again. Its pitch pointing gain is its own, the rest of its config the ace's."""
    eng = Engagement(DogfightConfig())
    eng.reset(np.random.default_rng(10_005), kind="defensive")  # 1.8 km behind us
    high = _at_altitudes(eng.views[0], 5_000.0, 5_000.0)
    low = _at_altitudes(eng.views[0], 2_000.0, 2_000.0)
    over_stressing = dataclasses.replace(high, target=dataclasses.replace(
        high.target, load_factor_g=SplitSAcePilot.OVERSTRESS_SEEN_G + 0.1))

    split_s, ace = _prepared(high, SplitSAcePilot, AcePilot)
    ace_mode, ace_aim = ace._expert_aim(high)
    assert ace_mode == "break"  # the start is a threat
    assert split_s._expert_aim(high) == ("break", ace_aim)
    mode, aim = split_s._expert_aim(over_stressing)
    assert mode == "break"
    assert math.isclose(_elevation_deg(aim), -SplitSAcePilot.SPLIT_S_DIVE_DEG, abs_tol=1e-6)
    assert _along_our_track(aim, high)
    # Low down (the latch stays set) the break is the ace's again.
    assert split_s._expert_aim(low) == ace._expert_aim(low)

    base = autopilot_config(load_profile("f16"))
    config, ace_config = SplitSAcePilot().configure(base), AcePilot().configure(base)
    assert config.guidance.pitch_pointing_gain_per_s == 3.0 > (
        ace_config.guidance.pitch_pointing_gain_per_s)
    assert dataclasses.replace(config.guidance, pitch_pointing_gain_per_s=(
        ace_config.guidance.pitch_pointing_gain_per_s)) == ace_config.guidance
    assert config.pursuit == ace_config.pursuit and config.inner == ace_config.inner
    assert isinstance(make_opponent("ace_split_s"), SplitSAcePilot)


def _drag_views():
    """A defensive start's threat (the attacker 1.8 km behind, its nose on us) at 5 km, as a
    function of the fight's time, the attacker's CAS and, optionally, range and altitude."""
    eng = Engagement(DogfightConfig())
    eng.reset(np.random.default_rng(10_005), kind="defensive")
    high = _at_altitudes(eng.views[0], 5_000.0, 5_000.0)

    def at(time_s, target_cas_mps=250.0, range_m=None, altitude_m=None):
        view = dataclasses.replace(high, time_s=time_s, target=dataclasses.replace(
            high.target, calibrated_airspeed_mps=target_cas_mps))
        if range_m is not None:
            view = dataclasses.replace(view, geometry=dataclasses.replace(
                view.geometry, range_m=range_m))
        if altitude_m is not None:
            view = _at_altitudes(view, altitude_m, altitude_m)
        return view
    return at


def _is_the_run(mode, aim, view) -> bool:
    return (mode == "extend" and _along_our_track(aim, view)
            and math.isclose(_elevation_deg(aim), -DragAcePilot.DRAG_DIVE_DEG, abs_tol=1e-6))


def test_ace_drag_runs_from_a_threat_beyond_gun_range_after_the_opening():
    """Threatened beyond the gun's range, high enough, after the fight's first 20 s: the run
    (along our track, 10 deg down, full burner). In the opening, inside gun range and low
    down: ``ace_split_s``'s break."""
    at = _drag_views()
    late = at(30.0)
    drag, split_s = _prepared(late, DragAcePilot, SplitSAcePilot)
    assert split_s._expert_aim(late)[0] == "break"  # the start is a threat
    assert _is_the_run(*drag._expert_aim(late), late)
    assert drag.throttle_command("extend") == FULL_BURNER_CMD
    for view in (at(DragAcePilot.PROBE_AFTER_S - 0.1),
                 at(30.0, range_m=DragAcePilot.DRAG_MIN_RANGE_M),
                 at(30.0, altitude_m=DragAcePilot.DRAG_MIN_ALTITUDE_M)):
        drag, split_s = _prepared(view, DragAcePilot, SplitSAcePilot)
        assert drag._expert_aim(view) == split_s._expert_aim(view)
    assert isinstance(make_opponent("ace_drag"), DragAcePilot)


def test_ace_drag_stops_running_from_an_attacker_held_at_the_expert_speed_limit():
    """An attacker that follows the run at the expert's 320 m/s CAS for 4 s is the expert: the
    break from then on, to the next reset. One seen past 330 m/s CAS holds no such limit: it
    is run from at every threat, the opening's included."""
    at = _drag_views()
    drag, split_s = _prepared(at(30.0), DragAcePilot, SplitSAcePilot)
    cap = DragAcePilot.EXPERT_MAX_CAS_MPS
    modes = [drag._expert_aim(at(30.0 + 0.1 * k, cap))[0] for k in range(60)]
    first_break = modes.index("break")
    assert set(modes[:first_break]) == {"extend"} and set(modes[first_break:]) == {"break"}
    assert math.isclose(0.1 * first_break, DragAcePilot.EXPERT_CAP_DWELL_S, abs_tol=0.15)
    slower = at(90.0, 250.0)
    assert drag._expert_aim(slower) == split_s._expert_aim(slower)
    # A chaser accelerating through the band is not held at it.
    drag.reset(0)
    speeds = [300.0 + 2.0 * k for k in range(60)]  # 300 -> 418 m/s in 6 s
    assert {drag._expert_aim(at(30.0 + 0.1 * k, v))[0] for k, v in enumerate(speeds)} == {
        "extend"}
    drag.reset(0)
    assert drag._expert_aim(at(0.0, DragAcePilot.FAST_SEEN_CAS_MPS + 1.0))[0] == "extend"
    assert drag._expert_aim(at(0.1, 250.0))[0] == "extend"  # known: the opening too
    assert drag._expert_aim(at(0.2, 250.0, range_m=1_000.0)) == split_s._expert_aim(
        at(0.2, 250.0, range_m=1_000.0))


def _rolling(view, roll_rate_rps: float, load_factor_g: float = 1.0,
             time_s: float | None = None):
    view = dataclasses.replace(view, target=dataclasses.replace(
        view.target, roll_rate_rps=roll_rate_rps, load_factor_g=load_factor_g))
    return view if time_s is None else dataclasses.replace(view, time_s=time_s)


def test_ace_low_takes_a_target_roll_jerk_for_the_switch():
    """A target roll rate that changes by more than ``ROLL_JERK_SEEN_RPS`` between two
    decisions 0.1 s apart sets the over-stress switch (to the next reset); a smaller change
    does not, and until it is set the aim is ``ace_drag``'s."""
    eng = Engagement(DogfightConfig())
    eng.reset(np.random.default_rng(10_000), kind="offensive")
    level = _at_altitudes(eng.views[0], 5_000.0, 5_000.0)
    low, drag = _prepared(level, LowAcePilot, DragAcePilot)
    jerk = LowAcePilot.ROLL_JERK_SEEN_RPS
    t0 = level.time_s
    for k, p in enumerate((0.0, jerk - 0.01, 0.0, -(jerk - 0.02))):
        view = _rolling(level, p, time_s=t0 + 0.1 * k)
        assert low._expert_aim(view) == drag._expert_aim(view)
    assert not low._overstress_seen
    view = _rolling(level, 0.04, time_s=t0 + 0.4)  # a change of 0.56 rad/s in 0.1 s
    mode, aim = low._expert_aim(view)
    assert low._overstress_seen and mode == "lead"
    assert aim != drag._expert_aim(view)[1]
    low.reset(0)
    assert not low._overstress_seen
    # The first decision after a reset has no earlier roll rate to jump from.
    low._expert_aim(_rolling(level, 2.0, time_s=t0))
    assert not low._overstress_seen
    assert isinstance(make_opponent("ace_low"), LowAcePilot)


@pytest.mark.parametrize("decision_rate_hz", [20.0, 5.0])
def test_ace_low_roll_tell_is_a_roll_acceleration_at_any_decision_rate(decision_rate_hz):
    """The tell is the roll rate's change over at least 0.1 s, its threshold scaled up with
    the span (5.5 rad/s^2): at 20 Hz two steps of 0.3 rad/s set it (0.6 in 0.1 s) where one
    of 0.35 that comes straight back does not; at 5 Hz a change of 0.6 rad/s between two
    decisions (3 rad/s^2) does not, and 1.2 (6 rad/s^2) does."""
    eng = Engagement(DogfightConfig(decision_rate_hz=decision_rate_hz))
    eng.reset(np.random.default_rng(10_000), kind="offensive")
    level = _at_altitudes(eng.views[0], 5_000.0, 5_000.0)
    dt, t0 = 1.0 / decision_rate_hz, level.time_s

    def seen_after(rates_rps) -> bool:
        (low,) = _prepared(level, LowAcePilot)
        for k, p in enumerate(rates_rps):
            low._expert_aim(_rolling(level, p, time_s=t0 + dt * k))
        return low._overstress_seen

    if decision_rate_hz == 20.0:
        assert not seen_after([0.0, 0.35, 0.0, 0.35, 0.0, 0.35])
        assert not seen_after([0.0, 0.25, 0.5, 0.75, 1.0])  # 5 rad/s^2: under the tell
        assert seen_after([0.0, 0.3, 0.6])
    else:
        assert not seen_after([0.0, 0.6, 1.2, 0.6])
        assert seen_after([0.0, 1.2])


def test_ace_low_fights_lower_after_the_switch():
    """After the switch the lead aim is tilted 15 deg down above 1.5 km and 25 deg above
    2.5 km, where ``ace_drag`` tilts 10 deg above 2 km and 25 deg above 3.5 km."""
    eng = Engagement(DogfightConfig())
    eng.reset(np.random.default_rng(10_000), kind="offensive")
    tilts = {}
    for altitude_m in (1_800.0, 2_200.0, 3_000.0, 5_000.0):
        level = _at_altitudes(eng.views[0], altitude_m, altitude_m)
        over_stressing = _rolling(level, 0.0, AdaptiveAcePilot.OVERSTRESS_SEEN_G + 0.1)
        low, drag, ace = _prepared(level, LowAcePilot, DragAcePilot, AcePilot)
        ace_elevation = _elevation_deg(ace._expert_aim(level)[1])
        tilts[altitude_m] = tuple(
            round(_elevation_deg(p._expert_aim(over_stressing)[1]) - ace_elevation, 6)
            for p in (low, drag))
    assert tilts == {1_800.0: (-15.0, 0.0), 2_200.0: (-15.0, -10.0),
                     3_000.0: (-25.0, -10.0), 5_000.0: (-25.0, -25.0)}, tilts


def test_ace_deep_runs_lower_and_closer_from_a_known_clone():
    """Before the target gives itself away, ``ace_low``'s run (down to 1,500 m, in to the
    gun's 1,200 m); once it has (seen past 330 m/s CAS on an earlier decision), the run goes
    on down to 1,000 m and in to 900 m, and inside that it is ``ace_low``'s break."""
    at = _drag_views()
    between = (at(30.0, range_m=1_000.0), at(30.0, altitude_m=1_200.0))
    for view in between:  # not known: ace_low's fight
        deep, low = _prepared(view, DeepDragAcePilot, LowAcePilot)
        assert deep._expert_aim(view) == low._expert_aim(view)
        assert not _is_the_run(*deep._expert_aim(view), view)
    fast = DeepDragAcePilot.FAST_SEEN_CAS_MPS + 10.0
    for view in between:  # known from the decision before: the run
        deep, low = _prepared(view, DeepDragAcePilot, LowAcePilot)
        for pilot in (deep, low):
            pilot._expert_aim(at(29.9, fast))
        assert _is_the_run(*deep._expert_aim(view), view)
        assert not _is_the_run(*low._expert_aim(view), view)
    inside = at(30.0, range_m=DeepDragAcePilot.KNOWN_DRAG_MIN_RANGE_M - 50.0)
    deep, low = _prepared(inside, DeepDragAcePilot, LowAcePilot)
    for pilot in (deep, low):
        pilot._expert_aim(at(29.9, fast))
    assert deep._expert_aim(inside) == low._expert_aim(inside)
    # A tell counts from the next decision: this one's limits are still ace_low's.
    first = at(30.0, fast, range_m=1_000.0)
    deep, low = _prepared(first, DeepDragAcePilot, LowAcePilot)
    assert deep._expert_aim(first) == low._expert_aim(first)
    assert deep._fast_seen
    deep.reset(0)
    assert not (deep._fast_seen or deep._known_at_decision)
    assert isinstance(make_opponent("ace_deep"), DeepDragAcePilot)


def test_ace_close_takes_a_known_clone_for_a_threat_only_inside_2_km():
    """An attacker at 2.5 km behind us, its nose on us: a threat to ``ace_deep`` (the run) and
    to ``ace_close`` while the attacker is not known; once it is known for no expert (seen
    past 330 m/s CAS on an earlier decision), ``ace_close`` meets it as the pursuit does,
    and inside 2 km it is ``ace_deep``'s threat again."""
    at = _drag_views()
    fast = CloseThreatAcePilot.FAST_SEEN_CAS_MPS + 10.0
    outside = at(30.0, range_m=2_500.0)
    close, deep = _prepared(outside, CloseThreatAcePilot, DeepDragAcePilot)
    assert close._expert_aim(outside) == deep._expert_aim(outside)
    assert _is_the_run(*close._expert_aim(outside), outside)
    for view, same in ((outside, False),
                       (at(30.0, range_m=CloseThreatAcePilot.KNOWN_THREAT_RANGE_M - 100.0), True)):
        close, deep = _prepared(view, CloseThreatAcePilot, DeepDragAcePilot)
        for pilot in (close, deep):
            pilot._expert_aim(at(29.9, fast))
        assert _is_the_run(*deep._expert_aim(view), view)
        assert (close._expert_aim(view) == deep._expert_aim(view)) == same
        # Not a threat: met as the pursuit meets it (here nose-on, a merge), not run from.
        assert close._expert_aim(view)[0] in (("extend",) if same else ("merge", "lead", "lag"))
    assert isinstance(make_opponent("ace_close"), CloseThreatAcePilot)


def test_ace_early_takes_a_smaller_roll_jerk_in_the_first_20_s():
    """A target roll rate changing by 0.5 rad/s in 0.1 s sets ``ace_early``'s switch in the
    fight's first 20 s, not later; ``ace_close``'s (0.55) at neither; 0.45 never."""
    eng = Engagement(DogfightConfig())
    eng.reset(np.random.default_rng(10_000), kind="offensive")
    level = _at_altitudes(eng.views[0], 5_000.0, 5_000.0)
    t0 = level.time_s

    def seen(pilot_type, change_rps: float, after_s: float) -> bool:
        (pilot,) = _prepared(_rolling(level, 0.0, time_s=t0), pilot_type)
        pilot._expert_aim(_rolling(level, 0.0, time_s=t0 + after_s))
        pilot._expert_aim(_rolling(level, change_rps, time_s=t0 + after_s + 0.1))
        return pilot._overstress_seen

    early = EarlyTellAcePilot.EARLY_TELL_S
    assert seen(EarlyTellAcePilot, 0.5, 1.0) and seen(EarlyTellAcePilot, 0.5, early - 1.0)
    assert not seen(EarlyTellAcePilot, 0.5, early + 1.0)
    assert seen(EarlyTellAcePilot, 0.6, early + 1.0)
    assert not seen(EarlyTellAcePilot, 0.45, 1.0)
    assert not seen(CloseThreatAcePilot, 0.5, 1.0)
    assert isinstance(make_opponent("ace_early"), EarlyTellAcePilot)


@pytest.mark.parametrize("decision_rate_hz", [10.0, 20.0])
def test_ace_pull_takes_a_held_pull_for_the_switch(decision_rate_hz):
    """A target past 7.5 g for 2.5 s of the last 5 s sets ``ace_pull``'s switch on the
    decision that completes it, at any decision rate; 2.4 s does not, nor 7.4 g held for
    the whole window, nor 8 g every other 2.5 s; until it is set the aim is ``ace_early``'s."""
    eng = Engagement(DogfightConfig(decision_rate_hz=decision_rate_hz))
    eng.reset(np.random.default_rng(10_000), kind="offensive")
    level = _at_altitudes(eng.views[0], 5_000.0, 5_000.0)
    dt, t0 = 1.0 / decision_rate_hz, level.time_s
    pull_g = SustainedPullAcePilot.SUSTAINED_PULL_G

    def first_seen_s(loads_g):
        """The fight time at which the switch went on (None: never); on every decision
        before it the aim is checked to be ``ace_early``'s."""
        pull, early = _prepared(level, lambda: SustainedPullAcePilot(dt_s=dt),
                                lambda: EarlyTellAcePilot(dt_s=dt))
        for k, g in enumerate(loads_g):
            view = _rolling(level, 0.0, load_factor_g=g, time_s=t0 + dt * k)
            aim = pull._expert_aim(view)
            if pull._overstress_seen:
                return dt * k
            assert aim == early._expert_aim(view)
        return None

    steps = round(SustainedPullAcePilot.SUSTAINED_PULL_S / dt)
    assert first_seen_s([pull_g + 0.5] * (steps - 1) + [1.0] * steps) is None
    assert first_seen_s([pull_g + 0.5] * steps) == pytest.approx(dt * (steps - 1))
    assert first_seen_s([pull_g - 0.1] * 4 * steps) is None
    # 2.5 s of pull in 2.5 s bursts 2.5 s apart: never 2.5 s within 5 s ...
    bursts = ([pull_g + 0.5] * (steps - 1) + [1.0] * (steps + 1)) * 3
    assert first_seen_s(bursts) is None
    # ... and every other decision past it: 2.5 s within 5 s on the decision that makes it.
    assert first_seen_s([pull_g + 0.5, 1.0] * 2 * steps) == pytest.approx(dt * (2 * steps - 2))
    assert isinstance(make_opponent("ace_pull"), SustainedPullAcePilot)


def _longest_target_pull_s(red, seed: int, start: str, duration_s: float) -> float:
    """The most time within any 5 s that ``red`` spent past ``ace_pull``'s 7.5 g, seen by an
    ``ace_low`` blue in one fight (10 Hz decisions)."""
    pulled, longest = [], [0.0]
    p = SustainedPullAcePilot

    def on_step(e):
        view = e.views[0]
        if view.target.load_factor_g > p.SUSTAINED_PULL_G:
            pulled.append(view.time_s)
        while pulled and view.time_s - pulled[0] > p.SUSTAINED_PULL_WINDOW_S - 1e-6:
            pulled.pop(0)
        longest[0] = max(longest[0], 0.1 * len(pulled))

    fly_engagement(LowAcePilot(), red, DogfightConfig(max_duration_s=duration_s), seed=seed,
                   start=start, on_step=on_step)
    return longest[0]


def test_ace_pull_tells_the_clone_from_the_expert():
    """Flown for real: the expert holds its 7 g, and never spends 2.5 s of 5 past 7.5 g in
    these fights; the shipped clone holds its stick aft past it in some of them."""
    expert = [_longest_target_pull_s(PursuitExpert(), 10_000 + i, STARTS[i % 4], 60.0)
              for i in range(FIGHTS)]
    assert max(expert) < SustainedPullAcePilot.SUSTAINED_PULL_S, expert
    clone = [_longest_target_pull_s(make_opponent(f"policy:{CLONE}"), 10_000 + i,
                                    STARTS[i % 4], 60.0) for i in range(FIGHTS)]
    assert max(clone) >= SustainedPullAcePilot.SUSTAINED_PULL_S, clone


def _max_target_roll_jerk_rps(red, seed: int, start: str, duration_s: float) -> float:
    """The largest change of ``red``'s roll rate between two decisions, seen by an
    ``ace_low`` blue in one fight."""
    last, jerk = [None], [0.0]

    def on_step(e):
        p = e.views[0].target.roll_rate_rps
        if last[0] is not None:
            jerk[0] = max(jerk[0], abs(p - last[0]))
        last[0] = p

    fly_engagement(LowAcePilot(), red, DogfightConfig(max_duration_s=duration_s), seed=seed,
                   start=start, on_step=on_step)
    return jerk[0]


def test_ace_low_roll_tell_tells_the_clone_from_the_expert():
    """Flown for real: the expert's roll loop never jerks past the tell in these fights
    (measured: at most 0.38 rad/s), the shipped clone's aileron does in its first seconds
    (0.66 and 0.78 rad/s in two of these four 5 s openings)."""
    expert = [_max_target_roll_jerk_rps(PursuitExpert(), 10_000 + i, STARTS[i], 60.0)
              for i in range(4)]
    assert max(expert) < LowAcePilot.ROLL_JERK_SEEN_RPS, expert
    clone = [_max_target_roll_jerk_rps(make_opponent(f"policy:{CLONE}"),
                                       10_000 + i, STARTS[i], 5.0) for i in range(4)]
    assert max(clone) > LowAcePilot.ROLL_JERK_SEEN_RPS, clone
