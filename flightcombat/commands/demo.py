"""``flightcombat demo``: the README's main job, one command that shows the stack at work.

The shipped TD3 agent (``models/td3_f16_tactics_pull.pt``: TD3 choosing the ace's
tactics, the best TD3-made pilot of the project, flown without the envelope protection it
trained behind, on the ``ace_pull`` base, which fights low and dives away from a threat
once the opponent is seen over-stressing, jerking its roll or holding a pull past 7.5 g,
and runs from a threat beyond gun range while the opponent may be no expert, lower and
closer once it is known for none, and then takes it for a threat only inside 2 km; the
weights of
``models/td3_f16_tactics_unprotected.pt``; blue)
fights the shipped behavioural clone of the autopilot (``models/bc_opponent.pt``, red) in
a JSBSim F-16 1v1. The command prints a timeline of the fight and its outcome and writes a
replay of it: a rerun recording (``demo.rrd``, open it with ``flightcombat replay`` or
``rerun``) and a Tacview file (``demo.acmi``). ``--blue`` / ``--red`` take any opponent
name (``autopilot``, ``ap_level_turn``, ...) or ``policy:PATH``.

Then the expert of the pipeline, the PID autopilot (``autopilot``), flies against a
maneuvering opponent (``ap_level_turn``: a sustained 4 g turn), replayed as ``expert.rrd`` /
``expert.acmi`` (``--no-expert`` skips it).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

#: The repository's models/ (the defaults name shipped files, wherever the command runs).
MODELS_DIR = Path(__file__).resolve().parents[2] / "models"
#: The engagement the demo flies: blue pilot, red pilot, start geometry, seed.
DEMO_BLUE = f"policy:{MODELS_DIR / 'td3_f16_tactics_pull.pt'}"
DEMO_RED = f"policy:{MODELS_DIR / 'bc_opponent.pt'}"
DEMO_START = "offensive"
DEMO_SEED = 1
DEMO_OUT = Path("runs") / "demo"
#: The second engagement: the autopilot expert against a maneuvering opponent.
EXPERT_BLUE = "autopilot"
EXPERT_RED = "ap_level_turn"
EXPERT_START = "neutral"
EXPERT_SEED = 1
#: Seconds between two timeline lines.
TIMELINE_EVERY_S = 10.0


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("demo", help="the main job: fly a demo engagement, print and"
                              " replay it")
    p.add_argument("--blue", default=DEMO_BLUE, help="blue pilot (default: the shipped TD3"
                   " agent, policy:models/td3_f16_tactics_pull.pt)")
    p.add_argument("--red", default=DEMO_RED, help="red pilot (default: the shipped clone,"
                   " policy:models/bc_opponent.pt)")
    p.add_argument("--seed", type=int, default=DEMO_SEED, help=f"start seed (default {DEMO_SEED})")
    p.add_argument("--start", default=DEMO_START, help=f"start geometry (default {DEMO_START})")
    p.add_argument("--duration", type=float, default=None,
                   help="time limit in s (default: the env's, 180)")
    p.add_argument("--out", type=Path, default=DEMO_OUT,
                   help=f"where demo.rrd and demo.acmi go (default {DEMO_OUT})")
    p.add_argument("--no-replay", action="store_true", help="write no replay files")
    p.add_argument("--no-expert", action="store_true", help="skip the second engagement (the"
                   f" autopilot expert vs {EXPERT_RED}, a 4 g turn)")
    p.add_argument("--quiet", action="store_true", help="print the outcome only")
    p.set_defaults(func=run)


def _label(name: str) -> str:
    return f"policy:{Path(name.split(':', 1)[1]).name}" if name.startswith("policy:") else name


def run(args: argparse.Namespace) -> int:
    import math

    from flightcombat.jsbsim_env.engagement import DogfightConfig

    config = DogfightConfig() if args.duration is None else DogfightConfig(
        max_duration_s=args.duration)
    every = round(TIMELINE_EVERY_S * config.decision_rate_hz)

    def timeline(eng) -> None:
        if args.quiet or eng.step_count % every:
            return
        v = eng.views[0]
        print(f"  t={v.time_s:5.1f} s  range {v.geometry.range_m:6.0f} m  blue gun angle"
              f" {math.degrees(v.geometry.gun_angle_rad):5.1f} deg  aspect"
              f" {math.degrees(v.geometry.aa_rad):5.1f} deg  blue {v.own.load_factor_g:4.1f} g"
              f"  health blue {v.own_health:.2f} red {v.target_health:.2f}")

    _fly(args, config, args.blue, args.red, args.start, args.seed, "demo", timeline)
    if not args.no_expert:
        print()
        _fly(args, config, EXPERT_BLUE, EXPERT_RED, EXPERT_START, EXPERT_SEED, "expert", None)
    return 0


def _described(name: str, pilot: Any) -> str:
    """``name``, with what flies beside a policy: a residual's base pilot, the protection."""
    notes = []
    residual = getattr(pilot, "residual", None)
    if residual is not None:
        base = residual.settings.base
        notes.append(f"choosing the {base} pilot's tactics" if residual.kind == "tactics"
                     else f"correcting the {base} pilot's sticks")
    if getattr(pilot, "envelope", None) is not None:
        notes.append("behind envelope protection")
    return f"{name} ({', '.join(notes)})" if notes else name


def _fly(args: argparse.Namespace, config, blue_name: str, red_name: str, start: str,
         seed: int, stem: str, on_step) -> None:
    """One engagement: print its outcome and write ``<stem>.rrd`` / ``<stem>.acmi``."""
    import time

    from flightcombat.envs import make_opponent
    from flightcombat.replay import record_episode

    blue, red = make_opponent(blue_name, config), make_opponent(red_name, config)
    names = (_label(blue_name), _label(red_name))
    shown = [_described(n, p) for n, p in zip(names, (blue, red), strict=True)]
    print(f"JSBSim F-16 1v1: blue {shown[0]} vs red {shown[1]}, {start} start, seed {seed}")
    rrd = acmi = None
    if not args.no_replay:
        args.out.mkdir(parents=True, exist_ok=True)
        rrd, acmi = args.out / f"{stem}.rrd", args.out / f"{stem}.acmi"
    t0 = time.perf_counter()
    result, _ = record_episode(blue, red, config, seed=seed, start=start, rrd=rrd, acmi=acmi,
                               pilots=names, on_step=on_step)
    wall_s = time.perf_counter() - t0
    print(f"  {result.summary()}")
    print(f"  simulated {result.duration_s:.0f} s in {wall_s:.1f} s of wall time, replay"
          f" files included ({result.duration_s / wall_s:.0f}x real time)")
    if rrd is not None:
        print(f"  replay: {rrd} (flightcombat replay {rrd}), Tacview: {acmi}")
