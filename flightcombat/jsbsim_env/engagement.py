"""The 1v1 engagement: two simulators, two guns, observations, rewards and terminations.

Both the single-agent Gymnasium env and the two-agent PettingZoo env are thin shells around
an :class:`Engagement`, so the two fly exactly the same physics and rules.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from flightcombat.config import check_range, from_dict
from flightcombat.jsbsim_env.actions import action_to_controls, throttle_action, validate_action
from flightcombat.jsbsim_env.geodesy import EnuFrame
from flightcombat.jsbsim_env.geometry import pair_geometry
from flightcombat.jsbsim_env.gun import Gun, GunShot
from flightcombat.jsbsim_env.observations import ObservationBuilder, get_preset
from flightcombat.jsbsim_env.profiles import AircraftProfile, load_profile
from flightcombat.jsbsim_env.rewards import RewardConfig, SeatOutcome, build_reward_terms
from flightcombat.jsbsim_env.seat import SeatView
from flightcombat.jsbsim_env.simulator import DEFAULT_SIM_RATE_HZ, InitialCondition, Simulator
from flightcombat.jsbsim_env.starts import StartConfig, sample_start
from flightcombat.jsbsim_env.terminations import (
    DESTROYED_HEALTH,
    Arena,
    default_conditions,
    first_reason,
)
from flightcombat.jsbsim_env.units import DEG_TO_RAD

SEATS: tuple[str, str] = ("blue", "red")
#: Reasons that mean an aircraft failed on its own (as opposed to being shot down).
FAILURE_REASONS = frozenset({"crash", "altitude_floor", "over_g", "stall", "out_of_arena"})
#: Every seat's outcome of a step after which the fight goes on (shared: it is frozen).
_FIGHT_GOES_ON = SeatOutcome()


@dataclass(frozen=True)
class DogfightConfig:
    """Everything that defines an engagement; loadable from a TOML table.

    Args:
        blue_aircraft / red_aircraft: airframe profile names (``aircraft/<name>.toml``).
        decision_rate_hz: agent decisions per second; must divide the simulation rate.
        sim_rate_hz: JSBSim integration rate.
        max_duration_s: the time limit (a truncation, scored as a draw).
        observation: observation preset (``egocentric`` or ``paper``).
        origin_lat_deg / origin_lon_deg: the arena origin on WGS84 (default: over the
            Nevada Test and Training Range).
        arena_half_width_m / arena_ceiling_m: the arena box about the origin.
    """

    blue_aircraft: str = "f16"
    red_aircraft: str = "f16"
    decision_rate_hz: float = 10.0
    sim_rate_hz: float = DEFAULT_SIM_RATE_HZ
    max_duration_s: float = 180.0
    observation: str = "egocentric"
    origin_lat_deg: float = 37.0
    origin_lon_deg: float = -116.0
    arena_half_width_m: float = 50_000.0
    arena_ceiling_m: float = 15_000.0
    start: StartConfig = field(default_factory=StartConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)

    def __post_init__(self) -> None:
        check_range("decision_rate_hz", self.decision_rate_hz, 0.0, self.sim_rate_hz, low_open=True)
        check_range("sim_rate_hz", self.sim_rate_hz, 10.0, 1000.0)
        ratio = self.sim_rate_hz / self.decision_rate_hz
        if abs(ratio - round(ratio)) > 1e-9:
            raise ValueError(
                f"decision_rate_hz = {self.decision_rate_hz} must divide sim_rate_hz ="
                f" {self.sim_rate_hz} (e.g. 5, 10, 20, 30, 60 at 120 Hz)"
            )
        check_range("max_duration_s", self.max_duration_s, 0.0, 3600.0, low_open=True)
        check_range("origin_lat_deg", self.origin_lat_deg, -89.0, 89.0)
        check_range("origin_lon_deg", self.origin_lon_deg, -180.0, 180.0)
        check_range("arena_half_width_m", self.arena_half_width_m, 1000.0, 90_000.0)
        check_range("arena_ceiling_m", self.arena_ceiling_m, 1000.0, 30_000.0)
        get_preset(self.observation)

    @property
    def substeps(self) -> int:
        return int(round(self.sim_rate_hz / self.decision_rate_hz))

    @property
    def max_steps(self) -> int:
        return int(math.ceil(self.max_duration_s * self.decision_rate_hz - 1e-9))

    @classmethod
    def from_dict(cls, data: dict) -> DogfightConfig:
        return from_dict(cls, data, "env")


@dataclass(slots=True)
class StepOutcome:
    terminated: bool = False
    truncated: bool = False
    #: Why it ended (a termination reason, "time_limit"), or None while it goes on.
    reason: str | None = None
    #: "blue", "red", "draw", or None while the fight goes on.
    winner: str | None = None
    #: Per-seat reason (None where that aircraft did not end it).
    seat_reasons: dict = field(default_factory=dict)


class _Fighter:
    __slots__ = ("name", "profile", "sim", "gun", "health", "conditions", "shot", "hit")

    def __init__(
        self, name: str, profile: AircraftProfile, frame: EnuFrame, sim_rate_hz: float, arena: Arena
    ) -> None:
        self.name = name
        self.profile = profile
        self.sim = Simulator(profile, frame, sim_rate_hz)
        self.gun = Gun(profile.gun)
        self.health = 1.0
        self.conditions = default_conditions(profile.limits, arena)
        self.shot = GunShot()
        self.hit = False


class Engagement:
    """Two aircraft, one fight. Seats are ``"blue"`` (index 0) and ``"red"`` (index 1)."""

    def __init__(self, config: DogfightConfig | None = None) -> None:
        self.config = cfg = config or DogfightConfig()
        self.frame = EnuFrame(cfg.origin_lat_deg * DEG_TO_RAD, cfg.origin_lon_deg * DEG_TO_RAD)
        self.arena = Arena(cfg.arena_half_width_m, cfg.arena_ceiling_m)
        self.fighters = (
            _Fighter(
                "blue", load_profile(cfg.blue_aircraft), self.frame, cfg.sim_rate_hz, self.arena
            ),
            _Fighter(
                "red", load_profile(cfg.red_aircraft), self.frame, cfg.sim_rate_hz, self.arena
            ),
        )
        self.observer = ObservationBuilder(cfg.observation)
        #: Builders of other presets, for pilots that name their own (see observation_for).
        self._observers: dict[str, ObservationBuilder] = {}
        self.reward_terms = (build_reward_terms(cfg.reward), build_reward_terms(cfg.reward))
        self.decision_dt_s = 1.0 / cfg.decision_rate_hz
        self.substeps = cfg.substeps
        self.step_count = 0
        self.start_kind = ""
        self.views: tuple[SeatView, SeatView] | None = None
        self.outcome = StepOutcome()
        self.rewards = (0.0, 0.0)
        self.last_actions: tuple[tuple[float, ...], tuple[float, ...]] = ((0.0,) * 5,) * 2

    # ------------------------------------------------------------------------------------
    def reset(
        self,
        rng: np.random.Generator,
        kind: str | None = None,
        starts: tuple[InitialCondition, InitialCondition] | None = None,
    ) -> None:
        """Start a new fight: sampled from ``rng`` (optionally of one ``kind``) or given."""
        blue, red = self.fighters
        if starts is None:
            self.start_kind, ic_blue, ic_red = sample_start(
                rng, self.config.start, blue.profile, red.profile, kind
            )
        else:
            self.start_kind, (ic_blue, ic_red) = "given", starts
        for f, ic in ((blue, ic_blue), (red, ic_red)):
            f.sim.reset(ic)
            f.gun.reset()
            f.health = 1.0
            f.shot = GunShot()
            f.hit = False
        self.step_count = 0
        self.outcome = StepOutcome()
        self.rewards = (0.0, 0.0)
        # What "the last action" means before the first one: the trimmed neutral controls.
        self.last_actions = tuple(  # type: ignore[assignment]
            (throttle_action(f.sim.trim_throttle_cmd), -1.0, 0.0, 0.0, 0.0)
            for f in self.fighters)
        self._update_views()
        for terms, view in zip(self.reward_terms, self.views, strict=True):
            for t in terms:
                t.reset(view)

    def step(self, blue_action: object, red_action: object) -> StepOutcome:
        """Advance one decision step. Actions are validated (NaN raises, range clipped)."""
        if self.outcome.terminated or self.outcome.truncated:
            raise RuntimeError("the engagement is over: call reset() before step()")
        a_blue = validate_action(blue_action, "blue action")
        a_red = validate_action(red_action, "red action")
        self.last_actions = (a_blue, a_red)
        blue, red = self.fighters
        blue.sim.set_controls(*action_to_controls(a_blue))
        red.sim.set_controls(*action_to_controls(a_red))
        n = self.substeps
        blue.sim.run(n)
        red.sim.run(n)
        blue.sim.read_state()
        red.sim.read_state()
        self.step_count += 1

        # Guns fire on the geometry at the end of the step, for the step's duration.
        g_br, g_rb = pair_geometry(blue.sim.state, red.sim.state)
        blue.shot = blue.gun.fire(g_br, self.decision_dt_s)
        red.shot = red.gun.fire(g_rb, self.decision_dt_s)
        red.hit, blue.hit = blue.shot.damage > 0.0, red.shot.damage > 0.0
        red.health = max(0.0, red.health - blue.shot.damage)
        blue.health = max(0.0, blue.health - red.shot.damage)
        if red.health <= DESTROYED_HEALTH:
            red.health = 0.0
        if blue.health <= DESTROYED_HEALTH:
            blue.health = 0.0

        self.outcome = self._judge()
        self._update_views(g_br, g_rb)
        # Computed once per step: shaping terms keep state, so reward() must not recompute.
        self.rewards = (self._compute_reward(0), self._compute_reward(1))
        return self.outcome

    # ------------------------------------------------------------------------------------
    def _judge(self) -> StepOutcome:
        blue, red = self.fighters
        rb = first_reason(blue.conditions, blue.sim.state, blue.health)
        rr = first_reason(red.conditions, red.sim.state, red.health)
        out = StepOutcome(seat_reasons={"blue": rb, "red": rr})
        if rb or rr:
            out.terminated = True
            if rb and rr:
                out.winner = "draw"
                out.reason = rb if rb == rr else f"{rb}+{rr}"
            elif rb:
                out.winner, out.reason = "red", rb
            else:
                out.winner, out.reason = "blue", rr
        elif self.step_count >= self.config.max_steps:
            out.truncated = True
            out.winner = "draw"
            out.reason = "time_limit"
        return out

    def _update_views(self, g_br=None, g_rb=None) -> None:
        blue, red = self.fighters
        sb, sr = blue.sim.state, red.sim.state
        if g_br is None:
            g_br, g_rb = pair_geometry(sb, sr)
        t = self.step_count * self.decision_dt_s
        self.views = (
            SeatView(
                sb,
                sr,
                g_br,
                g_rb,
                blue.profile,
                red.profile,
                blue.health,
                red.health,
                blue.gun.rounds_fraction,
                red.gun.rounds_fraction,
                t,
                blue.sim.trim_throttle_cmd,
                blue.shot.fired,
                blue.hit,
                self.last_actions[0],
            ),
            SeatView(
                sr,
                sb,
                g_rb,
                g_br,
                red.profile,
                blue.profile,
                red.health,
                blue.health,
                red.gun.rounds_fraction,
                blue.gun.rounds_fraction,
                t,
                red.sim.trim_throttle_cmd,
                red.shot.fired,
                red.hit,
                self.last_actions[1],
            ),
        )

    # ------------------------------------------------------------------------------------
    def observation(self, seat: int) -> np.ndarray:
        return self.observer(self.views[seat])

    def observation_for(self, seat: int, pilot: object) -> np.ndarray | None:
        """The observation ``pilot`` flies ``seat`` on: ``None`` for a pilot that reads only
        the SeatView (``uses_observation = False``), its own ``observation_preset`` where it
        names one (a saved policy sees what it was trained on, whatever the env's preset),
        else the env's."""
        if not getattr(pilot, "uses_observation", True):
            return None
        preset = getattr(pilot, "observation_preset", None)
        if preset is None or preset == self.config.observation:
            return self.observer(self.views[seat])
        builder = self._observers.get(preset)
        if builder is None:
            builder = self._observers[preset] = ObservationBuilder(preset)
        return builder(self.views[seat])

    def seat_outcome(self, seat: int) -> SeatOutcome:
        out = self.outcome
        if not (out.terminated or out.truncated):
            return _FIGHT_GOES_ON
        me, other = SEATS[seat], SEATS[1 - seat]
        mine, theirs = out.seat_reasons.get(me), out.seat_reasons.get(other)
        return SeatOutcome(
            killed_target=theirs == "killed" and mine is None,
            was_killed=mine == "killed",
            own_failure=mine in FAILURE_REASONS,
            target_failure=theirs in FAILURE_REASONS,
            done=out.terminated or out.truncated,
        )

    def _compute_reward(self, seat: int) -> float:
        view, outcome = self.views[seat], self.seat_outcome(seat)
        total = 0.0
        for term in self.reward_terms[seat]:
            total += term(view, outcome)
        return float(total)

    def reward(self, seat: int) -> float:
        """The reward of ``seat`` for the last step (0 before the first); idempotent."""
        return self.rewards[seat]

    def info(self, seat: int) -> dict:
        me, other = self.fighters[seat], self.fighters[1 - seat]
        out = self.outcome
        g = self.views[seat].geometry
        return {
            "time_s": self.step_count * self.decision_dt_s,
            "start": self.start_kind,
            "range_m": g.range_m,
            "aa_deg": math.degrees(g.aa_rad),
            "ata_deg": math.degrees(g.ata_rad),
            "health": me.health,
            "opponent_health": other.health,
            "rounds": me.gun.rounds,
            "rounds_fired": me.shot.rounds_fired,
            "reason": out.reason,
            "winner": out.winner,
        }
