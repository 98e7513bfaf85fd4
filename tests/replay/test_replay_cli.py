"""``flightcombat record`` and ``flightcombat replay``, run through the real CLI entry point."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from rerun.chunk import RrdReader

from flightcombat.cli import main
from flightcombat.commands import replay as replay_cmd
from flightcombat.replay import viewer


def test_record_writes_both_files(tmp_path, capsys):
    rrd, acmi = tmp_path / "run.rrd", tmp_path / "run.acmi"
    rc = main(["record", "--policy", "level_turn", "--opponent", "straight", "--out", str(rrd),
               "--acmi", str(acmi), "--seed", "1", "--start", "offensive", "--duration", "5"])
    assert rc == 0
    out = capsys.readouterr().out
    assert "blue level_turn vs red straight: draw (time_limit) after 5.0 s" in out
    assert f"flightcombat replay {rrd}" in out
    (store,) = RrdReader(rrd).recordings()
    rows = sum(c.num_rows for c in RrdReader(rrd).stream()
               if c.entity_path == "/world/aircraft/blue" and not c.is_static)
    assert rows == 51
    text = acmi.read_text()
    assert text.startswith("FileType=text/acmi/tacview\nFileVersion=2.2\n")
    assert text.count("\n#") == 51 and "Pilot=level_turn" in text and "Pilot=straight" in text
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.acmi", "run.rrd"]


def test_record_rejects_bad_input(tmp_path, capsys):
    assert main(["record", "--policy", "nobody", "--opponent", "straight",
                 "--out", str(tmp_path / "x.rrd")]) == 2
    assert "unknown opponent 'nobody'" in capsys.readouterr().err
    assert main(["record", "--policy", "straight", "--opponent", "straight",
                 "--out", str(tmp_path / "x.txt")]) == 2
    assert "must end in .rrd" in capsys.readouterr().err
    assert main(["record", "--policy", "straight", "--opponent", "straight",
                 "--out", str(tmp_path / "x.rrd"), "--model-scale", "0"]) == 2
    assert "--model-scale 0.0: must be in (0, 1000]" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_replay_without_a_display_says_how_to_view(tmp_path, capsys, monkeypatch, kill_rrd_path):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(sys, "platform", "linux")
    assert main(["replay", str(kill_rrd_path)]) == 0
    out = capsys.readouterr().out
    assert "No display here" in out and f"flightcombat replay {kill_rrd_path} --web" in out
    assert "127.0.0.1" in out


def test_replay_rejects_what_is_not_a_recording(tmp_path, capsys):
    assert main(["replay", str(tmp_path / "missing.rrd")]) == 2
    assert "no such recording" in capsys.readouterr().err
    bogus = tmp_path / "bogus.rrd"
    bogus.write_text("FileType=text/acmi/tacview\n")
    assert main(["replay", str(bogus)]) == 2
    assert "is not a rerun recording" in capsys.readouterr().err


def test_viewer_commands_bind_localhost_only(kill_rrd_path):
    native = viewer.open_viewer_command(kill_rrd_path)
    web = viewer.web_viewer_command(kill_rrd_path, web_port=19090, grpc_port=19876)
    for cmd in (native, web):
        assert cmd[cmd.index("--bind") + 1] == "127.0.0.1"
        assert Path(cmd[0]).is_file() and cmd[-1] == str(kill_rrd_path)
    assert "--web-viewer" in web and "0.0.0.0" not in " ".join(web)
    assert viewer.web_viewer_url(19090, 19876).startswith("http://127.0.0.1:19090/?url=")


def _listening(port: int) -> list[str]:
    """Local addresses (hex, as in /proc/net/tcp) listening on ``port``."""
    out = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            local, state = line.split()[1], line.split()[3]
            addr, p = local.split(":")
            if state == "0A" and int(p, 16) == port:
                out.append(addr)
    return out


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/net/tcp")
def test_web_viewer_listens_on_127_0_0_1_only(kill_rrd_path):
    web_port, grpc_port = viewer.free_port(), viewer.free_port()
    cmd = viewer.web_viewer_command(kill_rrd_path, web_port=web_port, grpc_port=grpc_port)
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            env={**os.environ, "BROWSER": "true"})  # no browser tab
    try:
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and not (_listening(web_port) and
                                                    _listening(grpc_port)):
            time.sleep(0.1)
        assert _listening(web_port) == ["0100007F"]  # 127.0.0.1, and nothing else
        assert _listening(grpc_port) == ["0100007F"]
        with socket.create_connection(("127.0.0.1", web_port), timeout=2):
            pass
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def test_how_to_view_names_the_tunnel():
    text = replay_cmd.how_to_view(Path("x.rrd"))
    assert "ssh -L 9090:127.0.0.1:9090 -L 9876:127.0.0.1:9876" in text


@pytest.mark.slow
@pytest.mark.skipif(not Path(viewer.LAVAPIPE_ICD).is_file(), reason="no lavapipe Vulkan driver")
def test_headless_screenshot(kill_rrd_path, tmp_path):
    png = tmp_path / "shot.png"
    assert main(["replay", str(kill_rrd_path), "--screenshot", str(png), "--time", "3",
                 "--size", "800x450"]) == 0
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000
