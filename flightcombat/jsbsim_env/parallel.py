"""A PettingZoo ``ParallelEnv``: two learners fly the same engagement, ``blue`` and ``red``."""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv

from flightcombat.jsbsim_env.actions import ACTION_DIM
from flightcombat.jsbsim_env.dogfight import _as_config
from flightcombat.jsbsim_env.engagement import SEATS, DogfightConfig, Engagement


class F16DogfightParallelEnv(ParallelEnv):
    """Two-agent version of :class:`~flightcombat.jsbsim_env.dogfight.F16DogfightEnv`.

    Agents ``"blue"`` and ``"red"`` each act with the 5-axis action and observe from their own
    seat (same preset and tables as the single-agent env). Each gets its own reward from the
    same terms; ``infos[agent]["winner"]`` is ``"blue"``, ``"red"`` or ``"draw"``. Both agents
    leave together when the engagement ends (terminated or truncated for both).
    """

    metadata = {"render_modes": [], "name": "f16_dogfight_v0", "is_parallelizable": True}

    def __init__(self, config: DogfightConfig | dict | None = None) -> None:
        self.config = _as_config(config)
        self.engagement = Engagement(self.config)
        self.possible_agents = list(SEATS)
        self.agents: list[str] = []
        self._obs_space = self.engagement.observer.space
        self._act_space = spaces.Box(-1.0, 1.0, (ACTION_DIM,), dtype=np.float32)
        self._np_random, _ = seeding.np_random(None)

    @functools.cache  # noqa: B019 - two agents, spaces never change
    def observation_space(self, agent: str) -> spaces.Box:
        return self._obs_space

    @functools.cache  # noqa: B019
    def action_space(self, agent: str) -> spaces.Box:
        return self._act_space

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is not None:
            self._np_random, _ = seeding.np_random(seed)
        options = options or {}
        self.engagement.reset(
            self._np_random, kind=options.get("start"), starts=options.get("starts")
        )
        self.agents = list(self.possible_agents)
        obs = {a: self.engagement.observation(i) for i, a in enumerate(SEATS)}
        infos = {a: self.engagement.info(i) for i, a in enumerate(SEATS)}
        return obs, infos

    def step(self, actions: dict[str, np.ndarray]):
        if not self.agents:
            raise RuntimeError("the engagement is over: call reset() before step()")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"step() needs an action for every live agent; missing {missing}")
        out = self.engagement.step(actions["blue"], actions["red"])
        obs = {a: self.engagement.observation(i) for i, a in enumerate(SEATS)}
        rewards = {a: self.engagement.reward(i) for i, a in enumerate(SEATS)}
        terms = {a: out.terminated for a in SEATS}
        truncs = {a: out.truncated for a in SEATS}
        infos = {a: self.engagement.info(i) for i, a in enumerate(SEATS)}
        if out.terminated or out.truncated:
            self.agents = []
        return obs, rewards, terms, truncs, infos
