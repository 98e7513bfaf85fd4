"""``flightcombat demo``: the README's main job, one command that shows the stack at work.

At this stage it flies one F-16 engagement between two scripted pilots and prints the outcome;
it grows with the project (the autopilot expert, the trained agent, a replay file).
"""

from __future__ import annotations

import argparse

#: The engagement the demo flies: blue pilot, red pilot, start geometry, seed.
DEMO_BLUE = "level_turn"
DEMO_RED = "straight"
DEMO_START = "offensive"
DEMO_SEED = 1


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("demo", help="the main job: fly a demo engagement and print it")
    p.add_argument("--seed", type=int, default=DEMO_SEED, help=f"start seed (default {DEMO_SEED})")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import time

    from flightcombat.envs import make_opponent
    from flightcombat.jsbsim_env.engagement import DogfightConfig
    from flightcombat.jsbsim_env.runner import fly_engagement

    config = DogfightConfig()
    t0 = time.perf_counter()
    result = fly_engagement(
        make_opponent(DEMO_BLUE, config),
        make_opponent(DEMO_RED, config),
        config,
        seed=args.seed,
        start=DEMO_START,
    )
    wall_s = time.perf_counter() - t0
    print(f"JSBSim F-16 1v1: blue {DEMO_BLUE} vs red {DEMO_RED}")
    print(f"  {result.summary()}")
    print(
        f"  simulated {result.duration_s:.0f} s in {wall_s:.1f} s of wall time"
        f" ({result.duration_s / wall_s:.0f}x real time)"
    )
    return 0
