"""Env factories that sit above every room: they turn opponent *names* into objects.

``gymnasium.make("flightcombat/F16Dogfight-v0", opponent="level_turn")`` lands here. The
dogfight env itself only knows the ``Opponent`` protocol; this module knows which room
provides which opponent, and imports it only when asked for.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

from flightcombat.jsbsim_env.dogfight import F16DogfightEnv
from flightcombat.jsbsim_env.engagement import DogfightConfig
from flightcombat.jsbsim_env.opponents import LevelTurnOpponent, Opponent, StraightOpponent
from flightcombat.jsbsim_env.parallel import F16DogfightParallelEnv

#: Opponent names -> factories, or "module:attribute" strings imported on first use (rooms
#: such as the autopilot add theirs here without the env ever importing them).
OPPONENTS: dict[str, Callable[[], Opponent] | str] = {
    "straight": StraightOpponent,
    "level_turn": LevelTurnOpponent,
    # The autopilot's maneuver library (flightcombat.autopilot.maneuvers).
    "climb": "flightcombat.autopilot.maneuvers:ClimbPilot",
    "break_turn": "flightcombat.autopilot.maneuvers:BreakTurnPilot",
    "autopilot": "flightcombat.autopilot.maneuvers:PursuitExpert",
    # The expert with sharper gun tracking (the expert of the ace demonstrations).
    "ace": "flightcombat.autopilot.maneuvers:AcePilot",
    "ace_extend": "flightcombat.autopilot.maneuvers:ExtendingAcePilot",
    "ace_downhill": "flightcombat.autopilot.maneuvers:DownhillAcePilot",
    "ace_adaptive": "flightcombat.autopilot.maneuvers:AdaptiveAcePilot",
    "ace_split_s": "flightcombat.autopilot.maneuvers:SplitSAcePilot",
    "ace_drag": "flightcombat.autopilot.maneuvers:DragAcePilot",
    "ace_low": "flightcombat.autopilot.maneuvers:LowAcePilot",
    "ace_deep": "flightcombat.autopilot.maneuvers:DeepDragAcePilot",
    "ace_close": "flightcombat.autopilot.maneuvers:CloseThreatAcePilot",
    "ace_early": "flightcombat.autopilot.maneuvers:EarlyTellAcePilot",
    "ace_pull": "flightcombat.autopilot.maneuvers:SustainedPullAcePilot",
    # PID-flown versions of the two scripted pilots above (tighter holds; a 4 g turn).
    "ap_straight": "flightcombat.autopilot.maneuvers:StraightPilot",
    "ap_level_turn": "flightcombat.autopilot.maneuvers:LevelTurnPilot",
}
#: Prefix for a saved policy: ``policy:path/to/model.pt``.
POLICY_PREFIX = "policy:"
POLICY_OPPONENT_FACTORY = "flightcombat.bc.policy_opponent:PolicyOpponent"


def _import(spec: str) -> Callable:
    module_name, _, attr = spec.partition(":")
    return getattr(importlib.import_module(module_name), attr)


def make_opponent(name: str, config: DogfightConfig | None = None) -> Opponent:
    """An opponent object from its name (see :data:`OPPONENTS`) or ``policy:PATH``."""
    if not isinstance(name, str):
        raise TypeError(f"opponent must be a name or an Opponent object, got {name!r}")
    if name.startswith(POLICY_PREFIX):
        path = name[len(POLICY_PREFIX) :]
        try:
            factory = _import(POLICY_OPPONENT_FACTORY)
        except (ImportError, AttributeError) as exc:
            raise ValueError(
                f"opponent {name!r}: policy opponents are not available in this build ({exc})"
            ) from exc
        return factory(path, config=config)
    entry = OPPONENTS.get(name)
    if entry is None:
        raise ValueError(
            f"unknown opponent {name!r}; available: {', '.join(sorted(OPPONENTS))},"
            f" or {POLICY_PREFIX}PATH for a saved policy"
        )
    factory = _import(entry) if isinstance(entry, str) else entry
    return factory()


def make_f16_dogfight(
    opponent: str | Opponent = "straight", config: DogfightConfig | dict | None = None, **overrides
) -> F16DogfightEnv:
    """Entry point of ``flightcombat/F16Dogfight-v0``.

    ``overrides`` are fields of :class:`DogfightConfig` (``max_duration_s=60``, ...), applied
    on top of ``config``.
    """
    if overrides:
        base = {} if config is None else (config if isinstance(config, dict) else None)
        if base is None:
            import dataclasses

            config = dataclasses.replace(config, **overrides)  # type: ignore[arg-type]
        else:
            config = {**base, **overrides}
    env = F16DogfightEnv(config=config)
    env.opponent = (
        opponent if not isinstance(opponent, str) else make_opponent(opponent, env.config)
    )
    return env


def make_f16_dogfight_parallel(
    config: DogfightConfig | dict | None = None,
) -> F16DogfightParallelEnv:
    return F16DogfightParallelEnv(config)
