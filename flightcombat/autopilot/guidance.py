"""Guidance against an opponent: where to point the nose, and how hard to pull to get there.

Aim points (ENU, relative to own aircraft, from a ``SeatView``):

| law          | aims at                               | use                               |
|--------------|---------------------------------------|-----------------------------------|
| pure pursuit | the target                            | nose on the target (the gun line) |
| lead pursuit | the target + its velocity x lead time | cuts the corner of a turning or   |
|              |                                       | crossing target; closes range     |
| lag pursuit  | the target - its velocity x lag time  | stays outside the target's turn:  |
|              |                                       | kills closure, avoids overshoots  |
| gun solution | the line of sight (optionally         | tracking inside the gun envelope, |
|              | predicted), its rotation fed forward  | the nose on a moving target       |
| hold fire    | 3.5 deg under the target              | closing from afar: the automatic  |
|              | (``offset_aim``)                      | gun must not spend its rounds     |

Steering (:class:`Steering`) turns an aim into the inner loops' bank error and load factor
by *lift-vector placement*, in body axes (no Euler-angle singularity near the vertical):

1. the nose must rotate at ``omega = K e + I + omega_aim``: ``e`` the pointing error (a
   rotation vector nose -> aim), ``K`` per body axis (pitch quick, lateral slower: it
   needs a roll first), ``I`` a small integral (gun solution only, in ENU axes so that it
   does not roll with the aircraft), ``omega_aim`` the aim's own rotation, fed forward;
2. the velocity then needs ``a = V * omega x nose``, and the wings ``L = a + g * up``;
3. roll until ``L`` lies in the plane of symmetry above the canopy (bank error
   ``atan2(L_y, -L_z)``) and pull ``|L| / g``, less while the bank error is large ("roll,
   then pull").

Near the boresight while tracking (*fine tracking*), the lift vector may tilt at most
``fine_bank_deg`` from where the feedforward alone puts it: a degree of error must tilt the
wings a little, not swing them through 180 deg. A lift demand weaker than
``min_lift_for_roll_g`` scales the bank error down, so a small correction below the nose is
flown by unloading (gravity does it) instead of rolling inverted. Negative g is not asked
for there: a push mode was tried and dropped (the g loop overshoots pushes, -1 g gave -2.1 g
at 8 km, and the flip between pushing and rolling chattered at gun ranges). With
``fine_plane_bank_deg`` set (the ``ace``), fine tracking instead holds the present lift plane,
rolls at most that far and pulls or pushes along it: head-on passes, where the lift the
target's motion asks for is weak, kept the nose on that way. With
``tracking_rate_damping_s`` set, tracking's proportional term acts on the error predicted
that far ahead from the nose's measured rates (``e + tau * (omega_aim - omega_nose)``), a
derivative term that slows the nose before it swings through the aim.

Protections (:class:`Protections`), applied after any guidance:

- **ground avoidance**: when the height left above the hard deck is less than what a
  pull-up from the present dive would lose (rolling wings level, then a recovery-g circle)
  plus a margin, roll the lift vector up and pull, whatever the guidance wants; below the
  soft deck, aim points under the horizon are lifted to it;
- **low speed**: below ``low_energy_cas_mps`` aim points above the horizon are lowered to
  it; below ``low_speed_cas_mps`` the pull is capped (unload, let the nose fall);
- **g limit**: the inner loops clip every load factor (``InnerLoopConfig``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from flightcombat.autopilot.config import GuidanceConfig
from flightcombat.autopilot.pid import PID
from flightcombat.jsbsim_env.geometry import body_dcm, enu_to_body, line_of_sight_rate, nose_enu
from flightcombat.jsbsim_env.seat import SeatView
from flightcombat.jsbsim_env.simulator import AircraftState
from flightcombat.jsbsim_env.units import DEG_TO_RAD, STANDARD_GRAVITY_MPS2

G = STANDARD_GRAVITY_MPS2
#: Below this distance (m) an aim point is on top of us: no direction.
_MIN_AIM_DISTANCE_M = 1.0
#: Speeds below this (m/s) are treated as this in the kinematics.
_MIN_SPEED_MPS = 30.0


Vector = tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class Aim:
    """An aim point relative to own aircraft (ENU, m) and its velocity relative to it (m/s)."""

    rel_position_m: Vector
    rel_velocity_mps: Vector

    @property
    def distance_m(self) -> float:
        x, y, z = self.rel_position_m
        return math.sqrt(x * x + y * y + z * z)

    def direction(self) -> Vector:
        d = self.distance_m
        if d < _MIN_AIM_DISTANCE_M:
            return (0.0, 0.0, 0.0)
        x, y, z = self.rel_position_m
        return (x / d, y / d, z / d)

    def rotation_rate_rps(self) -> Vector:
        """Angular velocity of the direction to the aim point (ENU, rad/s): r x v / |r|^2."""
        return line_of_sight_rate(self.rel_position_m, self.rel_velocity_mps)


def _relative(view: SeatView) -> tuple[Vector, Vector, Vector]:
    o, t = view.own, view.target
    r = (t.east_m - o.east_m, t.north_m - o.north_m, t.up_m - o.up_m)
    v = (t.v_east_mps - o.v_east_mps, t.v_north_mps - o.v_north_mps, t.v_up_mps - o.v_up_mps)
    return r, v, (t.v_east_mps, t.v_north_mps, t.v_up_mps)


def pure_pursuit(view: SeatView) -> Aim:
    """Aim at the target itself."""
    r, v, _ = _relative(view)
    return Aim(r, v)


def lead_pursuit(view: SeatView, lead_s: float) -> Aim:
    """Aim where the target will be in ``lead_s`` seconds if it flies straight."""
    r, v, vt = _relative(view)
    return Aim((r[0] + vt[0] * lead_s, r[1] + vt[1] * lead_s, r[2] + vt[2] * lead_s), v)


def lag_pursuit(view: SeatView, lag_s: float) -> Aim:
    """Aim where the target was ``lag_s`` seconds ago (behind it, outside its turn)."""
    return lead_pursuit(view, -lag_s)


def gun_solution(view: SeatView, prediction_s: float) -> Aim:
    """The line of sight predicted ``prediction_s`` ahead (both flying straight): the nose
    put there now is on the target when the steering, which lags, gets it there."""
    r, v, _ = _relative(view)
    return Aim((r[0] + v[0] * prediction_s, r[1] + v[1] * prediction_s,
                r[2] + v[2] * prediction_s), v)


def offset_aim(aim: Aim, line_of_sight: Vector, min_angle_rad: float) -> Aim:
    """``aim``, or, if it lies within ``min_angle_rad`` of ``line_of_sight``, the line of
    sight turned down by that angle (in its vertical plane): the nose is kept just under the
    target, outside the gun cone, so that the automatic gun holds its fire.

    The offset is always "low": an offset that followed the aim's own drift (the relative
    motion) fed back into the steering and wound the tracking into a corkscrew.
    """
    lx, ly, lz = _unit(line_of_sight)
    ax, ay, az = aim.direction()
    if ax * lx + ay * ly + az * lz < math.cos(min_angle_rad):
        return aim
    # "Down" minus its share along the LOS (east, if the LOS is vertical).
    px, py, pz = lz * lx, lz * ly, lz * lz - 1.0
    if px * px + py * py + pz * pz < 1e-6:
        px, py, pz = 1.0, 0.0, 0.0
    px, py, pz = _unit((px, py, pz))
    cs, sn = math.cos(min_angle_rad), math.sin(min_angle_rad)
    d = max(aim.distance_m, _MIN_AIM_DISTANCE_M)
    return Aim(((lx * cs + px * sn) * d, (ly * cs + py * sn) * d, (lz * cs + pz * sn) * d),
               aim.rel_velocity_mps)


#: The steepest aim a tilt gives (rad): the vertical itself has no heading to keep.
_MAX_TILTED_ELEVATION_RAD = 80.0 * DEG_TO_RAD


def tilted_up(aim: Aim, angle_rad: float) -> Aim:
    """``aim`` turned up by ``angle_rad`` (down if negative) in its vertical plane, at the
    same distance, its elevation kept within +-80 deg: a tactic's vertical offset (a high or
    low yo-yo, a climbing break)."""
    x, y, z = aim.rel_position_m
    d = aim.distance_m
    h = math.hypot(x, y)
    if d < _MIN_AIM_DISTANCE_M or h < 1e-9:
        return aim
    lim = _MAX_TILTED_ELEVATION_RAD
    elevation = min(max(math.atan2(z, h) + angle_rad, -lim), lim)
    k = d * math.cos(elevation) / h
    return Aim((x * k, y * k, d * math.sin(elevation)), aim.rel_velocity_mps)


def _cross(a: Vector, b: Vector) -> Vector:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _scale(v: Vector, k: float) -> Vector:
    return (v[0] * k, v[1] * k, v[2] * k)


def _body_up_enu(state: AircraftState) -> Vector:
    """The body -z axis (through the canopy) in ENU."""
    m = body_dcm(state)
    # Row 3 of the NED -> body matrix is body z in NED; (n, e, d) -> (e, n, -d), negated.
    return (-m[7], -m[6], m[8])


def _unit(v: Vector) -> Vector:
    n = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    if n < 1e-12:
        return (0.0, 0.0, 0.0)
    return (v[0] / n, v[1] / n, v[2] / n)


@dataclass(slots=True)
class SteeringCommand:
    """A bank error (rad, + roll right) and a load factor (g) for the inner loops."""

    roll_error_rad: float
    load_factor_g: float
    angle_off_rad: float = 0.0


class Steering:
    """Lift-vector placement: an aim direction -> (bank error, load factor), see the module.

    The nose-rate command is a PI law per body axis (pitch and yaw components of the
    pointing error); the integrators run only while ``track`` is asked (the gun solution),
    where a steady error of a degree would keep the target out of a 2 deg gun cone, and are
    reset otherwise.
    """

    def __init__(self, config: GuidanceConfig, dt_s: float) -> None:
        self.config = config
        # One PI loop per ENU component of the pointing error (a rotation vector): the
        # integrators live in a frame that does not roll with the aircraft. Integrated in
        # body axes they were scrambled by every roll, and gun tracking became a corkscrew
        # (a 5 deg error chasing itself around the nose, 360 deg of roll every 8 s).
        self.pids = tuple(PID(config.pointing, dt_s) for _ in range(3))
        self._tracking = False

    def reset(self) -> None:
        for pid in self.pids:
            pid.reset()
        self._tracking = False

    def lift_command(self, state: AircraftState, lift_enu: Vector) -> SteeringCommand:
        """Roll and pull to produce a lift acceleration (ENU, m/s^2, gravity included)."""
        return self._from_body_lift(*enu_to_body(state, *lift_enu)[1:], angle_off=0.0)

    def point(self, state: AircraftState, aim: Aim, track: bool = False) -> SteeringCommand:
        """Steer the nose towards ``aim`` (its rotation fed forward); ``track`` integrates."""
        c = self.config
        if not track and self._tracking:
            for pid in self.pids:
                pid.reset()
        self._tracking = track
        nose = nose_enu(state)
        d = aim.direction()
        # Pointing error as a rotation vector nose -> aim, in ENU.
        cx = nose[1] * d[2] - nose[2] * d[1]
        cy = nose[2] * d[0] - nose[0] * d[2]
        cz = nose[0] * d[1] - nose[1] * d[0]
        sin_off = math.sqrt(cx * cx + cy * cy + cz * cz)
        cos_off = nose[0] * d[0] + nose[1] * d[1] + nose[2] * d[2]
        angle_off = math.atan2(sin_off, cos_off)
        if sin_off > 1e-9:
            k = angle_off / sin_off
            error = (cx * k, cy * k, cz * k)
        elif cos_off < 0.0:
            # Dead astern: any plane will do; pull through the canopy.
            error = _scale(_cross(nose, _body_up_enu(state)), -math.pi)
        else:
            error = (0.0, 0.0, 0.0)
        ff = c.rate_feedforward
        w_aim = aim.rotation_rate_rps()
        if track and angle_off < c.integrate_within_deg * DEG_TO_RAD:
            for pid, e in zip(self.pids, error, strict=True):
                pid.update(0.0, 0.0, error=e)
        elif not track:
            for pid in self.pids:
                pid.reset()
        # Integral and feedforward act in ENU; the proportional part in body axes, with
        # its own gain per axis: pitching the nose is the F-16's quick axis, moving it
        # sideways needs a roll first (and rolls are kept gentle), so it gets less.
        i_ff = tuple(pid.integral + ff * o for pid, o in zip(self.pids, w_aim, strict=True))
        _, ey, ez = enu_to_body(state, *error)
        _, iy, iz = enu_to_body(state, *i_ff)
        tau = c.tracking_rate_damping_s
        if track and tau > 0.0:
            # The error tau from now if the nose keeps its present rate (body q, r) while
            # the aim turns at its own: the pull eases before the nose arrives, not after
            # it has swung through (the pitch loop lags the demand by a few tenths of a s).
            _, wy_aim, wz_aim = enu_to_body(state, *w_aim)
            ey += tau * (ff * wy_aim - state.pitch_rate_rps)
            ez += tau * (ff * wz_aim - state.yaw_rate_rps)
        wy = c.pitch_pointing_gain_per_s * ey + iy
        wz = c.pointing.kp * ez + iz
        speed = max(state.airspeed_mps, _MIN_SPEED_MPS)
        # a = V * (omega x nose) = V * (0, wz, -wy) in body axes; then add gravity's share.
        _, uy, uz = enu_to_body(state, 0.0, 0.0, 1.0)
        ly, lz = speed * wz + G * uy, -speed * wy + G * uz
        if track and angle_off < c.fine_tracking_deg * DEG_TO_RAD:
            if c.fine_plane_bank_deg > 0.0:
                return self._fine_in_plane(ly, lz, angle_off)
            return self._fine(ly, lz, speed * iz + G * uy, -speed * iy + G * uz, angle_off)
        return self._from_body_lift(ly, lz, angle_off)

    def _fine(self, ly: float, lz: float, ly_ff: float, lz_ff: float, angle_off: float
              ) -> SteeringCommand:
        """Fine tracking: the lift vector stays within ``fine_bank_deg`` of where the
        feedforward alone puts it (the target's turn plus gravity), so that a correction of
        a degree tilts the wings a little instead of swinging them through 180 deg: small
        errors near the boresight made the lift-vector direction swing wildly (measured:
        180 deg of roll for a 3 deg error), each swing a new error."""
        c = self.config
        if math.hypot(ly_ff, lz_ff) < c.min_lift_for_roll_g * G:
            return self._from_body_lift(ly, lz, angle_off)
        ff_roll = math.atan2(ly_ff, -lz_ff)
        limit = c.fine_bank_deg * DEG_TO_RAD
        dev = math.remainder(math.atan2(ly, -lz) - ff_roll, 2.0 * math.pi)
        roll = ff_roll + min(max(dev, -limit), limit)
        # The pull is the demand's share along the chosen lift direction (never a push).
        n = max(0.0, (ly * math.sin(roll) - lz * math.cos(roll)) / G)
        return SteeringCommand(roll, n, angle_off)

    def _fine_in_plane(self, ly: float, lz: float, angle_off: float) -> SteeringCommand:
        """Fine tracking in the present lift plane (``fine_plane_bank_deg`` > 0): roll at most
        that far towards the demand, and pull (or push: the inner loops clip it) the demand's
        share along the wings' normal. Why: in a head-on pass the lift the target's motion
        asks for is weak and its direction swings, and :meth:`_fine` rolled towards it
        unloaded (measured: 90 deg of bank error at 1.2 g with the target 4 deg off at
        1,300 m, then 16 deg off at 430 m with no round fired); pitching in the plane keeps
        the nose on. Measured against the expert and the clone, 280 fights each on seed
        blocks no evaluation uses: the ace won 220 and 198 with it, 208 and 192 without."""
        limit = self.config.fine_plane_bank_deg * DEG_TO_RAD
        # Pulling (demand above the canopy) a roll to the right moves the nose right; pushing,
        # the same roll moves it left.
        roll = math.atan2(ly, max(abs(lz), G))
        if lz > 0.0:
            roll = -roll
        return SteeringCommand(min(max(roll, -limit), limit), -lz / G, angle_off)

    def _from_body_lift(self, ly: float, lz: float, angle_off: float) -> SteeringCommand:
        c = self.config
        lift_g = math.hypot(ly, lz) / G
        roll_error = math.atan2(ly, -lz)
        # Roll, then pull: the pull is scaled down while the lift vector is far from where
        # it must go; with it pointing away (a demand below the wings) the aircraft
        # unloads, and gravity moves the nose down.
        pull = lift_g * max(math.cos(roll_error), 0.0) ** c.roll_pull_exponent
        n = max(pull, min(lift_g, c.rolling_load_factor_g))
        # A lift demand weaker than min_lift_for_roll_g scales the bank error down: its
        # direction is ill-defined, and a small correction below the nose (gravity does it
        # once unloaded) must not roll the aircraft on its back.
        weak = min(1.0, lift_g / c.min_lift_for_roll_g)
        return SteeringCommand(roll_error * weak, n, angle_off)


class Protections:
    """Ground avoidance and the soft deck; see the module docstring."""

    def __init__(self, config: GuidanceConfig, floor_m: float, max_load_factor_g: float
                 ) -> None:
        self.config = config
        self.floor_m = floor_m
        self.max_load_factor_g = max_load_factor_g
        self.recovering = False

    def reset(self) -> None:
        self.recovering = False

    def pull_up_loss_m(self, state: AircraftState) -> float:
        """Height lost rolling wings level and pulling out of the present dive (m)."""
        c = self.config
        speed = max(state.airspeed_mps, _MIN_SPEED_MPS)
        gamma = math.asin(max(-1.0, min(1.0, state.v_up_mps / speed)))
        if gamma >= 0.0:
            return 0.0
        n = c.recovery_load_factor_g
        radius = speed * speed / (G * max(n - 1.0, 0.5))
        # Rolling the lift vector up takes time, flown along the dive.
        bank_off = abs(math.remainder(state.roll_rad, 2.0 * math.pi))
        roll_time = c.recovery_reaction_s + bank_off / c.recovery_roll_rate_rps
        return radius * (1.0 - math.cos(gamma)) - state.v_up_mps * roll_time

    def needs_recovery(self, state: AircraftState) -> bool:
        c = self.config
        height = state.altitude_m - self.floor_m
        if self.recovering:
            # Out of the dive, with the margin restored: hand back.
            self.recovering = not (state.v_up_mps > 0.0 and height > c.recovery_margin_m)
        else:
            self.recovering = height < c.recovery_margin_m + self.pull_up_loss_m(state)
        return self.recovering

    def recovery(self, state: AircraftState, steering: Steering) -> SteeringCommand:
        """Lift vector straight up, recovery g (a climb once the nose is above the horizon)."""
        c = self.config
        cmd = steering.lift_command(state, (0.0, 0.0, c.recovery_load_factor_g * G))
        cmd.load_factor_g = c.recovery_load_factor_g if state.v_up_mps < 0.0 else max(
            cmd.load_factor_g, 1.0)
        return cmd

    def low_speed(self, state: AircraftState, cmd: SteeringCommand) -> SteeringCommand:
        """Below ``low_speed_cas_mps`` the pull is capped at ``low_speed_load_factor_g``:
        the stall termination is at 60 m/s CAS, and a nose-high pull at the merge (the
        opponent above) bled one expert to it (measured)."""
        c = self.config
        if state.calibrated_airspeed_mps < c.low_speed_cas_mps:
            cap = c.low_speed_load_factor_g
            if state.pitch_rad > c.low_speed_nose_high_rad:
                cap = min(cap, c.low_speed_nose_high_load_factor_g)  # let the nose fall
            cmd.load_factor_g = min(cmd.load_factor_g, cap)
        return cmd

    def low_energy(self, state: AircraftState, aim: Aim) -> Aim:
        """Below ``low_energy_cas_mps``, aim points above the horizon are lowered to it:
        a slow climb after an opponent above ends in a stall (measured: two experts
        climbed a vertical fight to 12 km and one stalled at 60 m/s CAS)."""
        c = self.config
        if state.calibrated_airspeed_mps >= c.low_energy_cas_mps:
            return aim
        x, y, z = aim.rel_position_m
        if z <= 0.0:
            return aim
        return Aim((x, y, 0.0), (aim.rel_velocity_mps[0], aim.rel_velocity_mps[1], 0.0))

    def soft_deck(self, state: AircraftState, aim: Aim) -> Aim:
        """Below the soft deck, an aim point under the horizon is raised to it."""
        c = self.config
        if state.altitude_m - self.floor_m > c.soft_deck_m:
            return aim
        x, y, z = aim.rel_position_m
        if z >= 0.0:
            return aim
        return Aim((x, y, 0.0), (aim.rel_velocity_mps[0], aim.rel_velocity_mps[1], 0.0))


def bank_limit_rad(degrees: float) -> float:
    return degrees * DEG_TO_RAD
