"""``flightcombat replay RUN.rrd``: open a recording in the rerun viewer.

Where there is a display, it starts the native viewer shipped with rerun-sdk; where there is
none, it says how to view the recording. ``--web`` serves the web viewer instead, bound to
127.0.0.1 only (reach it from another machine through an SSH tunnel).
``--screenshot PNG`` renders the recording headless (needs a Vulkan driver; without a GPU,
Mesa's lavapipe: ``apt-get install mesa-vulkan-drivers``).
"""

from __future__ import annotations

import argparse
import signal
import subprocess
import sys
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    from flightcombat.replay.viewer import DEFAULT_GRPC_PORT, DEFAULT_WEB_PORT

    p = subparsers.add_parser(
        "replay", help="open a recording (.rrd) in the rerun viewer",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("rrd", type=Path, metavar="RUN.rrd")
    p.add_argument("--web", action="store_true",
                   help="serve the web viewer on 127.0.0.1 instead of opening a window")
    p.add_argument("--web-port", type=int, default=DEFAULT_WEB_PORT,
                   help=f"web viewer HTTP port (default {DEFAULT_WEB_PORT})")
    p.add_argument("--grpc-port", type=int, default=DEFAULT_GRPC_PORT,
                   help=f"web viewer data port (default {DEFAULT_GRPC_PORT})")
    p.add_argument("--screenshot", type=Path, metavar="PNG",
                   help="render the recording headless into PNG and exit")
    p.add_argument("--time", type=float, metavar="S",
                   help="with --screenshot: the moment to show (default: the end)")
    p.add_argument("--size", default="1600x900",
                   help="with --screenshot: viewer size in points (default 1600x900)")
    p.set_defaults(func=run)


def _check_recording(path: Path) -> None:
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such recording")
    from rerun.chunk import RrdReader

    try:
        ok = bool(RrdReader(path).recordings())
    except Exception as exc:  # the reader raises various errors for a file that is no .rrd
        raise ValueError(f"{path} is not a rerun recording ({exc})") from exc
    if not ok:
        raise ValueError(f"{path} holds no recording")


def how_to_view(rrd: Path) -> str:
    from flightcombat.replay.viewer import DEFAULT_GRPC_PORT, DEFAULT_WEB_PORT

    return "\n".join([
        f"No display here (DISPLAY / WAYLAND_DISPLAY are not set), so no viewer window for {rrd}.",
        "To view it:",
        f"  - on a machine with a display: pip install 'rerun-sdk>=0.41,<0.42'; rerun {rrd.name}",
        f"  - or serve it from here:       flightcombat replay {rrd} --web",
        f"    and tunnel both ports: ssh -L {DEFAULT_WEB_PORT}:127.0.0.1:{DEFAULT_WEB_PORT}"
        f" -L {DEFAULT_GRPC_PORT}:127.0.0.1:{DEFAULT_GRPC_PORT} <this host>",
        f"  - or render a picture:         flightcombat replay {rrd} --screenshot replay.png",
    ])


def run(args: argparse.Namespace) -> int:
    from flightcombat.replay import viewer

    rrd: Path = args.rrd
    _check_recording(rrd)
    if args.screenshot:
        png = viewer.screenshot(rrd, args.screenshot, time_s=args.time, size=args.size)
        print(png)
        return 0
    if args.web:
        cmd = viewer.web_viewer_command(rrd, web_port=args.web_port, grpc_port=args.grpc_port)
        print(f"serving {rrd} at {viewer.web_viewer_url(args.web_port, args.grpc_port)}"
              " (127.0.0.1 only; Ctrl-C stops it)", flush=True)
        return _run_viewer(cmd)
    if not viewer.has_display():
        print(how_to_view(rrd))
        return 0
    return _run_viewer(viewer.open_viewer_command(rrd))


def _run_viewer(cmd: list[str]) -> int:
    """Run the viewer until it exits; Ctrl-C or SIGTERM stops it too (no orphan left)."""
    proc = subprocess.Popen(cmd)

    def on_sigterm(signum, frame):
        raise KeyboardInterrupt

    try:
        previous = signal.signal(signal.SIGTERM, on_sigterm)
    except ValueError:  # not the main thread: leave signals alone
        previous = None
    try:
        return proc.wait()
    except KeyboardInterrupt:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        print("viewer stopped", file=sys.stderr)
        return 0
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
