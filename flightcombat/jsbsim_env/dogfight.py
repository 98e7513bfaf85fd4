"""``flightcombat/F16Dogfight-v0``: a learner flies a JSBSim F-16 against a plugged-in opponent."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from flightcombat.jsbsim_env.actions import ACTION_DIM
from flightcombat.jsbsim_env.engagement import DogfightConfig, Engagement
from flightcombat.jsbsim_env.opponents import Opponent, StraightOpponent

#: Seed-sequence spawn key for the opponent, so its randomness never aliases the env's.
_OPPONENT_SEED_KEY = 1


def _as_config(config: DogfightConfig | dict | None) -> DogfightConfig:
    if config is None:
        return DogfightConfig()
    if isinstance(config, DogfightConfig):
        return config
    if isinstance(config, dict):
        return DogfightConfig.from_dict(config)
    raise TypeError(f"config must be a DogfightConfig or a dict, got {type(config).__name__}")


class F16DogfightEnv(gym.Env):
    """A 1v1 within-visual-range gun fight between two JSBSim fighters.

    ## Description

    The learner flies the blue aircraft (JSBSim's ``f16`` by default) against an opponent in
    the red one. Both are full 6-DOF JSBSim flight models integrated at 120 Hz; the learner
    decides at ``decision_rate_hz`` (10 Hz by default: 12 integration steps per env step).
    Guns fire automatically inside their cone and range band; the first to run the other's
    health to 0 wins. Crashing, busting the hard deck, over-g, stalling or leaving the arena
    loses. The opponent is any :class:`~flightcombat.jsbsim_env.opponents.Opponent`
    (``straight`` by default; ``gymnasium.make`` takes a name, see ``flightcombat.envs``).

    ## Action Space

    ``Box(-1, 1, (5,), float32)``; see :mod:`flightcombat.jsbsim_env.actions` for the mapping.

    | index | action     | -1                  | +1                      |
    |-------|------------|---------------------|-------------------------|
    | 0     | throttle   | idle                | full afterburner        |
    | 1     | speedbrake | closed (a <= 0)     | open (a > 0)            |
    | 2     | elevator   | full aft stick      | full forward stick      |
    | 3     | rudder     | full right pedal    | full left pedal         |
    | 4     | aileron    | full left roll      | full right roll         |

    Out-of-range values are clipped; NaN or infinity raises ``ValueError`` naming the index.

    ## Observation Space

    ``Box(float32)`` of the chosen preset, each field clipped to a physical range and divided
    by a named scale (``flightcombat.jsbsim_env.observations``). Default ``egocentric``:

    | index | field               | unit     | observation range |
    |-------|---------------------|----------|-------------------|
    | 0-2   | target position in own body axes (x fwd, y right, z down) / 10 km | m | [-10, 10] |
    | 3-5   | target velocity relative to own, body axes / 500 m/s | m/s | [-3, 3] |
    | 6     | range / 10 km       | m        | [0, 10]           |
    | 7     | aspect angle / pi   | rad      | [0, 1]            |
    | 8     | antenna-train angle / pi | rad | [0, 1]            |
    | 9     | closure rate / 500 m/s | m/s   | [-3, 3]           |
    | 10    | true airspeed / 500 m/s | m/s  | [0, 3]            |
    | 11    | altitude MSL / 10 km | m       | [-0.1, 3]         |
    | 12    | vertical speed / 500 m/s | m/s | [-3, 3]           |
    | 13    | angle of attack / 0.5 rad | rad | [-6.283, 6.283]  |
    | 14    | load factor / 9 g   | g        | [-3.333, 3.333]   |
    | 15-18 | sin, cos of roll; sin, cos of pitch | - | [-1, 1]    |
    | 19-22 | own rounds, own health, target rounds, target health (fractions) | - | [0, 1] |

    ``extended``: the 23 fields above, then what the autopilot's inner loops act on and a
    memoryless policy cannot infer from one frame:

    | index | field               | unit     | observation range |
    |-------|---------------------|----------|-------------------|
    | 23-25 | roll, pitch, yaw rate / pi rad/s | rad/s | [-3.183, 3.183] |
    | 26    | sideslip / 0.5 rad  | rad      | [-6.283, 6.283]   |
    | 27    | gun angle (nose to LOS) / pi | rad | [0, 1]        |
    | 28-32 | last step's action (throttle ... aileron; trim at reset) | - | [-1, 1] |

    ``gunnery``: the 33 fields of ``extended``, then what gun tracking acts on, at its scale:

    | index | field               | unit     | observation range |
    |-------|---------------------|----------|-------------------|
    | 33-34 | target elevation, azimuth off the nose (clipped at 20 deg) / 2 deg | rad | [-10, 10] |
    | 35-36 | line-of-sight rate about body pitch, yaw axes / 0.1 rad/s | rad/s | [-10, 10] |

    ``energy``: the 37 fields of ``gunnery``, then the target's energy state:

    | index | field               | unit     | observation range |
    |-------|---------------------|----------|-------------------|
    | 37    | target calibrated airspeed / 500 m/s | m/s | [0, 3]  |
    | 38    | target load factor / 9 g | g   | [-3.333, 3.333]   |

    ``paper`` (the study's 3D state): own and opponent roll, pitch, heading; own and
    opponent horizontal and vertical speed; own ammunition; own and opponent positions.
    ``observations.describe_preset(name)`` prints any table in full. A saved-policy opponent
    sees the preset it was trained on, whatever this seat's preset is.

    ## Rewards

    The sum of composable terms (``flightcombat.jsbsim_env.rewards``), scales from config.
    Default: the study's AA/ATA reward each step (range < 100 m: -10; 100 m-2 km with
    AA < 60 deg and ATA < 30 deg: +1; ATA > 120 deg and AA > 150 deg: -1; else 0) plus events
    (kill +100, killed -100, own crash or limit violation -100). Optional: potential-based
    posture shaping, altitude safety, and the gun's hits as they land (``damage``: health
    dealt and taken, each scaled).

    ## Starting State

    One of ``offensive``, ``defensive``, ``neutral``, ``head_on`` (uniform, or forced with
    ``reset(options={"start": kind})``), range 1-5 km, altitudes and speeds uniform within
    each profile's envelope, both aircraft trimmed for level flight, the picture rotated to a
    random bearing (``flightcombat.jsbsim_env.starts``).

    ## Episode End

    Terminated when either aircraft is killed, crashes, goes below the hard deck, over-g,
    stalls or leaves the arena (``flightcombat.jsbsim_env.terminations``); truncated at
    ``max_duration_s`` (180 s). ``info["reason"]`` says why and ``info["winner"]`` who won:
    ``"agent"``, ``"opponent"`` or ``"draw"`` (``None`` while the fight goes on).

    ## Arguments

    - ``config``: a :class:`~flightcombat.jsbsim_env.engagement.DogfightConfig` or a dict of
      its fields (aircraft, rates, duration, observation preset, arena, start, reward).
    - ``opponent``: an ``Opponent`` object (default :class:`StraightOpponent`).
    """

    metadata = {"render_modes": []}

    def __init__(
        self, config: DogfightConfig | dict | None = None, opponent: Opponent | None = None
    ) -> None:
        self.config = _as_config(config)
        self.engagement = Engagement(self.config)
        self.opponent: Opponent = opponent if opponent is not None else StraightOpponent()
        if not isinstance(self.opponent, Opponent):
            raise TypeError(
                f"opponent {self.opponent!r} does not implement the Opponent protocol"
                " (reset(seed) and act(observation, view))"
            )
        self.observation_space = self.engagement.observer.space
        self.action_space = spaces.Box(-1.0, 1.0, (ACTION_DIM,), dtype=np.float32)
        self.observation_fields = self.engagement.observer.names
        self._opponent_obs: np.ndarray | None = None
        self._needs_reset = True

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        options = options or {}
        unknown = set(options) - {"start", "starts"}
        if unknown:
            raise ValueError(
                f"unknown reset option(s) {sorted(unknown)}; allowed: 'start', 'starts'"
            )
        self.engagement.reset(
            self.np_random, kind=options.get("start"), starts=options.get("starts")
        )
        opponent_seed = int(self.np_random.integers(2**31 - 1))
        self.opponent.reset(opponent_seed)
        self._needs_reset = False
        self._opponent_obs = self._observe_opponent()
        return self.engagement.observation(0), self._info()

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        if self._needs_reset:
            raise RuntimeError("call reset() before step(), and again after an episode ends")
        opp_action = self.opponent.act(self._opponent_obs, self.engagement.views[1])
        out = self.engagement.step(action, opp_action)
        self._opponent_obs = self._observe_opponent()
        self._needs_reset = out.terminated or out.truncated
        return (
            self.engagement.observation(0),
            self.engagement.reward(0),
            out.terminated,
            out.truncated,
            self._info(),
        )

    def _observe_opponent(self) -> np.ndarray | None:
        # Scripted pilots read the SeatView only and skip the vector; saved policies get the
        # preset they were trained on.
        return self.engagement.observation_for(1, self.opponent)

    def _info(self) -> dict:
        info = self.engagement.info(0)
        w = info["winner"]
        info["winner"] = {"blue": "agent", "red": "opponent"}.get(w, w)
        return info

    @property
    def opponent_observation(self) -> np.ndarray | None:
        """The observation the opponent acted on last (from its seat)."""
        return self._opponent_obs
