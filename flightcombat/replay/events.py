"""What happened in an engagement, as a short list of timed events, from its track.

Kinds (``Event.kind``):

| kind        | when                                                                  |
|-------------|-----------------------------------------------------------------------|
| `guns`      | a burst starts: the gun fires on a step after a step it did not       |
| `hit`       | the first step of a burst whose rounds do damage                      |
| `cease_fire`| a burst ends (the frame after its last firing step, or the last frame)|
| `kill`      | the target's health reaches 0                                         |
| `crash`     | an aircraft crashes (termination reason `crash`: ground contact, a    |
|             | structural load factor, a non-finite state)                           |
| `lost`      | an aircraft loses by its own flying: `altitude_floor`, `over_g`,      |
|             | `stall`, `out_of_arena` (``Event.reason`` says which)                 |
| `outcome`   | the last frame of a finished engagement: who won, why, when           |

The gun fires automatically whenever the target is in its envelope, so a burst lasts many
steps; an event per step would drown the log, hence one event per burst start, first hit and
end, with the rounds and damage of the burst.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flightcombat.replay.track import EngagementTrack, SeatTrack

#: Termination reasons that mean an aircraft was lost on its own (not shot down).
LOSS_REASONS: dict[str, str] = {
    "crash": "crashes",
    "altitude_floor": "goes below the hard deck",
    "over_g": "exceeds its load-factor limits",
    "stall": "departs controlled flight (stall)",
    "out_of_arena": "leaves the arena",
}
#: rerun TextLog levels per event kind.
LEVELS: dict[str, str] = {
    "guns": "INFO", "hit": "INFO", "cease_fire": "DEBUG", "kill": "WARN", "crash": "ERROR",
    "lost": "ERROR", "outcome": "WARN",
}


@dataclass(frozen=True)
class Event:
    frame: int
    time_s: float
    kind: str
    #: The seat the event is about (the shooter for guns/hit/cease_fire/kill), or None.
    seat: str | None
    text: str
    #: The other seat involved (the target), if any.
    target: str | None = None
    #: The termination reason behind a crash, a loss or an outcome.
    reason: str | None = None

    @property
    def level(self) -> str:
        return LEVELS[self.kind]


def _bursts(firing: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) frames of each run of True."""
    f = np.concatenate([[False], firing, [False]]).astype(np.int8)
    d = np.diff(f)
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1) - 1, strict=True))


def _gun_events(track: EngagementTrack, shooter: SeatTrack, target: SeatTrack) -> list[Event]:
    out = []
    t = track.time_s
    for first, last in _bursts(shooter.firing):
        first, last = int(first), int(last)
        out.append(Event(
            first, float(t[first]), "guns", shooter.seat,
            f"{shooter.seat} guns on {target.seat}: range {shooter.range_m[first]:.0f} m,"
            f" gun angle {np.degrees(shooter.gun_angle_rad[first]):.1f} deg",
            target=target.seat,
        ))
        damaging = np.flatnonzero(shooter.damage_dealt[first:last + 1] > 0.0)
        if damaging.size:
            k = first + int(damaging[0])
            out.append(Event(k, float(t[k]), "hit", shooter.seat,
                             f"{shooter.seat} hits {target.seat}: health"
                             f" {target.health[k]:.2f}", target=target.seat))
        end = min(last + 1, track.n_frames - 1)
        rounds = int(shooter.rounds_fired[first:last + 1].sum())
        before = target.health[first - 1] if first > 0 else target.health[0]
        out.append(Event(
            end, float(t[end]), "cease_fire", shooter.seat,
            f"{shooter.seat} ceases fire: {rounds} rounds in {t[last] - t[first - 1]:.1f} s,"
            f" {target.seat} health {before:.2f} -> {target.health[last]:.2f}",
            target=target.seat,
        ))
    dead = np.flatnonzero(target.health <= 0.0)
    if dead.size:
        k = int(dead[0])
        out.append(Event(k, float(t[k]), "kill", shooter.seat,
                         f"{shooter.seat} shoots down {target.seat}", target=target.seat))
    return out


def engagement_events(track: EngagementTrack) -> list[Event]:
    """The engagement's events, sorted by frame (see the module doc for the kinds)."""
    blue, red = track.seats
    events = _gun_events(track, blue, red) + _gun_events(track, red, blue)
    last = track.n_frames - 1
    t_end = float(track.time_s[last])
    for s in track.seats:
        if s.end_reason in LOSS_REASONS:
            kind = "crash" if s.end_reason == "crash" else "lost"
            events.append(Event(last, t_end, kind, s.seat,
                                f"{s.seat} {LOSS_REASONS[s.end_reason]} ({s.end_reason})",
                                reason=s.end_reason))
    if track.finished:
        who = "draw" if track.winner in (None, "draw") else f"{track.winner} wins"
        events.append(Event(last, t_end, "outcome", None,
                            f"{who} ({track.reason}) after {t_end:.1f} s", reason=track.reason))
    order = {"guns": 0, "hit": 1, "cease_fire": 2, "kill": 3, "crash": 4, "lost": 4, "outcome": 5}
    events.sort(key=lambda e: (e.frame, order[e.kind], e.seat or ""))
    return events
