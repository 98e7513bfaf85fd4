"""``flightcombat demo``: the README's main job flies the shipped agents and writes a replay."""

from __future__ import annotations

from rerun.chunk import RrdReader

from flightcombat.cli import main
from flightcombat.commands import demo


def test_the_shipped_agent_flies_the_shipped_clone_and_the_replay_reads_back(tmp_path, capsys):
    assert demo.DEMO_BLUE.endswith("td3_f16_tactics_pull.pt")
    assert demo.DEMO_RED.endswith("bc_opponent.pt")
    rc = main(["demo", "--duration", "8", "--out", str(tmp_path), "--quiet"])
    assert rc == 0
    out = capsys.readouterr().out
    # The shipped agent chooses the ace's tactics; the ace flies its own protections.
    assert ("blue policy:td3_f16_tactics_pull.pt (choosing the ace_pull pilot's tactics) vs"
            " red policy:bc_opponent.pt" in out)
    assert "after 8.0 s" in out or "wins" in out
    rrd, acmi = tmp_path / "demo.rrd", tmp_path / "demo.acmi"
    assert f"flightcombat replay {rrd}" in out
    (_store,) = RrdReader(rrd).recordings()
    rows = sum(c.num_rows for c in RrdReader(rrd).stream()
               if c.entity_path == "/world/aircraft/blue" and not c.is_static)
    frames = acmi.read_text().count("\n#")
    assert rows == frames and 2 <= frames <= 81  # one per decision step, reset included
    # Then the expert against the maneuvering opponent, with its own replay.
    assert "blue autopilot vs red ap_level_turn" in out
    assert (tmp_path / "expert.rrd").stat().st_size > 0
    assert (tmp_path / "expert.acmi").read_text().startswith("FileType=text/acmi")


def test_the_demo_expert_kills_the_turning_opponent(capsys):
    assert main(["demo", "--no-replay", "--quiet"]) == 0
    expert_part = capsys.readouterr().out.split("blue autopilot vs red ap_level_turn")[1]
    assert "blue wins (killed)" in expert_part


def test_demo_rejects_an_unknown_pilot(tmp_path, capsys):
    assert main(["demo", "--blue", "autopilot", "--red", "nobody", "--out", str(tmp_path)]) == 2
    assert "unknown opponent 'nobody'" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())
