"""The rerun viewer that ships with rerun-sdk: find it, open a recording, serve it, render it.

Every server the viewer starts is bound to 127.0.0.1 (its default is 0.0.0.0, every
interface): the native viewer's gRPC port, the web viewer's HTTP and gRPC ports, and the
headless viewer used for screenshots.

Headless screenshots need a Vulkan driver; without a GPU, Mesa's lavapipe works
(Debian: ``apt-get install mesa-vulkan-drivers``). :func:`screenshot` points the viewer at
lavapipe when no other ICD is configured and the lavapipe ICD file exists.
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

#: Address every viewer server binds to.
LOCALHOST = "127.0.0.1"
DEFAULT_GRPC_PORT = 9876
DEFAULT_WEB_PORT = 9090
#: Where Debian/Ubuntu's mesa-vulkan-drivers puts the lavapipe (CPU) Vulkan ICD.
LAVAPIPE_ICD = "/usr/share/vulkan/icd.d/lvp_icd.x86_64.json"
#: Seconds to wait for a headless viewer's gRPC port.
VIEWER_START_TIMEOUT_S = 30.0
#: Seconds the headless viewer is given to draw a frame after the time cursor moves.
SETTLE_S = 2.0


class ViewerNotFoundError(FileNotFoundError):
    pass


def viewer_executable() -> str:
    """Path of the ``rerun`` viewer binary (``$RERUN_CLI_PATH``, rerun-sdk's, or on PATH)."""
    override = os.environ.get("RERUN_CLI_PATH")
    if override:
        return override
    spec = importlib.util.find_spec("rerun_cli")
    if spec is not None and spec.origin:
        here = Path(spec.origin).parent
        candidates = [here / "Rerun.app" / "Contents" / "MacOS" / "Rerun", here / "rerun",
                      here / "rerun.exe"]
        for c in candidates:
            if c.is_file():
                return str(c)
    found = shutil.which("rerun")
    if found:
        return found
    raise ViewerNotFoundError(
        "the rerun viewer binary was not found: install rerun-sdk (pip install"
        " 'rerun-sdk>=0.41,<0.42') or set RERUN_CLI_PATH"
    )


def has_display() -> bool:
    """Whether a native window can be opened here (X11/Wayland on Linux; assumed elsewhere)."""
    if sys.platform.startswith("linux"):
        return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return True


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((LOCALHOST, 0))
        return int(s.getsockname()[1])


def open_viewer_command(rrd: Path, *, grpc_port: int | None = None) -> list[str]:
    """The native viewer on ``rrd``, its gRPC server on 127.0.0.1 (a free port by default)."""
    port = str(grpc_port) if grpc_port else "auto"
    return [viewer_executable(), "--bind", LOCALHOST, "--port", port, str(rrd)]


def web_viewer_command(rrd: Path, *, web_port: int = DEFAULT_WEB_PORT,
                       grpc_port: int = DEFAULT_GRPC_PORT) -> list[str]:
    """The web viewer serving ``rrd``, HTTP and gRPC both on 127.0.0.1."""
    return [viewer_executable(), "--web-viewer", "--bind", LOCALHOST, "--port", str(grpc_port),
            "--web-viewer-port", str(web_port), str(rrd)]


def web_viewer_url(web_port: int = DEFAULT_WEB_PORT, grpc_port: int = DEFAULT_GRPC_PORT) -> str:
    return (f"http://{LOCALHOST}:{web_port}/?url=rerun%2Bhttp%3A%2F%2F{LOCALHOST}%3A{grpc_port}"
            "%2Fproxy")


def _wait_for_port(port: int, proc: subprocess.Popen, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(
                f"the headless viewer exited with code {proc.returncode}: it needs a Vulkan"
                " driver (without a GPU: apt-get install mesa-vulkan-drivers, for lavapipe)")
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
            s.settimeout(0.2)
            if s.connect_ex((LOCALHOST, port)) == 0:
                return
        time.sleep(0.2)
    raise TimeoutError(f"the headless viewer did not open port {port} in {timeout_s:.0f} s")


def screenshot(rrd: str | os.PathLike, png: str | os.PathLike, *, time_s: float | None = None,
               size: str = "1600x900", log: str | os.PathLike | None = None) -> Path:
    """Render ``rrd`` in a headless viewer at ``time_s`` (default: the end) into ``png``.

    The viewer runs with its gRPC server on a free 127.0.0.1 port and is shut down after.
    ``log`` keeps the viewer's output (default: discarded).
    """
    from rerun.experimental import ViewerClient

    from flightcombat.replay.rerun_writer import SIM_TIMELINE

    rrd, png = Path(rrd).resolve(), Path(png).resolve()
    if not rrd.is_file():
        raise FileNotFoundError(f"{rrd}: no such recording")
    png.parent.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ)
    if "VK_ICD_FILENAMES" not in env and "VK_DRIVER_FILES" not in env \
            and Path(LAVAPIPE_ICD).is_file():
        env["VK_ICD_FILENAMES"] = LAVAPIPE_ICD
    port = free_port()
    cmd = [viewer_executable(), "--headless", "--bind", LOCALHOST, "--port", str(port),
           "--window-size", size, "--hide-welcome-screen"]
    out = open(log, "w") if log else subprocess.DEVNULL  # noqa: SIM115
    proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, env=env)
    tmp = png.with_name(f".{png.stem}.{os.getpid()}.tmp.png")
    try:
        _wait_for_port(port, proc, VIEWER_START_TIMEOUT_S)
        client = ViewerClient.connect(f"rerun+http://{LOCALHOST}:{port}/proxy")
        client.open(str(rrd))
        if time_s is None:
            client.set_time(SIM_TIMELINE, play_state="following")
        else:
            client.set_time(SIM_TIMELINE, duration=float(time_s), play_state="paused")
        time.sleep(SETTLE_S)
        client.save_screenshot(str(tmp))
        os.replace(tmp, png)
    finally:
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
        if log:
            out.close()
        if tmp.exists():
            tmp.unlink()
    return png
