"""Small, honest goal env for checking HER: a 2D point mass with a sparse reward.

Importing this module registers ``flightcombat/PointMassGoal-v0`` with Gymnasium, so a
config can name ``env = "flightcombat.td3.testing_envs:flightcombat/PointMassGoal-v0"``
(Gymnasium imports the module before the ``:``).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

#: Half-width of the square arena, m.
ARENA_HALF_WIDTH_M = 1.0
#: Distance at which the goal counts as reached, m (small: random flailing seldom hits it).
GOAL_TOLERANCE_M = 0.05
#: Largest displacement per step, m (an action of norm 1 per axis moves this far).
MAX_STEP_M = 0.1
#: Episode length limit, steps (enough to cross the arena's diagonal ~1.5 times).
MAX_EPISODE_STEPS = 30
#: Starts closer to the goal than this are redrawn, so an episode is never won at reset.
MIN_START_DISTANCE_M = 0.3


class PointMassGoalEnv(gym.Env):
    """## Description
    A point mass in a square arena must reach a goal point. The reward is sparse: -1 per step
    until the goal is within ``GOAL_TOLERANCE_M``, then 0 and the episode ends.

    ## Action Space
    ``Box(-1, 1, (2,))``: displacement along x and y as a fraction of ``MAX_STEP_M``.

    ## Observation Space
    ``Dict`` with (all in m, each in ``[-ARENA_HALF_WIDTH_M, ARENA_HALF_WIDTH_M]``):

    | key | index | meaning |
    |---|---|---|
    | observation | 0, 1 | position x, y |
    | achieved_goal | 0, 1 | position x, y |
    | desired_goal | 0, 1 | goal x, y |

    ## Rewards
    ``compute_reward(achieved, desired, info) = -(distance > GOAL_TOLERANCE_M)`` (vectorised).

    ## Starting State
    Position and goal uniform in the arena, at least ``MIN_START_DISTANCE_M`` apart.

    ## Episode End
    Terminated when the goal is reached (``compute_terminated``); truncated after
    ``MAX_EPISODE_STEPS`` steps. ``info["is_success"]`` flags a reached goal.

    ## Arguments
    ``max_episode_steps`` (default ``MAX_EPISODE_STEPS``), ``tolerance_m``.
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(
        self, max_episode_steps: int = MAX_EPISODE_STEPS, tolerance_m: float = GOAL_TOLERANCE_M
    ) -> None:
        box = gym.spaces.Box(-ARENA_HALF_WIDTH_M, ARENA_HALF_WIDTH_M, (2,), np.float32)
        self.observation_space = gym.spaces.Dict(
            {"observation": box, "achieved_goal": box, "desired_goal": box}
        )
        self.action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.max_episode_steps, self.tolerance_m = int(max_episode_steps), float(tolerance_m)
        self._pos = np.zeros(2, np.float32)
        self._goal = np.zeros(2, np.float32)
        self._t = 0

    def _obs(self) -> dict[str, np.ndarray]:
        return {
            "observation": self._pos.copy(),
            "achieved_goal": self._pos.copy(),
            "desired_goal": self._goal.copy(),
        }

    def compute_reward(
        self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any
    ) -> np.ndarray:
        d = np.linalg.norm(np.asarray(achieved_goal) - np.asarray(desired_goal), axis=-1)
        return -(d > self.tolerance_m).astype(np.float32)

    def compute_terminated(
        self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any
    ) -> np.ndarray:
        d = np.linalg.norm(np.asarray(achieved_goal) - np.asarray(desired_goal), axis=-1)
        return d <= self.tolerance_m

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        h = ARENA_HALF_WIDTH_M
        while True:
            self._pos = self.np_random.uniform(-h, h, 2).astype(np.float32)
            self._goal = self.np_random.uniform(-h, h, 2).astype(np.float32)
            if np.linalg.norm(self._pos - self._goal) >= MIN_START_DISTANCE_M:
                break
        self._t = 0
        return self._obs(), {"is_success": False}

    def step(self, action: np.ndarray):
        a = np.clip(np.asarray(action, np.float32), -1.0, 1.0)
        self._pos = np.clip(
            self._pos + MAX_STEP_M * a, -ARENA_HALF_WIDTH_M, ARENA_HALF_WIDTH_M
        ).astype(np.float32)
        self._t += 1
        obs = self._obs()
        reward = float(self.compute_reward(obs["achieved_goal"], obs["desired_goal"], None))
        terminated = bool(self.compute_terminated(obs["achieved_goal"], obs["desired_goal"], None))
        truncated = self._t >= self.max_episode_steps and not terminated
        return obs, reward, terminated, truncated, {"is_success": terminated}


POINT_MASS_ID = "flightcombat/PointMassGoal-v0"
if POINT_MASS_ID not in gym.registry:
    gym.register(id=POINT_MASS_ID, entry_point=PointMassGoalEnv)
