"""The closed-loop evaluation table counts what happened."""

import dataclasses

import pytest

from flightcombat.envs import make_opponent
from flightcombat.jsbsim_env.engagement import DogfightConfig, Engagement
from flightcombat.jsbsim_env.evaluation import (
    EpisodeRecord,
    EvaluationReport,
    _tabulate,
    evaluate_pilot,
    wilson_interval,
)
from flightcombat.jsbsim_env.opponents import LevelTurnOpponent, StraightOpponent
from flightcombat.jsbsim_env.runner import fly_engagement


def test_wilson_interval_known_values():
    lo, hi = wilson_interval(50, 100)
    assert lo == pytest.approx(0.4038, abs=1e-3) and hi == pytest.approx(0.5962, abs=1e-3)
    assert wilson_interval(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)
    assert wilson_interval(10, 10) == pytest.approx((0.7225, 1.0), abs=1e-4)
    assert wilson_interval(0, 0) == (0.0, 1.0)


def test_table_counts_and_same_starts_for_every_opponent():
    config = DogfightConfig(max_duration_s=3.0)
    report = evaluate_pilot(
        StraightOpponent(),
        {"straight": StraightOpponent(), "level_turn": LevelTurnOpponent()},
        4,
        seed=10,
        config=config,
        expert=StraightOpponent(),
    )
    assert [r.opponent for r in report.rows] == ["straight", "level_turn"]
    for row in report.rows:
        assert row.episodes == 4 and row.wins + row.losses + row.draws == 4
        # 3 s from 1-5 km: nobody dies, every engagement times out.
        assert row.draws == 4 and row.crashes == 0
        # The pilot *is* the expert: it agrees with itself on every state it visits.
        assert row.action_mse == pytest.approx(0.0, abs=1e-12)
    starts = [(e.start, e.seed) for e in report.episodes]
    assert starts[:4] == starts[4:]
    assert [s for s, _ in starts[:4]] == ["offensive", "defensive", "neutral", "head_on"]
    assert "| straight | 4 | 0 | 0 | 4 | 0 |" in report.table()
    assert all(row.endings == {"draw": {"time_limit": 4}} for row in report.rows)
    assert "  straight: draws time_limit 4" in report.table()


def test_endings_count_each_outcome_by_its_reason():
    def rec(outcome, reason, crashed=False):
        return EpisodeRecord("clone", 0, 0, "neutral", outcome, reason, 60.0, crashed, 0.1)

    records = [rec("win", "over_g"), rec("win", "altitude_floor"), rec("win", "over_g"),
               rec("win", "killed"), rec("loss", "altitude_floor", True), rec("draw", "time_limit")]
    (row,) = _tabulate(records, ["clone"])
    assert row.endings == {"win": {"over_g": 2, "altitude_floor": 1, "killed": 1},
                           "loss": {"altitude_floor": 1}, "draw": {"time_limit": 1}}
    assert (row.wins, row.losses, row.draws, row.crashes) == (4, 1, 1, 1)
    assert row.mean_time_to_kill_s == 60.0  # only the kill counts for the time to kill
    table = EvaluationReport("p", [row], records).table()
    assert ("  clone: wins over_g 2, altitude_floor 1, killed 1; losses altitude_floor 1;"
            " draws time_limit 1") in table


def test_gunnery_averages_the_health_taken_and_the_draws_alone():
    def rec(outcome, reason, dealt, taken=0.0, rounds=0):
        return EpisodeRecord("clone", 0, 0, "neutral", outcome, reason, 180.0, False, 0.0,
                             damage_dealt=dealt, damage_taken=taken, rounds_fired=rounds)

    records = [rec("win", "killed", 1.0, 0.1, 300), rec("win", "over_g", 0.0),
               rec("draw", "time_limit", 0.4, 0.3, 100), rec("draw", "time_limit", 0.8, 0.0, 200)]
    (row,) = _tabulate(records, ["clone"])
    assert row.mean_damage_dealt == pytest.approx(0.55)  # (1 + 0 + 0.4 + 0.8) / 4
    assert row.mean_damage_dealt_in_draws == pytest.approx(0.6)  # (0.4 + 0.8) / 2
    assert row.mean_damage_taken == pytest.approx(0.1)
    assert row.mean_rounds_fired == pytest.approx(150.0)
    table = EvaluationReport("p", [row], records).table()
    assert "  clone: dealt 0.55 (0.60 in the draws), taken 0.10, 150 rounds fired" in table
    (no_draw,) = _tabulate(records[:2], ["clone"])
    assert no_draw.mean_damage_dealt_in_draws is None
    assert "  clone: dealt 0.50, taken 0.05, 150 rounds fired" in EvaluationReport(
        "p", [no_draw], records[:2]).table()


def test_wins_by_the_clock_count_the_wins_decided_by_each_mark():
    def rec(outcome, duration_s):
        return EpisodeRecord("clone", 0, 0, "neutral", outcome, "over_g", duration_s, False, 0.0)

    records = [rec("win", 12.5), rec("win", 60.0), rec("win", 60.1), rec("loss", 30.0),
               rec("win", 179.9), rec("draw", 180.0)]
    (row,) = _tabulate(records, ["clone"])
    # Marks every 60 s up to the longest fight; a win at the mark counts; losses never do.
    assert row.wins_by_time_s == {"60": 2, "120": 3, "180": 4}
    assert row.wins_by_time_s["180"] == row.wins
    table = EvaluationReport("p", [row], records).table()
    assert "  clone: 60 s 2, 120 s 3, 180 s 4" in table and "each minute of the clock:" in table
    # Fights flown longer get more marks; the first three are the same fights' counts.
    (longer,) = _tabulate(records + [rec("win", 250.0), rec("draw", 300.0)], ["clone"])
    assert longer.wins_by_time_s == {"60": 2, "120": 3, "180": 4, "240": 4, "300": 5}
    assert _tabulate([], ["clone"])[0].wins_by_time_s == {}
    # Every opponent gets the evaluation's marks, also one whose fights all ended early.
    early = [dataclasses.replace(rec("win", 40.0), opponent="straight")]
    rows = _tabulate(records + early, ["clone", "straight"])
    assert rows[1].wins_by_time_s == {"60": 1, "120": 1, "180": 1}


def test_an_evaluation_records_what_the_guns_did():
    config = DogfightConfig(max_duration_s=60.0)
    # The expert from behind a target flying straight: shot down by the gun.
    report = evaluate_pilot(make_opponent("autopilot", config),
                            {"straight": make_opponent("straight", config)}, 1, seed=3,
                            starts=("offensive",), config=config)
    (kill,) = report.episodes
    assert (kill.outcome, kill.reason) == ("win", "killed")
    assert kill.damage_dealt == pytest.approx(1.0) and kill.damage_taken == 0.0
    assert 0 < kill.rounds_fired <= 511  # the f16's magazine
    # 3 s from 1-5 km apart: out of gun range, nothing fired, nothing taken.
    report = evaluate_pilot(make_opponent("autopilot", config),
                            {"straight": make_opponent("straight", config)}, 2, seed=3,
                            config=DogfightConfig(max_duration_s=3.0))
    assert all(e.rounds_fired == 0 and e.damage_dealt == 0.0 and e.damage_taken == 0.0
               for e in report.episodes)
    assert report.rows[0].mean_damage_dealt_in_draws == 0.0


def test_a_different_pilot_disagrees_with_the_expert():
    report = evaluate_pilot(
        LevelTurnOpponent(),
        {"straight": StraightOpponent()},
        2,
        config=DogfightConfig(max_duration_s=3.0),
        expert=StraightOpponent(),
    )
    assert report.rows[0].action_mse > 0.01


def test_bad_arguments():
    with pytest.raises(ValueError, match="episodes"):
        evaluate_pilot(StraightOpponent(), {"s": StraightOpponent()}, 0)
    with pytest.raises(ValueError, match="unknown start geometry"):
        evaluate_pilot(StraightOpponent(), {"s": StraightOpponent()}, 1, starts=["behind"])


def test_an_expert_with_track_is_resynced_before_each_label_but_the_first():
    class TrackingExpert(StraightOpponent):
        tracked = 0

        def track(self, view):
            TrackingExpert.tracked += 1

    report = evaluate_pilot(
        LevelTurnOpponent(),
        {"straight": StraightOpponent()},
        2,
        config=DogfightConfig(max_duration_s=3.0),
        expert=TrackingExpert(),
    )
    # 30 labels per 3 s episode at 10 Hz; the first of each follows no flown step.
    assert report.rows[0].draws == 2 and TrackingExpert.tracked == 2 * 29


def _flight(blue, red, engagement, seed, start):
    """Every step's states and actions of one fight, as flown."""
    steps = []

    def record(e):
        blue_view, red_view = e.views
        steps.append((dataclasses.astuple(blue_view.own), dataclasses.astuple(red_view.own),
                      blue_view.own_last_action, red_view.own_last_action))

    fly_engagement(blue, red, engagement=engagement, seed=seed, start=start, on_step=record)
    return steps


def test_a_fight_does_not_depend_on_the_fights_flown_before():
    """An evaluation reuses its engagement and pilots: a row must not depend on the rows
    before it, nor a fight on the one before (a replay of one seed is the fight counted)."""
    config = DogfightConfig(max_duration_s=20.0)
    engagement, ace, expert = Engagement(config), make_opponent("ace", config), make_opponent(
        "autopilot", config)
    _flight(ace, expert, engagement, seed=4, start="offensive")
    after = _flight(ace, expert, engagement, seed=5, start="defensive")
    fresh = _flight(make_opponent("ace", config), make_opponent("autopilot", config),
                    Engagement(config), seed=5, start="defensive")
    assert len(fresh) > 100 and after == fresh  # bit for bit
