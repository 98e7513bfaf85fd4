"""Envelope protection for a pilot that flies raw sticks: the F-16's g limiter and Auto-GCAS.

A learned policy commands the five axes directly; nothing stops it pulling into the over-g
termination or diving through the hard deck, and that is how most fights between learned
pilots end (each side's own over-g, floor or stall). The real F-16's flight-control system
limits load factor and angle of attack whatever the stick asks, and its Automatic Ground
Collision Avoidance System (Auto-GCAS) takes the jet from the pilot, rolls wings level and
pulls when the predicted recovery would break the floor. :class:`EnvelopeProtection` does
the same between a pilot's action and the env, with the autopilot expert's own laws:

| protection | engaged when                                   | what it does to the action       |
|------------|------------------------------------------------|----------------------------------|
| `ground`   | the height left above the hard deck is under   | replaced by the expert's ground  |
|            | ``ground_margin_m`` + the height a roll-out    | recovery: lift vector up at the  |
|            | and pull-up would lose (:class:`Protections`)  | recovery g (idle and brake while |
|            |                                                | diving), until climbing with the |
|            |                                                | margin restored                  |
| `g_limit`  | the stick would take the g past the limit (the | the elevator moves at most as    |
|            | expert's, lowered while rolling fast, capped   | far as the g margin allows; above|
|            | at low speed) or the push limit; above 4 g,    | 4 g the aileron slews and reaches|
|            | the aileron moves faster or further than the   | only as far as the expert's      |
|            | expert's roll-g interconnect allows            | roll-g interconnect allows       |
| `low_speed`| calibrated airspeed under the low-energy speed | throttle at least military power;|
|            | or, nose high, the stall speed less than       | zooming, full burner (and the g  |
|            | ``zoom_lead_s`` of deceleration away (zooming) | limiter caps the pull: the nose  |
|            |                                                | falls)                           |

Only the axes a protection needs are touched: under the g limiter the pilot keeps throttle,
brake and rudder. ``last_engaged`` names the protection that changed the last
action (``None`` when the pilot's action went through as it was).

The g limiter works in velocity form, from the stick flown the step before: the stick may
move aft by at most ``stick_per_g_margin * pull_per_g(CAS)`` per g of margin left to the
pull limit (the expert's stick-per-g schedule, so the bound means the same at every speed),
and forward likewise towards the push limit. Far from the limits that is a loose rate limit
(from 1 g at 300 m/s, full aft stick in ~0.4 s); at a limit it holds the stick; past one it
walks the stick back by the excess. A bound on the stick alone, from the schedule's
feedforward, was measured too tight (full aft stick gave 4 g under a 7 g limit: the schedule
leaves the rest to the autopilot's integrator) and blind to the g a stopped roll adds.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from flightcombat.autopilot.config import AutopilotConfig
from flightcombat.autopilot.guidance import Protections
from flightcombat.autopilot.maneuvers import AutopilotPilot
from flightcombat.config import check_range, from_dict
from flightcombat.jsbsim_env.actions import ACTION_DIM, throttle_action
from flightcombat.jsbsim_env.seat import SeatView
from flightcombat.jsbsim_env.units import STANDARD_GRAVITY_MPS2 as G

#: Military power and full afterburner (f16): the throttle floors of the low-speed protection.
MILITARY_POWER_CMD = 0.5
FULL_BURNER_CMD = 1.0

#: Forward stick per g of push below the FCS's zero-stick g (f16, measured at 170-300 m/s
#: CAS after 1.5 s: +0.1 -> ~0 g, +0.2 -> -0.4..-1.2 g, +0.3 -> -1.1..-2.2 g wings level).
PUSH_STICK_PER_G = 0.1
#: Action indices (see flightcombat.jsbsim_env.actions).
_THROTTLE, _SPEEDBRAKE, _ELEVATOR, _AILERON = 0, 1, 2, 4
PROTECTIONS = ("ground", "g_limit", "low_speed")
#: The policy-file metadata key under which a pilot's protection settings travel.
METADATA_KEY = "envelope_protection"


@dataclass(frozen=True)
class EnvelopeProtectionConfig:
    """Which protections run and the limiter's margins.

    The pull limit is the autopilot's own ``max_load_factor_g`` (7 g on the f16, 3 g inside
    the 10 g over-g termination for overshoot); the push limit is ``min_load_factor_g``.
    """

    ground: bool = True
    g_limit: bool = True
    low_speed: bool = True
    #: Push limit (g); the termination is at the profile's ``min_load_factor_g`` (-4 g).
    min_load_factor_g: float = -1.0
    #: Height kept above the hard deck by the ground recovery (m): it starts when the height
    #: left is under this plus what rolling out and pulling up would lose (the expert: 600).
    ground_margin_m: float = 1200.0
    #: Nose high, the protection acts when the stall speed is less than this many seconds
    #: of the climb's deceleration away.
    zoom_lead_s: float = 10.0
    #: The pull (g) that brings the nose down, lift vector to the ground, in a zoom recovery.
    zoom_recovery_g: float = 2.0
    #: How far the stick may move from last step's per g of margin left to a limit, in units
    #: of the autopilot's scheduled stick per g at the present airspeed (see the module doc).
    stick_per_g_margin: float = 1.0

    def __post_init__(self) -> None:
        w = "protection"
        # A push limit at or above 0 g would forbid unloading; the termination is at -4 g.
        check_range(f"{w}.min_load_factor_g", self.min_load_factor_g, -4.0, 0.0)
        check_range(f"{w}.ground_margin_m", self.ground_margin_m, 0.0, 5000.0)
        check_range(f"{w}.zoom_lead_s", self.zoom_lead_s, 0.0, 60.0)
        check_range(f"{w}.zoom_recovery_g", self.zoom_recovery_g, 0.5, 6.0)
        check_range(f"{w}.stick_per_g_margin", self.stick_per_g_margin, 0.0, 10.0,
                    low_open=True)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = "protection"
                  ) -> EnvelopeProtectionConfig:
        return from_dict(cls, dict(data), where)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


class EnvelopeProtection(AutopilotPilot):
    """Filters one seat's actions through the protections (see the module table).

    Call :meth:`reset` at the start of each engagement, then :meth:`filter` once per
    decision step with the seat's view and the pilot's action; the loops it borrows from the
    autopilot are re-synced to what was flown (``view.own_last_action``) on every step the
    pilot flew, so a recovery starts from the flight as it is.
    """

    name = "envelope_protection"

    def __init__(self, protection: EnvelopeProtectionConfig | None = None,
                 config: AutopilotConfig | None = None, dt_s: float | None = None) -> None:
        super().__init__(config, dt_s)
        self.protection = protection or EnvelopeProtectionConfig()
        self.last_engaged: str | None = None
        self.engaged_steps = dict.fromkeys(PROTECTIONS, 0)
        self._zoom_recovering = False
        self._recovering_last = False

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self._zoom_recovering = False
        self._recovering_last = False
        self.last_engaged = None
        self.engaged_steps = dict.fromkeys(PROTECTIONS, 0)

    def _build(self, view: SeatView, dt_s: float) -> None:
        super()._build(view, dt_s)
        # The expert's ground margin, widened: the expert never dives at the floor rolling,
        # a learned pilot does (it caught one 2.4 s late, measured).
        guidance = dataclasses.replace(self.config.guidance,
                                       recovery_margin_m=self.protection.ground_margin_m)
        self.protections = Protections(guidance, view.own_profile.limits.altitude_floor_m,
                                       self.config.inner.max_load_factor_g)

    def fly(self, view: SeatView) -> np.ndarray:
        # As a pilot on its own: level flight, protected (what filter does to a centred stick).
        return self.filter(view, np.zeros(ACTION_DIM))

    def filter(self, view: SeatView, action: np.ndarray) -> np.ndarray:
        """The action to fly: ``action`` (shape (5,), in [-1, 1]) with the protections."""
        started = self._first_time_s is not None
        self._prepare(view)
        s = view.own
        inner = self.autopilot.inner
        # The loops borrowed for a recovery follow the flight the pilot flies, so that a
        # recovery starts from it; while they fly it themselves their memory is their own.
        if started and not self._recovering_last:
            self.track(view)
        out = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        p = self.protection
        engaged = None
        guidance = self.config.guidance
        cas = s.calibrated_airspeed_mps
        # Nose high with the speed running out: at the climb's deceleration (g sin(pitch))
        # the stall speed is less than `zoom_lead_s` away, or the speed is already under the
        # low-energy one. The pull is capped so the nose falls and the throttle goes to full
        # burner; under the low-speed CAS the nose is brought down (lift vector down at
        # `zoom_recovery_g`) until it is below the horizon. A zoom to 11 km hung at 60-70 deg
        # of pitch for 20 s, the speed bleeding 2-3 m/s each second, and stalled (measured).
        stall_margin_mps = cas - view.own_profile.limits.min_airspeed_mps
        zooming = s.pitch_rad > guidance.low_speed_nose_high_rad and (
            cas < guidance.low_energy_cas_mps
            or stall_margin_mps < G * math.sin(s.pitch_rad) * p.zoom_lead_s)
        if self._zoom_recovering:
            self._zoom_recovering = s.pitch_rad > 0.0
        elif p.low_speed and zooming and cas < guidance.low_speed_cas_mps:
            self._zoom_recovering = True
        if p.ground and self.protections.needs_recovery(s):
            if not self._recovering_last:
                # Taking over: no bumpless start of the pull from the pilot's stick. The
                # integrator tracked a push the pilot held (0.5 of forward stick, inverted at
                # 376 m/s CAS) and a recovery that unwound it slowly pushed to -4 g, measured.
                inner.load_factor_pid.reset()
            cmd = self.protections.recovery(s, self.steering)
            if s.v_up_mps < 0.0:
                # Still diving: idle and the brake out, or the dive's speed gain widens the
                # pull-out (a rolling dive at full power went from 320 to 430 m/s CAS while
                # pulling 6 g, into the floor, measured).
                out = self.autopilot.fly(s, cmd.roll_error_rad, cmd.load_factor_g,
                                         throttle_cmd=0.0, speedbrake=True)
            else:
                out = self.autopilot.fly(s, cmd.roll_error_rad, cmd.load_factor_g,
                                         speed_mps=s.airspeed_mps)
            engaged = "ground"
        elif self._zoom_recovering:
            if not self._recovering_last:
                inner.load_factor_pid.reset()
            cmd = self.steering.lift_command(s, (0.0, 0.0, -p.zoom_recovery_g * G))
            out = self.autopilot.fly(s, cmd.roll_error_rad, cmd.load_factor_g,
                                     throttle_cmd=FULL_BURNER_CMD)
            engaged = "low_speed"
        else:
            if p.g_limit:
                g = s.load_factor_g
                hi = inner.clip_load_factor(math.inf, s.roll_rate_rps)
                if cas < guidance.low_speed_cas_mps:
                    hi = min(hi, guidance.low_speed_load_factor_g)
                if zooming:
                    hi = min(hi, guidance.low_speed_nose_high_load_factor_g)
                lo = p.min_load_factor_g
                # Velocity form: from the stick flown last step, at most `step_per_g` of
                # stick per g of margin left (negative elevator = aft = more g); beyond a
                # limit the bound walks the stick back by the excess.
                step_per_g = p.stick_per_g_margin * inner.pull_per_g(cas)
                last = view.own_last_action[_ELEVATOR]
                most_aft = max(last - step_per_g * (hi - g), -1.0)
                most_fwd = min(last + step_per_g * (g - lo), 1.0)
                # Pushing, the g follows a held stick seconds later: bound the stick itself
                # at the push that holds the limit (f16, measured at 170-300 m/s CAS: ~0.1
                # of forward stick per g below the FCS's zero-stick g).
                fcs_g = math.cos(s.pitch_rad) * math.cos(s.roll_rad)
                most_fwd = min(most_fwd, PUSH_STICK_PER_G * max(fcs_g - lo, 0.0))
                elevator = min(max(out[_ELEVATOR], most_aft), max(most_fwd, most_aft))
                # The roll-g interconnect: the f16's tailerons move Nz by ~4.5 g per unit of
                # aileron, and a fast roll stopped under g adds up to 2 g. Above
                # roll_limit_start_g the expert's slew and authority limits bound the
                # aileron; below 0 g its slowest slew does (a swing of aileron at -0.5 g
                # took Nz to -4.7 g in 0.3 s, measured).
                aileron = out[_AILERON]
                if g > inner.config.roll_limit_start_g or g < 0.0:
                    n = g if g > 0.0 else inner.config.max_load_factor_g
                    slew = inner.aileron_slew_per_s(n) * self.autopilot.dt_s
                    last_aileron = view.own_last_action[_AILERON]
                    aileron = min(max(aileron, last_aileron - slew), last_aileron + slew)
                    if g > 0.0:
                        authority = inner.roll_authority(g)
                        aileron = min(max(aileron, -authority), authority)
                if elevator != out[_ELEVATOR] or aileron != out[_AILERON]:
                    out[_ELEVATOR], out[_AILERON] = elevator, aileron
                    engaged = "g_limit"
            if p.low_speed and (zooming or cas < guidance.low_energy_cas_mps):
                floor = throttle_action(FULL_BURNER_CMD if zooming else MILITARY_POWER_CMD)
                if out[_THROTTLE] < floor or out[_SPEEDBRAKE] > 0.0:
                    out[_THROTTLE] = max(out[_THROTTLE], floor)
                    out[_SPEEDBRAKE] = -1.0
                    engaged = engaged or "low_speed"
        self.last_engaged = engaged
        # The loops flew this step themselves (a recovery), or the pilot did.
        self._recovering_last = engaged == "ground" or (
            engaged == "low_speed" and self._zoom_recovering)
        if engaged:
            self.engaged_steps[engaged] += 1
        return out


class ProtectedPilot:
    """A pilot (the ``Opponent`` protocol) whose every action goes through the protections.

    ``name`` and ``uses_observation`` (and ``observation_preset``, when the pilot has one)
    are the wrapped pilot's, so the env builds the same observation for it.
    """

    def __init__(self, pilot, protection: EnvelopeProtectionConfig | None = None,
                 dt_s: float | None = None) -> None:
        self.pilot = pilot
        self.envelope = EnvelopeProtection(protection, dt_s=dt_s)
        self.name = f"{getattr(pilot, 'name', type(pilot).__name__)}+protection"
        self.uses_observation = getattr(pilot, "uses_observation", True)
        preset = getattr(pilot, "observation_preset", None)
        if preset is not None:
            self.observation_preset = preset

    def reset(self, seed: int | None = None) -> None:
        self.pilot.reset(seed)
        self.envelope.reset(seed)

    def act(self, observation: np.ndarray | None, view: SeatView) -> np.ndarray:
        return self.envelope.filter(view, self.pilot.act(observation, view))

    def track(self, view: SeatView) -> None:
        if hasattr(self.pilot, "track"):
            self.pilot.track(view)
