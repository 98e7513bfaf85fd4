"""Evaluation of Dubins policies over a fixed, seeded set of starts (batched: one forward pass
of the policy per step for all episodes).

A *policy* here is any callable mapping a batch of observations to a batch of actions: for the
goal envs a dict batch (``observation`` / ``achieved_goal`` / ``desired_goal``), for the
dogfight a ``(G, n_obs)`` array. ``flightcombat.td3.load_policy`` gives such callables.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from flightcombat.dubins.envs import DubinsVectorEnv
from flightcombat.dubins.vehicle import DT_S

#: First seed of the default evaluation starts. Training seeds come from hashed
#: (seed, env, episode) streams, so these plain integers are held out from training.
EVAL_SEED_BASE = 10_000
#: The issue's evaluation size: 100 starts.
DEFAULT_EPISODES = 100


def eval_seeds(episodes: int = DEFAULT_EPISODES, seed: int = 0) -> list[int]:
    """The fixed evaluation starts: ``EVAL_SEED_BASE + 1000 * seed + i``."""
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    return [EVAL_SEED_BASE + 1000 * seed + i for i in range(episodes)]


def seed_ranges(seeds: Sequence[int]) -> str:
    """``seeds`` as their runs of consecutive integers: ``10000..10099, 11000..11099``."""
    runs: list[list[int]] = []
    for s in seeds:
        if runs and s == runs[-1][1] + 1:
            runs[-1][1] = s
        else:
            runs.append([s, s])
    return ", ".join(f"{a}..{b}" if b > a else str(a) for a, b in runs)


@dataclass
class ReachReport:
    """Figures of a reach/obstacle evaluation; times are over the successful episodes."""

    env: str
    episodes: int
    success_rate: float
    mean_time_to_target_s: float | None
    mean_steps_to_target: float | None
    mean_wall_hits: float
    episodes_with_wall_hits: int
    total_wall_hits: int
    mean_return: float
    seeds: str

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def lines(self) -> list[str]:
        t = ("n/a" if self.mean_time_to_target_s is None
             else f"{self.mean_time_to_target_s:.1f} s ({self.mean_steps_to_target:.0f} steps)")
        return [f"{self.env}: {self.episodes} episodes from seeds {self.seeds}",
                f"  success rate          {self.success_rate:.1%}",
                f"  mean time to target   {t}",
                f"  wall hits             {self.mean_wall_hits:.2f} per episode,"
                f" {self.total_wall_hits} in all, in {self.episodes_with_wall_hits} episodes",
                f"  mean return           {self.mean_return:.3f}"]


def evaluate_reach(policy: Callable[[Mapping[str, np.ndarray]], np.ndarray], task: str,
                   env_kwargs: Mapping[str, Any] | None = None,
                   seeds: Sequence[int] | None = None, env_id: str = "") -> ReachReport:
    """Run one noiseless episode per seed (``DubinsReachEnv.reset(seed=s)``'s start) at once.

    ``task``: ``"reach"`` or ``"obstacles"``. Episode ``i`` of the batch is exactly the single
    env's episode from ``reset(seed=seeds[i])``.
    """
    seeds = list(seeds if seeds is not None else eval_seeds())
    n = len(seeds)
    env = DubinsVectorEnv(n, task=task, **dict(env_kwargs or {}))
    obs, _ = env.reset(seed=seeds)
    live = np.ones(n, dtype=bool)
    success = np.zeros(n, dtype=bool)
    steps = np.zeros(n, dtype=np.int64)
    hits = np.zeros(n, dtype=np.int64)
    ret = np.zeros(n)
    while live.any():
        actions = np.asarray(policy(obs), dtype=np.float32).reshape(n, 2)
        obs, reward, term, trunc, info = env.step(actions)
        ret += np.where(live, reward, 0.0)
        hits += live & info["wall_hit"]
        done = live & (term | trunc)
        success[done] = term[done]
        steps[done] = info["steps"][done]
        live &= ~done
    ok = success.sum()
    return ReachReport(
        env=env_id or f"Dubins {task}", episodes=n, success_rate=float(success.mean()),
        mean_time_to_target_s=float(steps[success].mean() * DT_S) if ok else None,
        mean_steps_to_target=float(steps[success].mean()) if ok else None,
        mean_wall_hits=float(hits.mean()), episodes_with_wall_hits=int((hits > 0).sum()),
        total_wall_hits=int(hits.sum()), mean_return=float(ret.mean()),
        seeds=seed_ranges(seeds))


@dataclass
class DogfightReport:
    """Figures of a dogfight evaluation (agent = ``uav_0``)."""

    env: str
    opponent: str
    engagements: int
    win_rate: float
    loss_rate: float
    draw_rate: float
    mean_time_to_kill_s: float | None
    mean_agent_wall_hits: float
    mean_opponent_wall_hits: float
    mean_return: float
    seeds: str

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def lines(self) -> list[str]:
        t = "n/a" if self.mean_time_to_kill_s is None else f"{self.mean_time_to_kill_s:.1f} s"
        return [f"{self.env} against {self.opponent}: {self.engagements} engagements from"
                f" seeds {self.seeds}",
                f"  won {self.win_rate:.1%}   lost {self.loss_rate:.1%}   drawn"
                f" {self.draw_rate:.1%}",
                f"  mean time to a win    {t}",
                f"  wall hits per engagement: agent {self.mean_agent_wall_hits:.2f},"
                f" opponent {self.mean_opponent_wall_hits:.2f}",
                f"  mean return           {self.mean_return:.2f}"]


def evaluate_dogfight(policy: Callable[[np.ndarray], np.ndarray], opponent: Any,
                      env_kwargs: Mapping[str, Any] | None = None,
                      seeds: Sequence[int] | None = None,
                      env_id: str = "flightcombat/DubinsDogfight-v0") -> DogfightReport:
    """``policy`` flies ``uav_0`` against ``opponent`` (a name or an object with ``act``)."""
    from flightcombat.dubins.dogfight import _make_task, batched_engagements
    from flightcombat.dubins.opponents import make_opponent

    seeds = list(seeds if seeds is not None else eval_seeds())
    task = _make_task(**dict(env_kwargs or {}))
    opp = make_opponent(opponent, task, seed=seeds[0])
    res = batched_engagements(task, policy, opp, seeds)
    out = res["outcome"]
    won = out == 1
    return DogfightReport(
        env=env_id, opponent=opponent if isinstance(opponent, str) else type(opponent).__name__,
        engagements=len(seeds), win_rate=float(won.mean()), loss_rate=float((out == -1).mean()),
        draw_rate=float((out == 0).mean()),
        mean_time_to_kill_s=float(res["steps"][won].mean() * DT_S) if won.any() else None,
        mean_agent_wall_hits=float(res["agent_wall_hits"].mean()),
        mean_opponent_wall_hits=float(res["opponent_wall_hits"].mean()),
        mean_return=float(res["return"].mean()),
        seeds=seed_ranges(seeds))


def fly_reach_episode(policy: Callable[[Mapping[str, np.ndarray]], np.ndarray], task: str,
                      env_kwargs: Mapping[str, Any] | None = None, seed: int = EVAL_SEED_BASE,
                      lidar_every_steps: int = 25) -> dict[str, Any]:
    """One noiseless episode in a single env, recorded for a picture: the path (metres),
    LIDAR snapshots ``(x, y, heading, ranges)`` every ``lidar_every_steps``, wall-hit points."""
    from flightcombat.dubins.envs import DubinsObstaclesEnv, DubinsReachEnv

    cls = DubinsObstaclesEnv if task == "obstacles" else DubinsReachEnv
    env = cls(**dict(env_kwargs or {}))
    obs, _ = env.reset(seed=seed)
    w = env.world

    def snapshot() -> tuple[float, float, float, np.ndarray]:
        s = w.state
        return float(s.x_m[0]), float(s.y_m[0]), float(s.heading_rad[0]), w.lidar_m()[0]

    path, lidar, hits = [w.position_m()[0].copy()], [snapshot()], []
    t, info, terminated = 0, {}, False
    while True:
        batch = {k: v[None] for k, v in obs.items()}
        action = np.asarray(policy(batch), dtype=np.float32).reshape(2)
        obs, _, terminated, truncated, info = env.step(action)
        t += 1
        path.append(w.position_m()[0].copy())
        if info["wall_hit"]:
            hits.append(path[-1])
        if t % lidar_every_steps == 0:
            lidar.append(snapshot())
        if terminated or truncated:
            break
    lidar.append(snapshot())
    return {"layout": env.task.layout, "target_m": tuple(env.world.target_m[0]),
            "target_radius_m": env.task.target_radius_m, "path_m": np.array(path),
            "lidar": lidar, "beam_offsets_rad": w.beam_offsets_rad,
            "lidar_range_m": env.task.lidar_range_m,
            "hits_m": np.array(hits).reshape(-1, 2), "success": bool(terminated),
            "steps": t, "seed": seed}


def dogfight_picture(policy: Callable[[np.ndarray], np.ndarray], opponent: Any,
                     env_kwargs: Mapping[str, Any] | None, seeds: Sequence[int],
                     path: Any) -> Any:
    """Draw the first engagement of ``seeds`` that the agent won (else the first one)."""
    from flightcombat.dubins.dogfight import _make_task, batched_engagements
    from flightcombat.dubins.opponents import make_opponent
    from flightcombat.dubins.render import save_dogfight_picture

    seeds = list(seeds)
    task = _make_task(**dict(env_kwargs or {}))
    opp = make_opponent(opponent, task, seed=seeds[0])
    res = batched_engagements(task, policy, opp, seeds, record=True)
    won = np.flatnonzero(res["outcome"] == 1)
    i = int(won[0]) if won.size else 0
    p = res["paths_m"][i]
    result = {1: "won", -1: "lost", 0: "drawn"}[int(res["outcome"][i])]
    name = opponent if isinstance(opponent, str) else type(opponent).__name__
    return save_dogfight_picture(
        [p[:, 0], p[:, 1]], task.layout, path, labels=("trained agent (uav_0)", name),
        title=f"seed {seeds[i]}: {result} after {res['steps'][i] * DT_S:.1f} s",
        kill_point_m=p[-1, 1] if res["outcome"][i] == 1 else None)
