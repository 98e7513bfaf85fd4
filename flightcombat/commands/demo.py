"""``flightcombat demo``: the README's main job, one command that shows the stack at work.

The autopilot's pursuit expert (blue) hunts a maneuvering opponent (red, a sustained 4 g
level turn flown by the PID autopilot) from a neutral start in a JSBSim F-16 1v1, and the
command prints a timeline of the fight and its outcome. It grows with the project (the
trained agent, a replay file).
"""

from __future__ import annotations

import argparse

#: The engagement the demo flies: blue pilot, red pilot, start geometry, seed.
DEMO_BLUE = "autopilot"
DEMO_RED = "ap_level_turn"
DEMO_START = "neutral"
DEMO_SEED = 1
#: Seconds between two timeline lines.
TIMELINE_EVERY_S = 5.0


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("demo", help="the main job: fly a demo engagement and print it")
    p.add_argument("--seed", type=int, default=DEMO_SEED, help=f"start seed (default {DEMO_SEED})")
    p.add_argument("--red", default=DEMO_RED, help=f"the opponent (default {DEMO_RED})")
    p.add_argument("--start", default=DEMO_START, help=f"start geometry (default {DEMO_START})")
    p.add_argument("--quiet", action="store_true", help="print the outcome only")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import math
    import time

    from flightcombat.envs import make_opponent
    from flightcombat.jsbsim_env.engagement import DogfightConfig
    from flightcombat.jsbsim_env.runner import fly_engagement

    config = DogfightConfig()
    blue = make_opponent(DEMO_BLUE, config)
    red = make_opponent(args.red, config)
    every = round(TIMELINE_EVERY_S * config.decision_rate_hz)
    print(f"JSBSim F-16 1v1: blue {DEMO_BLUE} (the PID pursuit expert) vs red {args.red},"
          f" {args.start} start, seed {args.seed}")

    def timeline(eng) -> None:
        if args.quiet or eng.step_count % every:
            return
        v = eng.views[0]
        mode = getattr(blue, "mode", "")
        print(f"  t={v.time_s:5.1f} s  range {v.geometry.range_m:6.0f} m  angle off"
              f" {math.degrees(v.geometry.gun_angle_rad):5.1f} deg  aspect"
              f" {math.degrees(v.geometry.aa_rad):5.1f} deg  blue {mode:7s}"
              f" {v.own.load_factor_g:4.1f} g  red health {v.target_health:.2f}")

    t0 = time.perf_counter()
    result = fly_engagement(blue, red, config, seed=args.seed, start=args.start,
                            on_step=timeline)
    wall_s = time.perf_counter() - t0
    print(f"  {result.summary()}")
    print(f"  simulated {result.duration_s:.0f} s in {wall_s:.1f} s of wall time"
          f" ({result.duration_s / wall_s:.0f}x real time)")
    return 0
