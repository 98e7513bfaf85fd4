"""One JSBSim flight model, wrapped: SI units, an exact ENU frame, cached property nodes.

Every reset runs on a freshly loaded executive (``FGFDMExec``, ~10 ms to build and load):
JSBSim's own reset (~0.1 ms) keeps history that no property can clear (the kinematic FCS
components' positions, the initial-condition object's derived values), and a seeded 180 s
fight amplified it into another outcome depending on the fights flown before. A fresh
executive costs ~1-2% of an engagement's flight (``benchmarks/env_speed.py``).

Trim: JSBSim's trim routine costs ~11 ms, too slow for every reset. A profile with
``trim = true`` gets a :class:`TrimTable` instead: JSBSim's own trim solved once per process
on a grid over the profile's envelope (altitude x speed), then interpolated bilinearly at
each reset. Interpolated trim holds level flight to within ~60 ft over 60 s with fixed
controls (measured), about what the exact trim gives.

Every value that leaves this module is in metres, m/s, radians, seconds or g.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

# JSBSim prints its banner and model loading chatter unless told not to before the first
# executive is created.
os.environ.setdefault("JSBSIM_DEBUG", "0")

import jsbsim  # noqa: E402

from flightcombat.jsbsim_env.geodesy import EnuFrame  # noqa: E402
from flightcombat.jsbsim_env.profiles import AircraftProfile  # noqa: E402
from flightcombat.jsbsim_env.units import (  # noqa: E402
    DEG_TO_RAD,
    FT_TO_M,
    M_TO_FT,
    RAD_TO_DEG,
)

#: JSBSim's default integration rate for these models (Hz).
DEFAULT_SIM_RATE_HZ = 120.0

#: Properties read into :class:`AircraftState` at every decision step, in this order.
_STATE_PROPERTIES = (
    "position/lat-geod-rad",
    "position/long-gc-rad",
    "position/h-sl-ft",
    "position/h-agl-ft",
    "velocities/v-north-fps",
    "velocities/v-east-fps",
    "velocities/v-down-fps",
    "attitude/phi-rad",
    "attitude/theta-rad",
    "attitude/psi-rad",
    "velocities/vt-fps",
    "velocities/vc-fps",
    "velocities/mach",
    "aero/alpha-rad",
    "aero/beta-rad",
    "accelerations/Nz",
    "velocities/p-rad_sec",
    "velocities/q-rad_sec",
    "velocities/r-rad_sec",
    "simulation/sim-time-sec",
)

_CONTROL_PROPERTIES = (
    "fcs/speedbrake-cmd-norm",
    "fcs/elevator-cmd-norm",
    "fcs/rudder-cmd-norm",
    "fcs/aileron-cmd-norm",
)


@dataclass(slots=True)
class AircraftState:
    """Kinematic state of one aircraft, SI units, positions in the arena's ENU frame.

    Attitude (roll, pitch, yaw) is relative to the local level frame under the aircraft;
    yaw is the true heading, clockwise from north. ``altitude_m`` is above mean sea level.
    """

    east_m: float = 0.0
    north_m: float = 0.0
    up_m: float = 0.0
    v_east_mps: float = 0.0
    v_north_mps: float = 0.0
    v_up_mps: float = 0.0
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    yaw_rad: float = 0.0
    altitude_m: float = 0.0
    altitude_agl_m: float = 0.0
    airspeed_mps: float = 0.0
    calibrated_airspeed_mps: float = 0.0
    mach: float = 0.0
    alpha_rad: float = 0.0
    beta_rad: float = 0.0
    load_factor_g: float = 0.0
    roll_rate_rps: float = 0.0
    pitch_rate_rps: float = 0.0
    yaw_rate_rps: float = 0.0
    lat_rad: float = 0.0
    lon_rad: float = 0.0
    time_s: float = 0.0
    finite: bool = True

    @property
    def position_enu_m(self) -> tuple[float, float, float]:
        return (self.east_m, self.north_m, self.up_m)

    @property
    def velocity_enu_mps(self) -> tuple[float, float, float]:
        return (self.v_east_mps, self.v_north_mps, self.v_up_mps)

    def copy(self) -> AircraftState:
        return AircraftState(*(getattr(self, f) for f in self.__slots__))


@dataclass(frozen=True, slots=True)
class InitialCondition:
    """Where and how an aircraft starts: position in the arena's ENU frame, level flight."""

    east_m: float
    north_m: float
    altitude_m: float
    heading_rad: float
    speed_mps: float
    roll_rad: float = 0.0


class TrimError(RuntimeError):
    """JSBSim could not trim the model at a point of the profile's envelope."""


class TrimTable:
    """Level-flight trim (alpha, throttle, pitch trim, roll) on a fine altitude x speed grid.

    Each grid node is solved with JSBSim's own trim routine (``do_trim(1)``, full trim) the
    first time a reset needs it (~11 ms), then cached for the process; a reset interpolates
    bilinearly between the four nodes around its condition. Interpolation over coarse grids
    is not good enough: over 1.7 km x 27 m/s cells the pitch-trim error climbs or sinks the
    aircraft 100-280 m in a minute, so the default spacing is 250 m x 5 m/s.

    The roll angle matters: off the equator the Coriolis force needs a small bank (~2 mrad at
    37 deg N, 240 m/s) to fly straight; without it the spiral mode takes the aircraft down
    500 m in a minute.

    Solved nodes are also kept on disk (``$FLIGHTCOMBAT_CACHE_DIR``, default
    ``~/.cache/flightcombat``), keyed by the JSBSim version, the model file's hash, the rate,
    the arena origin and the grid: filling the table over a whole envelope costs ~10 s, which
    every new process (a rollout worker, a test run) would otherwise pay again.

    Each node is solved on a freshly loaded executive (~5 ms more than the trim itself): a
    trim on an executive that trimmed other points first lands up to ~1e-14 away, and a 180 s
    dogfight amplifies that into another fight, so a table filled in another order (another
    process, a cache written by a run that needed other nodes first) changed evaluation
    figures by several wins in 100. A node is now the same bits whatever was solved before it
    and whether it came from the cache (tested), so a seeded engagement flies the same fight
    on any machine with the same JSBSim.
    """

    def __init__(self, profile: AircraftProfile, frame: EnuFrame, sim_rate_hz: float) -> None:
        self._profile = profile
        self._sim_rate_hz = sim_rate_hz
        self._frame = frame
        env = profile.envelope
        self.altitude_origin_m = env.altitude_min_m
        self.speed_origin_mps = env.speed_min_mps
        self.altitude_step_m = env.trim_altitude_step_m
        self.speed_step_mps = env.trim_speed_step_mps
        self.nodes: dict[tuple[int, int], tuple[float, float, float, float]] = {}
        self._cache_file = _trim_cache_file(profile, frame, sim_rate_hz)
        self._load_cache()

    def _load_cache(self) -> None:
        if self._cache_file is None or not self._cache_file.is_file():
            return
        try:
            data = json.loads(self._cache_file.read_text())
            self.nodes = {
                (int(i), int(j)): tuple(float(x) for x in v)  # type: ignore[misc]
                for i, j, *v in data["nodes"]
                if len(v) == 4
            }
        except (OSError, ValueError, KeyError, TypeError):
            self.nodes = {}  # a damaged cache is only a slower start

    def _save_cache(self) -> None:
        if self._cache_file is None:
            return
        try:
            self._cache_file.parent.mkdir(parents=True, exist_ok=True)
            tmp = self._cache_file.with_suffix(f".{os.getpid()}.tmp")
            rows = [[i, j, *v] for (i, j), v in sorted(self.nodes.items())]
            tmp.write_text(json.dumps({"nodes": rows}))
            os.replace(tmp, self._cache_file)
        except OSError:
            pass  # read-only home: keep the table in memory only

    def fill_envelope(self) -> int:
        """Solve every node the profile's envelope can touch; returns how many there are."""
        env = self._profile.envelope
        n_alt = math.ceil((env.altitude_max_m - env.altitude_min_m) / self.altitude_step_m)
        n_speed = math.ceil((env.speed_max_mps - env.speed_min_mps) / self.speed_step_mps)
        for i in range(n_alt + 1):
            for j in range(n_speed + 1):
                self._node(i, j)
        return (n_alt + 1) * (n_speed + 1)

    def _node(self, i: int, j: int) -> tuple[float, float, float, float]:
        values = self.nodes.get((i, j))
        if values is None:
            # A fresh executive per node: a trim leaves state behind (FCS and integrator
            # history) that neither a reset nor the next trim clears.
            values = self.nodes[(i, j)] = self._solve(
                _load_executive(self._profile, 1.0 / self._sim_rate_hz),
                self.altitude_origin_m + i * self.altitude_step_m,
                self.speed_origin_mps + j * self.speed_step_mps,
            )
            self._save_cache()
        return values

    def _solve(
        self, fdm: jsbsim.FGFDMExec, altitude_m: float, speed_mps: float
    ) -> tuple[float, float, float, float]:
        profile, frame = self._profile, self._frame
        fdm["ic/lat-geod-rad"] = frame.lat0_rad
        fdm["ic/long-gc-rad"] = frame.lon0_rad
        fdm["ic/h-sl-ft"] = altitude_m * M_TO_FT
        fdm["ic/vt-fps"] = speed_mps * M_TO_FT
        fdm["ic/gamma-deg"] = 0.0
        fdm["ic/phi-deg"] = 0.0
        fdm["ic/beta-deg"] = 0.0
        fdm["ic/psi-true-deg"] = 0.0
        fdm.reset_to_initial_conditions(0)
        fdm["propulsion/set-running"] = -1
        fdm["gear/gear-cmd-norm"] = 0.0
        try:
            fdm.do_trim(1)
        except Exception as exc:  # JSBSim raises a bare TrimFailureException
            raise TrimError(
                f"JSBSim could not trim {profile.jsbsim_model!r} for level flight at"
                f" {altitude_m:.0f} m, {speed_mps:.0f} m/s: {exc}. Start inside the"
                f" profile's [envelope] ({profile.source or profile.name})."
            ) from exc
        return (
            fdm["aero/alpha-rad"],
            fdm["fcs/throttle-cmd-norm"],
            fdm["fcs/pitch-trim-cmd-norm"],
            fdm["attitude/phi-rad"],
        )

    def lookup(self, altitude_m: float, speed_mps: float) -> tuple[float, float, float, float]:
        """(alpha_rad, throttle_cmd, pitch_trim_cmd, roll_rad) for level flight."""
        x = (altitude_m - self.altitude_origin_m) / self.altitude_step_m
        y = (speed_mps - self.speed_origin_mps) / self.speed_step_mps
        i, j = math.floor(x), math.floor(y)
        fx, fy = x - i, y - j
        v00, v01 = self._node(i, j), self._node(i, j + 1)
        v10, v11 = self._node(i + 1, j), self._node(i + 1, j + 1)
        w00, w01, w10, w11 = (1 - fx) * (1 - fy), (1 - fx) * fy, fx * (1 - fy), fx * fy
        return tuple(  # type: ignore[return-value]
            w00 * a + w01 * b + w10 * c + w11 * d
            for a, b, c, d in zip(v00, v01, v10, v11, strict=True)
        )


#: Initial-condition properties a reset writes.
_IC_PROPERTIES = (
    "ic/lat-geod-rad",
    "ic/long-gc-rad",
    "ic/h-sl-ft",
    "ic/phi-rad",
    "ic/theta-rad",
    "ic/psi-true-rad",
    "ic/u-fps",
    "ic/v-fps",
    "ic/w-fps",
    "ic/p-rad_sec",
    "ic/q-rad_sec",
    "ic/r-rad_sec",
)

#: The atmosphere's wind, zeroed after each reset's run_ic (see Simulator.reset).
_WIND_PROPERTIES = (
    "atmosphere/wind-north-fps",
    "atmosphere/wind-east-fps",
    "atmosphere/wind-down-fps",
)
#: Unintegrated passes after the wind is zeroed: alpha, then the FCS and the forces, then
#: the load factor take one pass each to reach values free of the old wind (measured).
_SETTLE_PASSES = 3

#: Where trim tables are cached between processes (see TrimTable); "off" disables it.
TRIM_CACHE_ENV = "FLIGHTCOMBAT_CACHE_DIR"
#: Bumped when a node's solution changes, so caches of the old solver are not read.
#: 2: each node on a fresh executive (1 solved them all on one, in the order needed).
TRIM_CACHE_VERSION = 2


def _trim_cache_file(profile: AircraftProfile, frame: EnuFrame, sim_rate_hz: float) -> Path | None:
    root = os.environ.get(TRIM_CACHE_ENV) or str(Path.home() / ".cache" / "flightcombat")
    if root == "off":
        return None
    model_dir = Path(jsbsim.get_default_root_dir()) / "aircraft" / profile.jsbsim_model
    model_file = model_dir / f"{profile.jsbsim_model}.xml"
    digest = hashlib.sha256()
    try:
        digest.update(model_file.read_bytes())
    except OSError:
        return None  # a model from elsewhere: no cache rather than a wrong one
    env = profile.envelope
    key = (
        TRIM_CACHE_VERSION,
        jsbsim.__version__,
        profile.jsbsim_model,
        sim_rate_hz,
        frame.lat0_rad,
        frame.lon0_rad,
        env.altitude_min_m,
        env.speed_min_mps,
        env.trim_altitude_step_m,
        env.trim_speed_step_mps,
    )
    digest.update(repr(key).encode())
    return Path(root) / f"trim-{profile.jsbsim_model}-{digest.hexdigest()[:16]}.json"


def _load_executive(profile: AircraftProfile, dt_s: float) -> jsbsim.FGFDMExec:
    fdm = jsbsim.FGFDMExec(None)
    fdm.set_debug_level(0)
    fdm.disable_output()
    try:
        loaded = fdm.load_model(profile.jsbsim_model)
    except Exception as exc:  # JSBSim raises BaseError subclasses with the reason
        loaded, reason = False, f": {exc}"
    else:
        reason = ""
    if not loaded:
        raise ValueError(
            f"JSBSim could not load model {profile.jsbsim_model!r}{reason}"
            f" (profile {profile.source or profile.name}); use a model shipped in"
            f" {os.path.join(fdm.get_root_dir(), 'aircraft')}"
        )
    fdm.set_dt(dt_s)
    return fdm


#: Trim tables are shared by the simulators of a process, per (model, envelope, rate, origin).
_TRIM_CACHE: dict[tuple, TrimTable] = {}


class Simulator:
    """One aircraft: a reusable JSBSim executive with SI, ENU-frame state.

    Args:
        profile: the airframe profile (model name, envelope, limits, gun).
        frame: the arena's ENU frame; the executive's geodetic position is set from it.
        sim_rate_hz: JSBSim integration rate (default 120 Hz, the models' own).
    """

    def __init__(
        self, profile: AircraftProfile, frame: EnuFrame, sim_rate_hz: float = DEFAULT_SIM_RATE_HZ
    ) -> None:
        self.profile = profile
        self.frame = frame
        self.dt_s = 1.0 / sim_rate_hz
        self._trim_throttle = 0.0
        self._trim_pitch = 0.0
        self.state = AircraftState()
        self.trim_table: TrimTable | None = None
        if profile.trim:
            key = (
                profile.jsbsim_model,
                profile.envelope,
                self.dt_s,
                frame.lat0_rad,
                frame.lon0_rad,
            )
            table = _TRIM_CACHE.get(key)
            if table is None:
                table = _TRIM_CACHE[key] = TrimTable(profile, frame, sim_rate_hz)
            self.trim_table = table
        env = profile.envelope
        self.reset(InitialCondition(0.0, 0.0, env.altitude_min_m, 0.0, env.speed_min_mps))

    def _bind(self, fdm: jsbsim.FGFDMExec) -> None:
        """Make ``fdm`` this simulator's executive: bind the property nodes read and written
        on the hot path (a node lookup by name costs ~1 us; a bound accessor ~0.1 us)."""
        profile = self.profile
        self._fdm = fdm
        manager = fdm.get_property_manager()

        def node(name: str) -> jsbsim.FGPropertyNode:
            n = manager.get_node(name, False)
            if n is None:
                raise ValueError(f"model {profile.jsbsim_model!r} has no property {name!r}")
            return n

        self._state_getters = tuple(node(p).get_double_value for p in _STATE_PROPERTIES)
        self._control_setters = tuple(node(p).set_double_value for p in _CONTROL_PROPERTIES)
        # Multi-engine models (the f15 has two) have one throttle per engine; the reset
        # zeroes them all, so one command drives every engine.
        n_engines = fdm.get_propulsion().get_num_engines()
        self._throttle_setters = tuple(
            node(f"fcs/throttle-cmd-norm[{i}]").set_double_value for i in range(n_engines)
        )
        self._pitch_trim_setter = node("fcs/pitch-trim-cmd-norm").set_double_value
        self._ic_setters = {name: node(name).set_double_value for name in _IC_PROPERTIES}
        self._wind_setters = tuple(node(p).set_double_value for p in _WIND_PROPERTIES)
        self._speedbrake_pos = node("fcs/speedbrake-pos-norm").get_double_value
        self._throttle_pos = node("fcs/throttle-pos-norm").get_double_value
        self._run = fdm.run
        self._has_gear_control = manager.get_node("fcs/gear-control", False) is not None

    # -- reset --------------------------------------------------------------------------
    def reset(self, ic: InitialCondition) -> AircraftState:
        """Place the aircraft at ``ic``, engine running, gear up, trimmed if the profile asks."""
        # Geodetic point under the ENU position at the start altitude (the ellipsoid normal
        # tilts away from the origin's up axis by ~0.16 mrad per km).
        lat, lon, _ = self.frame.enu_to_geodetic(ic.east_m, ic.north_m, ic.altitude_m)
        alpha_rad, throttle, pitch_trim, roll_trim = 0.0, 0.0, 0.0, 0.0
        if self.trim_table is not None:
            alpha_rad, throttle, pitch_trim, roll_trim = self.trim_table.lookup(
                ic.altitude_m, ic.speed_mps
            )
        roll = ic.roll_rad + roll_trim
        # Level flight with bank phi and alpha needs tan(theta) = cos(phi) tan(alpha).
        theta = math.atan(math.cos(roll) * math.tan(alpha_rad))
        speed_fps = ic.speed_mps * M_TO_FT
        ic_values = (
            ("ic/lat-geod-rad", lat),
            ("ic/long-gc-rad", lon),
            ("ic/h-sl-ft", ic.altitude_m * M_TO_FT),
            ("ic/phi-rad", roll),
            ("ic/theta-rad", theta),
            ("ic/psi-true-rad", ic.heading_rad),
            ("ic/u-fps", speed_fps * math.cos(alpha_rad)),
            ("ic/v-fps", 0.0),
            ("ic/w-fps", speed_fps * math.sin(alpha_rad)),
            ("ic/p-rad_sec", 0.0),
            ("ic/q-rad_sec", 0.0),
            ("ic/r-rad_sec", 0.0),
        )
        self._trim_throttle = throttle
        self._trim_pitch = pitch_trim
        # A reset must not depend on what the executive flew before (same seed, same fight),
        # and JSBSim's reset keeps history: the initial-condition object derives each value
        # from those it held before, some FCS states survive it, and its kinematic components
        # (the f16's flaps, speedbrake, surface positions) keep their last position, which no
        # property can write (measured: the flaps of a fight that ended slow came down at the
        # next start, and a seeded fight's outcome depended on the fight flown before it). So
        # every reset runs on an executive that has never been reset: ~10 ms to load, against
        # ~1 s of flight per 180 s engagement.
        self._bind(_load_executive(self.profile, self.dt_s))
        fdm = self._fdm
        set_ic = self._ic_setters
        for name, value in ic_values:
            set_ic[name](value)
        fdm.reset_to_initial_conditions(0)
        # The reset zeroes every fcs/*-cmd-norm: controls go in after it.
        fdm["propulsion/set-running"] = -1
        self._gear_up()
        self._pitch_trim_setter(pitch_trim)
        self.set_controls(throttle, 0.0, 0.0, 0.0, 0.0)
        fdm.run_ic()
        # The initial-condition object keeps the wind as the difference of two velocities
        # it re-derives at every write, so the writes above leave a round-off wind (~1e-13
        # ft/s, mostly down) that run_ic hands to the atmosphere (on a reused executive it
        # depended on the flights before). The arena has no wind: zero it where the model
        # reads it, then let the derived values settle without integrating: each pass
        # carries it one stage on (alpha, the FCS, the forces, the load factor).
        for set_wind in self._wind_setters:
            set_wind(0.0)
        fdm.suspend_integration()
        for _ in range(_SETTLE_PASSES):
            fdm.run()
        fdm.resume_integration()
        return self.read_state()

    def _gear_up(self) -> None:
        # Commanding the gear up is not enough: it then takes seconds to retract, with drag,
        # and an executive that trimmed before starts with it already up. Set the position
        # too, so every reset starts from the same clean configuration.
        fdm = self._fdm
        fdm["gear/gear-cmd-norm"] = 0.0
        fdm["gear/gear-pos-norm"] = 0.0
        if self._has_gear_control:
            fdm["fcs/gear-control"] = 0.0

    @property
    def trim_throttle_cmd(self) -> float:
        """Throttle command that held level flight at the last reset's condition."""
        return self._trim_throttle

    # -- controls and stepping ------------------------------------------------------------
    def set_controls(
        self, throttle: float, speedbrake: float, elevator: float, rudder: float, aileron: float
    ) -> None:
        """Write the five normalised JSBSim commands (no clipping here: see ``actions``)."""
        for set_throttle in self._throttle_setters:
            set_throttle(throttle)
        s = self._control_setters
        s[0](speedbrake)
        s[1](elevator)
        s[2](rudder)
        s[3](aileron)

    def run(self, substeps: int) -> None:
        """Advance ``substeps`` integration steps of ``dt_s``."""
        run = self._run
        for _ in range(substeps):
            run()

    def read_state(self) -> AircraftState:
        """Read the executive into :attr:`state` (SI units, ENU frame) and return it."""
        (
            lat,
            lon,
            h_ft,
            agl_ft,
            vn,
            ve,
            vd,
            phi,
            theta,
            psi,
            vt,
            vc,
            mach,
            alpha,
            beta,
            nz,
            p,
            q,
            r,
            t,
        ) = [g() for g in self._state_getters]
        s = self.state
        alt_m = h_ft * FT_TO_M
        (s.east_m, s.north_m, s.up_m, s.v_east_mps, s.v_north_mps, s.v_up_mps
         ) = self.frame.position_velocity_to_enu(lat, lon, alt_m,
                                                 vn * FT_TO_M, ve * FT_TO_M, vd * FT_TO_M)
        s.roll_rad, s.pitch_rad, s.yaw_rad = phi, theta, psi
        s.altitude_m = alt_m
        s.altitude_agl_m = agl_ft * FT_TO_M
        s.airspeed_mps = vt * FT_TO_M
        s.calibrated_airspeed_mps = vc * FT_TO_M
        s.mach = mach
        s.alpha_rad, s.beta_rad = alpha, beta
        s.load_factor_g = nz
        s.roll_rate_rps, s.pitch_rate_rps, s.yaw_rate_rps = p, q, r
        s.lat_rad, s.lon_rad = lat, lon
        s.time_s = t
        # One NaN anywhere spreads through the whole state within a second; catch it here.
        s.finite = math.isfinite(
            h_ft + vn + ve + vd + phi + theta + psi + vt + alpha + nz + p + q + r
        )
        return s

    # -- extras used by tests, tools and the autopilot --------------------------------------
    @property
    def speedbrake_position_norm(self) -> float:
        return self._speedbrake_pos()

    @property
    def throttle_position_norm(self) -> float:
        return self._throttle_pos()

    def get_property(self, name: str) -> float:
        """Read any JSBSim property by name (slow path; for diagnostics)."""
        return float(self._fdm[name])

    @property
    def fdm(self) -> jsbsim.FGFDMExec:
        """The underlying executive, for diagnostics. Not picklable, and replaced at every
        :meth:`reset` (each runs on a fresh one): fetch it again after a reset."""
        return self._fdm

    def __getstate__(self) -> None:
        raise TypeError(
            "a Simulator wraps a JSBSim executive, which cannot be pickled; build the env"
            " inside each worker process instead"
        )


def heading_deg(state: AircraftState) -> float:
    """True heading in degrees [0, 360), for display."""
    return (state.yaw_rad * RAD_TO_DEG) % 360.0


__all__ = [
    "AircraftState",
    "DEFAULT_SIM_RATE_HZ",
    "InitialCondition",
    "Simulator",
    "TrimError",
    "TrimTable",
    "DEG_TO_RAD",
    "heading_deg",
]
