"""Population training: M TD3 agents with different seeds or hyper-parameters, ranked.

The study compared network variants (one agent in several envs, several agents each in its
own env) to find which works best; a population does that systematically. Each member is an
ordinary TD3 run (``runs/<population>/member_<k>``) of the same base config, with its own
seed and, optionally, its own overrides. After training every member is evaluated on the
same held-out episodes:

- single-agent envs (the 2D reach and obstacle tasks, Pendulum): success rate, then mean
  return, over ``eval_episodes`` noiseless episodes from seeds no training or validation
  episode used; the ranking sorts by (success, return);
- ``flightcombat/F16Dogfight-v0``: the win/loss table against the fixed opponents, and a
  round robin between the members (each pair flies ``eval_episodes`` engagements from the
  fixed start set, seats alternating); the ranking is by Elo over the round robin and the
  fixed-opponent games together.

``population.json`` holds the members, their scores and the ranking; ``population.png`` draws
it. The best member's policy is copied to ``best_policy.pt``.
"""

from __future__ import annotations

import copy
import csv
import json
import math
import os
import shutil
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

#: Seeds of held-out evaluation episodes start here (far from training and validation).
EVAL_SEED_BASE = 900_000
#: Elo: initial rating and K-factor (FIDE's 32 for new players; many games per pair here).
ELO_INITIAL = 1500.0
ELO_K = 16.0
F16_ENV_ID = "flightcombat/F16Dogfight-v0"


@dataclass(frozen=True)
class PopulationConfig:
    """The ``[population]`` table of a config."""

    members: int = 4
    #: Member k trains with seed ``base_seed + k * seed_stride``.
    base_seed: int = 0
    seed_stride: int = 1
    #: Per-member overrides, e.g. ``[{td3 = {actor_lr = 3e-4}}, {train = {total_steps = 2e4}}]``
    #: (cycled when shorter than ``members``).
    variations: tuple[dict, ...] = ()
    eval_episodes: int = 100
    #: Env kwargs for evaluation (default: the training ones).
    eval_env_kwargs: dict | None = None
    #: Fixed opponents of a dogfight population.
    opponents: tuple[str, ...] = ("straight", "level_turn")

    def __post_init__(self) -> None:
        if not 2 <= self.members <= 256:
            raise ValueError(f"population.members = {self.members} is out of range [2, 256]")
        if self.eval_episodes < 1:
            raise ValueError("population.eval_episodes must be >= 1")
        for v in self.variations:
            bad = sorted(set(v) - {"td3", "train", "env_kwargs"})
            if bad:
                raise ValueError(
                    f"population.variations: unknown table {bad[0]!r} (allowed: td3, train,"
                    " env_kwargs)"
                )

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> PopulationConfig:
        known = {f for f in cls.__dataclass_fields__}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(
                f"unknown key 'population.{unknown[0]}' (allowed: {', '.join(sorted(known))})"
            )
        d = dict(data)
        for key in ("variations", "opponents"):
            if key in d:
                d[key] = tuple(d[key])
        return cls(**d)


@dataclass
class MemberResult:
    member: int
    run_dir: str
    seed: int
    overrides: dict
    success_rate: float | None
    mean_return: float | None
    #: The member's own last validation figures during training (progress.csv).
    validation_success_rate: float | None
    validation_reward: float | None
    elo: float | None = None
    table: dict | None = None
    #: The policy file evaluated (see :func:`member_policy`).
    policy: str = ""


@dataclass
class PopulationReport:
    env_id: str
    members: list[MemberResult]
    ranking: list[int]  # member indices, best first
    games: list[dict] = field(default_factory=list)

    def to_json(self) -> str:
        return json.dumps(asdict(self), indent=2)


def member_doc(base: Mapping[str, Any], cfg: PopulationConfig, k: int) -> tuple[dict, dict, int]:
    """The training config of member ``k``: (config doc, its overrides, its seed)."""
    doc = copy.deepcopy(dict(base))
    doc.pop("population", None)
    overrides = copy.deepcopy(cfg.variations[k % len(cfg.variations)]) if cfg.variations else {}
    for table, values in overrides.items():
        doc.setdefault(table, {}).update(values)
    seed = cfg.base_seed + k * cfg.seed_stride
    doc.setdefault("train", {})["seed"] = seed
    return doc, overrides, seed


def _last_validation(run_dir: Path) -> tuple[float | None, float | None]:
    path = run_dir / "progress.csv"
    if not path.is_file():
        return None, None
    success = reward = None
    with path.open() as f:
        for row in csv.DictReader(f):
            if row.get("validation_reward"):
                reward = float(row["validation_reward"])
                s = row.get("validation_success_rate")
                success = float(s) if s not in (None, "") else None
    return success, reward


def member_policy(run_dir: Path) -> Path:
    """The policy a member run stands for: ``policy_best.pt`` (the one its validation picked)
    when there is one, else the final ``policy.pt`` -- the same file ``flightcombat eval
    RUN_DIR`` evaluates, so the population ranks what a member's own evaluation measures."""
    from flightcombat.td3.trainer import BEST_POLICY_NAME, POLICY_NAME

    best = run_dir / BEST_POLICY_NAME
    return best if best.is_file() else run_dir / POLICY_NAME


def train_member(doc: Mapping[str, Any], run_dir: Path, resume: bool, progress: bool) -> Path:
    """Train one member (an ordinary TD3 run); returns the policy it stands for."""
    from flightcombat.td3 import TD3Config, TrainConfig, train

    train_table = dict(doc.get("train", {}))
    train_table["progress"] = progress
    result = train(
        doc["env_id"],
        TD3Config.from_dict(dict(doc.get("td3", {}))),
        run_dir,
        resume=resume,
        train_config=TrainConfig.from_dict(train_table),
        env_kwargs=dict(doc.get("env_kwargs", {})),
        env_name=doc["env_id"],
    )
    return member_policy(result.policy_path.parent)


def evaluate_single_agent(
    policy_path: Path, env_id: str, env_kwargs: Mapping[str, Any], episodes: int
) -> tuple[float, float | None]:
    """(mean return, success rate) of a saved policy over held-out noiseless episodes."""
    import gymnasium as gym

    import flightcombat  # noqa: F401
    from flightcombat.td3 import evaluate, inspect_spaces, load_policy

    env = gym.make(env_id, **dict(env_kwargs))
    policy = load_policy(policy_path)
    spaces = inspect_spaces(env.observation_space, env.action_space)
    try:
        return evaluate(policy, env, episodes, EVAL_SEED_BASE, spaces)
    finally:
        env.close()


def elo_ratings(n: int, games: Sequence[tuple[int, int, float]], rounds: int = 20) -> list[float]:
    """Elo of ``n`` players from games ``(a, b, score_of_a)`` (1 win, 0.5 draw, 0 loss).

    ``b = -1`` is the pool of fixed opponents, whose rating stays at ``ELO_INITIAL`` (an
    anchor). Sequential Elo depends on game order; replaying the games ``rounds`` times with
    a shrinking K makes the ratings all but order-independent.
    """
    r = [ELO_INITIAL] * (n + 1)  # index n: the fixed opponents
    mapped = [(a, n if b < 0 else b, s) for a, b, s in games]
    for i in range(rounds):
        k = ELO_K / (1 + i)
        for a, b, s in mapped:
            ea = 1.0 / (1.0 + 10 ** ((r[b] - r[a]) / 400.0))
            r[a] += k * (s - ea)
            if b != n:
                r[b] -= k * (s - ea)
    return r[:n]


def _f16_games(
    policies: list[Path], cfg: PopulationConfig, env_kwargs: Mapping[str, Any]
) -> tuple[list[tuple[int, int, float]], list[dict], list[dict]]:
    """Round robin between members, and each member against the fixed opponents."""
    from flightcombat.bc.policy_opponent import PolicyOpponent
    from flightcombat.envs import make_opponent
    from flightcombat.jsbsim_env.engagement import DogfightConfig, Engagement
    from flightcombat.jsbsim_env.evaluation import evaluate_pilot
    from flightcombat.jsbsim_env.runner import fly_engagement
    from flightcombat.jsbsim_env.starts import START_KINDS

    config = DogfightConfig.from_dict(dict(env_kwargs)) if env_kwargs else DogfightConfig()
    pilots = [PolicyOpponent(p, config) for p in policies]
    eng = Engagement(config)
    games: list[tuple[int, int, float]] = []
    log: list[dict] = []
    n = len(pilots)
    score = {"blue": 1.0, "red": 0.0, "draw": 0.5}
    for a in range(n):
        for b in range(a + 1, n):
            for i in range(cfg.eval_episodes):
                blue, red = (a, b) if i % 2 == 0 else (b, a)
                res = fly_engagement(
                    pilots[blue],
                    pilots[red],
                    engagement=eng,
                    seed=EVAL_SEED_BASE + i,
                    start=START_KINDS[i % 4],
                )
                s_blue = score[res.winner]
                games.append((blue, red, s_blue))
                log.append({"blue": blue, "red": red, "winner": res.winner, "reason": res.reason})
    tables = []
    # Fixed opponents count as players with a fixed rating: encoded as b = -1 (no update).
    for k, pilot in enumerate(pilots):
        opponents = {name: make_opponent(name, config) for name in cfg.opponents}
        report = evaluate_pilot(
            pilot,
            opponents,
            cfg.eval_episodes,
            seed=EVAL_SEED_BASE,
            config=config,
            pilot_name=f"member_{k}",
        )
        tables.append(report.to_dict())
        for row in report.rows:
            for _ in range(row.wins):
                games.append((k, -1, 1.0))
            for _ in range(row.losses):
                games.append((k, -1, 0.0))
            for _ in range(row.draws):
                games.append((k, -1, 0.5))
    return games, log, tables


def run_population(
    base: Mapping[str, Any],
    cfg: PopulationConfig,
    out_dir: str | os.PathLike,
    *,
    resume: bool = False,
    progress: bool = True,
) -> PopulationReport:
    """Train, evaluate and rank the members; write population.json / .png and the best policy."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    env_id = base.get("env_id")
    if not isinstance(env_id, str):
        raise ValueError("a population config needs env_id (a registered Gymnasium id)")
    members: list[MemberResult] = []
    policies: list[Path] = []
    for k in range(cfg.members):
        doc, overrides, seed = member_doc(base, cfg, k)
        run_dir = out / f"member_{k}"
        from flightcombat.td3.trainer import POLICY_NAME

        if (run_dir / POLICY_NAME).is_file():  # finished: reuse it
            policy = member_policy(run_dir)
        else:
            member_resume = resume and (run_dir / "checkpoint.pt").is_file()
            policy = train_member(doc, run_dir, member_resume, progress)
        policies.append(policy)
        vs, vr = _last_validation(run_dir)
        members.append(MemberResult(k, str(run_dir), seed, overrides, None, None, vs, vr,
                                    policy=str(policy)))
    eval_kwargs = (
        cfg.eval_env_kwargs if cfg.eval_env_kwargs is not None else base.get("env_kwargs", {})
    )
    games_log: list[dict] = []
    if env_id == F16_ENV_ID:
        games, games_log, tables = _f16_games(policies, cfg, eval_kwargs)
        elo = elo_ratings(cfg.members, games)
        for m, e, t in zip(members, elo, tables, strict=True):
            m.elo, m.table = e, t
            rows = t["rows"]
            n = sum(r["episodes"] for r in rows)
            m.success_rate = sum(r["wins"] for r in rows) / n if n else None
        ranking = sorted(range(cfg.members), key=lambda k: -members[k].elo)
    else:
        for m, p in zip(members, policies, strict=True):
            m.mean_return, m.success_rate = evaluate_single_agent(
                p, env_id, eval_kwargs, cfg.eval_episodes
            )
        ranking = sorted(
            range(cfg.members),
            key=lambda k: (
                -(members[k].success_rate or 0.0),
                -(members[k].mean_return or -math.inf),
            ),
        )
    report = PopulationReport(env_id, members, ranking, games_log)
    tmp = out / "population.json.tmp"
    tmp.write_text(report.to_json())
    os.replace(tmp, out / "population.json")
    shutil.copyfile(policies[ranking[0]], out / "best_policy.pt.tmp")
    os.replace(out / "best_policy.pt.tmp", out / "best_policy.pt")
    plot_population(report, out / "population.png")
    return report


def plot_population(report: PopulationReport, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ms = report.members
    labels = [f"member {m.member}\nseed {m.seed}" for m in ms]
    fig, ax = plt.subplots(figsize=(1.6 * len(ms) + 2, 3.6))
    if ms and ms[0].elo is not None:
        values, ylabel = [m.elo for m in ms], "Elo"
    else:
        values = [m.success_rate if m.success_rate is not None else 0.0 for m in ms]
        ylabel = "held-out success rate"
    colours = ["tab:green" if m.member == report.ranking[0] else "tab:blue" for m in ms]
    ax.bar(range(len(ms)), values, color=colours)
    val = [m.validation_success_rate for m in ms]
    if all(v is not None for v in val) and ms[0].elo is None:
        ax.plot(range(len(ms)), val, "k_", markersize=30, mew=2, label="own last validation")
        ax.legend(loc="lower right")
    ax.set_xticks(range(len(ms)), labels)
    ax.set_ylabel(ylabel)
    ax.set_title(f"{report.env_id}: ranking {' > '.join(str(k) for k in report.ranking)}")
    fig.tight_layout()
    tmp = path.with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    os.replace(tmp, path)
    return path


def spearman(a: Sequence[float], b: Sequence[float]) -> float:
    """Spearman rank correlation (average ranks for ties)."""

    def ranks(x):
        x = np.asarray(x, dtype=float)
        order = np.argsort(x, kind="stable")
        r = np.empty(len(x))
        r[order] = np.arange(len(x), dtype=float)
        for v in np.unique(x):  # average ties
            idx = x == v
            r[idx] = r[idx].mean()
        return r

    ra, rb = ranks(a), ranks(b)
    if ra.std() == 0 or rb.std() == 0:
        return float("nan")
    return float(np.corrcoef(ra, rb)[0, 1])
