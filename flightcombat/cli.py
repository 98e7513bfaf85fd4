"""The ``flightcombat`` console script: one entry point, one subcommand per job.

Each subcommand lives in its own module under :mod:`flightcombat.commands` and exposes
``register(subparsers)`` (adds its parser and sets ``func``). Modules are imported when the
parser is built, but they keep their heavy imports (torch, jsbsim, rerun) inside ``run`` so
that ``flightcombat --help`` stays instant.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence

from flightcombat import __version__

#: Subcommand modules, in the order ``--help`` lists them. Add a module here to add a command.
COMMAND_MODULES: tuple[str, ...] = (
    "flightcombat.commands.demo",
    "flightcombat.commands.fly",
    "flightcombat.commands.train",
    "flightcombat.commands.plot",
    "flightcombat.commands.eval",
    "flightcombat.commands.demos",
    "flightcombat.commands.bc",
    "flightcombat.commands.record",
    "flightcombat.commands.replay",
    "flightcombat.commands.population",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="flightcombat",
        description="Air-combat maneuver generation with reinforcement learning (JSBSim F-16).",
    )
    parser.add_argument("--version", action="version", version=f"flightcombat {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module_name in COMMAND_MODULES:
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            if exc.name != module_name:
                raise
            continue  # a command whose module is not written yet is simply absent
        module.register(subparsers)
    return parser


#: libgomp (torch's OpenMP) threads spin between parallel regions by default; on a shared
#: 2-core machine they steal the cores the work needs (a 256x256 TD3 update: ~9 ms sleeping,
#: 180-340 ms spinning at load 6). Set before any command imports torch; the user's wins.
OMP_WAIT_POLICY = "PASSIVE"


def main(argv: Sequence[str] | None = None) -> int:
    if "torch" not in sys.modules:
        os.environ.setdefault("OMP_WAIT_POLICY", OMP_WAIT_POLICY)
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except (ValueError, FileNotFoundError, KeyError) as exc:
        # Bad input from the user: say what was wrong without a traceback.
        print(f"flightcombat {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
