"""``flightcombat record``: fly one engagement and record it for rerun (and Tacview).

    flightcombat record --policy level_turn --opponent straight --out run.rrd \\
        [--acmi run.acmi] [--seed 1] [--start offensive] [--duration 180]

``--policy`` flies blue, ``--opponent`` red; both are pilot names (straight, level_turn, ...)
or ``policy:PATH`` for a saved policy. Open the recording with ``flightcombat replay run.rrd``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

START_KINDS = ("offensive", "defensive", "neutral", "head_on")


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "record", help="fly one engagement and record it (rerun .rrd, Tacview .acmi)",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--policy", required=True, metavar="A",
                   help="blue pilot: a pilot name or policy:PATH")
    p.add_argument("--opponent", required=True, metavar="B",
                   help="red pilot: a pilot name or policy:PATH")
    p.add_argument("--out", required=True, type=Path, metavar="RUN.rrd",
                   help="rerun recording to write")
    p.add_argument("--acmi", type=Path, metavar="RUN.acmi",
                   help="also write a Tacview ACMI 2.2 file")
    p.add_argument("--seed", type=int, default=0, help="seed of the start geometry (default 0)")
    p.add_argument("--start", choices=START_KINDS,
                   help="start geometry from blue's seat (default: drawn from the seed)")
    p.add_argument("--duration", type=float, default=180.0,
                   help="time limit in s (default 180)")
    p.add_argument("--aircraft", default="f16", help="airframe profile for both (default f16)")
    p.add_argument("--model-scale", type=float, default=None, metavar="X",
                   help="draw the aircraft X times their true size (default 15, so that they"
                        " read at dogfight ranges)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import time

    from flightcombat.envs import make_opponent
    from flightcombat.jsbsim_env.engagement import DogfightConfig
    from flightcombat.jsbsim_env.runner import fly_engagement
    from flightcombat.replay import EngagementRecorder, write_acmi, write_rrd

    if args.out.suffix != ".rrd":
        raise ValueError(f"--out {args.out}: a rerun recording must end in .rrd")
    if args.model_scale is not None and not 0.0 < args.model_scale <= 1000.0:
        raise ValueError(f"--model-scale {args.model_scale}: must be in (0, 1000]")
    config = DogfightConfig(blue_aircraft=args.aircraft, red_aircraft=args.aircraft,
                            max_duration_s=args.duration)
    blue, red = make_opponent(args.policy, config), make_opponent(args.opponent, config)
    recorder = EngagementRecorder((args.policy, args.opponent), seed=args.seed,
                                  info={"command": "record", "aircraft": args.aircraft})
    t0 = time.perf_counter()
    result = fly_engagement(blue, red, config, seed=args.seed, start=args.start,
                            on_step=recorder)
    t1 = time.perf_counter()
    track = recorder.track()
    write_rrd(track, args.out, **({} if args.model_scale is None
                                  else {"model_scale": args.model_scale}))
    if args.acmi:
        write_acmi(track, args.acmi)
    t2 = time.perf_counter()
    print(f"blue {args.policy} vs red {args.opponent}: {result.summary()}")
    print(f"  flew {result.duration_s:.0f} s in {t1 - t0:.1f} s; wrote {args.out}"
          + (f" and {args.acmi}" if args.acmi else "") + f" in {t2 - t1:.2f} s")
    print(f"  view it: flightcombat replay {args.out}")
    return 0
