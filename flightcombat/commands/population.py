"""``flightcombat population``: train M agents, evaluate them, rank them, keep the best."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "population",
        help="train a population of TD3 agents (seeds / hyper-parameters) and rank them",
        description="Train --members TD3 agents from one config (a td3 training config with an"
        " optional [population] table: base_seed, seed_stride, variations,"
        " eval_episodes, eval_env_kwargs, opponents), evaluate each on the same"
        " held-out episodes (dogfights: a round robin and the fixed opponents, Elo),"
        " and write population.json, population.png and best_policy.pt.",
    )
    p.add_argument("--config", type=Path, required=True, help="TOML training config")
    p.add_argument("--members", type=int, help="population size (overrides [population])")
    p.add_argument("--out", type=Path, help="output dir (default runs/<config name>_population)")
    p.add_argument("--eval-episodes", type=int, help="held-out episodes per member")
    p.add_argument(
        "--resume", action="store_true", help="resume interrupted members, reuse done ones"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from flightcombat.commands.train import load_toml
    from flightcombat.population import PopulationConfig, run_population

    doc = load_toml(args.config)
    if doc.get("trainer", "td3") != "td3":
        raise ValueError(f"{args.config}: a population trains td3 members, not {doc['trainer']!r}")
    table = dict(doc.get("population", {}))
    if args.members is not None:
        table["members"] = args.members
    if args.eval_episodes is not None:
        table["eval_episodes"] = args.eval_episodes
    cfg = PopulationConfig.from_dict(table)
    out = args.out or Path("runs") / f"{args.config.stem}_population"
    if out.exists() and any(out.iterdir()) and not args.resume:
        raise ValueError(f"{out} is not empty: pass --resume to continue it, or another --out")
    report = run_population(doc, cfg, out, resume=args.resume, progress=not args.no_progress)
    print(f"population of {cfg.members} on {report.env_id} -> {out}")
    for rank, k in enumerate(report.ranking, 1):
        m = report.members[k]
        score = (
            f"Elo {m.elo:.0f}"
            if m.elo is not None
            else (
                f"success {m.success_rate:.0%}, return {m.mean_return:.1f}"
                if m.success_rate is not None
                else f"return {m.mean_return:.1f}"
            )
        )
        own = (
            f"; own last validation success {m.validation_success_rate:.0%}"
            if m.validation_success_rate is not None
            else ""
        )
        print(f"  {rank}. member {k} (seed {m.seed}): {score}{own}")
    return 0
