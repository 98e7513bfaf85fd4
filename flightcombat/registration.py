"""Gymnasium registrations for every flightcombat environment.

Entry points are strings, so registering imports neither JSBSim nor torch.
"""

from __future__ import annotations

import gymnasium as gym

#: (id, entry point). Environments enforce their own time limits (no TimeLimit wrapper).
_ENVS: tuple[tuple[str, str], ...] = (
    ("flightcombat/F16Dogfight-v0", "flightcombat.envs:make_f16_dogfight"),
    ("flightcombat/DubinsReach-v0", "flightcombat.dubins.envs:DubinsReachEnv"),
    ("flightcombat/DubinsObstacles-v0", "flightcombat.dubins.envs:DubinsObstaclesEnv"),
    ("flightcombat/DubinsDogfight-v0", "flightcombat.dubins.dogfight:DubinsDogfightEnv"),
)


def register_envs() -> None:
    for env_id, entry_point in _ENVS:
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry_point)
