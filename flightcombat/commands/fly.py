"""``flightcombat fly``: one engagement between two named pilots, and its outcome."""

from __future__ import annotations

import argparse
import json


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "fly",
        help="fly one 1v1 engagement between two named pilots and print the outcome",
        description="Fly one F-16 engagement between two pilots (opponent names such as"
        " straight, level_turn, or policy:PATH) and print who won, when and why.",
    )
    p.add_argument("--blue", default="level_turn", help="blue pilot (default: level_turn)")
    p.add_argument("--red", default="straight", help="red pilot (default: straight)")
    p.add_argument("--seed", type=int, default=0, help="seed of the start geometry (default 0)")
    p.add_argument(
        "--start",
        choices=["offensive", "defensive", "neutral", "head_on"],
        help="start geometry from blue's seat (default: drawn from the seed)",
    )
    p.add_argument("--duration", type=float, default=180.0, help="time limit in s (default 180)")
    p.add_argument("--aircraft", default="f16", help="airframe profile for both (default f16)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import dataclasses

    from flightcombat.envs import make_opponent
    from flightcombat.jsbsim_env.engagement import DogfightConfig
    from flightcombat.jsbsim_env.runner import fly_engagement

    config = DogfightConfig(
        blue_aircraft=args.aircraft, red_aircraft=args.aircraft, max_duration_s=args.duration
    )
    result = fly_engagement(
        make_opponent(args.blue, config),
        make_opponent(args.red, config),
        config,
        seed=args.seed,
        start=args.start,
    )
    if args.json:
        print(json.dumps(dataclasses.asdict(result)))
    else:
        print(f"blue {args.blue} vs red {args.red}: {result.summary()}")
    return 0
