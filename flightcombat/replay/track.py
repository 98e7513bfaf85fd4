"""The frame buffer: every decision step of one engagement, as numpy arrays, for any writer.

:class:`EngagementRecorder` is the ``on_step`` callback of
:func:`~flightcombat.jsbsim_env.runner.fly_engagement` (or of any loop that drives an
:class:`~flightcombat.jsbsim_env.engagement.Engagement`: call it once after ``reset`` and once
after every ``step``). Each call copies a few dozen floats per aircraft into Python lists
(~10 us); :meth:`EngagementRecorder.track` turns them into an :class:`EngagementTrack`, the
input of the rerun writer (:mod:`flightcombat.replay.rerun_writer`), the ACMI writer
(:mod:`flightcombat.replay.acmi`) and the event list (:mod:`flightcombat.replay.events`).
Nothing here imports rerun.

Frame ``k`` is the engagement after ``k`` decision steps (frame 0 is the start), so a track of
an engagement of ``n`` steps has ``n + 1`` frames, at ``t = k * decision_dt_s``.

Rewards: :meth:`Engagement.reward` is not idempotent (shaping terms such as
:class:`~flightcombat.jsbsim_env.rewards.PostureShaping` keep the previous potential), so the
recorder never calls it. It keeps its own copy of each seat's reward terms, built from the
engagement's config, reset on frame 0 and called once per step on the same views and
outcomes: the recorded rewards equal what the env paid (the tests check this against
``fly_engagement``'s returns).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from flightcombat.jsbsim_env.engagement import SEATS, Engagement
from flightcombat.jsbsim_env.rewards import build_reward_terms

#: AircraftState fields copied at every frame, in this order.
STATE_FIELDS: tuple[str, ...] = (
    "east_m", "north_m", "up_m", "v_east_mps", "v_north_mps", "v_up_mps",
    "roll_rad", "pitch_rad", "yaw_rad", "altitude_m", "altitude_agl_m", "airspeed_mps",
    "calibrated_airspeed_mps", "mach", "alpha_rad", "load_factor_g", "lat_rad", "lon_rad",
)
#: Fields that come from the engagement around the aircraft (own seat's view, gun, reward).
ENGAGEMENT_FIELDS: tuple[str, ...] = (
    "range_m", "aa_rad", "ata_rad", "gun_angle_rad", "health", "rounds", "rounds_fired",
    "damage_dealt", "reward",
)
FRAME_FIELDS: tuple[str, ...] = STATE_FIELDS + ENGAGEMENT_FIELDS


@dataclass(frozen=True, eq=False)
class SeatTrack:
    """One aircraft over the engagement: one array entry per frame (see the module doc).

    Positions and velocities are in the arena's ENU frame; attitude is 3-2-1 Euler from the
    local NED frame (yaw = true heading). ``range_m``/``aa_rad``/``ata_rad``/``gun_angle_rad``
    are the opponent seen from this seat. ``rounds_fired`` and ``damage_dealt`` are what this
    seat's gun did during the step that ended at the frame; ``reward`` is this seat's reward
    for that step (NaN at frame 0, where no step was taken).
    """

    seat: str
    pilot: str
    aircraft: str
    gun_rounds: int
    gun_cone_half_angle_deg: float
    gun_min_range_m: float
    gun_max_range_m: float
    east_m: np.ndarray
    north_m: np.ndarray
    up_m: np.ndarray
    v_east_mps: np.ndarray
    v_north_mps: np.ndarray
    v_up_mps: np.ndarray
    roll_rad: np.ndarray
    pitch_rad: np.ndarray
    yaw_rad: np.ndarray
    altitude_m: np.ndarray
    altitude_agl_m: np.ndarray
    airspeed_mps: np.ndarray
    calibrated_airspeed_mps: np.ndarray
    mach: np.ndarray
    alpha_rad: np.ndarray
    load_factor_g: np.ndarray
    lat_rad: np.ndarray
    lon_rad: np.ndarray
    range_m: np.ndarray
    aa_rad: np.ndarray
    ata_rad: np.ndarray
    gun_angle_rad: np.ndarray
    health: np.ndarray
    rounds: np.ndarray
    rounds_fired: np.ndarray
    damage_dealt: np.ndarray
    reward: np.ndarray
    #: Why this aircraft ended the engagement (a termination reason), or None.
    end_reason: str | None = None

    @property
    def position_enu_m(self) -> np.ndarray:
        """(n, 3) positions in the arena's ENU frame."""
        return np.stack([self.east_m, self.north_m, self.up_m], axis=1)

    @property
    def velocity_enu_mps(self) -> np.ndarray:
        """(n, 3) velocities in the arena's ENU frame."""
        return np.stack([self.v_east_mps, self.v_north_mps, self.v_up_mps], axis=1)

    @property
    def firing(self) -> np.ndarray:
        """Boolean per frame: the gun fired during the step that ended there."""
        return self.rounds_fired > 0


@dataclass(frozen=True, eq=False)
class EngagementTrack:
    """A whole engagement, frame by frame, with what is needed to place and judge it."""

    time_s: np.ndarray
    blue: SeatTrack
    red: SeatTrack
    decision_dt_s: float
    origin_lat_rad: float
    origin_lon_rad: float
    start_kind: str
    seed: int | None
    winner: str | None
    reason: str | None
    terminated: bool
    truncated: bool
    #: Free-form labels (pilot names, config) kept with the recording.
    info: dict = field(default_factory=dict)

    @property
    def seats(self) -> tuple[SeatTrack, SeatTrack]:
        return (self.blue, self.red)

    @property
    def n_frames(self) -> int:
        return int(self.time_s.shape[0])

    @property
    def steps(self) -> int:
        """Decision steps flown (``n_frames - 1``)."""
        return self.n_frames - 1

    @property
    def duration_s(self) -> float:
        return float(self.time_s[-1])

    @property
    def finished(self) -> bool:
        return self.terminated or self.truncated

    def title(self) -> str:
        seed = "" if self.seed is None else f", seed {self.seed}"
        start = f", {self.start_kind} start" if self.start_kind else ""
        return f"blue {self.blue.pilot} vs red {self.red.pilot}{seed}{start}"

    def identity(self) -> str:
        """What names this engagement: pilots, airframes, seed, start, its start positions (to
        1 cm), steps and outcome. The same engagement flown again has the same identity; a
        digest of every float would not be stable, as JSBSim's reset leaves ~1e-14 rad
        residues that depend on the executive's history."""
        parts = [f"dt={self.decision_dt_s!r}",
                 f"origin={self.origin_lat_rad!r},{self.origin_lon_rad!r}",
                 f"start={self.start_kind}", f"seed={self.seed}", f"steps={self.steps}",
                 f"outcome={self.winner},{self.reason}"]
        for s in self.seats:
            p0 = ",".join(f"{v:.2f}" for v in s.position_enu_m[0])
            parts.append(f"{s.seat}={s.pilot}|{s.aircraft}|{p0}")
        return ";".join(parts)


class EngagementRecorder:
    """Buffers an engagement, frame by frame; pass it as ``on_step`` (it is callable).

    Args:
        pilots: names of the blue and red pilots (labels only).
        seed: the engagement's seed, kept with the track (labels only).
        info: extra labels kept in :attr:`EngagementTrack.info`.

    The first call must come right after ``Engagement.reset`` (step 0) and every later call
    right after one ``step``; a missed step raises. To record another episode, call
    :meth:`clear` (or make a new recorder).
    """

    def __init__(self, pilots: tuple[str, str] = ("blue", "red"), *, seed: int | None = None,
                 info: dict | None = None) -> None:
        self.pilots = tuple(pilots)
        self.seed = seed
        self.info = dict(info or {})
        self.clear()

    def clear(self) -> None:
        self._rows: tuple[list[tuple[float, ...]], list[tuple[float, ...]]] = ([], [])
        self._times: list[float] = []
        self._terms: tuple[list, list] | None = None
        self._meta: dict | None = None
        self._final: dict | None = None

    @property
    def n_frames(self) -> int:
        return len(self._times)

    def __call__(self, engagement: Engagement) -> None:
        self.record(engagement)

    def record(self, eng: Engagement) -> None:
        """Buffer the engagement's current frame (after reset, or after a step)."""
        k = eng.step_count
        if k != len(self._times):
            if k == 0:
                raise RuntimeError(
                    f"the recorder already holds {len(self._times)} frames of an earlier"
                    " engagement: call clear() (or use a new EngagementRecorder) before"
                    " recording another"
                )
            raise RuntimeError(
                f"the recorder saw step {k} after {len(self._times)} frames: it must be called"
                " once after reset and once after every step"
            )
        views = eng.views
        if views is None:
            raise RuntimeError("the engagement has not been reset")
        if k == 0:
            self._start(eng)
        for seat in (0, 1):
            f = eng.fighters[seat]
            s = f.sim.state
            g = views[seat].geometry
            if k == 0:
                reward = math.nan
            else:
                outcome = eng.seat_outcome(seat)
                reward = float(sum(t(views[seat], outcome) for t in self._terms[seat]))
            self._rows[seat].append((
                s.east_m, s.north_m, s.up_m, s.v_east_mps, s.v_north_mps, s.v_up_mps,
                s.roll_rad, s.pitch_rad, s.yaw_rad, s.altitude_m, s.altitude_agl_m,
                s.airspeed_mps, s.calibrated_airspeed_mps, s.mach, s.alpha_rad,
                s.load_factor_g, s.lat_rad, s.lon_rad,
                g.range_m, g.aa_rad, g.ata_rad, g.gun_angle_rad, f.health, f.gun.rounds,
                f.shot.rounds_fired, f.shot.damage, reward,
            ))
        self._times.append(k * eng.decision_dt_s)
        out = eng.outcome
        self._final = {
            "winner": out.winner, "reason": out.reason, "terminated": out.terminated,
            "truncated": out.truncated, "seat_reasons": dict(out.seat_reasons),
        }

    def _start(self, eng: Engagement) -> None:
        terms = (build_reward_terms(eng.config.reward), build_reward_terms(eng.config.reward))
        for seat_terms, view in zip(terms, eng.views, strict=True):
            for t in seat_terms:
                t.reset(view)
        self._terms = terms
        self._meta = {
            "decision_dt_s": eng.decision_dt_s,
            "origin_lat_rad": eng.frame.lat0_rad,
            "origin_lon_rad": eng.frame.lon0_rad,
            "start_kind": eng.start_kind,
            "profiles": tuple(f.profile for f in eng.fighters),
        }

    def track(self) -> EngagementTrack:
        """The buffered engagement as arrays (it may still be running: see ``finished``)."""
        if not self._times or self._meta is None or self._final is None:
            raise RuntimeError("nothing recorded yet: call the recorder after reset")
        meta, final = self._meta, self._final
        seats = []
        for i, name in enumerate(SEATS):
            rows = np.asarray(self._rows[i], dtype=np.float64)
            cols = {f: rows[:, j].copy() for j, f in enumerate(FRAME_FIELDS)}
            cols["rounds"] = cols["rounds"].astype(np.int64)
            cols["rounds_fired"] = cols["rounds_fired"].astype(np.int64)
            p = meta["profiles"][i]
            seats.append(SeatTrack(
                seat=name, pilot=str(self.pilots[i]), aircraft=p.name, gun_rounds=p.gun.rounds,
                gun_cone_half_angle_deg=p.gun.cone_half_angle_deg,
                gun_min_range_m=p.gun.min_range_m, gun_max_range_m=p.gun.max_range_m,
                end_reason=final["seat_reasons"].get(name), **cols,
            ))
        return EngagementTrack(
            time_s=np.asarray(self._times, dtype=np.float64), blue=seats[0], red=seats[1],
            decision_dt_s=meta["decision_dt_s"], origin_lat_rad=meta["origin_lat_rad"],
            origin_lon_rad=meta["origin_lon_rad"], start_kind=meta["start_kind"],
            seed=self.seed, winner=final["winner"], reason=final["reason"],
            terminated=final["terminated"], truncated=final["truncated"], info=dict(self.info),
        )
