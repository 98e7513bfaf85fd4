"""Autopilot gains and limits: dataclasses with the F-16 defaults, overridable from TOML.

The airframe profile carries them in its ``[autopilot]`` table (``aircraft/f16.toml``), one
sub-table per loop, each key a field below; the tuning that produced each value is recorded
in comments there and in the field docs here. :func:`autopilot_config` builds the config of a
profile, with :class:`~flightcombat.config.ConfigError` messages naming the bad key.

Units: angles in the TOML are degrees where the key says ``_deg``; gains are per SI unit
(per radian, per m/s, per g) as each field says.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from flightcombat.autopilot.pid import PIDGains
from flightcombat.config import ConfigError, check_range, from_dict
from flightcombat.jsbsim_env.profiles import AircraftProfile


def _bank_gains() -> PIDGains:
    # Roll-rate command (rad/s) per radian of bank error: a 0.4 s time constant on the last
    # degrees; the integrator (at most 0.3 rad/s) trims the overbanking of steep turns.
    return PIDGains(kp=2.5, ki=0.3, output_min=-3.5, output_max=3.5, integral_limit=0.3)


def _load_factor_gains() -> PIDGains:
    # Pull (aft stick, = -elevator action) per g of load-factor error, on top of the
    # scheduled feedforward; the error is scaled by the same schedule. Tuned on 1 -> 2, 3,
    # 5 g steps at 3-8 km, 200-280 m/s: 90 % rise in 0.5-0.9 s; overshoot 5-20 % at 2 g (the
    # FCS's own pitch-rate path), < 7 % from 3 g up. A derivative on Nz (0.02-0.08) did not
    # reduce the 2 g overshoot and was left out.
    return PIDGains(kp=0.08, ki=0.2)


def _sideslip_gains() -> PIDGains:
    # Rudder (+ yaws the nose left, raising beta) per radian of sideslip, sign applied in the
    # loop. Steady response of the f16 yaw channel: 0.1 rudder -> ~0.25 deg of beta (~0.7 s),
    # so kp = 3/rad uses ~5 % of the pedal per degree; the FCS yaw damper does the rest.
    return PIDGains(kp=3.0, ki=3.0, output_min=-0.5, output_max=0.5)


def _airspeed_gains() -> PIDGains:
    # Throttle command (0 idle, 0.5 military, 1 full burner) per m/s of airspeed error, about
    # the trimmed throttle. 10 m/s of error reaches full burner from a typical 0.4 trim.
    return PIDGains(kp=0.1, ki=0.02, output_min=0.0, output_max=1.0)


@dataclass(frozen=True)
class LoadFactorSchedule:
    """Elevator feedforward per g above 1, scheduled on calibrated airspeed.

    Measured on the f16 model: the aft stick that holds a 2 g pull after 2.5 s, wings level,
    full burner, at 3-8 km and 180-300 m/s (per g, then x 0.8 so that the PI loop closes the
    rest from below): the stick per g falls with dynamic pressure (~1/CAS^2 up to ~200 m/s
    CAS) and flattens above.
    """

    cas_mps: tuple[float, ...] = (130.0, 150.0, 175.0, 200.0, 225.0, 250.0, 300.0, 400.0)
    pull_per_g: tuple[float, ...] = (0.24, 0.16, 0.112, 0.08, 0.068, 0.068, 0.047, 0.027)
    #: The PI error is scaled by ``pull_per_g(cas) / pull_per_g(reference_cas_mps)``.
    reference_cas_mps: float = 200.0

    def __post_init__(self) -> None:
        if len(self.cas_mps) != len(self.pull_per_g) or len(self.cas_mps) < 2:
            raise ConfigError(
                "autopilot.inner.load_factor_schedule: cas_mps and pull_per_g must be lists of the"
                f" same length >= 2 (got {len(self.cas_mps)} and {len(self.pull_per_g)})"
            )
        if any(b <= a for a, b in zip(self.cas_mps, self.cas_mps[1:], strict=False)):
            raise ConfigError(
                "autopilot.inner.load_factor_schedule.cas_mps must increase strictly")
        for i, v in enumerate(self.pull_per_g):
            check_range(f"autopilot.inner.load_factor_schedule.pull_per_g[{i}]", v, 0.0, 2.0,
                        low_open=True)
        check_range("autopilot.inner.load_factor_schedule.reference_cas_mps",
                    self.reference_cas_mps, self.cas_mps[0], self.cas_mps[-1])


@dataclass(frozen=True)
class InnerLoopConfig:
    """The four inner loops and the limits they enforce whatever the outer loops ask."""

    bank: PIDGains = field(default_factory=_bank_gains)
    load_factor: PIDGains = field(default_factory=_load_factor_gains)
    load_factor_schedule: LoadFactorSchedule = field(default_factory=LoadFactorSchedule)
    sideslip: PIDGains = field(default_factory=_sideslip_gains)
    airspeed: PIDGains = field(default_factory=_airspeed_gains)
    #: Roll-rate limit (rad/s), and the roll acceleration the bank loop plans its stop with
    #: (rad/s^2): the braking curve sqrt(2 a |error|) caps the roll-rate command, so a roll
    #: ends where it should without a reversal of the aileron.
    max_roll_rate_rps: float = 2.0
    max_roll_accel_rps2: float = 2.0
    #: The bank loop's integrator runs only inside this bank error (rad, ~5 deg).
    bank_integrate_within_rad: float = 0.09
    #: The f16 FCS's roll rate per unit of aileron command (measured: 2.6 rad/s at 200 m/s,
    #: 8 km; 3.0 at 280 m/s, 3 km), fed forward; and aileron per rad/s of roll-rate error.
    roll_rate_per_aileron_rps: float = 2.8
    roll_rate_gain: float = 0.4
    #: Aileron slew-rate limit (per s), lowered linearly from ``roll_limit_start_g`` to
    #: ``aileron_slew_at_max_g_per_s`` at the g limit: on the f16 model a change of aileron
    #: moves the load factor by ~4.5 g per unit (its tailerons) until the FCS's pitch loop
    #: takes it out ~0.4 s later (measured: 0 -> 0.35 in one step, -1.6 g; a reversal to
    #: -0.35, +2.9 g). 8 g pulls ended in over-g terminations before these limits.
    aileron_slew_per_s: float = 1.2
    aileron_slew_at_max_g_per_s: float = 0.5
    #: The g limit of every command (chosen: 2.5 g inside the engagement's 10 g over-g
    #: termination, for the overshoot of a g step (~0.5 g) and the f16 model's roll-pitch
    #: coupling (up to +2 g when a fast roll is stopped); 8 g was tried and over-g'd).
    max_load_factor_g: float = 7.0
    #: Roll-g interconnect: aileron authority falls linearly from 1 at this load factor to
    #: ``roll_authority_at_max_g`` at the g limit (see ``InnerLoops.roll_authority``).
    roll_limit_start_g: float = 4.0
    roll_authority_at_max_g: float = 0.4
    #: ... and the g limit falls by this much per rad/s of roll rate, to no less than
    #: ``max_load_factor_g_rolling`` (measured: a 195 deg/s roll stopped while 7.5 g was
    #: asked reached 10.15 g).
    roll_rate_g_per_rps: float = 1.2
    max_load_factor_g_rolling: float = 3.5
    #: g onset (and offset) rate limit of the load-factor command, g/s (chosen; the real
    #: F-16 limits onset too): a 1 -> 7 g step at 300 m/s, 3 km, peaked at 8.1 g unlimited.
    g_onset_per_s: float = 10.0
    #: Push limit (chosen: the f16 FCS allows -3 g and the termination is at -4 g, but a
    #: -1 g push overshoots to -2.1 g at 8 km, 200 m/s (measured): its schedule is tuned on
    #: pulls, and pushes are only for small corrections).
    min_load_factor_g: float = -1.0
    #: Open the speedbrake when this much too fast (m/s) with the throttle at idle, close it
    #: again below ``speedbrake_close_error_mps`` (hysteresis, chosen).
    speedbrake_open_error_mps: float = 8.0
    speedbrake_close_error_mps: float = 3.0

    def __post_init__(self) -> None:
        check_range("autopilot.inner.max_roll_rate_rps", self.max_roll_rate_rps, 0.1, 10.0)
        check_range("autopilot.inner.max_roll_accel_rps2", self.max_roll_accel_rps2, 0.1, 100.0)
        check_range("autopilot.inner.roll_rate_per_aileron_rps", self.roll_rate_per_aileron_rps,
                    0.1, 20.0)
        check_range("autopilot.inner.bank_integrate_within_rad", self.bank_integrate_within_rad,
                    0.0, 3.2)
        check_range("autopilot.inner.roll_rate_gain", self.roll_rate_gain, 0.0, 5.0)
        check_range("autopilot.inner.aileron_slew_per_s", self.aileron_slew_per_s, 0.1, 100.0)
        check_range("autopilot.inner.aileron_slew_at_max_g_per_s", self.aileron_slew_at_max_g_per_s,
                    0.05, self.aileron_slew_per_s)
        check_range("autopilot.inner.max_load_factor_g", self.max_load_factor_g, 1.0, 9.0)
        check_range("autopilot.inner.roll_limit_start_g", self.roll_limit_start_g, 1.0,
                    self.max_load_factor_g)
        check_range("autopilot.inner.roll_authority_at_max_g", self.roll_authority_at_max_g,
                    0.05, 1.0)
        check_range("autopilot.inner.roll_rate_g_per_rps", self.roll_rate_g_per_rps, 0.0, 10.0)
        check_range("autopilot.inner.max_load_factor_g_rolling",
                    self.max_load_factor_g_rolling, 1.0, self.max_load_factor_g)
        check_range("autopilot.inner.g_onset_per_s", self.g_onset_per_s, 0.5, 100.0)
        check_range("autopilot.inner.min_load_factor_g", self.min_load_factor_g, -3.0, 1.0)
        check_range("autopilot.inner.speedbrake_open_error_mps", self.speedbrake_open_error_mps,
                    0.0, 100.0, low_open=True)
        check_range("autopilot.inner.speedbrake_close_error_mps", self.speedbrake_close_error_mps,
                    0.0, self.speedbrake_open_error_mps)


@dataclass(frozen=True)
class OuterLoopConfig:
    """Heading, altitude and vertical-speed loops (they command bank and load factor)."""

    #: Commanded turn rate per radian of heading error (1/s): a 2.5 s time constant on the
    #: last degrees of a turn (tuned: 90 deg changes settle in ~13 s, overshoot < 2 deg).
    heading_gain_per_s: float = 0.8
    #: Bank limit of heading changes (deg): 75 deg is ~3.9 g level, ~9 deg/s at 240 m/s.
    max_bank_deg: float = 75.0
    #: Vertical-speed command per metre of altitude error (1/s), and its limit (m/s).
    altitude_gain_per_s: float = 0.2
    max_vertical_speed_mps: float = 60.0
    #: Load factor per m/s of vertical-speed error (g per m/s), a PI loop.
    vertical_speed: PIDGains = field(
        default_factory=lambda: PIDGains(kp=0.06, ki=0.01, output_min=-3.0, output_max=3.0)
    )

    def __post_init__(self) -> None:
        check_range("autopilot.outer.heading_gain_per_s", self.heading_gain_per_s, 0.0, 5.0,
                    low_open=True)
        check_range("autopilot.outer.max_bank_deg", self.max_bank_deg, 5.0, 85.0)
        check_range("autopilot.outer.altitude_gain_per_s", self.altitude_gain_per_s, 0.0, 5.0,
                    low_open=True)
        check_range("autopilot.outer.max_vertical_speed_mps", self.max_vertical_speed_mps,
                    1.0, 300.0)


@dataclass(frozen=True)
class GuidanceConfig:
    """Steering by lift-vector placement, and the ground protections (see ``guidance``)."""

    #: Nose rotation rate (rad/s) per radian off the aim, per axis (pitch and yaw components):
    #: kp, and ki (used while tracking a gun solution only), with the integrator kept
    #: within ``integral_limit`` rad/s (~1.5 g at 300 m/s). Above ~15 deg off, kp asks more
    #: than the g limit: a max-rate turn.
    pointing: PIDGains = field(default_factory=lambda: PIDGains(
        kp=0.5, ki=0.1, output_min=-3.0, output_max=3.0, integral_limit=0.005))
    #: Proportional gain of the pitch axis of pointing (1/s): pitching is the quick axis
    #: (no roll needed first), so it gets more than the lateral ``pointing.kp``.
    pitch_pointing_gain_per_s: float = 1.2
    #: Fine tracking (gun solution, this close to the aim, deg): the lift vector may tilt
    #: at most ``fine_bank_deg`` from the feedforward's (target's turn + gravity).
    fine_tracking_deg: float = 6.0
    fine_bank_deg: float = 30.0
    #: Above 0, fine tracking holds the present lift plane instead: it rolls at most this
    #: far (deg) towards the demand and pulls or pushes the demand's share along the plane
    #: (see ``Steering.point``). The expert keeps 0: the ``ace`` flies 20.
    fine_plane_bank_deg: float = 0.0
    #: The pointing integrators run only this close to the aim (deg): an integrator zone.
    integrate_within_deg: float = 4.0
    #: Fraction of the aim direction's rotation rate fed forward (1 = full lead).
    rate_feedforward: float = 1.0
    #: While tracking (``track``), the pointing error of the proportional part is the one
    #: predicted this far ahead (s) from the nose's measured rotation: ``e + tau * (omega_aim
    #: - omega_nose)``. A derivative term: the nose is slowed before it reaches the aim
    #: instead of swinging through it. 0 (the default; every shipped pilot) leaves the law
    #: as it was (docs/f16_td3_log.md, "Where the time goes against the clone, and damped
    #: gun tracking").
    tracking_rate_damping_s: float = 0.0
    #: The pull is scaled by cos(bank error) ** this while rolling ("roll, then pull").
    roll_pull_exponent: float = 1.0
    #: Load factor kept while rolling (g): the wings still carry the aircraft.
    rolling_load_factor_g: float = 1.0
    #: Lift demands weaker than this (g) scale the bank error down (their direction is noise).
    min_lift_for_roll_g: float = 1.0
    #: Ground avoidance: recovery pull (g), extra height kept above the hard deck (m), the
    #: pilot's reaction time (s) and the roll rate used to size the roll to wings level.
    recovery_load_factor_g: float = 6.0
    recovery_margin_m: float = 600.0
    recovery_reaction_s: float = 1.0
    recovery_roll_rate_rps: float = 1.5
    #: Below this height above the hard deck (m), aim points under the horizon are raised.
    soft_deck_m: float = 1500.0
    #: Low-speed protection (chosen; the stall termination is at 60 m/s CAS): below
    #: ``low_energy_cas_mps`` no aim above the horizon; below ``low_speed_cas_mps`` the
    #: pull is capped at ``low_speed_load_factor_g``, or at the nose-high cap with the
    #: nose more than ``low_speed_nose_high_rad`` above the horizon.
    low_energy_cas_mps: float = 150.0
    low_speed_cas_mps: float = 110.0
    low_speed_load_factor_g: float = 1.0
    low_speed_nose_high_rad: float = 0.5
    low_speed_nose_high_load_factor_g: float = 0.3

    def __post_init__(self) -> None:
        w = "autopilot.guidance"
        check_range(f"{w}.pointing.kp", self.pointing.kp, 0.0, 10.0, low_open=True)
        check_range(f"{w}.pitch_pointing_gain_per_s", self.pitch_pointing_gain_per_s, 0.0, 10.0,
                    low_open=True)
        check_range(f"{w}.fine_tracking_deg", self.fine_tracking_deg, 0.0, 90.0)
        check_range(f"{w}.fine_bank_deg", self.fine_bank_deg, 0.0, 90.0)
        check_range(f"{w}.fine_plane_bank_deg", self.fine_plane_bank_deg, 0.0, 90.0)
        check_range(f"{w}.integrate_within_deg", self.integrate_within_deg, 0.0, 180.0)
        check_range(f"{w}.rate_feedforward", self.rate_feedforward, 0.0, 2.0)
        check_range(f"{w}.tracking_rate_damping_s", self.tracking_rate_damping_s, 0.0, 2.0)
        check_range(f"{w}.roll_pull_exponent", self.roll_pull_exponent, 0.0, 8.0)
        check_range(f"{w}.rolling_load_factor_g", self.rolling_load_factor_g, 0.0, 3.0)
        check_range(f"{w}.min_lift_for_roll_g", self.min_lift_for_roll_g, 0.0, 3.0, low_open=True)
        check_range(f"{w}.recovery_load_factor_g", self.recovery_load_factor_g, 2.0, 9.0)
        check_range(f"{w}.recovery_margin_m", self.recovery_margin_m, 0.0, 5000.0)
        check_range(f"{w}.recovery_reaction_s", self.recovery_reaction_s, 0.0, 5.0)
        check_range(f"{w}.recovery_roll_rate_rps", self.recovery_roll_rate_rps, 0.1, 5.0)
        check_range(f"{w}.soft_deck_m", self.soft_deck_m, 0.0, 10000.0)
        check_range(f"{w}.low_energy_cas_mps", self.low_energy_cas_mps, 0.0, 400.0)
        check_range(f"{w}.low_speed_cas_mps", self.low_speed_cas_mps, 0.0, 300.0)
        check_range(f"{w}.low_speed_nose_high_rad", self.low_speed_nose_high_rad, 0.0, 1.6)
        check_range(f"{w}.low_speed_nose_high_load_factor_g",
                    self.low_speed_nose_high_load_factor_g, 0.0, 9.0)
        check_range(f"{w}.low_speed_load_factor_g", self.low_speed_load_factor_g, 0.0, 9.0)


@dataclass(frozen=True)
class PursuitConfig:
    """The pursuit expert's tactics (see ``maneuvers.PursuitExpert``)."""

    #: Threat: an opponent behind us (off the nose by > 90 deg) inside this range (m) and
    #: pointing at us (its ATA on us below ``threat_ata_deg``) makes the expert break.
    threat_range_m: float = 3000.0
    threat_ata_deg: float = 30.0
    #: The merge: an opponent at an aspect above ``merge_min_aa_deg`` (coming at us)
    #: inside ``merge_range_m`` is met nose-on with the gun solution.
    merge_min_aa_deg: float = 120.0
    merge_range_m: float = 3000.0
    #: Inside this range (m) and angle off, the expert flies the gun solution.
    gun_mode_range_m: float = 1800.0
    gun_mode_angle_deg: float = 25.0
    #: Aileron authority while tracking (~60 deg/s of roll rate at 0.35): measured, rolls at
    #: 100+ deg/s in the gun solution built 3 deg of sideslip and dips of -1.5 g.
    tracking_aileron_limit: float = 0.35
    #: Prediction of the gun solution (s). 0: the LOS rate fed forward already leads the
    #: target; a 0.3 s straight-line prediction on top of it double-counted the lead and
    #: held the nose 2.7 deg ahead of a 4 g turning target (measured).
    gun_prediction_s: float = 0.0
    #: Hold fire beyond this range (m): the gun fires by itself whenever the target is in
    #: its 2 deg cone, and from 1200 m to 600 m its hits fade linearly to nothing, so a
    #: nose on the target from afar spends the 511 rounds (5 s of fire) for ~0.3 of a kill.
    #: Beyond it the expert keeps its aim ``hold_fire_offset_deg`` off the target (low,
    #: or on the lag side), outside the cone, and pulls the nose on inside it.
    open_fire_range_m: float = 700.0
    hold_fire_offset_deg: float = 3.5
    #: Lead pursuit outside gun mode: lead time = fraction x time to go, capped (s).
    lead_fraction: float = 0.5
    max_lead_s: float = 4.0
    #: Lag pursuit (aim ``lag_s`` behind the target) inside ``lag_range_m`` while in front
    #: of the target's wing line (AA above ``lag_min_aa_deg``) and turning.
    lag_range_m: float = 1500.0
    lag_min_aa_deg: float = 90.0
    lag_s: float = 1.5
    #: Hysteresis (deg) on leaving lag pursuit (chosen).
    mode_hysteresis_deg: float = 15.0
    #: Range the expert tries to hold behind its target (m): inside the gun's 600 m
    #: full-effect range, well outside its 150 m minimum.
    desired_range_m: float = 450.0
    #: Closure is flown on a braking curve: the overtake that idle power and the speedbrake
    #: can still take out before ``desired_range_m``, sqrt(2 a (R - R_d)), with ``a`` the
    #: deceleration they give (measured: 1.4 m/s^2 at 8 km / 280 m/s, 2.4 at 6 km, 3.9+ at
    #: 3 km; 2.0 chosen: a little overshoot up high, a little slow down low); within 100 m
    #: of the desired range, a linear law (``closure_gain_per_s``). Limits in m/s.
    braking_decel_mps2: float = 2.0
    closure_gain_per_s: float = 0.2
    max_overtake_mps: float = 120.0
    max_separation_rate_mps: float = 60.0
    #: The lowest speed the expert lets a fight take it to (m/s TAS).
    min_fight_speed_mps: float = 150.0
    #: Turning fights are flown at corner speed (m/s CAS): the slowest speed at which the g
    #: limit is available, hence the tightest, fastest turn. Measured on the f16 model:
    #: full aft stick gives ~6.8 g at 195 m/s CAS and the 8 g limit from ~220 m/s CAS.
    corner_cas_mps: float = 220.0
    #: Never faster than this (m/s CAS) or this Mach (chosen: the loops are verified stable
    #: to M 1.35 at 3-11 km; a target climbing on full burner reaches M 1.26).
    max_cas_mps: float = 320.0
    max_mach: float = 1.4
    #: Angle off the nose (deg) beyond which the fight counts as a turning fight.
    turning_angle_deg: float = 30.0

    def __post_init__(self) -> None:
        w = "autopilot.pursuit"
        check_range(f"{w}.lag_range_m", self.lag_range_m, 0.0, 20000.0)
        check_range(f"{w}.lag_min_aa_deg", self.lag_min_aa_deg, 0.0, 180.0)
        check_range(f"{w}.lag_s", self.lag_s, 0.0, 30.0)
        check_range(f"{w}.mode_hysteresis_deg", self.mode_hysteresis_deg, 0.0, 90.0)
        check_range(f"{w}.threat_range_m", self.threat_range_m, 0.0, 20000.0)
        check_range(f"{w}.threat_ata_deg", self.threat_ata_deg, 0.0, 180.0)
        check_range(f"{w}.merge_min_aa_deg", self.merge_min_aa_deg, 0.0, 180.0)
        check_range(f"{w}.merge_range_m", self.merge_range_m, 0.0, 20000.0)
        check_range(f"{w}.gun_mode_range_m", self.gun_mode_range_m, 100.0, 10000.0)
        check_range(f"{w}.gun_mode_angle_deg", self.gun_mode_angle_deg, 1.0, 90.0)
        check_range(f"{w}.tracking_aileron_limit", self.tracking_aileron_limit, 0.05, 1.0)
        check_range(f"{w}.gun_prediction_s", self.gun_prediction_s, 0.0, 3.0)
        check_range(f"{w}.open_fire_range_m", self.open_fire_range_m, 150.0, 5000.0)
        check_range(f"{w}.hold_fire_offset_deg", self.hold_fire_offset_deg, 0.0, 30.0)
        check_range(f"{w}.lead_fraction", self.lead_fraction, 0.0, 2.0)
        check_range(f"{w}.max_lead_s", self.max_lead_s, 0.0, 30.0)
        check_range(f"{w}.desired_range_m", self.desired_range_m, 150.0, 1200.0)
        check_range(f"{w}.braking_decel_mps2", self.braking_decel_mps2, 0.1, 50.0)
        check_range(f"{w}.closure_gain_per_s", self.closure_gain_per_s, 0.0, 5.0)
        check_range(f"{w}.max_overtake_mps", self.max_overtake_mps, 0.0, 500.0)
        check_range(f"{w}.max_separation_rate_mps", self.max_separation_rate_mps, 0.0, 500.0)
        check_range(f"{w}.min_fight_speed_mps", self.min_fight_speed_mps, 60.0, 300.0)
        check_range(f"{w}.corner_cas_mps", self.corner_cas_mps, 80.0, 400.0)
        check_range(f"{w}.max_cas_mps", self.max_cas_mps, self.corner_cas_mps, 500.0)
        check_range(f"{w}.max_mach", self.max_mach, 0.3, 2.0)
        check_range(f"{w}.turning_angle_deg", self.turning_angle_deg, 0.0, 180.0)


@dataclass(frozen=True)
class AutopilotConfig:
    inner: InnerLoopConfig = field(default_factory=InnerLoopConfig)
    outer: OuterLoopConfig = field(default_factory=OuterLoopConfig)
    guidance: GuidanceConfig = field(default_factory=GuidanceConfig)
    pursuit: PursuitConfig = field(default_factory=PursuitConfig)


def autopilot_config(profile: AircraftProfile | None = None) -> AutopilotConfig:
    """The autopilot config of ``profile`` (its ``[autopilot]`` table over the defaults)."""
    table = {} if profile is None else profile.extra.get("autopilot", {})
    where = f"{profile.source or profile.name}: autopilot" if profile is not None else "autopilot"
    try:
        return from_dict(AutopilotConfig, table, where)
    except ConfigError:
        raise
    except ValueError as exc:  # a PIDGains check (it is generic, so it raises ValueError)
        raise ConfigError(f"{where}: {exc}") from exc


def replace(config: AutopilotConfig, **changes) -> AutopilotConfig:
    """A copy with top-level fields replaced (a convenience for experiments and tests)."""
    return dataclasses.replace(config, **changes)
