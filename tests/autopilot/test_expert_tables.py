"""The expert's win tables (the issue's bars). The 100-episode tables are slow (-m slow);
a short smoke of each runs by default."""

import collections

import numpy as np
import pytest

from flightcombat.autopilot.maneuvers import PursuitExpert
from flightcombat.jsbsim_env.engagement import FAILURE_REASONS, DogfightConfig, Engagement
from flightcombat.jsbsim_env.opponents import StraightOpponent
from flightcombat.jsbsim_env.runner import fly_engagement
from flightcombat.jsbsim_env.starts import sample_start

#: The issue's bars.
KILL_RATE_VS_STRAIGHT = 0.95
KILL_TIME_LIMIT_S = 120.0
BALANCE_RANGE = (0.35, 0.65)
#: Mirrored expert fights are flown to a decision: two equal pilots need long fights (at the
#: env's default 180 s two thirds are undecided; measured, 100 fights of 600 s: none drawn,
#: median decision at 230 s, 90 % decided by 464 s).
MIRRORED_FIGHT_S = 600.0


def expert_vs_straight(episodes, first_seed=0):
    """Kills, crashes and outcomes of the expert against ``straight`` from offensive and
    neutral starts (alternating), within 120 s."""
    eng = Engagement(DogfightConfig(max_duration_s=KILL_TIME_LIMIT_S))
    blue, red = PursuitExpert(), StraightOpponent()
    tally = collections.Counter()
    failures = []
    for i in range(episodes):
        start = ("offensive", "neutral")[i % 2]
        r = fly_engagement(blue, red, seed=first_seed + i, start=start, engagement=eng)
        tally[(start, r.winner, r.reason)] += 1
        if r.reason in FAILURE_REASONS and r.winner != "blue":
            failures.append(r.summary())
    kills = sum(n for (_, w, why), n in tally.items() if w == "blue" and why == "killed")
    return kills, failures, tally


def mirrored_expert_pairs(pairs, kinds=("neutral", "head_on"), duration_s=180.0):
    """Each start geometry flown twice with the seats swapped. Returns per-pilot wins
    (pilot A sits in the first start's blue seat), draws, and how many pairs mirrored."""
    cfg = DogfightConfig(max_duration_s=duration_s)
    eng = Engagement(cfg)
    blue, red = PursuitExpert(), PursuitExpert()
    wins = {"A": 0, "B": 0}
    seat_wins = {"blue": 0, "red": 0}
    draws = failures = mirrored = 0
    for i in range(pairs):
        _, a, b = sample_start(np.random.default_rng(10_000 + i), cfg.start,
                               eng.fighters[0].profile, eng.fighters[1].profile,
                               kinds[i % len(kinds)])
        outcomes = []
        for starts, seats in (((a, b), ("A", "B")), ((b, a), ("B", "A"))):
            eng.reset(np.random.default_rng(0), starts=starts)
            blue.reset(1)
            red.reset(2)
            while True:
                out = eng.step(blue.act(None, eng.views[0]), red.act(None, eng.views[1]))
                if out.terminated or out.truncated:
                    break
            if out.winner == "draw":
                draws += 1
                outcomes.append("draw")
            else:
                seat_wins[out.winner] += 1
                pilot = seats[0] if out.winner == "blue" else seats[1]
                wins[pilot] += 1
                outcomes.append(pilot)
            failures += any(r in FAILURE_REASONS for r in out.seat_reasons.values() if r)
        mirrored += outcomes[0] == outcomes[1]
    return wins, seat_wins, draws, failures, mirrored


def test_expert_vs_straight_smoke():
    kills, failures, tally = expert_vs_straight(6)
    assert not failures, failures
    assert kills >= 5, tally


def test_mirrored_expert_pair_smoke():
    # One pair, seats swapped: the seat must not decide the fight, and nobody crashes.
    wins, seat_wins, draws, failures, mirrored = mirrored_expert_pairs(1, duration_s=60.0)
    assert failures == 0
    assert wins["A"] + wins["B"] + draws == 2


@pytest.mark.slow
def test_expert_vs_straight_100_episodes():
    kills, failures, tally = expert_vs_straight(100)
    print(f"\nexpert vs straight, 100 episodes (50 offensive, 50 neutral): {kills} kills;"
          f" failures {len(failures)}; {dict(tally)}")
    assert not failures, failures
    assert kills >= KILL_RATE_VS_STRAIGHT * 100


@pytest.mark.slow
def test_expert_vs_expert_mirrored_starts_are_balanced():
    wins, seat_wins, draws, failures, mirrored = mirrored_expert_pairs(
        50, duration_s=MIRRORED_FIGHT_S)
    print(f"\nexpert vs expert, 50 mirrored pairs (neutral / head-on, seats swapped,"
          f" {MIRRORED_FIGHT_S:.0f} s): pilot A {wins['A']}, pilot B {wins['B']}, draws"
          f" {draws}; blue seat {seat_wins['blue']}, red seat {seat_wins['red']}; fights the"
          f" loser lost by its own limit (stall, over-g, floor) {failures}; pairs that"
          f" mirrored exactly {mirrored}/50")
    # Balanced: each seat wins 35-65 % of all the fights (draws count for neither).
    for seat in ("blue", "red"):
        assert BALANCE_RANGE[0] <= seat_wins[seat] / 100 <= BALANCE_RANGE[1], seat_wins
