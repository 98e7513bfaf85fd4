"""Closed-loop evaluation of a pilot against opponents: the win / loss / draw / crash table.

A *pilot* is anything with the ``Opponent`` protocol flying the blue seat (a scripted pilot,
the autopilot, a behavioural clone, a TD3 actor). Each opponent meets it over the same fixed,
seeded set of starts: episode ``i`` starts from geometry ``starts[i % len(starts)]`` with
seed ``seed + i``, so two pilots evaluated with the same arguments fly the same starts.

Per opponent the table gives wins, losses, draws and crashes with 95% Wilson intervals, the
mean time to a kill, the share of time the pilot spends in the study's advantage zone
(range 0.1-2 km, AA < 60 deg, ATA < 30 deg), and, when an ``expert`` is given, the mean
squared error between the pilot's actions and the expert's on the states the pilot visits
(an expert with a ``track(view)`` method is re-synced to the pilot's flown action before each
label, so that a PID expert's integrators do not wind up against a flight it never flew),
and the gunnery: the target's health the pilot's gun took per engagement (1 = a kill), the
same in the drawn ones alone (how close they came), and the rounds fired.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field

import numpy as np

from flightcombat.jsbsim_env.engagement import FAILURE_REASONS, DogfightConfig, Engagement
from flightcombat.jsbsim_env.opponents import Opponent
from flightcombat.jsbsim_env.runner import fly_engagement
from flightcombat.jsbsim_env.starts import START_KINDS
from flightcombat.jsbsim_env.units import DEG_TO_RAD

#: z for a two-sided 95% interval.
Z_95 = 1.959963984540054
#: The study's advantage zone (see rewards.AdvantageConfig).
ADVANTAGE_MIN_RANGE_M = 100.0
ADVANTAGE_MAX_RANGE_M = 2000.0
ADVANTAGE_MAX_AA_RAD = 60.0 * DEG_TO_RAD
ADVANTAGE_MAX_ATA_RAD = 30.0 * DEG_TO_RAD


def wilson_interval(successes: int, n: int, z: float = Z_95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (good at 0% and 100%, unlike Wald)."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


@dataclass
class EpisodeRecord:
    opponent: str
    episode: int
    seed: int
    start: str
    outcome: str  # "win", "loss" or "draw"
    reason: str
    duration_s: float
    pilot_crashed: bool
    advantage_fraction: float
    action_mse: float | None = None
    #: The target's health the pilot's gun took (health starts at 1; a kill takes it all).
    damage_dealt: float = 0.0
    #: The pilot's health the opponent's gun took.
    damage_taken: float = 0.0
    rounds_fired: int = 0


@dataclass
class OpponentRow:
    opponent: str
    episodes: int
    wins: int
    losses: int
    draws: int
    crashes: int
    win_rate: float
    win_rate_ci95: tuple[float, float]
    loss_rate_ci95: tuple[float, float]
    crash_rate_ci95: tuple[float, float]
    mean_time_to_kill_s: float | None
    advantage_fraction: float
    action_mse: float | None
    #: How the engagements ended: outcome ("win", "loss", "draw") -> reason -> count, e.g.
    #: a win by the opponent's ``altitude_floor`` is a fight it lost by flying into the deck.
    endings: dict[str, dict[str, int]] = field(default_factory=dict)
    #: Gunnery, per engagement: the target's health taken by the pilot's gun (1 = all of
    #: it), the same over the draws alone (None without a draw: how close they came), the
    #: pilot's health taken by the opponent's gun, and the rounds the pilot fired.
    mean_damage_dealt: float = 0.0
    mean_damage_dealt_in_draws: float | None = None
    mean_damage_taken: float = 0.0
    mean_rounds_fired: float = 0.0
    #: The wins decided by each mark of the clock, every ``WIN_CLOCK_STEP_S`` up to the
    #: evaluation's longest engagement (seconds as a string -> wins): how the win rate depends on
    #: the time limit (the undecided fights of a 180 s evaluation are not all stuck ones).
    wins_by_time_s: dict[str, int] = field(default_factory=dict)


#: The spacing of the marks of :attr:`OpponentRow.wins_by_time_s`.
WIN_CLOCK_STEP_S = 60


@dataclass
class EvaluationReport:
    pilot: str
    rows: list[OpponentRow]
    episodes: list[EpisodeRecord] = field(default_factory=list)

    def row(self, opponent: str) -> OpponentRow:
        for r in self.rows:
            if r.opponent == opponent:
                return r
        raise KeyError(f"no row for opponent {opponent!r}")

    def to_dict(self) -> dict:
        return asdict(self)

    def table(self) -> str:
        """A Markdown table, one row per opponent."""
        lines = [
            f"pilot: {self.pilot}",
            "| opponent | n | wins | losses | draws | crashes | win rate (95% CI)"
            " | mean time to kill | time in advantage |" + (" action MSE |" if self._mse else ""),
            "|---|---|---|---|---|---|---|---|---|" + ("---|" if self._mse else ""),
        ]
        for r in self.rows:
            ttk = f"{r.mean_time_to_kill_s:.1f} s" if r.mean_time_to_kill_s is not None else "-"
            lo, hi = r.win_rate_ci95
            line = (
                f"| {r.opponent} | {r.episodes} | {r.wins} | {r.losses} | {r.draws} | {r.crashes}"
                f" | {r.win_rate:.0%} ({lo:.0%}-{hi:.0%}) | {ttk} | {r.advantage_fraction:.1%} |"
            )
            if self._mse:
                line += f" {r.action_mse:.4f} |" if r.action_mse is not None else " - |"
            lines.append(line)
        lines.append("how they ended (by the reason the engagement stopped):")
        for r in self.rows:
            parts = [
                f"{_PLURAL[outcome]} " + ", ".join(f"{why} {k}" for why, k in reasons.items())
                for outcome, reasons in r.endings.items()
            ]
            lines.append(f"  {r.opponent}: " + "; ".join(parts))
        lines.append("gunnery, per engagement (health taken, 1 = a kill):")
        for r in self.rows:
            in_draws = (f" ({r.mean_damage_dealt_in_draws:.2f} in the draws)"
                        if r.mean_damage_dealt_in_draws is not None else "")
            lines.append(f"  {r.opponent}: dealt {r.mean_damage_dealt:.2f}{in_draws},"
                         f" taken {r.mean_damage_taken:.2f}, {r.mean_rounds_fired:.0f} rounds"
                         " fired")
        lines.append("wins decided by each minute of the clock:")
        for r in self.rows:
            lines.append(f"  {r.opponent}: " + ", ".join(
                f"{mark} s {wins}" for mark, wins in r.wins_by_time_s.items()))
        return "\n".join(lines)

    @property
    def _mse(self) -> bool:
        return any(r.action_mse is not None for r in self.rows)


def evaluate_pilot(
    pilot: Opponent,
    opponents: Mapping[str, Opponent],
    episodes: int,
    *,
    seed: int = 0,
    starts: Sequence[str] = START_KINDS,
    config: DogfightConfig | None = None,
    expert: Opponent | None = None,
    pilot_name: str = "pilot",
    progress: Callable[[int], None] | None = None,
) -> EvaluationReport:
    """Fly ``episodes`` engagements against each opponent and tabulate them (module doc)."""
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    for s in starts:
        if s not in START_KINDS:
            raise ValueError(f"unknown start geometry {s!r} (allowed: {', '.join(START_KINDS)})")
    eng = Engagement(config)
    records: list[EpisodeRecord] = []
    for name, opponent in opponents.items():
        for i in range(episodes):
            stats = {"steps": 0, "advantage": 0, "sq_err": 0.0}
            if expert is not None:
                expert.reset(seed + i)

            def on_step(e: Engagement, stats=stats) -> None:
                if e.step_count == 0:
                    return
                stats["steps"] += 1
                g = e.views[0].geometry
                if (
                    ADVANTAGE_MIN_RANGE_M <= g.range_m <= ADVANTAGE_MAX_RANGE_M
                    and g.aa_rad < ADVANTAGE_MAX_AA_RAD
                    and g.ata_rad < ADVANTAGE_MAX_ATA_RAD
                ):
                    stats["advantage"] += 1

            def on_step_expert(e: Engagement, stats=stats) -> None:
                # The expert labels the state the pilot acted on: call it *before* the step
                # consumes the pilot's action. The runner calls on_step after reset and after
                # each step, which is exactly the state of the next decision.
                on_step(e)
                if not (e.outcome.terminated or e.outcome.truncated):
                    if e.step_count > 0 and hasattr(expert, "track"):
                        expert.track(e.views[0])  # the pilot flew the last step, not it
                    obs = e.observation_for(0, expert)
                    stats["label"] = np.asarray(expert.act(obs, e.views[0]), dtype=np.float64)

            result = fly_engagement(
                _ErrorTracking(pilot, stats) if expert is not None else pilot,
                opponent,
                engagement=eng,
                seed=seed + i,
                start=starts[i % len(starts)],
                on_step=on_step_expert if expert is not None else on_step,
            )
            outcome = {"blue": "win", "red": "loss"}.get(result.winner, "draw")
            pilot_reason = eng.outcome.seat_reasons.get("blue")
            steps = max(stats["steps"], 1)
            records.append(
                EpisodeRecord(
                    opponent=name,
                    episode=i,
                    seed=seed + i,
                    start=result.start,
                    outcome=outcome,
                    reason=result.reason,
                    duration_s=result.duration_s,
                    pilot_crashed=pilot_reason in FAILURE_REASONS,
                    advantage_fraction=stats["advantage"] / steps,
                    action_mse=(stats["sq_err"] / steps) if expert is not None else None,
                    damage_dealt=1.0 - result.red_health,
                    damage_taken=1.0 - result.blue_health,
                    rounds_fired=result.blue_rounds_fired,
                )
            )
            if progress:
                progress(1)
    return EvaluationReport(pilot_name, _tabulate(records, list(opponents)), records)


class _ErrorTracking:
    """Wraps a pilot: adds the squared error between its action and the expert's label."""

    def __init__(self, pilot: Opponent, stats: dict) -> None:
        self.pilot, self.stats = pilot, stats
        self.uses_observation = getattr(pilot, "uses_observation", True)
        self.observation_preset = getattr(pilot, "observation_preset", None)

    def reset(self, seed: int | None = None) -> None:
        self.pilot.reset(seed)

    def act(self, observation, view):
        a = np.asarray(self.pilot.act(observation, view), dtype=np.float64)
        label = self.stats.get("label")
        if label is not None:
            self.stats["sq_err"] += float(np.mean((np.clip(a, -1, 1) - np.clip(label, -1, 1)) ** 2))
        return a


def _tabulate(records: list[EpisodeRecord], names: list[str]) -> list[OpponentRow]:
    rows = []
    longest_s = max((r.duration_s for r in records), default=0.0)
    for name in names:
        rs = [r for r in records if r.opponent == name]
        n = len(rs)
        wins = sum(r.outcome == "win" for r in rs)
        losses = sum(r.outcome == "loss" for r in rs)
        crashes = sum(r.pilot_crashed for r in rs)
        kills = [r.duration_s for r in rs if r.outcome == "win" and r.reason == "killed"]
        mses = [r.action_mse for r in rs if r.action_mse is not None]
        rows.append(
            OpponentRow(
                opponent=name,
                episodes=n,
                wins=wins,
                losses=losses,
                draws=n - wins - losses,
                crashes=crashes,
                win_rate=wins / n if n else 0.0,
                win_rate_ci95=wilson_interval(wins, n),
                loss_rate_ci95=wilson_interval(losses, n),
                crash_rate_ci95=wilson_interval(crashes, n),
                mean_time_to_kill_s=_mean(kills, None),
                advantage_fraction=_mean([r.advantage_fraction for r in rs]),
                action_mse=_mean(mses, None),
                endings=_endings(rs),
                mean_damage_dealt=_mean([r.damage_dealt for r in rs]),
                mean_damage_dealt_in_draws=_mean([r.damage_dealt for r in rs
                                                  if r.outcome == "draw"], None),
                mean_damage_taken=_mean([r.damage_taken for r in rs]),
                mean_rounds_fired=_mean([float(r.rounds_fired) for r in rs]),
                wins_by_time_s=_wins_by_time(rs, longest_s),
            )
        )
    return rows


def _mean(values: list[float], empty: float | None = 0.0) -> float | None:
    """The mean of ``values``, or ``empty`` when there are none."""
    return float(np.mean(values)) if values else empty


_PLURAL = {"win": "wins", "loss": "losses", "draw": "draws"}


def _wins_by_time(records: list[EpisodeRecord], longest_s: float) -> dict[str, int]:
    """Wins decided by each ``WIN_CLOCK_STEP_S`` mark, up to ``longest_s`` (the longest
    engagement of the evaluation, so every opponent's marks are the same)."""
    if not records:
        return {}
    # The tolerance keeps a fight that ends on a mark (180.0 s) from opening one more.
    n_marks = math.ceil(longest_s / WIN_CLOCK_STEP_S - 1e-9)
    marks = [WIN_CLOCK_STEP_S * k for k in range(1, n_marks + 1)]
    wins = [r.duration_s for r in records if r.outcome == "win"]
    return {str(m): sum(t <= m for t in wins) for m in marks}


def _endings(records: list[EpisodeRecord]) -> dict[str, dict[str, int]]:
    """Outcome -> reason -> count, outcomes in win/loss/draw order, reasons most common first."""
    out: dict[str, dict[str, int]] = {}
    for outcome in ("win", "loss", "draw"):
        counts: dict[str, int] = {}
        for r in records:
            if r.outcome == outcome:
                counts[r.reason] = counts.get(r.reason, 0) + 1
        if counts:
            out[outcome] = dict(sorted(counts.items(), key=lambda kv: (-kv[1], kv[0])))
    return out
