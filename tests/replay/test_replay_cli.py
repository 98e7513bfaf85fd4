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


def test_same_engagement_recorded_twice_is_the_same_recording(tmp_path):
    """Two `flightcombat record` runs of one seed, checked by rerun's own `rrd compare`."""
    paths = []
    for name, seed in (("a", "4"), ("b", "4"), ("c", "5")):
        path = tmp_path / f"{name}.rrd"
        assert main(["record", "--policy", "level_turn", "--opponent", "straight", "--out",
                     str(path), "--seed", seed, "--start", "neutral", "--duration", "3"]) == 0
        paths.append(str(path))

    def compare(x, y):
        return subprocess.run([viewer.viewer_executable(), "rrd", "compare", x, y],
                              capture_output=True, text=True, timeout=60).returncode

    assert compare(paths[0], paths[1]) == 0
    assert compare(paths[0], paths[2]) != 0


def _children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


@pytest.mark.slow
@pytest.mark.skipif(not (Path("/usr/bin/Xvfb").is_file() and Path(viewer.LAVAPIPE_ICD).is_file()),
                    reason="needs Xvfb and the lavapipe Vulkan driver")
def test_native_viewer_on_a_display_binds_localhost_and_stops_with_the_command(kill_rrd_path):
    display = ":93"
    xvfb = subprocess.Popen(["/usr/bin/Xvfb", display, "-screen", "0", "1280x720x24"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    env = {**os.environ, "DISPLAY": display, "VK_ICD_FILENAMES": viewer.LAVAPIPE_ICD}
    cmd = [sys.executable, "-m", "flightcombat.cli", "replay", str(kill_rrd_path)]
    fc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline, port = time.monotonic() + 30, None
        while time.monotonic() < deadline and port is None:
            time.sleep(0.5)
            for child in _children(fc.pid):
                inodes = {os.readlink(f).split("[")[-1].rstrip("]")
                          for f in Path(f"/proc/{child}/fd").iterdir()
                          if os.readlink(f).startswith("socket:")}
                for line in Path("/proc/net/tcp").read_text().splitlines()[1:]:
                    cols = line.split()
                    if cols[3] == "0A" and cols[9] in inodes:
                        port = cols[1]
        assert port is not None, "the viewer opened no listening port"
        assert port.split(":")[0] == "0100007F"  # 127.0.0.1
        viewer_pids = _children(fc.pid)
        fc.terminate()
        assert fc.wait(timeout=15) == 0
        time.sleep(0.5)
        assert not [p for p in viewer_pids if Path(f"/proc/{p}").exists()]
    finally:
        if fc.poll() is None:
            fc.kill()
        xvfb.terminate()
        xvfb.wait(timeout=10)
