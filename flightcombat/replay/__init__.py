"""Engagement replays: rerun recordings (``.rrd``) and Tacview ACMI 2.2 exports (``.acmi``).

Record while flying (any loop over an ``Engagement``; the recorder is an ``on_step``)::

    from flightcombat.replay import EngagementRecorder, write_acmi, write_rrd

    recorder = EngagementRecorder(pilots=("level_turn", "straight"), seed=1)
    result = fly_engagement(blue, red, config, seed=1, on_step=recorder)
    track = recorder.track()
    write_rrd(track, "run.rrd")
    write_acmi(track, "run.acmi")

or in one call: ``record_episode(blue, red, config, seed=1, rrd="run.rrd", acmi="run.acmi")``.
With the Gymnasium env, call ``recorder(env.unwrapped.engagement)`` after ``reset`` and after
every ``step``.

Nothing is imported until it is used (``import flightcombat.replay.viewer`` stays cheap for the
CLI), and only the rerun writer and the viewer import rerun.
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from flightcombat.jsbsim_env.engagement import DogfightConfig, Engagement
    from flightcombat.jsbsim_env.opponents import Opponent
    from flightcombat.jsbsim_env.runner import EngagementResult
    from flightcombat.replay.acmi import write_acmi
    from flightcombat.replay.events import Event, engagement_events
    from flightcombat.replay.track import EngagementRecorder, EngagementTrack, SeatTrack

__all__ = [
    "EngagementRecorder", "EngagementTrack", "Event", "SeatTrack", "engagement_events",
    "record_episode", "write_acmi", "write_rrd",
]

_LAZY = {
    "EngagementRecorder": "flightcombat.replay.track",
    "EngagementTrack": "flightcombat.replay.track",
    "SeatTrack": "flightcombat.replay.track",
    "Event": "flightcombat.replay.events",
    "engagement_events": "flightcombat.replay.events",
    "write_acmi": "flightcombat.replay.acmi",
}


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)


def write_rrd(track: EngagementTrack, path: str | os.PathLike, **kwargs) -> Path:
    """Write a rerun recording; see :func:`flightcombat.replay.rerun_writer.write_rrd`."""
    from flightcombat.replay.rerun_writer import write_rrd as _write_rrd

    return _write_rrd(track, path, **kwargs)


def record_episode(blue: Opponent, red: Opponent, config: DogfightConfig | None = None, *,
                   seed: int | None = None, start: str | None = None,
                   rrd: str | os.PathLike | None = None, acmi: str | os.PathLike | None = None,
                   pilots: tuple[str, str] | None = None, engagement: Engagement | None = None,
                   on_step: Callable[[Engagement], None] | None = None,
                   ) -> tuple[EngagementResult, EngagementTrack]:
    """Fly one engagement with :func:`fly_engagement`, recording it; write the files asked for.

    ``pilots`` labels the two sides (default: the pilots' class names); ``on_step`` is
    called after the recorder at every step, as ``fly_engagement`` calls it. Returns the
    engagement's result and its track.
    """
    from flightcombat.jsbsim_env.runner import fly_engagement
    from flightcombat.replay.acmi import write_acmi
    from flightcombat.replay.track import EngagementRecorder

    if pilots is None:
        pilots = (type(blue).__name__, type(red).__name__)
    recorder = EngagementRecorder(pilots, seed=seed)
    def record(eng: Engagement) -> None:
        recorder(eng)
        if on_step is not None:
            on_step(eng)

    result = fly_engagement(blue, red, config, seed=seed, start=start, engagement=engagement,
                            on_step=record)
    track = recorder.track()
    if rrd is not None:
        write_rrd(track, rrd)
    if acmi is not None:
        write_acmi(track, acmi)
    return result, track
