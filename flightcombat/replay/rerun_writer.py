"""Write an :class:`~flightcombat.replay.track.EngagementTrack` as a rerun (0.41) recording.

The whole episode is sent with ``send_columns``: one call per entity, a few tens of
milliseconds for a 300 s engagement, where one ``log`` call per frame would cost
~100-200 us each. The recording has no wall-clock data: ``log_time``/``log_tick`` are off,
the recording properties (which carry a start time) are not sent, and the recording id is
derived from the track's identity, so the same engagement gives the same recording.

Timelines: ``sim_time`` (a duration, seconds since the start) and ``step`` (decision steps).

Entities (``SEAT`` is ``blue`` or ``red``; the world is the arena's East-North-Up frame, m):

| entity                            | what                                                   |
|-----------------------------------|--------------------------------------------------------|
| `/world`                          | view coordinates: right-handed, Z up (x east, y north) |
| `/world/aircraft/SEAT`            | `Transform3D` per frame: position, attitude quaternion |
| `/world/aircraft/SEAT/mesh`       | static `Mesh3D` in body axes, in the side's colour     |
| `/world/aircraft/SEAT/marker`     | static labelled point (visible at any zoom)            |
| `/world/aircraft/SEAT/gun_cone`   | `LineStrips3D`: the gun envelope on frames it fires,   |
|                                   | empty on the others (no rows if it never fires)        |
| `/world/trail/SEAT`               | `LineStrips3D`: one segment per step (the blueprint    |
|                                   | shows the last ``trail_s`` seconds)                    |
| `/world/velocity/SEAT`            | `Arrows3D`: velocity times ``velocity_arrow_s``        |
| `/world/drop_line/SEAT`           | `LineStrips3D`: vertical line to sea level             |
| `/plots/QUANTITY/SEAT`            | `Scalars`: altitude_m, airspeed_mps, load_factor_g,    |
|                                   | aa_deg, ata_deg, reward, health, rounds                |
| `/plots/range_m`                  | `Scalars`: the range between the two                   |
| `/events`                         | `TextLog`: shots, hits, kills, crashes, the outcome    |

Every per-frame entity has one row per frame (``steps + 1``, frame 0 is the start); trails
and rewards have one row per step.
"""

from __future__ import annotations

import os
import uuid
from pathlib import Path

import numpy as np

from flightcombat.replay.attitude import quat_enu_from_body
from flightcombat.replay.events import engagement_events
from flightcombat.replay.mesh import aircraft_mesh, gun_cone_strips
from flightcombat.replay.track import EngagementTrack

APPLICATION_ID = "flightcombat"
SIM_TIMELINE = "sim_time"
STEP_TIMELINE = "step"
#: Namespace of the recording ids derived from track identities.
_RECORDING_NAMESPACE = uuid.UUID("7f1c2d5e-3b4a-4c8e-9a61-0d2f6b8e4c11")

#: Side colours (RGBA).
SEAT_COLORS: dict[str, tuple[int, int, int, int]] = {
    "blue": (50, 120, 255, 255),
    "red": (235, 55, 45, 255),
}
#: The mesh is drawn this many times its true size (15 m) so that it reads at dogfight
#: ranges (km) in a view that frames both aircraft.
DEFAULT_MODEL_SCALE = 15.0
#: The velocity arrow shows where the aircraft would be this many seconds later.
DEFAULT_VELOCITY_ARROW_S = 2.0
#: Seconds of trail the default blueprint shows behind each aircraft.
DEFAULT_TRAIL_S = 30.0
#: Opening camera: this far from the fight's midpoint (at least the minimum), this high.
CAMERA_RANGE_FACTOR = 2.0
CAMERA_MIN_DISTANCE_M = 1000.0
CAMERA_ELEVATION_DEG = 20.0
#: ... and this far round from dead astern (a three-quarter view reads better than end-on).
CAMERA_AZIMUTH_DEG = -35.0
#: Line widths in UI points (negative radii are UI points in rerun).
TRAIL_RADIUS_UI = 1.5
ARROW_RADIUS_UI = 1.5
CONE_RADIUS_UI = 0.75
DROP_LINE_RADIUS_UI = 0.5
MARKER_RADIUS_UI = 3.0

#: Per-seat plots: (entity name, title, SeatTrack field, scale to the plotted unit). Titles
#: are short so that they fit a 3x3 grid; AA/ATA are the opponent seen from the seat, altitude
#: is above mean sea level, TAS the true airspeed.
SEAT_PLOTS: tuple[tuple[str, str, str, float], ...] = (
    ("altitude_m", "Altitude (m)", "altitude_m", 1.0),
    ("airspeed_mps", "TAS (m/s)", "airspeed_mps", 1.0),
    ("load_factor_g", "Load (g)", "load_factor_g", 1.0),
    ("aa_deg", "AA (deg)", "aa_rad", float(np.degrees(1.0))),
    ("ata_deg", "ATA (deg)", "ata_rad", float(np.degrees(1.0))),
    ("reward", "Reward", "reward", 1.0),
    ("health", "Health", "health", 1.0),
    ("rounds", "Rounds", "rounds", 1.0),
)
RANGE_PLOT = ("range_m", "Range (m)")


def recording_id(track: EngagementTrack) -> str:
    """The deterministic recording id of a track: a UUID derived from its identity (so the
    same engagement, recorded again, is the same recording to the viewer)."""
    return str(uuid.uuid5(_RECORDING_NAMESPACE, track.identity()))


def chase_camera(track: EngagementTrack, seat: str = "blue") -> tuple[np.ndarray, np.ndarray]:
    """(eye position, look target) of the opening view: behind, to one side of and above
    ``seat``, looking at the midpoint of the two aircraft, far enough to frame both (world
    ENU, m)."""
    own = getattr(track, seat)
    other = track.red if seat == "blue" else track.blue
    p_own, p_other = own.position_enu_m[0], other.position_enu_m[0]
    mid = 0.5 * (p_own + p_other)
    dist = max(CAMERA_MIN_DISTANCE_M, CAMERA_RANGE_FACTOR * float(np.linalg.norm(p_other - p_own)))
    yaw = float(own.yaw_rad[0]) + np.radians(CAMERA_AZIMUTH_DEG)
    back = -np.array([np.sin(yaw), np.cos(yaw), 0.0])
    el = np.radians(CAMERA_ELEVATION_DEG)
    eye = mid + dist * (np.cos(el) * back + np.array([0.0, 0.0, np.sin(el)]))
    return eye, mid


def default_blueprint(track: EngagementTrack | None = None, trail_s: float = DEFAULT_TRAIL_S):
    """The layout: 3D view and events on the left, a 3x3 grid of plots on the right.

    With a ``track``, the 3D view opens on a chase camera that follows blue (see
    :func:`chase_camera`).
    """
    import rerun as rr
    import rerun.blueprint as rrb

    eye = None
    if track is not None:
        position, target = chase_camera(track)
        eye = rrb.EyeControls3D(position=position.tolist(), look_target=target.tolist(),
                                eye_up=[0.0, 0.0, 1.0], tracking_entity="/world/aircraft/blue")

    trail_range = rrb.VisibleTimeRanges(
        timeline=SIM_TIMELINE,
        start=rrb.TimeRangeBoundary.cursor_relative(seconds=-float(trail_s)),
        end=rrb.TimeRangeBoundary.cursor_relative(),
    )
    scene = rrb.Spatial3DView(
        name="Engagement (ENU, m)",
        origin="/world",
        overrides={f"/world/trail/{s}": trail_range for s in SEAT_COLORS},
        line_grid=rrb.LineGrid3D(visible=True, spacing=1000.0, plane=rr.components.Plane3D.XY,
                                 color=[140, 140, 140, 90]),
        eye_controls=eye,
    )
    linked = rrb.TimeAxis(link=rrb.components.LinkAxis.LinkToGlobal)
    plots = [rrb.TimeSeriesView(name=title, origin=f"/plots/{name}", axis_x=linked,
                                plot_legend=rrb.Corner2D.LeftTop)
             for name, title, _, _ in SEAT_PLOTS]
    plots.insert(3, rrb.TimeSeriesView(name=RANGE_PLOT[1], origin=f"/plots/{RANGE_PLOT[0]}",
                                       axis_x=linked, plot_legend=rrb.Corner2D.LeftTop))
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(scene, rrb.TextLogView(name="Events", origin="/events"),
                         row_shares=[3, 1]),
            rrb.Grid(*plots, grid_columns=3),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(timeline=SIM_TIMELINE, state="collapsed"),
        collapse_panels=True,
    )


def _send_world(rec, rr, track: EngagementTrack, model_scale: float, velocity_arrow_s: float,
                indexes: list, step_indexes: list) -> None:
    ui = rr.components.Radius.ui_points
    rec.log("/world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    for s in track.seats:
        color = SEAT_COLORS[s.seat]
        pos = s.position_enu_m
        base = f"/world/aircraft/{s.seat}"
        quat = quat_enu_from_body(s.roll_rad, s.pitch_rad, s.yaw_rad)
        rec.send_columns(base, indexes=indexes,
                         columns=rr.Transform3D.columns(translation=pos, quaternion=quat))
        mesh = aircraft_mesh(color, model_scale)
        rec.log(f"{base}/mesh", rr.Mesh3D(
            vertex_positions=mesh.vertices, triangle_indices=mesh.triangles,
            vertex_normals=mesh.normals, vertex_colors=mesh.colors,
            face_rendering=rr.components.MeshFaceRendering.DoubleSided), static=True)
        rec.log(f"{base}/marker", rr.Points3D(
            [[0.0, 0.0, 0.0]], colors=[color], radii=ui(MARKER_RADIUS_UI),
            labels=[f"{s.seat}: {s.pilot}"]), static=True)

        # The gun cone: the envelope's wireframe on frames where the gun fired, none otherwise.
        cone = gun_cone_strips(s.gun_cone_half_angle_deg, s.gun_min_range_m, s.gun_max_range_m)
        firing = s.firing
        rec.log(f"{base}/gun_cone", rr.LineStrips3D.from_fields(
            colors=[(255, 230, 80, 200)], radii=ui(CONE_RADIUS_UI)), static=True)
        if firing.any():
            rec.send_columns(
                f"{base}/gun_cone", indexes=indexes,
                columns=rr.LineStrips3D.columns(strips=cone * int(firing.sum())).partition(
                    np.where(firing, len(cone), 0)),
            )

        if track.steps > 0:
            segments = np.stack([pos[:-1], pos[1:]], axis=1)
            rec.log(f"/world/trail/{s.seat}", rr.LineStrips3D.from_fields(
                colors=[color], radii=ui(TRAIL_RADIUS_UI)), static=True)
            rec.send_columns(f"/world/trail/{s.seat}", indexes=step_indexes,
                             columns=rr.LineStrips3D.columns(strips=segments))
        rec.log(f"/world/velocity/{s.seat}", rr.Arrows3D.from_fields(
            colors=[color], radii=ui(ARROW_RADIUS_UI)), static=True)
        rec.send_columns(f"/world/velocity/{s.seat}", indexes=indexes,
                         columns=rr.Arrows3D.columns(origins=pos,
                                                     vectors=s.velocity_enu_mps * velocity_arrow_s))
        ground = pos.copy()
        ground[:, 2] = 0.0
        rec.log(f"/world/drop_line/{s.seat}", rr.LineStrips3D.from_fields(
            colors=[(*color[:3], 110)], radii=ui(DROP_LINE_RADIUS_UI)), static=True)
        rec.send_columns(f"/world/drop_line/{s.seat}", indexes=indexes,
                         columns=rr.LineStrips3D.columns(strips=np.stack([pos, ground], axis=1)))


def _send_plots(rec, rr, track: EngagementTrack, indexes: list, step_indexes: list) -> None:
    for name, _title, attr, scale in SEAT_PLOTS:
        for s in track.seats:
            path = f"/plots/{name}/{s.seat}"
            rec.log(path, rr.SeriesLines(colors=[SEAT_COLORS[s.seat]], names=[s.seat],
                                         widths=[1.5]), static=True)
            values = getattr(s, attr).astype(np.float64) * scale
            if attr == "reward":  # no reward at frame 0: one row per step
                rec.send_columns(path, indexes=step_indexes,
                                 columns=rr.Scalars.columns(scalars=values[1:]))
            else:
                rec.send_columns(path, indexes=indexes, columns=rr.Scalars.columns(scalars=values))
    path = f"/plots/{RANGE_PLOT[0]}"
    rec.log(path, rr.SeriesLines(colors=[(220, 220, 220)], names=["range"], widths=[1.5]),
            static=True)
    rec.send_columns(path, indexes=indexes, columns=rr.Scalars.columns(scalars=track.blue.range_m))


def _send_events(rec, rr, track: EngagementTrack) -> None:
    events = engagement_events(track)
    if not events:
        return
    white = (230, 230, 230, 255)
    rec.send_columns(
        "/events",
        indexes=[rr.TimeColumn(SIM_TIMELINE, duration=[e.time_s for e in events]),
                 rr.TimeColumn(STEP_TIMELINE, sequence=[e.frame for e in events])],
        columns=rr.TextLog.columns(
            text=[e.text for e in events], level=[e.level for e in events],
            color=[SEAT_COLORS[e.seat] if e.seat else white for e in events]),
    )


def write_rrd(track: EngagementTrack, path: str | os.PathLike, *,
              model_scale: float = DEFAULT_MODEL_SCALE,
              velocity_arrow_s: float = DEFAULT_VELOCITY_ARROW_S,
              trail_s: float = DEFAULT_TRAIL_S, blueprint: bool = True) -> Path:
    """Write ``track`` to a ``.rrd`` file (atomically: a temporary file, then a rename).

    ``blueprint=False`` leaves the default layout out (the viewer then picks its own).
    """
    import rerun as rr

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id(track),
                             send_properties=False)
    try:
        rec.set_log_time_enabled(False)
        rec.set_log_tick_enabled(False)
        rec.save(tmp, default_blueprint=default_blueprint(track, trail_s) if blueprint else None)
        rec.send_recording_name(track.title())
        frames = np.arange(track.n_frames, dtype=np.int64)
        indexes = [rr.TimeColumn(SIM_TIMELINE, duration=track.time_s),
                   rr.TimeColumn(STEP_TIMELINE, sequence=frames)]
        step_indexes = [rr.TimeColumn(SIM_TIMELINE, duration=track.time_s[1:]),
                        rr.TimeColumn(STEP_TIMELINE, sequence=frames[1:])]
        _send_world(rec, rr, track, model_scale, velocity_arrow_s, indexes, step_indexes)
        _send_plots(rec, rr, track, indexes, step_indexes)
        _send_events(rec, rr, track)
        rec.flush()
        rec.disconnect()  # closes the file and writes its footer
        os.replace(tmp, path)
    finally:
        rec.disconnect()  # a no-op after the first; on an error, lets go of the file
        if tmp.exists():
            tmp.unlink()
    return path
