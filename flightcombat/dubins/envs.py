"""Gymnasium envs of the 2D Dubins curriculum: reach a target, then reach it around obstacles.

``DubinsReachEnv`` (``flightcombat/DubinsReach-v0``) and ``DubinsObstaclesEnv``
(``flightcombat/DubinsObstacles-v0``) are single envs; :class:`DubinsVectorEnv` is a native
``gymnasium.vector.VectorEnv`` that steps N of them as arrays. All three are thin shells over
:class:`flightcombat.dubins.world.ReachWorld`, so a vector env equals N single envs step for
step.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from flightcombat.dubins.geometry import (
    LIDAR_RANGE_M,
    N_BEAMS,
    ObstacleLayout,
    layout_from_dict,
    load_layout,
)
from flightcombat.dubins.vehicle import VehicleParams
from flightcombat.dubins.world import (
    DISTANCE_PENALTY_PER_M,
    MAX_EPISODE_STEPS,
    SUCCESS_REWARD,
    TARGET_RADIUS_M,
    WALL_PENALTY,
    ReachTask,
    ReachWorld,
)

#: The default layout of DubinsObstacles-v0, also kept as data in
#: ``configs/obstacles/four_blocks.toml`` (a test checks that the two agree). Kept here too so
#: that the env works from an installed package without the repository's configs/.
DEFAULT_OBSTACLE_LAYOUT: ObstacleLayout = layout_from_dict({
    "name": "four_blocks",
    "arena_size_m": [4000.0, 4000.0],
    "target_m": [3300.0, 3300.0],
    "obstacle": [
        {"x_min_m": 1500.0, "y_min_m": 1500.0, "x_max_m": 2300.0, "y_max_m": 2300.0},
        {"x_min_m": 700.0, "y_min_m": 2700.0, "x_max_m": 1300.0, "y_max_m": 3300.0},
        {"x_min_m": 2700.0, "y_min_m": 700.0, "x_max_m": 3300.0, "y_max_m": 1300.0},
        {"x_min_m": 2700.0, "y_min_m": 2800.0, "x_max_m": 2900.0, "y_max_m": 3600.0},
    ],
}, where="DEFAULT_OBSTACLE_LAYOUT")


def _spaces(task: ReachTask) -> tuple[spaces.Dict, spaces.Box]:
    low = np.concatenate([np.zeros(task.n_beams),
                          -np.ones(task.n_obs - task.n_beams)]).astype(np.float32)
    high = np.ones(task.n_obs, dtype=np.float32)
    goal = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
    obs_space = spaces.Dict({
        "observation": spaces.Box(low, high, dtype=np.float32),
        "achieved_goal": goal,
        "desired_goal": goal,
    })
    act_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
    return obs_space, act_space


def _make_task(layout: str | ObstacleLayout | None, target_m: tuple[float, float] | None,
               random_target: bool, target_radius_m: float, max_episode_steps: int,
               n_beams: int, lidar_range_m: float, reward_scale: float,
               position_in_observation: bool,
               vehicle: VehicleParams | Mapping[str, float] | None,
               distance_penalty_per_m: float = DISTANCE_PENALTY_PER_M,
               success_reward: float = SUCCESS_REWARD,
               wall_penalty: float = WALL_PENALTY) -> ReachTask:
    if isinstance(vehicle, Mapping):
        vehicle = VehicleParams(**vehicle)
    if target_m is not None:
        target_m = tuple(target_m)  # TOML gives lists
    return ReachTask(layout=load_layout(layout), target_m=target_m, random_target=random_target,
                     target_radius_m=target_radius_m, max_episode_steps=max_episode_steps,
                     n_beams=n_beams, lidar_range_m=lidar_range_m, reward_scale=reward_scale,
                     position_in_observation=position_in_observation,
                     distance_penalty_per_m=distance_penalty_per_m,
                     success_reward=success_reward, wall_penalty=wall_penalty,
                     vehicle=vehicle or VehicleParams())


class DubinsReachEnv(gym.Env):
    """A Dubins UAV in a walled 4000 m x 4000 m arena must reach a target (goal-conditioned).

    ## Description
    The reach-target world of the study (TD3 + HER on a 2D Dubins UAV). The vehicle is a
    kinematic bicycle with the vehicle length (50 m) as wheelbase, stepped every 0.1 s (see
    :mod:`flightcombat.dubins.vehicle`). It starts at rest at a random point and must come
    within ``target_radius_m`` of the target. Walls (the arena boundary and any obstacle)
    cannot be passed: a vehicle that hits one stops at it (speed 0), is penalised, and the
    episode goes on, so it must back off and try again.

    ## Action Space
    ``Box(-1, 1, (2,), float32)``:

    | index | meaning  | effect                                                          |
    |-------|----------|-----------------------------------------------------------------|
    | 0     | throttle | ``500 * a`` m/s^2 along the heading; ``|a| < 0.15`` coasts      |
    |       |          | against a 50 m/s^2 drag; negative brakes, then drives backwards |
    | 1     | steering | wheel angle ``s * 60 deg``; ``|s| < 0.1`` is straight ahead     |

    Finite values outside [-1, 1] are clipped; NaN/inf or a wrong shape raise ``ValueError``.

    ## Observation Space
    ``Dict(observation=Box(16), achieved_goal=Box(2), desired_goal=Box(2))``, float32. Fields
    0-13 are the study's 14, each the raw value divided by a named scale (constants in
    :mod:`flightcombat.dubins.world`), because the raw values span 0.1 to 4000; fields 14-15
    are the position (the achieved goal again), because a goal-conditioned policy sees
    ``[observation, desired_goal]`` (``position_in_observation=False`` leaves the 14):

    | index | meaning                               | unit  | scale            | range    |
    |-------|---------------------------------------|-------|------------------|----------|
    | 0-7   | LIDAR range, beam k at heading+k*45deg | m     | ``lidar_range_m`` (1000) | [0, 1]   |
    | 8     | velocity x (east)                     | m/s   | 300              | [-1, 1]  |
    | 9     | velocity y (north)                    | m/s   | 300              | [-1, 1]  |
    | 10    | acceleration x (along the heading)    | m/s^2 | 600              | [-1, 1]  |
    | 11    | acceleration y (along the heading)    | m/s^2 | 600              | [-1, 1]  |
    | 12    | steering (wheel) angle                | rad   | 60 deg           | [-1, 1]  |
    | 13    | heading, counter-clockwise from east  | rad   | pi               | [-1, 1)  |
    | 14    | position x, ``(x - 2000) / 2000``     | m     | 2000             | [-1, 1]  |
    | 15    | position y, ``(y - 2000) / 2000``     | m     | 2000             | [-1, 1]  |

    ``achieved_goal`` is the vehicle position and ``desired_goal`` the target, both as
    ``(position - arena centre) / 2000 m`` (x, y), in [-1, 1]. The acceleration is the
    longitudinal one actually applied (thrust or drag, zero at the speed limit).

    ## Rewards
    Per step: ``reward_scale * (-1e-5 * distance_m + 10000 * reached - 100 * wall_hit)``, the
    study's values (``reward_scale`` defaults to 1; the three weights are arguments too).
    ``reached`` means the vehicle ends the step within ``target_radius_m`` (100 m) of the
    target; ``wall_hit`` that it hit a wall or an obstacle in the step.
    ``compute_reward(achieved_goal, desired_goal, info)`` recomputes it for any batch of
    goals (HER), reading ``info["wall_hit"]`` (a dict of arrays or a sequence of dicts;
    missing means no hit, so a learner that does not store infos relabels without the wall
    term). ``compute_terminated`` gives the matching termination.

    ## Starting State
    At rest, heading uniform in [-pi, pi), position uniform over the free space at least
    100 m from every wall and obstacle and at least 500 m from the target. The target is
    fixed (``target_m``, default (3000, 3000) m, or the layout's target) unless
    ``random_target``, when it is drawn first, uniformly over the same free space.
    ``reset(options=...)`` may fix ``start_m``, ``heading_rad`` and ``target_m``.

    ## Episode End
    Terminated when the target is reached; truncated after ``max_episode_steps`` (1000,
    i.e. 100 s). The env enforces its own limit (no TimeLimit wrapper).

    ## Arguments
    - ``layout``: an :class:`ObstacleLayout`, a TOML path, or a name in ``configs/obstacles``
      (``None``: the empty arena).
    - ``target_m``: fixed target (x, y) in metres; ``random_target``: draw it per episode.
    - ``target_radius_m`` (100), ``max_episode_steps`` (1000), ``n_beams`` (8),
      ``lidar_range_m`` (1000), ``reward_scale`` (1.0), ``position_in_observation`` (True).
    - ``distance_penalty_per_m`` (1e-5), ``success_reward`` (10,000), ``wall_penalty`` (100):
      the three reward weights (defaults: the study's), before ``reward_scale``.
    - ``vehicle``: :class:`VehicleParams` or a dict of its fields (default: the study's).
    - ``render_mode``: ``None`` or ``"rgb_array"``.

    ``info`` (reset and step): ``distance_m``, ``is_success``, ``wall_hit``, ``steps``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, layout: str | ObstacleLayout | None = None,
                 target_m: tuple[float, float] | None = None, random_target: bool = False,
                 target_radius_m: float = TARGET_RADIUS_M,
                 max_episode_steps: int = MAX_EPISODE_STEPS, n_beams: int = N_BEAMS,
                 lidar_range_m: float = LIDAR_RANGE_M, reward_scale: float = 1.0,
                 position_in_observation: bool = True,
                 vehicle: VehicleParams | Mapping[str, float] | None = None,
                 distance_penalty_per_m: float = DISTANCE_PENALTY_PER_M,
                 success_reward: float = SUCCESS_REWARD, wall_penalty: float = WALL_PENALTY,
                 render_mode: str | None = None) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of"
                             f" {self.metadata['render_modes']}, got {render_mode!r}")
        self.task = _make_task(layout, target_m, random_target, target_radius_m,
                               max_episode_steps, n_beams, lidar_range_m, reward_scale,
                               position_in_observation, vehicle, distance_penalty_per_m,
                               success_reward, wall_penalty)
        self.world = ReachWorld(1, self.task)
        self.observation_space, self.action_space = _spaces(self.task)
        self.render_mode = render_mode
        self._path_m: list[np.ndarray] = []
        self._needs_reset = True

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self.world.reset_rows([0], [self.np_random], options)
        self._needs_reset = False
        self._path_m = [self.world.position_m()[0].copy()]
        return self._obs(), self._info()

    def step(self, action):
        if self._needs_reset:
            raise RuntimeError("call reset() before step() (and after an episode ends)")
        a = np.asarray(action)
        if a.shape != (2,):
            raise ValueError(f"action has shape {a.shape}, expected (2,): (throttle, steering)")
        reward = float(self.world.step(a.reshape(1, 2))[0])
        terminated = bool(self.world.terminated()[0])
        truncated = bool(self.world.truncated()[0])
        self._needs_reset = terminated or truncated
        self._path_m.append(self.world.position_m()[0].copy())
        return self._obs(), reward, terminated, truncated, self._info()

    def compute_reward(self, achieved_goal, desired_goal, info) -> np.ndarray:
        """Vectorised reward for relabelled goals (see Rewards); shape = goals' leading shape."""
        return self.world.compute_reward(achieved_goal, desired_goal, info)

    def compute_terminated(self, achieved_goal, desired_goal, info) -> np.ndarray:
        """Vectorised termination for relabelled goals: the goal is within the target radius."""
        return self.world.compute_terminated(achieved_goal, desired_goal, info)

    def compute_truncated(self, achieved_goal, desired_goal, info) -> np.ndarray:
        """Truncation does not depend on the goal: all False (the step limit is the env's)."""
        return np.zeros(np.shape(achieved_goal)[:-1], dtype=bool)

    def _obs(self) -> dict[str, np.ndarray]:
        return {k: v[0] for k, v in self.world.observation().items()}

    def _info(self) -> dict[str, Any]:
        i = self.world.info_arrays()
        return {"distance_m": float(i["distance_m"][0]), "is_success": bool(i["is_success"][0]),
                "wall_hit": bool(i["wall_hit"][0]), "steps": int(i["steps"][0])}

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        from flightcombat.dubins.render import episode_rgb

        return episode_rgb(self.task, np.array(self._path_m), self.world.state,
                           self.world.target_m[0], self.world.lidar_m()[0],
                           self.world.beam_offsets_rad)


class DubinsObstaclesEnv(DubinsReachEnv):
    """``DubinsReachEnv`` with rectangular obstacles: reach the target around them.

    ## Description
    The study's obstacle world: the same vehicle, observation, rewards and episode rules as
    :class:`DubinsReachEnv` (see its docstring for the Action Space, Observation Space,
    Rewards, Starting State and Episode End tables); the LIDAR now also sees obstacles and
    hitting one counts as a wall hit (-100, the vehicle stops at it).

    ## Arguments
    As :class:`DubinsReachEnv`; ``layout`` defaults to :data:`DEFAULT_OBSTACLE_LAYOUT`
    (``configs/obstacles/four_blocks.toml``: three 600-800 m blocks and an 800 m bar, target
    (3300, 3300) m behind the bar). Any layout file can be passed instead, e.g.
    ``layout="corridor"``.
    """

    def __init__(self, layout: str | ObstacleLayout | None = DEFAULT_OBSTACLE_LAYOUT,
                 **kwargs: Any) -> None:
        super().__init__(layout=layout, **kwargs)


class DubinsVectorEnv(VectorEnv):
    """N reach-target (or obstacle) episodes stepped together: a native Gymnasium VectorEnv.

    Same world, spaces, rewards and rules as :class:`DubinsReachEnv`, batched: one numpy
    computation for all N vehicles, no Python loop over them. ``reset(seed=s)`` seeds
    sub-env ``i`` with ``s + i`` (as ``SyncVectorEnv`` does), so that ``DubinsVectorEnv(N)``
    equals N ``DubinsReachEnv`` in a ``SyncVectorEnv`` step for step, infos included.

    ## Arguments
    - ``num_envs``: N.
    - ``task``: ``"reach"`` (default layout: empty) or ``"obstacles"`` (default layout:
      :data:`DEFAULT_OBSTACLE_LAYOUT`); every keyword of :class:`DubinsReachEnv` is accepted.
    - ``autoreset_mode``: ``AutoresetMode.NEXT_STEP`` (Gymnasium's default: the step after an
      episode ends returns the new episode's first observation, reward 0, and ignores that
      row's action) or ``AutoresetMode.SAME_STEP`` (the ending step already returns the new
      first observation; the last one is in ``info["final_obs"]``, its info in
      ``info["final_info"]``).
    """

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int, task: str = "reach",
                 autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
                 **kwargs: Any) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if task not in ("reach", "obstacles"):
            raise ValueError(f"task must be 'reach' or 'obstacles', got {task!r}")
        mode = AutoresetMode(autoreset_mode) if isinstance(autoreset_mode, str) else autoreset_mode
        if mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise ValueError(f"autoreset_mode must be NEXT_STEP or SAME_STEP, got {mode!r}")
        if kwargs.pop("render_mode", None) is not None:
            raise ValueError("DubinsVectorEnv does not render; use a single env for pictures")
        kwargs.setdefault("layout", DEFAULT_OBSTACLE_LAYOUT if task == "obstacles" else None)
        kwargs = {"target_m": None, "random_target": False, "target_radius_m": TARGET_RADIUS_M,
                  "max_episode_steps": MAX_EPISODE_STEPS, "n_beams": N_BEAMS,
                  "lidar_range_m": LIDAR_RANGE_M, "reward_scale": 1.0,
                  "position_in_observation": True, "vehicle": None, **kwargs}
        unknown = sorted(set(kwargs) - {"layout", "target_m", "random_target", "target_radius_m",
                                        "max_episode_steps", "n_beams", "lidar_range_m",
                                        "reward_scale", "position_in_observation", "vehicle",
                                        "distance_penalty_per_m", "success_reward",
                                        "wall_penalty"})
        if unknown:
            raise TypeError(f"DubinsVectorEnv got an unexpected keyword argument {unknown[0]!r}")
        self.task = _make_task(**kwargs)
        self.num_envs = num_envs
        self.world = ReachWorld(num_envs, self.task)
        self.single_observation_space, self.single_action_space = _spaces(self.task)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.metadata = {**self.metadata, "autoreset_mode": mode}
        self.autoreset_mode = mode
        self._rngs: list[np.random.Generator] = [seeding.np_random()[0] for _ in range(num_envs)]
        self._autoreset = np.zeros(num_envs, dtype=bool)
        self._all = np.arange(num_envs)

    def reset(self, *, seed: int | list[int | None] | None = None,
              options: dict[str, Any] | None = None):
        if seed is None:
            seeds: list[int | None] = [None] * self.num_envs
        elif isinstance(seed, int):
            super().reset(seed=seed)
            seeds = [seed + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"reset got {len(seeds)} seeds for {self.num_envs} envs")
        for i, s in enumerate(seeds):
            if s is not None:
                self._rngs[i] = seeding.np_random(s)[0]
        self.world.reset_rows(self._all, self._rngs, options)
        self._autoreset[:] = False
        return self._obs(), self._infos(np.ones(self.num_envs, dtype=bool))

    def step(self, actions):
        actions = np.asarray(actions)
        if actions.shape != (self.num_envs, 2):
            raise ValueError(f"actions have shape {actions.shape}, expected ({self.num_envs}, 2):"
                             " one (throttle, steering) pair per sub-env")
        n = self.num_envs
        if self.autoreset_mode == AutoresetMode.NEXT_STEP and self._autoreset.any():
            rows = np.flatnonzero(self._autoreset)
            self.world.reset_rows(rows, [self._rngs[i] for i in rows])
            active = ~self._autoreset
            # A row waiting for its reset still has its action checked, like the others.
            reward = self.world.step(actions, active=active)
            terminated = self.world.terminated() & active
            truncated = self.world.truncated() & active
        else:
            reward = self.world.step(actions)
            terminated = self.world.terminated()
            truncated = self.world.truncated()
        done = terminated | truncated
        if self.autoreset_mode == AutoresetMode.SAME_STEP and done.any():
            rows = np.flatnonzero(done)
            final_obs = self._obs()
            final_info = self._infos(done)
            obj = np.full(n, None, dtype=object)
            for i in rows:
                obj[i] = {k: v[i] for k, v in final_obs.items()}
            self.world.reset_rows(rows, [self._rngs[i] for i in rows])
            infos = self._infos(np.ones(n, dtype=bool))
            infos = {"final_obs": obj, "_final_obs": done.copy(),
                     "final_info": final_info, "_final_info": done.copy(), **infos}
        else:
            infos = self._infos(np.ones(n, dtype=bool))
        self._autoreset = done
        return self._obs(), reward, terminated, truncated, infos

    def compute_reward(self, achieved_goal, desired_goal, info) -> np.ndarray:
        """Vectorised reward for relabelled goals, as :meth:`DubinsReachEnv.compute_reward`."""
        return self.world.compute_reward(achieved_goal, desired_goal, info)

    def compute_terminated(self, achieved_goal, desired_goal, info) -> np.ndarray:
        """As :meth:`DubinsReachEnv.compute_terminated`."""
        return self.world.compute_terminated(achieved_goal, desired_goal, info)

    def _obs(self) -> dict[str, np.ndarray]:
        return self.world.observation()

    def _infos(self, mask: np.ndarray) -> dict[str, np.ndarray]:
        """Infos in Gymnasium's vector layout: ``key`` (N values) and ``_key`` (who has it)."""
        out: dict[str, np.ndarray] = {}
        for key, value in self.world.info_arrays().items():
            if mask.all():
                out[key] = value
            else:
                out[key] = np.where(mask, value, np.zeros((), dtype=value.dtype))
            out[f"_{key}"] = mask.copy()
        return out


def make_reach_vector_env(num_envs: int, **kwargs: Any) -> DubinsVectorEnv:
    """Vector entry point for ``DubinsReach-v0`` (``gym.make_vec(..., "vector_entry_point")``)."""
    return DubinsVectorEnv(num_envs, task="reach", **kwargs)


def make_obstacles_vector_env(num_envs: int, **kwargs: Any) -> DubinsVectorEnv:
    """Vector entry point for ``DubinsObstacles-v0``."""
    return DubinsVectorEnv(num_envs, task="obstacles", **kwargs)
