"""The maneuver library: autopilot pilots that fly a seat through the ``Opponent`` protocol.

Every pilot reads the :class:`~flightcombat.jsbsim_env.seat.SeatView` only
(``uses_observation = False``), is deterministic under ``reset(seed)``, and flies its
maneuver with the PID loops of :mod:`flightcombat.autopilot` (gains from the airframe
profile's ``[autopilot]`` table), protected by ground avoidance and the g limit. Registered
names (``flightcombat.envs.OPPONENTS``) in backticks; the win rates are the expert's
(``autopilot``) against each, measured as in the README.

| name            | what it does                                 | the expert against it   |
|-----------------|----------------------------------------------|-------------------------|
| `ap_straight`   | wings level at its start altitude, course    | kills it 98 % (never    |
|                 | and speed (PID holds)                        | fights back)            |
| `ap_level_turn` | a sustained level turn at a fixed g (4 g),   | kills it 76 % (needs    |
|                 | direction drawn at reset, start speed held   | lead; never shoots)     |
| `climb`         | a wings-level 20 deg climb on full burner,   | kills it 58 %; it wins  |
|                 | levelling at 12 km                           | by outrunning a chaser  |
| `break_turn`    | straight and level until an attacker within  | 5 % kills, 95 % draws:  |
|                 | 3 km points at it from behind, then a break  | it survives the attacks |
|                 | into it and the expert's own fight           | it sees in time         |
| `autopilot`     | the pursuit expert (:class:`PursuitExpert`): | against itself from     |
|                 | lead pursuit, hold-fire offset, gun-solution | mirrored starts: each   |
|                 | tracking, nose-on merges, braking-curve      | seat wins ~1/6, 2/3     |
|                 | closure, break when threatened, protections  | draws                   |
| `ace`           | the pursuit expert with sharper gun tracking | the ace against the     |
|                 | (:class:`AcePilot`: pointing gains, the      | expert: 76 won, 7 lost, |
|                 | whole aileron and the lift plane held while  | 17 drawn of 100         |
|                 | tracking)                                    |                         |
| `ace_extend`    | the ace, extending out of a defensive circle | 78-9-13 of 100 (seed    |
|                 | after 8 s (:class:`ExtendingAcePilot`)       | block 5; the ace 79)    |
| `ace_downhill`  | `ace_extend` fighting downhill: its lead and | 70-8-22 of 100 (seed    |
|                 | lag aims tilted down high up                 | block 7; `ace_extend`   |
|                 | (:class:`DownhillAcePilot`)                  | 69-13-18)               |
| `ace_adaptive`  | the ace, and `ace_downhill` once the target  | the ace's: the expert   |
|                 | is seen past 8.8 g                           | never sets the switch   |
|                 | (:class:`AdaptiveAcePilot`)                  | off (300 fights)        |
| `ace_split_s`   | `ace_adaptive`, faster pitch pointing, and   | the faster-pointing     |
|                 | after the switch a split-S for the break     | ace's (the switch never |
|                 | (:class:`SplitSAcePilot`)                    | goes off)               |
| `ace_drag`      | `ace_split_s`, running from a threat beyond  | under the main job's    |
|                 | gun range while the opponent may be no       | weights it wins 488 of  |
|                 | expert (:class:`DragAcePilot`)               | 600 (blocks 3-8;        |
|                 |                                              | `ace_split_s` 491)      |
| `ace_low`       | `ace_drag`, fighting lower after the switch, | under the main job's    |
|                 | which a target's roll jerk also sets         | weights 319 of 400      |
|                 | (:class:`LowAcePilot`)                       | (blocks 3-6; `ace_drag` |
|                 |                                              | 320)                    |
| `ace_deep`      | `ace_low`, running from a threat lower and   | under the main job's    |
|                 | closer once the target is known for no       | weights 319 of 400      |
|                 | expert (:class:`DeepDragAcePilot`)           | (blocks 3-6; `ace_low`  |
|                 |                                              | 319)                    |
| `ace_close`     | `ace_deep`, taking an opponent known for no  | under the main job's    |
|                 | expert for a threat only inside 2 km         | weights 319 of 400      |
|                 | (:class:`CloseThreatAcePilot`)               | (blocks 3-6; `ace_deep` |
|                 |                                              | 319)                    |
| `ace_early`     | `ace_close`, its roll tell at 0.48 rad/s in  | under the main job's    |
|                 | a fight's first 20 s                         | weights 319 of 400      |
|                 | (:class:`EarlyTellAcePilot`)                 | (blocks 3-6; `ace_close`|
|                 |                                              | 319)                    |
| `ace_pull`      | `ace_early`, also telling a target held past | under the main job's    |
|                 | 7.5 g for 2.5 s within 5 s                   | weights 319 of 400      |
|                 | (:class:`SustainedPullAcePilot`)             | (blocks 3-6; `ace_early`|
|                 |                                              | 319)                    |

Figures: offensive and neutral starts (alternating), 120 s, 40-100 episodes each; against
the env's scripted ``straight`` and ``level_turn`` (2 g) it kills 98 % and 100 %.
(The env's own scripted ``straight`` and ``level_turn`` pilots, in
``flightcombat.jsbsim_env.opponents``, keep those two names.)
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from flightcombat.autopilot.config import AutopilotConfig, PursuitConfig, autopilot_config
from flightcombat.autopilot.guidance import (
    Aim,
    Protections,
    Steering,
    SteeringCommand,
    gun_solution,
    lag_pursuit,
    lead_pursuit,
    offset_aim,
    pure_pursuit,
    tilted_up,
)
from flightcombat.autopilot.outer import Autopilot
from flightcombat.jsbsim_env.seat import SeatView
from flightcombat.jsbsim_env.units import DEG_TO_RAD

#: The env's default decision step (s); a pilot learns the real one from its first two views.
DEFAULT_DECISION_DT_S = 0.1
#: Full afterburner and military power, as throttle commands (f16: 1.0 and 0.5).
FULL_BURNER_CMD = 1.0


def closure_schedule_mps(range_error_m: float, p) -> float:
    """The closure to fly at ``range_error_m`` beyond the desired range: a braking curve
    far out, linear near it (see :class:`PursuitConfig`)."""
    linear = p.closure_gain_per_s * range_error_m
    if range_error_m > 0.0:
        braking = math.sqrt(2.0 * p.braking_decel_mps2 * range_error_m)
        want = min(braking, linear)
    else:
        want = linear
    return min(max(want, -p.max_separation_rate_mps), p.max_overtake_mps)


class AutopilotPilot:
    """Base of the maneuver library: builds the loops for the seat's airframe on first use.

    ``dt_s`` is the env's decision step; left ``None``, it is read off the first two views
    (``SeatView.time_s``) and fixed from then on, so that ``gymnasium.make(...,
    opponent="autopilot", decision_rate_hz=20)`` tunes nothing by hand.
    """

    name = "autopilot_pilot"
    uses_observation = False

    def __init__(self, config: AutopilotConfig | None = None, dt_s: float | None = None) -> None:
        self._given_config = config
        self._given_dt_s = dt_s
        self.config: AutopilotConfig | None = None
        self.autopilot: Autopilot | None = None
        self.steering: Steering | None = None
        self.protections: Protections | None = None
        self._profile_name: str | None = None
        self._dt_s = dt_s
        self._first_time_s: float | None = None
        self.rng = np.random.default_rng()

    # -- the protocol ---------------------------------------------------------------------
    def reset(self, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(seed)
        self._first_time_s = None
        self._started = False

    def act(self, observation: np.ndarray | None, view: SeatView) -> np.ndarray:
        self._prepare(view)
        return self.fly(view)

    def track(self, view: SeatView) -> None:
        """Someone else flew this seat's last step (``view.own_last_action``): re-sync the
        loops' memories (integrators, slew and onset limits) to what was flown, so that the
        next :meth:`act` is the action this pilot would take *from the flight as it is*.
        DAgger calls it when the expert labels states a clone flew; before the first
        :meth:`act` of an episode there is nothing to re-sync."""
        if self.autopilot is None or self._first_time_s is None:
            return
        self.autopilot.inner.track(view.own, view.own_last_action)

    # -- for subclasses -------------------------------------------------------------------
    def start(self, view: SeatView) -> None:
        """Called on the first step of an episode, after the loops are reset."""

    def fly(self, view: SeatView) -> np.ndarray:
        raise NotImplementedError

    def protected(self, view: SeatView, cmd: SteeringCommand) -> tuple[SteeringCommand, bool]:
        """``cmd`` unless the ground is near (then the recovery, and True); below the
        low-speed limit the pull is capped (unload, let the nose fall, regain speed)."""
        if self.protections.needs_recovery(view.own):
            return self.protections.recovery(view.own, self.steering), True
        return self.protections.low_speed(view.own, cmd), False

    # -- plumbing -------------------------------------------------------------------------
    def configure(self, config: AutopilotConfig) -> AutopilotConfig:
        """The config this pilot flies, from the profile's (or the given) one: a subclass
        that is a variant of another pilot's tactics changes it here."""
        return config

    def _build(self, view: SeatView, dt_s: float) -> None:
        profile = view.own_profile
        config = self.configure(self._given_config or autopilot_config(profile))
        self.config = config
        self.autopilot = Autopilot(config, dt_s)
        self.steering = Steering(config.guidance, dt_s)
        self.protections = Protections(config.guidance, profile.limits.altitude_floor_m,
                                       config.inner.max_load_factor_g)
        self._profile_name = profile.name

    def _prepare(self, view: SeatView) -> None:
        if self._first_time_s is None:
            self._first_time_s = view.time_s
            if self.autopilot is None or self._profile_name != view.own_profile.name:
                self._build(view, self._dt_s or DEFAULT_DECISION_DT_S)
            self.autopilot.reset(view.own_trim_throttle_cmd)
            self.steering.reset()
            self.protections.reset()
            self.start(view)
        elif self._dt_s is None:
            # Second step of the first episode: the env's step is now known; rebuild the
            # loops at it (one step of integrator history is all that is lost).
            dt = view.time_s - self._first_time_s
            if not dt > 0.0:
                raise ValueError(f"{self.name}: time did not advance between steps ({dt} s)")
            self._dt_s = dt
            if abs(dt - self.autopilot.dt_s) > 1e-9:
                integral = self.autopilot.inner.airspeed_pid.integral
                self._build(view, dt)
                self.autopilot.reset(integral)


def _straight_and_level(pilot: StraightPilot | BreakTurnPilot, view: SeatView) -> np.ndarray:
    """Hold the heading, altitude and speed ``pilot`` noted at its start (PID holds, behind
    the protections)."""
    s = view.own
    ap = pilot.autopilot
    bank = ap.outer.bank_for_heading(s, pilot.heading_rad)
    roll_error, n = ap.outer.hold(s, bank, pilot.altitude_m)
    cmd, _ = pilot.protected(view, SteeringCommand(roll_error, n))
    return ap.fly(s, cmd.roll_error_rad, cmd.load_factor_g, speed_mps=pilot.speed_mps)


class StraightPilot(AutopilotPilot):
    """Straight and level at the start altitude, heading and speed (PID holds)."""

    name = "straight"

    def start(self, view: SeatView) -> None:
        s = view.own
        self.heading_rad, self.altitude_m, self.speed_mps = s.yaw_rad, s.altitude_m, s.airspeed_mps

    def fly(self, view: SeatView) -> np.ndarray:
        return _straight_and_level(self, view)


class LevelTurnPilot(AutopilotPilot):
    """A sustained level turn at ``load_factor_g`` at the start altitude and speed; the
    direction is drawn at each reset (or fixed with ``direction=+1`` right / ``-1`` left)."""

    name = "level_turn"

    def __init__(self, load_factor_g: float = 4.0, direction: float | None = None,
                 config: AutopilotConfig | None = None, dt_s: float | None = None) -> None:
        super().__init__(config, dt_s)
        if not 1.0 < load_factor_g <= 9.0:
            raise ValueError(f"load_factor_g = {load_factor_g} must be in (1, 9] g")
        if direction is not None and direction not in (-1, 1):
            raise ValueError(f"direction = {direction} must be +1 (right), -1 (left) or None")
        self.load_factor_g = load_factor_g
        self._fixed_direction = direction
        self.direction = 1.0

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self.direction = float(self._fixed_direction or (1 if self.rng.random() < 0.5 else -1))

    def start(self, view: SeatView) -> None:
        self.altitude_m, self.speed_mps = view.own.altitude_m, view.own.airspeed_mps

    def fly(self, view: SeatView) -> np.ndarray:
        s = view.own
        ap = self.autopilot
        roll_error, n = ap.outer.level_turn(s, self.load_factor_g, self.direction, self.altitude_m)
        cmd, _ = self.protected(view, SteeringCommand(roll_error, n))
        return ap.fly(s, cmd.roll_error_rad, cmd.load_factor_g, speed_mps=self.speed_mps)


class ClimbPilot(AutopilotPilot):
    """A wings-level climb at ``climb_angle_deg`` on full burner from the start heading,
    levelling off at ``ceiling_m`` (then straight and level there at the speed it has)."""

    name = "climb"

    def __init__(self, climb_angle_deg: float = 20.0, ceiling_m: float = 12_000.0,
                 config: AutopilotConfig | None = None, dt_s: float | None = None) -> None:
        super().__init__(config, dt_s)
        if not 0.0 < climb_angle_deg <= 60.0:
            raise ValueError(f"climb_angle_deg = {climb_angle_deg} must be in (0, 60] degrees")
        self.climb_angle_rad = climb_angle_deg * DEG_TO_RAD
        self.ceiling_m = ceiling_m

    def start(self, view: SeatView) -> None:
        self.heading_rad = view.own.yaw_rad
        self.level_speed_mps: float | None = None

    def fly(self, view: SeatView) -> np.ndarray:
        s = view.own
        ap = self.autopilot
        bank = ap.outer.bank_for_heading(s, self.heading_rad)
        if s.altitude_m < self.ceiling_m - 300.0 and self.level_speed_mps is None:
            # Fly the climb angle: a vertical speed of V sin(gamma).
            vs = s.airspeed_mps * math.sin(self.climb_angle_rad)
            lift = ap.outer.vertical_lift_g(s, vs)
            roll_error = math.remainder(bank - s.roll_rad, 2.0 * math.pi)
            n = lift / max(math.cos(s.roll_rad), 0.2)
            cmd, _ = self.protected(view, SteeringCommand(roll_error, n))
            return ap.fly(s, cmd.roll_error_rad, cmd.load_factor_g, throttle_cmd=FULL_BURNER_CMD)
        if self.level_speed_mps is None:
            self.level_speed_mps = s.airspeed_mps
        roll_error, n = ap.outer.hold(s, bank, self.ceiling_m)
        cmd, _ = self.protected(view, SteeringCommand(roll_error, n))
        return ap.fly(s, cmd.roll_error_rad, cmd.load_factor_g, speed_mps=self.level_speed_mps)


@dataclass(frozen=True, slots=True)
class TacticBias:
    """Offsets a higher level (a learned tactic policy, :mod:`flightcombat.residual`) puts on
    the pursuit expert's tactics; all zero (``pull_fraction`` 1) is the expert itself.

    ``lead_bias_s`` is added to the lead time of lead pursuit and subtracted from the lag time
    of lag pursuit (positive: cut the corner more); ``climb_rad`` tilts the aim of lead, lag
    and break up (positive) or down in its vertical plane (a yo-yo, a vertical break);
    ``speed_bias_mps`` is added to the speed the throttle flies; ``pull_fraction`` caps the
    load factor asked at that fraction of the expert's own g limit (1: no cap). The gun
    solution and the merge are flown as the expert aims them: their aim is the gun's.
    """

    lead_bias_s: float = 0.0
    climb_rad: float = 0.0
    speed_bias_mps: float = 0.0
    pull_fraction: float = 1.0


#: The pursuit modes whose aim a :class:`TacticBias` tilts.
BIASED_MODES = ("lead", "lag", "break")

#: The distance of an aim point along the track (only its direction counts).
_ALONG_TRACK_AIM_DISTANCE_M = 2000.0


def along_track(view: SeatView, tilt_rad: float) -> Aim:
    """An aim along our ground track, tilted up by ``tilt_rad`` (down if negative): an
    extension's or a dive's, which fly away from the fight and not at the target."""
    o = view.own
    ve, vn = o.v_east_mps, o.v_north_mps
    h = math.hypot(ve, vn) or 1.0
    d = _ALONG_TRACK_AIM_DISTANCE_M
    return tilted_up(Aim((d * ve / h, d * vn / h, 0.0), (0.0, 0.0, 0.0)), tilt_rad)


class PursuitExpert(AutopilotPilot):
    """The full pursuit expert (see the module table and :class:`PursuitConfig`).

    Each step, in priority order:

    1. ground avoidance, if the floor is near (:class:`Protections`);
    2. break, if the opponent is behind us, inside 3 km and pointing at us: the nose at the
       attacker at the g limit (its lift vector on it), denying it a gun solution;
    3. the merge, if the opponent comes at us (aspect above 120 deg) inside 3 km: met
       nose-on with the gun solution, which takes the head-on shot and refuses the
       two-circle stalemate that lead-turning the merge gives two equal pilots;
    4. inside gun-mode range and angle: the gun solution, the LOS rate fed forward;
    5. in front of the target's wing line and close: lag pursuit (no overshoot);
    6. otherwise lead pursuit;

    beyond 700 m the aim is held 3.5 deg under the target (the automatic gun must not
    spend its rounds at ranges where they do nothing); below the soft deck no aim under the
    horizon, when slow none above it, and slower still the pull is capped. The throttle
    flies the closure of a braking curve down to 450 m behind the target, and corner speed
    in turning fights and merges.
    """

    name = "autopilot"
    #: The mode an episode begins in (a tactic layer reads it before the first act).
    start_mode = "pursuit"

    def __init__(self, config: AutopilotConfig | None = None, dt_s: float | None = None) -> None:
        super().__init__(config, dt_s)
        self.mode = self.start_mode
        #: Set by a tactic layer before each :meth:`act`; None flies the expert unchanged.
        self.bias: TacticBias | None = None

    def reset(self, seed: int | None = None) -> None:
        # The mode is part of the tactics layer's first observation, read before the first
        # act: the last episode's must not leak into it.
        super().reset(seed)
        self.mode = self.start_mode

    def _lag(self, g, p) -> bool:
        """Lag-pursuit geometry, with hysteresis (``mode_hysteresis_deg``) on the aspect
        and angle-off thresholds: an aim that flips between lead and lag reverses the
        roll, and on the f16 a fast aileron reversal is an over-g."""
        margin = p.mode_hysteresis_deg * DEG_TO_RAD if self.mode == "lag" else 0.0
        return (g.range_m < p.lag_range_m and g.aa_rad > p.lag_min_aa_deg * DEG_TO_RAD - margin
                and g.gun_angle_rad > p.turning_angle_deg * DEG_TO_RAD - margin)

    def threatened(self, view: SeatView) -> bool:
        """The opponent is behind us (off our nose by more than 90 deg), inside
        ``threat_range_m`` and pointing at us (its ATA on us below ``threat_ata_deg``)."""
        p = self.config.pursuit
        g, tg = view.geometry, view.target_geometry
        return (g.range_m < self._threat_range_m() and tg.ata_rad < p.threat_ata_deg * DEG_TO_RAD
                and g.gun_angle_rad > 0.5 * math.pi)

    def _threat_range_m(self) -> float:
        """The range (m) inside which an opponent pointing at us is a threat."""
        return self.config.pursuit.threat_range_m

    def choose_aim(self, view: SeatView) -> tuple[str, Aim]:
        mode, aim = self._expert_aim(view)
        b = self.bias
        if b is not None and b.climb_rad != 0.0 and mode in BIASED_MODES:
            aim = tilted_up(aim, b.climb_rad)
        return mode, aim

    def _expert_aim(self, view: SeatView) -> tuple[str, Aim]:
        p = self.config.pursuit
        g = view.geometry
        b = self.bias
        if self.threatened(view):
            # Break: the nose at the attacker at the g limit (the steering saturates), which
            # puts the lift vector on it, raises its angle off and denies it a gun solution.
            return "break", pure_pursuit(view)
        if g.aa_rad > p.merge_min_aa_deg * DEG_TO_RAD and g.range_m < p.merge_range_m:
            # The merge: the opponent coming at us nose-on. Meet it nose-on too (the gun
            # solution, no hold-fire offset): a lead turn here hands it the first shot,
            # and two pursuers that each lead-turn the merge fly a two-circle stalemate
            # (measured: 100 of 100 expert-vs-expert fights drawn before this rule).
            return "merge", gun_solution(view, 0.0)
        if g.range_m < p.gun_mode_range_m and g.gun_angle_rad < p.gun_mode_angle_deg * DEG_TO_RAD:
            mode, aim = "gun", gun_solution(view, p.gun_prediction_s)
        elif self._lag(g, p):
            # In front of the target's wing line, close: a pursuit curve would overshoot
            # (and fly a scissors); aim behind it and turn the angle into position.
            lag_s = p.lag_s if b is None else max(p.lag_s - b.lead_bias_s, 0.0)
            mode, aim = "lag", lag_pursuit(view, lag_s)
        else:
            speed = max(view.own.airspeed_mps, 1.0)
            lead_s = min(p.lead_fraction * g.range_m / speed, p.max_lead_s)
            if b is not None:
                lead_s = max(lead_s + b.lead_bias_s, 0.0)
            mode, aim = "lead", lead_pursuit(view, lead_s)
        if g.range_m > p.open_fire_range_m:
            los = pure_pursuit(view).rel_position_m
            aim = offset_aim(aim, los, p.hold_fire_offset_deg * DEG_TO_RAD)
        return mode, aim

    def throttle(self, view: SeatView, mode: str) -> float:
        """The airspeed to hold (m/s TAS)."""
        p = self.config.pursuit
        g, s = view.geometry, view.own
        tas_per_cas = s.airspeed_mps / max(s.calibrated_airspeed_mps, 1.0)
        tas_per_mach = s.airspeed_mps / max(s.mach, 1e-3)
        max_speed = min(p.max_cas_mps * tas_per_cas, p.max_mach * tas_per_mach)
        turning = g.gun_angle_rad > p.turning_angle_deg * DEG_TO_RAD and mode != "gun"
        # A tactic's offset (0.0 without one: adding it leaves every speed's bits as they are).
        bias = 0.0 if self.bias is None else self.bias.speed_bias_mps
        if turning or mode == "merge":
            # Corner speed: a head-on closure is no overtake to brake off.
            return min(p.corner_cas_mps * tas_per_cas + bias, max_speed)
        want = closure_schedule_mps(g.range_m - p.desired_range_m, p)
        speed = s.airspeed_mps + (want - g.closure_mps) + bias
        return min(max(speed, p.min_fight_speed_mps), max_speed)

    def fly(self, view: SeatView) -> np.ndarray:
        s = view.own
        mode, aim = self.choose_aim(view)
        aim = self.protections.low_energy(s, self.protections.soft_deck(s, aim))
        cmd = self.steering.point(s, aim, track=mode in ("gun", "merge"))
        b = self.bias
        if b is not None and b.pull_fraction < 1.0:  # before the protections: they may pull
            cmd.load_factor_g = min(cmd.load_factor_g,
                                    b.pull_fraction * self.config.inner.max_load_factor_g)
        cmd, recovering = self.protected(view, cmd)
        if recovering:
            mode = "recover"
        self.mode = mode
        # Gentle rolls while tracking: a fast roll at alpha slews the nose sideways (beta,
        # which the f16's rudder cannot take out) and borrows the tailerons from pitch.
        limit = self.config.pursuit.tracking_aileron_limit if mode in ("gun", "merge") else 1.0
        # A fixed throttle command, where the mode has one, takes the place of the speed hold.
        return self.autopilot.fly(s, cmd.roll_error_rad, cmd.load_factor_g,
                                  speed_mps=self.throttle(view, mode),
                                  throttle_cmd=self.throttle_command(mode), aileron_limit=limit)

    def throttle_command(self, mode: str) -> float | None:
        """A fixed throttle command for ``mode``, or None to hold :meth:`throttle`'s speed
        (the expert always holds a speed)."""
        return None


class BreakTurnPilot(PursuitExpert):
    """Straight and level (PID holds) until threatened, then a break turn into the attacker
    at the g limit, and from then on the pursuit expert's fight (it reverses onto the
    attacker once the threat has passed, and shoots if it gets the chance)."""

    name = "break_turn"
    start_mode = "cruise"

    def start(self, view: SeatView) -> None:
        super().start(view)
        s = view.own
        self.heading_rad, self.altitude_m, self.speed_mps = s.yaw_rad, s.altitude_m, s.airspeed_mps
        self.engaged = False

    def fly(self, view: SeatView) -> np.ndarray:
        if not self.engaged and self.threatened(view):
            self.engaged = True
        if self.engaged:
            return super().fly(view)
        return _straight_and_level(self, view)


class AcePilot(PursuitExpert):
    """The pursuit expert with sharper gun tracking: the same tactics, with the lateral
    pointing gain at ``LATERAL_POINTING_GAIN_PER_S`` (the expert's: 0.5), the pitch one at
    ``PITCH_POINTING_GAIN_PER_S`` (1.2), the whole aileron while tracking (the expert's
    0.35, chosen to keep the sideslip of fast rolls down, cost it most of its shots), and
    fine tracking in the present lift plane (``FINE_PLANE_BANK_DEG``; the expert rolls the
    lift vector towards the demand, which in head-on passes let the nose drift off).

    Why a pilot of its own and not new defaults: ``autopilot`` is the opponent every policy
    of the project is measured against, and its figures must keep meaning the same thing.
    Measured against it (the 100 held-out starts of ``flightcombat eval``, 180 s, every reset
    on a fresh executive, bdd94cb): the ace wins 76 (all by the gun), loses 7 (one by its own
    over-g), draws 17; against the shipped clone (``policy:models/bc_opponent.pt``) it wins 66
    (9 by the gun), loses 5 (one by its own stall), draws 29. At c2dcae8 (the flaps of the
    fight before still down at a reset) 79-8-13 and 68-0-32. Before that: the
    expert against itself won 13, lost 10, drew 77; the ace won 76-5-19 against it, 58 (6 by
    the gun; the expert: 62, none) against the clone, and 99 and 100 of 100 against
    ``straight`` and ``level_turn``. The gains were searched one at
    a time on 20-40 engagements: the aileron limit alone took the expert from 2 to 10 kills
    in 40, the pitch gain to 18, the lateral gain (0.8-1.6 all alike) to 27-30. The in-plane
    tracking came last (before it: 71-9-20 against the expert, 65-4-31 against the clone on
    these starts); on 280 fights each of seed blocks no evaluation uses it won 220 of them
    against the expert where the ace before it won 208, and 198 against the clone where 192.
    """

    name = "ace"
    LATERAL_POINTING_GAIN_PER_S = 1.2
    PITCH_POINTING_GAIN_PER_S = 2.0
    TRACKING_AILERON_LIMIT = 1.0
    #: Fine tracking in the present lift plane (``GuidanceConfig.fine_plane_bank_deg``).
    FINE_PLANE_BANK_DEG = 20.0

    def configure(self, config: AutopilotConfig) -> AutopilotConfig:
        g = config.guidance
        guidance = dataclasses.replace(
            g, pitch_pointing_gain_per_s=self.PITCH_POINTING_GAIN_PER_S,
            fine_plane_bank_deg=self.FINE_PLANE_BANK_DEG,
            pointing=dataclasses.replace(g.pointing, kp=self.LATERAL_POINTING_GAIN_PER_S))
        pursuit = dataclasses.replace(config.pursuit,
                                      tracking_aileron_limit=self.TRACKING_AILERON_LIMIT)
        return dataclasses.replace(config, guidance=guidance, pursuit=pursuit)


class ExtendingAcePilot(AcePilot):
    """The ace, and a way out of the defensive circle: held for ``CIRCLE_ESCAPE_AFTER_S`` with
    the opponent inside ``CIRCLE_RANGE_M`` behind its wing line and the opponent's nose
    within ``CIRCLE_MAX_ATTACKER_ATA_DEG`` of it (a circle neither pilot's rules leave: 180 s
    of 6-7 g with no shot either way), it extends for ``EXTEND_S``, wings level along its
    track, nose ``EXTEND_DIVE_DEG`` low, full burner, and then flies the ace's rules again,
    which turn it back into a head-on merge, where the ace's kills are. During the extension
    its mode is ``"extend"``, which a tactics layer sees as no mode, and a tactic's offsets
    change nothing but the pull cap.

    Measured (the 100 held-out starts of seed blocks 3-5 no evaluation uses, then the standard
    blocks; docs/f16_td3_log.md, "A way out of the defensive circle"): against the shipped
    clone it turns draws into wins (alone on block 5: 74-1-25 where the ace 65-2-33; on 40
    defensive starts of block 4: 31-0-9 where 23-3-14), against the expert it is shot down a
    little more often on the way out (block 5: 78-9-13 where 79-10-11; the main job's tactics
    policy on it over blocks 0-2: 230 of 300 against the autopilot where 239, 229 of 300
    against the clone where 210). It is therefore a pilot of its own and not the ace's
    default.
    """

    name = "ace_extend"
    #: The defensive circle: the opponent inside this range, behind our wing line, its nose
    #: within ``CIRCLE_MAX_ATTACKER_ATA_DEG`` of us (not yet a threat's 30 deg, not a merge).
    CIRCLE_RANGE_M = 1500.0
    CIRCLE_MAX_ATTACKER_ATA_DEG = 60.0
    #: After this long in such a circle the pilot extends out of it ...
    CIRCLE_ESCAPE_AFTER_S = 8.0
    #: ... for this long: wings level along its track, the nose this far down, full burner;
    #: then its rules again, which turn it back into a head-on merge (where its kills are).
    EXTEND_S = 18.0
    EXTEND_DIVE_DEG = 10.0
    #: Since when the circle has lasted, and until when the extension runs (reset per episode).
    _circle_since_s: float | None = None
    _extend_until_s: float | None = None

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self._circle_since_s = None
        self._extend_until_s = None

    def _expert_aim(self, view: SeatView) -> tuple[str, Aim]:
        t = view.time_s
        if self._extend_until_s is not None and t < self._extend_until_s:
            return "extend", along_track(view, -self.EXTEND_DIVE_DEG * DEG_TO_RAD)
        g, tg = view.geometry, view.target_geometry
        in_circle = (g.range_m < self.CIRCLE_RANGE_M and g.gun_angle_rad > 0.5 * math.pi
                     and tg.ata_rad < self.CIRCLE_MAX_ATTACKER_ATA_DEG * DEG_TO_RAD)
        if not in_circle:
            self._circle_since_s = None
        elif self._circle_since_s is None:
            self._circle_since_s = t
        elif t - self._circle_since_s > self.CIRCLE_ESCAPE_AFTER_S:
            self._extend_until_s = t + self.EXTEND_S
            self._circle_since_s = None
        return super()._expert_aim(view)

    def throttle_command(self, mode: str) -> float | None:
        return FULL_BURNER_CMD if mode == "extend" else None


class DownhillAcePilot(ExtendingAcePilot):
    """``ace_extend``, fighting downhill: above ``DOWNHILL_STAGES``' altitudes the aim of
    lead and lag pursuit is tilted down (25 deg above 3.5 km, 10 deg above 2 km), so that
    the fight sinks to 2-4 km and stays there; merges, gun tracking, breaks, the extension
    and the protections are ``ace_extend``'s, and a tactic's climb offset adds to the tilt.

    Why: the shipped clone (``policy:models/bc_opponent.pt``) loses mostly by breaking
    itself, by over-g (it pulls past 10 g in lead pursuit, at 200-370 m/s CAS, most often
    220-260) or at the hard deck, and the F-16 can only pull 10 g above about corner speed.
    Fought at 5-7 km, where two equal pursuers drift, the fight bleeds to 130-200 m/s CAS,
    where the clone cannot over-stress, and ends in two circles of head-on passes, drawn.
    Lower, the engine gives more of the energy back and the clone flies fast enough to
    break.

    Measured alone against the clone on the 100 starts of each of seed blocks 3-8 (no
    evaluation uses them; 180 s, the starts of ``flightcombat eval``): 483 of 600 won
    (80 / 81 / 83 / 75 / 85 / 79) where ``ace_extend`` 460 (71 / 81 / 73 / 77 / 82 / 76).
    The stages were chosen on blocks 7-8 without the limit on a target above us (91 and 75;
    one stage, 15 deg above 2.5 km: 89 and 78; on block 7 10 deg: 87, 20 deg: 85, 30 deg
    above 2 km: 80, a climb of 20 deg instead: 47). Without that limit the rule won 506 of
    the 600, but killed only 40 of the standard block's 100 ``straight`` targets and 41
    ``level_turn`` ones (with it, on block 3: 98 and 99). Against the expert on block 7:
    70-8-22 where ``ace_extend`` 69-13-18; on the standard block alone 68-6-26 where
    ``ace_extend`` 74-10-16, and against the clone 80-1-19 where 80-2-18. A pilot of its
    own, as the extension is.
    """

    name = "ace_downhill"
    #: (altitude above which (m), tilt of the lead and lag aims (deg)), highest first.
    DOWNHILL_STAGES: tuple[tuple[float, float], ...] = ((3500.0, -25.0), (2000.0, -10.0))
    #: The modes whose aim the downhill rule tilts (not the merge and the gun: their aim is
    #: the gun's; not the break: it must face the attacker).
    DOWNHILL_MODES = ("lead", "lag")
    #: ... and only while the target is less than this far above us: one that does not
    #: follow us down (flying straight, or a level turn) must be climbed to (figures in the
    #: class docstring).
    TARGET_ABOVE_LIMIT_M = 300.0

    def _expert_aim(self, view: SeatView) -> tuple[str, Aim]:
        mode, aim = super()._expert_aim(view)
        altitude_m = view.own.altitude_m
        if (mode in self.DOWNHILL_MODES
                and view.target.altitude_m < altitude_m + self.TARGET_ABOVE_LIMIT_M):
            for above_m, tilt_deg in self.DOWNHILL_STAGES:
                if altitude_m > above_m:
                    return mode, tilted_up(aim, tilt_deg * DEG_TO_RAD)
        return mode, aim


class AdaptiveAcePilot(DownhillAcePilot):
    """The ace until the target is seen pulling past ``OVERSTRESS_SEEN_G``; from then on, to
    the end of the fight, ``ace_downhill`` (the extension and the downhill rule). The expert
    holds its 7 g (never past 8.6 g in 40 fights against the main job), the clone overshoots
    it (past 9 g in 35 of those 40): against the expert this is the ace, whose figures the
    extension and the downhill rule cost; against the clone a pilot that makes it fly fast
    and break itself.

    Measured under the main job's tactics weights on seed blocks 4 / 7 / 8 (no evaluation
    uses them): against the expert 79 / 86 / 78 of 100, the same fights as the ace's (the
    switch never went off); against the clone 81 / 75 / 77 where the ace 72 / 76 / 74.
    At 8.5 g the expert set it off in some fights (blocks 0-2: 238 of 300 where the ace
    242).
    """

    name = "ace_adaptive"
    #: A target seen above this load factor over-stresses: fight it downhill.
    OVERSTRESS_SEEN_G = 8.8
    _overstress_seen = False

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self._overstress_seen = False

    def _expert_aim(self, view: SeatView) -> tuple[str, Aim]:
        if view.target.load_factor_g > self.OVERSTRESS_SEEN_G:
            self._overstress_seen = True
        if self._overstress_seen:
            return super()._expert_aim(view)
        # The ace's rules alone: the extension's circle timer starts with the switch.
        return AcePilot._expert_aim(self, view)


class SplitSAcePilot(AdaptiveAcePilot):
    """``ace_adaptive`` with the nose pointed faster in pitch (``PITCH_POINTING_GAIN_PER_S``,
    the ace's 2.0 raised to 3.0) and, once the target has been seen past
    ``OVERSTRESS_SEEN_G``, a split-S in place of the break: threatened above
    ``SPLIT_S_MIN_ALTITUDE_M`` (an opponent behind us, inside 3 km, its nose on us), the nose
    goes ``SPLIT_S_DIVE_DEG`` down along our track instead of at the attacker.

    Why: the shipped clone holds full aft stick most of the fight (73 % of its steps on seed
    block 3) and over-stresses when a full-stick pull meets a high calibrated airspeed,
    nearly always pulling out of a steep dive (53 of its 58 over-g's there with the nose
    more than 30 deg low in the last 3 s; a median 229 m/s CAS). A chaser that follows a
    split-S dives that steeply. The expert holds its 7 g and shoots a
    target diving straight ahead: before the switch the break stays the ace's (a split-S
    from the first threat took the clone to 519 of 600 on seed blocks 3-8 with the faster
    pitch pointing, but the expert to 72 / 76 on blocks 3 / 4 where 78 / 76), so against the
    expert this is the ace with the faster pitch pointing.

    Measured under the main job's tactics weights, against the clone, on seed blocks no
    evaluation uses: 500 of 600 won on blocks 3-8 where ``ace_adaptive`` 469, and 238 of 300
    on blocks 9-11 where 229; then on the evaluation's blocks 0-2, 234 of 300 where 232, and
    243 of 300 against the expert where 242 (docs/f16_td3_log.md, "A split-S for an opponent that
    over-stresses").
    """

    name = "ace_split_s"
    PITCH_POINTING_GAIN_PER_S = 3.0
    #: Above this altitude a threatened pilot dives away (below it, the floor is too near
    #: for its pull-out and the chaser's: the ace's break).
    SPLIT_S_MIN_ALTITUDE_M = 2500.0
    #: The dive's flight-path aim below the horizon.
    SPLIT_S_DIVE_DEG = 60.0

    def _expert_aim(self, view: SeatView) -> tuple[str, Aim]:
        mode, aim = super()._expert_aim(view)
        if (mode == "break" and self._overstress_seen
                and view.own.altitude_m > self.SPLIT_S_MIN_ALTITUDE_M):
            return "break", along_track(view, -self.SPLIT_S_DIVE_DEG * DEG_TO_RAD)
        return mode, aim


class DragAcePilot(SplitSAcePilot):
    """``ace_split_s``, dragging a threat out beyond gun range: threatened (an opponent behind
    us, inside 3 km, its nose on us) while the attacker is still beyond ``DRAG_MIN_RANGE_M``
    and we are above ``DRAG_MIN_ALTITUDE_M``, it runs, the nose ``DRAG_DIVE_DEG`` down along
    its track at full burner (mode ``"extend"``), instead of breaking; inside that range, or
    once the threat is gone, its rules are ``ace_split_s``'s. The run is a probe before the
    opponent is known: an attacker seen faster than ``FAST_SEEN_CAS_MPS`` (or past
    ``OVERSTRESS_SEEN_G``) is no expert, and is dragged out at every threat; one that follows
    at the expert's speed limit (``EXPERT_MAX_CAS_MPS``, within ``EXPERT_CAP_BAND_MPS``) for
    ``EXPERT_CAP_DWELL_S`` is the expert, and from then on the fight is ``ace_split_s``'s. In
    the first ``PROBE_AFTER_S`` of a fight there is no probe (a defensive start's opening
    threat gets the break).

    Why: a chaser that follows the run at full power builds speed, and the shipped clone
    (``policy:models/bc_opponent.pt``), which holds no speed limit, reaches 390-460 m/s CAS
    in the longer runs and breaks itself pulling out (run at every threat, it lost 264 of 400
    fights on seed blocks 3-6 by its over-g, where against ``ace_split_s`` 222). The
    expert holds its 320 m/s CAS limit (never past 323 m/s in 100 such fights; the clone dwells
    inside 312-326 m/s for at most 4.3 s on its way through it, the expert a median 19 s),
    keeps its distance and is not broken by a run: run at every threat, the expert's
    defensive starts went from 54 of 75 won to 27 (40 draws, 6 flown out of the arena).

    Measured under the main job's tactics weights on seed blocks no evaluation uses (100
    fights each, 180 s): against the clone 521 of 600 on blocks 3-8 where ``ace_split_s``
    500, and 250 of 300 on blocks 9-11 where 238; against the expert 488 of 600 where 491,
    and 243 of 300 where 244 (docs/f16_td3_log.md, "Dragging a threat out beyond gun range").
    The speed tell is the expert's own configured limit: an opponent that holds some other
    limit is never told apart, and is run from at every threat after the first 20 s.

    The figures above, and those of the pilots it builds on, were measured on the clone
    before 98c8ab8, whose health and ammunition inputs saturated once shots were fired.
    Against the clone as it learned, blocks 3-6: 311 of 400, where ``ace_split_s`` 303
    (docs/f16_td3_log.md, "Inputs the clone never saw").
    """

    name = "ace_drag"
    #: The run lasts while the attacker is beyond this range: the gun's (1,200 m on the f16).
    DRAG_MIN_RANGE_M = 1200.0
    #: ... and while we are above this altitude: the pull-out must clear the floor.
    DRAG_MIN_ALTITUDE_M = 1500.0
    #: The run's flight-path aim below the horizon (full burner).
    DRAG_DIVE_DEG = 10.0
    #: The expert's speed limit (m/s CAS), and the band about it a chaser held at that limit
    #: sits in, and for how long while we run, to be the expert.
    EXPERT_MAX_CAS_MPS = PursuitConfig.max_cas_mps
    EXPERT_CAP_BAND_MPS = (EXPERT_MAX_CAS_MPS - 8.0, EXPERT_MAX_CAS_MPS + 6.0)
    EXPERT_CAP_DWELL_S = 4.0
    #: A target seen faster than this holds no such limit: dragged out at every threat.
    FAST_SEEN_CAS_MPS = 330.0
    #: No probe before this far into a fight.
    PROBE_AFTER_S = 20.0
    _fast_seen = False
    _capped_seen = False
    _cap_dwell_s = 0.0
    _last_time_s: float | None = None

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self._fast_seen = False
        self._capped_seen = False
        self._cap_dwell_s = 0.0
        self._last_time_s = None

    def _expert_aim(self, view: SeatView) -> tuple[str, Aim]:
        t = view.time_s
        dt_s = 0.0 if self._last_time_s is None else t - self._last_time_s
        self._last_time_s = t
        cas_mps = view.target.calibrated_airspeed_mps
        if cas_mps > self.FAST_SEEN_CAS_MPS:
            self._fast_seen = True
        mode, aim = super()._expert_aim(view)
        min_range_m, min_altitude_m = self._drag_limits()
        if (mode != "break" or view.geometry.range_m <= min_range_m
                or view.own.altitude_m <= min_altitude_m):
            self._cap_dwell_s = 0.0
            return mode, aim
        if not (self._fast_seen or self._overstress_seen):
            if self._capped_seen or t < self.PROBE_AFTER_S:
                return mode, aim
            low, high = self.EXPERT_CAP_BAND_MPS
            self._cap_dwell_s = self._cap_dwell_s + dt_s if low <= cas_mps <= high else 0.0
            if self._cap_dwell_s >= self.EXPERT_CAP_DWELL_S:
                self._capped_seen = True  # held at the expert's limit: the expert
                return mode, aim
        return "extend", along_track(view, -self.DRAG_DIVE_DEG * DEG_TO_RAD)

    def _drag_limits(self) -> tuple[float, float]:
        """(range (m), altitude (m)) down to which the run lasts."""
        return self.DRAG_MIN_RANGE_M, self.DRAG_MIN_ALTITUDE_M


class LowAcePilot(DragAcePilot):
    """``ace_drag``, told the clone sooner and fighting it lower: a target whose roll rate
    changes by more than ``ROLL_JERK_SEEN_RPS`` within ``ROLL_JERK_WINDOW_S`` (one decision
    at the env's 10 Hz) sets the over-stress switch (the clone rules: the downhill fight, the
    extension, the split-S, the run at every threat), as a pull past ``OVERSTRESS_SEEN_G``
    does; and after the switch the lead and lag aims are tilted down lower
    (``DOWNHILL_STAGES``: 25 deg above 2.5 km, 15 deg above 1.5 km, where ``ace_drag`` tilts
    25 deg above 3.5 km and 10 deg above 2 km).

    Why: against the clone as it learned (since 98c8ab8) its over-stress comes late, and a
    fight taken lower ends more often with it at the hard deck or broken pulling out. With
    the clone known from the first second (a scratch oracle) and these stages, the main
    job's weights won 675 of 800 fights on seed blocks 3-10 where ``ace_drag`` 638. The
    clone's aileron is a network's, and jerks: in the first 5 s of 44 of 100 fights (block
    3) its roll rate changed by more than 0.5 rad/s in one 0.1 s decision. The expert's roll
    loop never did in 100 whole fights (its largest 0.486 rad/s).

    The tell is a roll acceleration, so that it means the same at any decision rate: the
    roll rate now against the newest one seen at least ``ROLL_JERK_WINDOW_S`` before, the
    threshold scaled up with that span where decisions are further apart. At 10 Hz that is
    the last decision's and the threshold itself; at 20 Hz the one two decisions back.

    Measured under the main job's tactics weights, against the clone, 100 fights of 180 s a
    block: 324 of 400 on blocks 3-6 (chosen there; ``ace_drag`` 311), 335 on blocks 7-10
    (327) and 317 on blocks 11-14 (305); against the expert 319 of 400 on blocks 3-6 (320)
    and 330 on blocks 7-10 (330).
    The lower stages without the new tell: 318 on blocks 3-6; the tell with ``ace_drag``'s
    stages: 310 (docs/f16_td3_log.md, "Where the clone's damage is dealt ...").
    """

    name = "ace_low"
    DOWNHILL_STAGES: tuple[tuple[float, float], ...] = ((2500.0, -25.0), (1500.0, -15.0))
    #: A target roll rate changing by more than this (rad/s) within ``ROLL_JERK_WINDOW_S``
    #: (5.5 rad/s^2) is no expert: the clone rules from then on.
    ROLL_JERK_SEEN_RPS = 0.55
    ROLL_JERK_WINDOW_S = 0.1
    #: Tolerance on the window, for decision times that are sums of floating-point steps.
    _WINDOW_TOLERANCE_S = 1e-6

    def __init__(self, config: AutopilotConfig | None = None, dt_s: float | None = None) -> None:
        super().__init__(config, dt_s)
        #: (time (s), the target's roll rate (rad/s)): the newest seen a window ago, and on.
        self._target_roll_rates: list[tuple[float, float]] = []

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self._target_roll_rates = []

    def _roll_jerk_seen(self, time_s: float, roll_rate_rps: float) -> bool:
        """Whether the target's roll rate changed past the tell since the newest rate seen
        at least a window ago; keeps that rate and the ones after it for the next call."""
        history = self._target_roll_rates
        window_s = self.ROLL_JERK_WINDOW_S - self._WINDOW_TOLERANCE_S
        then = next((i for i in range(len(history) - 1, -1, -1)
                     if time_s - history[i][0] >= window_s), None)
        seen = False
        if then is not None:
            then_s, then_rps = history[then]
            span = max(1.0, (time_s - then_s - self._WINDOW_TOLERANCE_S)
                       / self.ROLL_JERK_WINDOW_S)
            seen = abs(roll_rate_rps - then_rps) > self._roll_jerk_threshold_rps(time_s) * span
            del history[:then]
        history.append((time_s, roll_rate_rps))
        return seen

    def _roll_jerk_threshold_rps(self, time_s: float) -> float:
        """The tell's roll-rate change (rad/s per ``ROLL_JERK_WINDOW_S``) at ``time_s``."""
        return self.ROLL_JERK_SEEN_RPS

    def _expert_aim(self, view: SeatView) -> tuple[str, Aim]:
        if self._roll_jerk_seen(view.time_s, view.target.roll_rate_rps):
            self._overstress_seen = True
        return super()._expert_aim(view)


class DeepDragAcePilot(LowAcePilot):
    """``ace_low``, running deeper from an opponent it knows for no expert: once the target
    has given itself away (seen past ``OVERSTRESS_SEEN_G`` or ``FAST_SEEN_CAS_MPS``, or the
    roll tell) before a decision, that decision's run from a threat lasts down to
    ``KNOWN_DRAG_MIN_ALTITUDE_M`` and in to ``KNOWN_DRAG_MIN_RANGE_M`` (``ace_drag``'s run:
    1,500 m and 1,200 m, the gun's range). Before that, and against the expert, whom the
    tells did not take for the clone on blocks 0-10 (its fights came out the same; in 8 of
    1,000 recorded fights of blocks 11-20 it pulled to 8.80-8.94 g and set the switch), it
    is ``ace_low``.

    Why: the clone breaks itself chasing us. In the last 10 s of its over-g's it is behind
    us in 53 % of the decisions, at ~300 m/s CAS: the run builds its speed, and it
    over-stresses pulling in the merge that follows. A run that goes on lower and closer
    builds more of it. The clone shoots less than the expert does (on blocks 3-6 ``ace_low``
    lost 10 of 400 fights to it, 31 to the expert), so running on into the gun's outer
    range costs little against it.

    Measured under the main job's tactics weights, 100 fights of 180 s a block, against the
    clone: 334 of 400 on blocks 3-6 (chosen there; ``ace_low`` 324), 343 on blocks 7-10
    (335) and 329 on blocks 11-14 (317); against the expert 319 of 400 on blocks 3-6 (319)
    and 330 on blocks 7-10 (330). Run so from every threat, known or not, it won 1,016 of
    those 1,200 against the clone but 633 of 800 against the expert (649): the expert
    shoots a target that runs inside 1,200 m (docs/f16_td3_log.md, "Running deeper from the
    clone").
    """

    name = "ace_deep"
    #: Once the opponent is known for no expert, the run lasts down to this altitude (m) ...
    KNOWN_DRAG_MIN_ALTITUDE_M = 1000.0
    #: ... and in to this range (m).
    KNOWN_DRAG_MIN_RANGE_M = 900.0
    _known_at_decision = False

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self._known_at_decision = False

    def _expert_aim(self, view: SeatView) -> tuple[str, Aim]:
        # What was known before this decision: its own tells count from the next one.
        self._known_at_decision = self._fast_seen or self._overstress_seen
        return super()._expert_aim(view)

    def _drag_limits(self) -> tuple[float, float]:
        if self._known_at_decision:
            return self.KNOWN_DRAG_MIN_RANGE_M, self.KNOWN_DRAG_MIN_ALTITUDE_M
        return super()._drag_limits()


class CloseThreatAcePilot(DeepDragAcePilot):
    """``ace_deep``, taking an opponent it knows for no expert for a threat only inside
    ``KNOWN_THREAT_RANGE_M`` (2 km; the pursuit's ``threat_range_m``, 3 km, before that and
    against the expert): between 2 and 3 km such an opponent pointing at us is pursued, not
    broken from, run from or split-S'd away from.

    Why: against the clone every reaction to a threat at 2-3 km gave up the fight that
    breaks it. Known for no expert, it won 355 of 400 fights on seed blocks 3-6 with the
    threat at 2 km (``ace_deep`` 334), 352 at 2.5 km, 340 at 1.5 km, and 300 at 4 km (with 20
    crashes of ours where 3); its draws fell from 171 of 1,200 to 110 (blocks 3-14), and its
    wins rose at the hard deck (345 where 308), by over-g (477 where 461) and by the gun (230
    where 224).

    Measured under the main job's tactics weights, 100 fights of 180 s a block, against the
    clone: 355 of 400 on blocks 3-6 (chosen there), 360 on blocks 7-10 (``ace_deep`` 343) and
    352 on blocks 11-14 (329): 1,067 of 1,200 (88.9 %) where 1,006; against the expert, whom
    the tells did not take for the clone on these blocks, 319 of 400 on blocks 3-6 and 330
    on blocks 7-10, the same fights as ``ace_deep``'s (docs/f16_td3_log.md, "Pursuing a
    known clone inside 3 km").
    """

    name = "ace_close"
    #: Once the opponent is known for no expert, it is a threat only inside this range (m).
    KNOWN_THREAT_RANGE_M = 2000.0

    def _threat_range_m(self) -> float:
        if self._known_at_decision:
            return self.KNOWN_THREAT_RANGE_M
        return super()._threat_range_m()


class EarlyTellAcePilot(CloseThreatAcePilot):
    """``ace_close``, told the clone sooner: in a fight's first ``EARLY_TELL_S`` the roll
    tell takes a change of ``EARLY_ROLL_JERK_SEEN_RPS`` (0.48 rad/s in 0.1 s; later, and in
    ``ace_low``, 0.55).

    Why: every rule since ``ace_deep`` acts only once the clone is known, and with the clone
    known from the first second (a scratch oracle) ``ace_close``'s rules won 369 of 400 on
    seed blocks 3-6 where the tells it has won 355. The expert's roll loop jerks least early
    in a fight: in 1,000 fights (blocks 11-20) its largest change in the first 20 s was
    0.440 rad/s (0.462 over whole fights; 0.486 the largest in 2,100). The clone's first 10 s
    pass 0.48 in 217 of 400 fights (blocks 11-14), where 0.55 in 150.

    Measured under the main job's tactics weights, 100 fights of 180 s a block: against the
    clone 362 of 400 on blocks 3-6 (``ace_close`` 355), 363 on blocks 7-10 (360) and 362 on
    blocks 11-14 (352): 1,087 of 1,200 (90.6 %) where 1,067; against the expert 319 on
    blocks 3-6 and 330 on blocks 7-10, ``ace_close``'s fights. The env's scripted
    ``level_turn`` rolls into its turn fast enough to set the early tell: on blocks 0-2 it
    was killed 296 times in 300 where 297 (docs/f16_td3_log.md, "Pursuing a known clone
    inside 3 km").
    """

    name = "ace_early"
    #: In a fight's first this many seconds ...
    EARLY_TELL_S = 20.0
    #: ... the roll tell takes this change of the target's roll rate (rad/s in 0.1 s).
    EARLY_ROLL_JERK_SEEN_RPS = 0.48

    def _roll_jerk_threshold_rps(self, time_s: float) -> float:
        start_s = self._first_time_s if self._first_time_s is not None else time_s
        if time_s - start_s < self.EARLY_TELL_S:
            return self.EARLY_ROLL_JERK_SEEN_RPS
        return super()._roll_jerk_threshold_rps(time_s)


class SustainedPullAcePilot(EarlyTellAcePilot):
    """``ace_early``, with a third tell: a target held past ``SUSTAINED_PULL_G`` (7.5 g) for
    ``SUSTAINED_PULL_S`` (2.5 s, not necessarily at once) within the last
    ``SUSTAINED_PULL_WINDOW_S`` (5 s) sets the over-stress switch, as a pull past
    ``OVERSTRESS_SEEN_G`` or the roll tell does. It counts from the decision it is seen on.

    Why: the expert's pull is its g limit, 7 g, and its loops overshoot that only for moments;
    the shipped clone holds its stick aft and sits past 7.5 g for seconds without ever passing
    8.8 g or jerking its roll. With the clone known from the first second (a scratch oracle)
    ``ace_early``'s rules won 97 of the standard block's 100 fights where it wins 87; 7 of its
    13 lost or drawn fights there had the clone known after 100 s or never. In recordings of
    1,000 expert fights (blocks 11-20) no window held 2.5 s past 7.5 g; in 400 clone fights
    (blocks 11-14), the clone was known within 60 s in 331 of them where 306 without this tell.

    Measured under the main job's tactics weights, 100 fights of 180 s a block, against the
    clone: 363 of 400 on blocks 3-6 (``ace_early`` 362), 362 on 7-10 (363) and 369 on 11-14
    (362): 1,094 of 1,200 (91.2 %) where 1,087; against the expert the same fights as
    ``ace_early``'s on blocks 0-10 (docs/f16_td3_log.md, "A held pull tells the clone").
    """

    name = "ace_pull"
    #: A target past this load factor ...
    SUSTAINED_PULL_G = 7.5
    #: ... for this long in all ...
    SUSTAINED_PULL_S = 2.5
    #: ... within this long is no expert: the clone rules from then on.
    SUSTAINED_PULL_WINDOW_S = 5.0
    #: Tolerance on the sums of decision steps (floating point).
    _PULL_TOLERANCE_S = 1e-6

    def __init__(self, config: AutopilotConfig | None = None, dt_s: float | None = None) -> None:
        super().__init__(config, dt_s)
        #: The decision times (s) in the window at which the target was past the pull.
        self._pulled_at_s: list[float] = []

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self._pulled_at_s = []

    def _sustained_pull_seen(self, time_s: float, load_factor_g: float) -> bool:
        """Whether the target has been past the pull for the tell's time within the window,
        this decision included (each decision counts one decision step)."""
        pulled = self._pulled_at_s
        if load_factor_g > self.SUSTAINED_PULL_G:
            pulled.append(time_s)
        window_s = self.SUSTAINED_PULL_WINDOW_S - self._PULL_TOLERANCE_S
        while pulled and time_s - pulled[0] > window_s:
            pulled.pop(0)
        return len(pulled) * self.autopilot.dt_s >= self.SUSTAINED_PULL_S - self._PULL_TOLERANCE_S

    def _expert_aim(self, view: SeatView) -> tuple[str, Aim]:
        if self._sustained_pull_seen(view.time_s, view.target.load_factor_g):
            self._overstress_seen = True
        return super()._expert_aim(view)


#: The maneuver library by opponent name (``flightcombat.envs.OPPONENTS`` registers them).
MANEUVERS: dict[str, type[AutopilotPilot]] = {
    "ap_straight": StraightPilot,
    "ap_level_turn": LevelTurnPilot,
    "climb": ClimbPilot,
    "break_turn": BreakTurnPilot,
    "autopilot": PursuitExpert,
    "ace": AcePilot,
    "ace_extend": ExtendingAcePilot,
    "ace_downhill": DownhillAcePilot,
    "ace_adaptive": AdaptiveAcePilot,
    "ace_split_s": SplitSAcePilot,
    "ace_drag": DragAcePilot,
    "ace_low": LowAcePilot,
    "ace_deep": DeepDragAcePilot,
    "ace_close": CloseThreatAcePilot,
    "ace_early": EarlyTellAcePilot,
    "ace_pull": SustainedPullAcePilot,
}

__all__ = [
    "MANEUVERS",
    "AcePilot",
    "AdaptiveAcePilot",
    "BreakTurnPilot",
    "DownhillAcePilot",
    "DragAcePilot",
    "ExtendingAcePilot",
    "TacticBias",
    "AutopilotPilot",
    "ClimbPilot",
    "LevelTurnPilot",
    "LowAcePilot",
    "DeepDragAcePilot",
    "CloseThreatAcePilot",
    "EarlyTellAcePilot",
    "SustainedPullAcePilot",
    "PursuitExpert",
    "SplitSAcePilot",
    "StraightPilot",
    "closure_schedule_mps",
]
