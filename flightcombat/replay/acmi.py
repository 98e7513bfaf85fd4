"""Tacview ACMI 2.2 text export of an :class:`~flightcombat.replay.track.EngagementTrack`.

The file Tacview (and OpenACMI and others) opens::

    FileType=text/acmi/tacview
    FileVersion=2.2
    0,ReferenceTime=2024-06-01T12:00:00Z
    0,ReferenceLongitude=-116
    0,ReferenceLatitude=37
    0,DataSource=...
    0,Title=blue level_turn vs red straight, seed 1, offensive start
    #0
    1001,T=0.0131|-0.0402|5012.3|0.1|2.9|45.0,Type=Air+FixedWing,Name=F-16C,Pilot=...
    2001,T=...
    #0.1
    1001,T=...,TAS=251.2,Mach=0.78,AOA=2.9,AGL=5012.3
    ...
    0,Event=Destroyed|2001|
    -2001

- ``T=lon|lat|alt|roll|pitch|yaw``: longitude and latitude in degrees *relative to*
  ``ReferenceLongitude``/``ReferenceLatitude`` (Tacview adds them back), altitude in metres
  MSL, roll (positive right wing down), pitch (positive nose up) and yaw (true heading,
  clockwise from north) in degrees: the simulator's own WGS84 position and Euler angles.
- ``#t``: seconds since ``ReferenceTime``. The reference time is fixed
  (:data:`DEFAULT_REFERENCE_TIME`, noon so that Tacview lights the scene) so that the same
  engagement always gives the same file; there is no ``RecordingTime``.
- Events: ``Destroyed`` (shot down or crashed; the object is then removed with ``-id``),
  ``LeftArea`` (out of the arena), ``Message`` (bursts, hits, other losses) and a
  ``Bookmark`` for the outcome.
- Text values escape commas as ``\\,`` (the ACMI rule).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

from flightcombat import __version__
from flightcombat.replay.events import engagement_events
from flightcombat.replay.track import EngagementTrack

FILE_TYPE = "text/acmi/tacview"
FILE_VERSION = "2.2"
#: Fixed mission time of every export (deterministic files); override with ``reference_time``.
DEFAULT_REFERENCE_TIME = "2024-06-01T12:00:00Z"
#: ACMI object ids (hexadecimal) of the two aircraft.
OBJECT_IDS: dict[str, str] = {"blue": "1001", "red": "2001"}
#: Tacview colours and coalitions of the two seats.
SEAT_STYLE: dict[str, tuple[str, str]] = {"blue": ("Blue", "Blue"), "red": ("Red", "Red")}
#: Decimal places written: 1e-7 deg is ~1 cm, 0.01 m, 0.01 deg.
LATLON_DECIMALS = 7
ALT_DECIMALS = 2
ANGLE_DECIMALS = 2


def escape(text: str) -> str:
    """An ACMI text value: backslash and comma escaped, newlines as escaped line breaks."""
    return text.replace("\\", "\\\\").replace(",", "\\,").replace("\n", "\\\n")


def _num(x: float, decimals: int) -> str:
    s = f"{x:.{decimals}f}"
    if "." in s:
        s = s.rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def _frame_time(t: float) -> str:
    return _num(t, 3)


def acmi_lines(track: EngagementTrack, *, reference_time: str = DEFAULT_REFERENCE_TIME):
    """The file's lines (without newlines), in order."""
    ref_lon = round(math.degrees(track.origin_lon_rad), LATLON_DECIMALS)
    ref_lat = round(math.degrees(track.origin_lat_rad), LATLON_DECIMALS)
    yield f"FileType={FILE_TYPE}"
    yield f"FileVersion={FILE_VERSION}"
    yield f"0,ReferenceTime={reference_time}"
    yield f"0,ReferenceLongitude={_num(ref_lon, LATLON_DECIMALS)}"
    yield f"0,ReferenceLatitude={_num(ref_lat, LATLON_DECIMALS)}"
    yield "0,DataSource=" + escape("flightcombat (JSBSim)")
    yield "0,DataRecorder=" + escape(f"flightcombat {__version__}")
    yield "0,Title=" + escape(track.title())
    events = engagement_events(track)
    for e in events:
        if e.kind == "outcome":
            yield "0,Comments=" + escape(e.text)
    events_by_frame: dict[int, list] = {}
    for e in events:
        events_by_frame.setdefault(e.frame, []).append(e)

    seats = track.seats
    cols = []
    for s in seats:
        cols.append((
            [math.degrees(v) - ref_lon for v in s.lon_rad.tolist()],
            [math.degrees(v) - ref_lat for v in s.lat_rad.tolist()],
            s.altitude_m.tolist(),
            [math.degrees(v) for v in s.roll_rad.tolist()],
            [math.degrees(v) for v in s.pitch_rad.tolist()],
            [math.degrees(v) % 360.0 for v in s.yaw_rad.tolist()],
            s.airspeed_mps.tolist(), s.mach.tolist(),
            [math.degrees(v) for v in s.alpha_rad.tolist()], s.altitude_agl_m.tolist(),
        ))
    removed: set[str] = set()
    for k, t in enumerate(track.time_s.tolist()):
        yield f"#{_frame_time(t)}"
        for s, (lon, lat, alt, roll, pitch, yaw, tas, mach, aoa, agl) in zip(seats, cols,
                                                                             strict=True):
            oid = OBJECT_IDS[s.seat]
            if oid in removed:
                continue
            line = (f"{oid},T={_num(lon[k], LATLON_DECIMALS)}|{_num(lat[k], LATLON_DECIMALS)}"
                    f"|{_num(alt[k], ALT_DECIMALS)}|{_num(roll[k], ANGLE_DECIMALS)}"
                    f"|{_num(pitch[k], ANGLE_DECIMALS)}|{_num(yaw[k], ANGLE_DECIMALS)}")
            if k == 0:
                color, coalition = SEAT_STYLE[s.seat]
                line += (f",Type=Air+FixedWing,Name={escape(s.aircraft)}"
                         f",Pilot={escape(s.pilot)},Color={color},Coalition={coalition}")
            line += (f",TAS={_num(tas[k], 1)},Mach={_num(mach[k], 3)}"
                     f",AOA={_num(aoa[k], ANGLE_DECIMALS)},AGL={_num(agl[k], 1)}")
            yield line
        for e in events_by_frame.get(k, ()):
            yield from _event_lines(e, removed)


def _event_lines(e, removed: set[str]):
    if e.kind == "outcome":
        yield "0,Event=Bookmark|" + escape(e.text)
        return
    if e.kind in ("kill", "crash"):
        victim = OBJECT_IDS[e.target if e.kind == "kill" else e.seat]
        yield "0,Event=Message|" + OBJECT_IDS[e.seat] + "|" + escape(e.text)
        if victim not in removed:
            yield f"0,Event=Destroyed|{victim}|"
            yield f"-{victim}"
            removed.add(victim)
        return
    if e.kind == "lost" and e.reason == "out_of_arena":
        yield f"0,Event=LeftArea|{OBJECT_IDS[e.seat]}|"
    yield f"0,Event=Message|{OBJECT_IDS[e.seat]}|" + escape(e.text)


def write_acmi(track: EngagementTrack, path: str | os.PathLike, *,
               reference_time: str = DEFAULT_REFERENCE_TIME) -> Path:
    """Write ``track`` as an ACMI 2.2 text file (atomically: a temporary file, then a rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "w", encoding="utf-8", newline="\n") as f:
            f.write("\n".join(acmi_lines(track, reference_time=reference_time)))
            f.write("\n")
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path
