"""The rerun recording, read back from the .rrd with rerun.chunk.RrdReader (no viewer)."""

from __future__ import annotations

import os
from collections import defaultdict

import numpy as np
import pyarrow as pa
import pytest
from rerun.chunk import RrdReader

from flightcombat.replay import write_rrd
from flightcombat.replay.attitude import quat_enu_from_body
from flightcombat.replay.rerun_writer import SEAT_PLOTS, recording_id

SEATS = ("blue", "red")
PER_FRAME = [f"/world/aircraft/{s}" for s in SEATS] + [
    f"/world/{kind}/{s}" for kind in ("velocity", "drop_line") for s in SEATS] + [
    f"/plots/{name}/{s}" for name, *_ in SEAT_PLOTS if name != "reward" for s in SEATS] + [
    "/plots/range_m"]
PER_STEP = [f"/world/trail/{s}" for s in SEATS] + [f"/plots/reward/{s}" for s in SEATS]
STATIC = [f"/world/aircraft/{s}/{part}" for s in SEATS for part in ("mesh", "marker")] + [
    "/world"]


class Recording:
    """Temporal columns per entity (rows sorted by step; durations as int ns) and static
    chunks, from an .rrd."""

    def __init__(self, path):
        reader = RrdReader(path)
        (self.store,) = reader.recordings()
        self.blueprints = reader.blueprints()
        parts: dict[str, list[pa.RecordBatch]] = defaultdict(list)
        self.static: dict[str, pa.RecordBatch] = {}
        self.timelines: set[str] = set()
        for chunk in reader.stream():
            batch = chunk.to_record_batch()
            if chunk.is_static:
                self.static[chunk.entity_path] = batch
            else:
                self.timelines.update(chunk.timeline_names)
                parts[chunk.entity_path].append(batch)
        self.columns: dict[str, dict[str, list]] = {}
        for entity, batches in parts.items():
            table = pa.concat_tables([pa.Table.from_batches([b]) for b in batches],
                                     promote_options="default").sort_by("step")
            self.columns[entity] = {}
            for n in table.column_names:
                col = table.column(n)
                if pa.types.is_duration(col.type):
                    col = col.cast(pa.int64())  # nanoseconds
                if n != "rerun.controls.RowId":
                    self.columns[entity][n] = col.to_pylist()

    def rows(self, entity: str) -> int:
        return len(self.columns[entity]["step"])

    def values(self, entity: str, component: str) -> list:
        """Each row's batch of one component."""
        return self.columns[entity][component]


@pytest.fixture(scope="module")
def kill_rrd(gun_kill, rrd_dir):
    path = write_rrd(gun_kill.track, rrd_dir / "kill.rrd")
    return path, Recording(path)


def test_entity_paths(kill_rrd):
    _, rec = kill_rrd
    expected = set(PER_FRAME + PER_STEP + ["/world/aircraft/blue/gun_cone", "/events"])
    assert set(rec.columns) == expected
    assert set(STATIC) <= set(rec.static)
    assert "/world/aircraft/red/gun_cone" in rec.static  # red never fires: its style only
    assert rec.store.application_id == "flightcombat"


def test_one_row_per_frame_or_step_on_the_sim_timelines_only(kill_rrd, gun_kill):
    _, rec = kill_rrd
    steps = gun_kill.steps
    for entity in PER_FRAME:
        assert rec.rows(entity) == steps + 1, entity
        assert rec.values(entity, "step") == list(range(steps + 1))
        assert rec.values(entity, "sim_time") == [round(k * 0.1 * 1e9) for k in range(steps + 1)]
    for entity in PER_STEP:
        assert rec.rows(entity) == steps, entity
        assert rec.values(entity, "step") == list(range(1, steps + 1))
    # Deterministic: no wall-clock (log_time) or log_tick timeline anywhere.
    assert rec.timelines == {"sim_time", "step"}
    assert "/__properties" not in rec.static or "RecordingInfo:start_time" not in \
        rec.static["/__properties"].schema.names


def test_positions_attitudes_and_altitudes_equal_the_envs(kill_rrd, gun_kill):
    _, rec = kill_rrd
    env, track = gun_kill.env, gun_kill.track
    for i, seat in enumerate(SEATS):
        entity = f"/world/aircraft/{seat}"
        logged = np.array([row[0] for row in rec.values(entity, "Transform3D:translation")])
        np.testing.assert_array_equal(logged, np.array(env.position[i], dtype=np.float32))
        quat = np.array([row[0] for row in rec.values(entity, "Transform3D:quaternion")])
        roll, pitch, yaw = np.array(env.euler_rad[i]).T
        np.testing.assert_array_equal(quat, quat_enu_from_body(roll, pitch, yaw).astype(np.float32))
        alt = [row[0] for row in rec.values(f"/plots/altitude_m/{seat}", "Scalars:scalars")]
        assert alt == env.altitude_m[i]  # float64, exactly
        health = [row[0] for row in rec.values(f"/plots/health/{seat}", "Scalars:scalars")]
        assert health == env.health[i]
        rounds = [row[0] for row in rec.values(f"/plots/rounds/{seat}", "Scalars:scalars")]
        assert rounds == [float(r) for r in env.rounds[i]]
        arrows = rec.values(f"/world/velocity/{seat}", "Arrows3D:origins")
        np.testing.assert_array_equal(np.array([r[0] for r in arrows]), logged)
    reward = [row[0] for row in rec.values("/plots/reward/blue", "Scalars:scalars")]
    assert reward == track.blue.reward[1:].tolist()
    trail = rec.values("/world/trail/blue", "LineStrips3D:strips")
    pos32 = np.array(env.position[0], dtype=np.float32)
    np.testing.assert_array_equal(np.array(trail[5][0]), pos32[5:7])  # step 6: frame 5 -> 6


def test_gun_cone_only_while_firing(kill_rrd, gun_kill):
    _, rec = kill_rrd
    cone = rec.values("/world/aircraft/blue/gun_cone", "LineStrips3D:strips")
    shown = [len(row) > 0 for row in cone]
    assert shown == gun_kill.track.blue.firing.tolist()
    assert shown[0] is False and all(shown[1:])
    tips = np.array(cone[1][0])
    assert tips[0].tolist() == [0.0, 0.0, 0.0] and tips[1][0] == pytest.approx(1200.0)


def test_events_text_log(kill_rrd):
    _, rec = kill_rrd
    text = [row[0] for row in rec.values("/events", "TextLog:text")]
    level = [row[0] for row in rec.values("/events", "TextLog:level")]
    assert text[0].startswith("blue guns on red") and text[-1] == "blue wins (killed) after 3.8 s"
    assert "blue shoots down red" in text and any(t.startswith("blue hits red") for t in text)
    assert level[0] == "INFO" and level[-1] == "WARN"
    assert rec.values("/events", "step") == [1, 1, 38, 38, 38]


def test_mesh_and_blueprint(kill_rrd):
    _, rec = kill_rrd
    mesh = rec.static["/world/aircraft/blue/mesh"]
    verts = mesh.column("Mesh3D:vertex_positions").to_pylist()[0]
    assert len(verts) > 100
    colors = mesh.column("Mesh3D:vertex_colors").to_pylist()[0]
    red_colors = rec.static["/world/aircraft/red/mesh"].column("Mesh3D:vertex_colors")
    assert colors[0] != red_colors.to_pylist()[0][0]  # each side in its own colour
    assert len(rec.blueprints) == 1
    reader = RrdReader(kill_rrd[0])
    paths = {c.entity_path for c in reader.stream(store=reader.blueprints()[0])}
    # The trail's visible time range is an override on each trail entity in the 3D view.
    for seat in SEATS:
        assert any(p.endswith(f"/ViewContents/overrides/world/trail/{seat}/visualizers")
                   for p in paths), seat


def test_same_track_same_recording_and_atomic_overwrite(gun_kill, kill_rrd, rrd_dir):
    path, first = kill_rrd
    again = write_rrd(gun_kill.track, rrd_dir / "kill.rrd")  # overwrite in place
    second = Recording(again)
    assert second.store.recording_id == first.store.recording_id == recording_id(gun_kill.track)
    assert second.columns == first.columns
    assert not [n for n in os.listdir(rrd_dir) if n.endswith(".tmp")]  # no temporary left


def test_no_blueprint_option_and_other_engagements(over_g, rrd_dir):
    path = write_rrd(over_g.track, rrd_dir / "over_g.rrd", blueprint=False)
    rec = Recording(path)
    assert rec.blueprints == []
    assert rec.rows("/world/aircraft/blue") == over_g.steps + 1 == 16
    assert "/world/aircraft/blue/gun_cone" not in rec.columns
    assert [row[0] for row in rec.values("/events", "TextLog:level")] == ["ERROR", "WARN"]


def test_a_failed_write_leaves_the_old_file_and_no_temporary(gun_kill, tmp_path, monkeypatch):
    from flightcombat.replay import rerun_writer

    path = write_rrd(gun_kill.track, tmp_path / "keep.rrd")
    before = path.read_bytes()

    def broken(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(rerun_writer, "_send_plots", broken)
    with pytest.raises(RuntimeError, match="disk full"):
        write_rrd(gun_kill.track, path)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["keep.rrd"]
