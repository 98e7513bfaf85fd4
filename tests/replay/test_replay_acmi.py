"""The Tacview ACMI 2.2 export, parsed back line by line."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from flightcombat.replay import write_acmi
from flightcombat.replay.acmi import DEFAULT_REFERENCE_TIME, OBJECT_IDS, escape


def split_props(rest: str) -> list[str]:
    """Split on commas that are not escaped with a backslash."""
    return [p.replace("\\,", ",") for p in re.split(r"(?<!\\),", rest)]


class Acmi:
    """A minimal ACMI 2.x text reader: header, global properties, frames, objects, events."""

    def __init__(self, text: str):
        lines = text.split("\n")
        assert lines[-1] == ""  # ends with a newline
        self.header = lines[:2]
        self.globals: dict[str, str] = {}
        self.frames: list[float] = []
        self.objects: dict[str, dict[str, str]] = {}
        self.samples: dict[str, list[tuple[float, list[float]]]] = {}
        self.events: list[tuple[float, str, list[str]]] = []
        self.removed: list[tuple[float, str]] = []
        for line in lines[2:-1]:
            if line.startswith("#"):
                self.frames.append(float(line[1:]))
                continue
            if line.startswith("-"):
                self.removed.append((self.frames[-1], line[1:]))
                continue
            oid, _, rest = line.partition(",")
            assert re.fullmatch(r"[0-9a-fA-F]+", oid), line
            for prop in split_props(rest):
                key, _, value = prop.partition("=")
                if oid == "0" and key == "Event":
                    kind, *args = value.split("|")
                    self.events.append((self.frames[-1], kind, args))
                elif oid == "0":
                    self.globals[key] = value
                else:
                    assert not any(r == oid for _, r in self.removed), f"{oid} after removal"
                    obj = self.objects.setdefault(oid, {})
                    if key == "T":
                        self.samples.setdefault(oid, []).append(
                            (self.frames[-1], [float(v) for v in value.split("|")]))
                    else:
                        obj[key] = value


@pytest.fixture(scope="module")
def kill_acmi(gun_kill, tmp_path_factory):
    path = write_acmi(gun_kill.track, tmp_path_factory.mktemp("acmi") / "kill.acmi")
    return path, Acmi(path.read_text(encoding="utf-8"))


def test_header_and_reference(kill_acmi):
    _, a = kill_acmi
    assert a.header == ["FileType=text/acmi/tacview", "FileVersion=2.2"]
    assert a.globals["ReferenceTime"] == DEFAULT_REFERENCE_TIME == "2024-06-01T12:00:00Z"
    assert float(a.globals["ReferenceLongitude"]) == -116.0
    assert float(a.globals["ReferenceLatitude"]) == 37.0
    assert a.globals["Title"] == "blue straight vs red straight, seed 0, given start"
    assert a.globals["Comments"] == "blue wins (killed) after 3.8 s"
    assert "RecordingTime" not in a.globals  # no wall clock: deterministic files


def test_objects(kill_acmi):
    _, a = kill_acmi
    assert set(a.objects) == {OBJECT_IDS["blue"], OBJECT_IDS["red"]}
    blue, red = a.objects[OBJECT_IDS["blue"]], a.objects[OBJECT_IDS["red"]]
    assert blue["Type"] == red["Type"] == "Air+FixedWing"
    assert blue["Name"] == red["Name"] == "F-16C"
    assert (blue["Color"], blue["Coalition"]) == ("Blue", "Blue")
    assert (red["Color"], red["Coalition"]) == ("Red", "Red")
    assert blue["Pilot"] == "straight"
    assert {"TAS", "Mach", "AOA", "AGL"} <= set(blue)


def test_frames_and_coordinates(kill_acmi, gun_kill):
    _, a = kill_acmi
    track, env = gun_kill.track, gun_kill.env
    assert len(a.frames) == track.n_frames == gun_kill.steps + 1
    np.testing.assert_allclose(a.frames, track.time_s, atol=1e-9)
    assert a.frames == sorted(a.frames)
    ref_lon, ref_lat = float(a.globals["ReferenceLongitude"]), float(a.globals["ReferenceLatitude"])
    for i, seat in enumerate(("blue", "red")):
        samples = a.samples[OBJECT_IDS[seat]]
        assert [t for t, _ in samples] == a.frames  # every frame
        t_values = np.array([v for _, v in samples])
        assert t_values.shape == (track.n_frames, 6)
        lat_lon = np.degrees(np.array(env.lat_lon_rad[i]))
        np.testing.assert_allclose(t_values[:, 0] + ref_lon, lat_lon[:, 1], atol=6e-8)
        np.testing.assert_allclose(t_values[:, 1] + ref_lat, lat_lon[:, 0], atol=6e-8)
        np.testing.assert_allclose(t_values[:, 2], env.altitude_m[i], atol=0.006)
        euler = np.degrees(np.array(env.euler_rad[i]))
        np.testing.assert_allclose(t_values[:, 3:5], euler[:, :2], atol=0.006)
        yaw_err = (t_values[:, 5] - euler[:, 2] + 180.0) % 360.0 - 180.0
        assert np.abs(yaw_err).max() < 0.006
        assert ((0.0 <= t_values[:, 5]) & (t_values[:, 5] < 360.0)).all()
    # Heading north: red (500 m ahead) is north of blue, on the same meridian (to ~1 m).
    blue0, red0 = a.samples["1001"][0][1], a.samples["2001"][0][1]
    north_m = (red0[1] - blue0[1]) * math.pi / 180.0 * 6.36e6
    assert north_m == pytest.approx(500.0, abs=5.0)
    assert abs(red0[0] - blue0[0]) < 1e-6


def test_destroyed_event_then_removal(kill_acmi):
    _, a = kill_acmi
    destroyed = [(t, args) for t, kind, args in a.events if kind == "Destroyed"]
    assert destroyed == [(3.8, [OBJECT_IDS["red"], ""])]
    assert a.removed == [(3.8, OBJECT_IDS["red"])]
    kinds = [kind for _, kind, _ in a.events]
    assert kinds.count("Bookmark") == 1 and "Message" in kinds


def test_left_area_and_losses(out_of_arena, over_g, tmp_path):
    a = Acmi(write_acmi(out_of_arena.track, tmp_path / "out.acmi").read_text())
    assert ("LeftArea", [OBJECT_IDS["red"], ""]) in [(k, args) for _, k, args in a.events]
    assert not a.removed
    assert len(a.frames) == out_of_arena.steps + 1
    b = Acmi(write_acmi(over_g.track, tmp_path / "over_g.acmi").read_text())
    assert not [k for _, k, _ in b.events if k == "Destroyed"]  # over-g is a loss, not a crash
    assert any(k == "Message" and "over_g" in args[-1] for _, k, args in b.events)


def test_deterministic_and_atomic(gun_kill, kill_acmi, tmp_path):
    path, _ = kill_acmi
    again = write_acmi(gun_kill.track, tmp_path / "again.acmi")
    assert again.read_bytes() == path.read_bytes()
    write_acmi(gun_kill.track, again)  # overwrite
    assert [p.name for p in tmp_path.iterdir()] == ["again.acmi"]


def test_escaping():
    assert escape("a, b\\c") == "a\\, b\\\\c"
    assert split_props("Title=" + escape("x, y") + ",Name=z") == ["Title=x, y", "Name=z"]


def test_a_failed_write_leaves_the_old_file_and_no_temporary(gun_kill, tmp_path, monkeypatch):
    from flightcombat.replay import acmi

    path = write_acmi(gun_kill.track, tmp_path / "keep.acmi")
    before = path.read_bytes()

    def broken(*args, **kwargs):
        yield "FileType=text/acmi/tacview"
        raise OSError("disk full")

    monkeypatch.setattr(acmi, "acmi_lines", broken)
    with pytest.raises(OSError, match="disk full"):
        write_acmi(gun_kill.track, path)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["keep.acmi"]
