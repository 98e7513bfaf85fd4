"""Demonstration collection: an expert flies ``F16Dogfight-v0`` and its seat is recorded.

The expert is any object with the :class:`~flightcombat.jsbsim_env.opponents.Opponent`
protocol (``reset(seed)``, ``act(observation, view)``), passed in: bc never imports the
autopilot (``flightcombat demos``, in the room above, hands it over). The expert flies the
env's agent seat; each step records the observation it acted on (the env's observation
preset), its *clean* action, the action executed, the reward, and the episode's end.

Noise injection (``noise_sigma``): the executed action is the expert's plus Gaussian noise
of that standard deviation on every axis, clipped to [-1, 1], while the clean action is
the label. The states then include the expert's recoveries from small upsets, which a
clone otherwise never sees (the DART idea: Laskey et al., "DART: Noise Injection for Robust
Imitation Learning", CoRL 2017).

With ``clean_gun_zone``, no noise is added while the target is inside the gun zone (inside
gun range and near the nose, :data:`~flightcombat.bc.trainer.GUN_ZONE_MAX_RANGE_M` and
``GUN_ZONE_MAX_ANGLE_DEG``): the expert kills within seconds of reaching a gun solution, and
noise of 0.5 on the stick there leaves the data with recoveries only, never the fine, steady
tracking that holds the target in a 2 deg cone.

Determinism: the same expert, opponents, seed and config give the same arrays, bit for bit
(episode seeds, start geometry and noise all come from ``seed``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from flightcombat.bc.dataset import FORMAT_NAME, FORMAT_VERSION, DemoDataset, build_dataset
from flightcombat.bc.trainer import GUN_ZONE_MAX_ANGLE_DEG, GUN_ZONE_MAX_RANGE_M
from flightcombat.jsbsim_env.actions import ACTION_DIM, ACTION_FIELDS
from flightcombat.jsbsim_env.dogfight import F16DogfightEnv
from flightcombat.jsbsim_env.engagement import DogfightConfig
from flightcombat.jsbsim_env.opponents import Opponent
from flightcombat.jsbsim_env.starts import START_KINDS

ENV_ID = "flightcombat/F16Dogfight-v0"
#: One line per action, for the dataset's metadata (see ``jsbsim_env.actions``).
ACTION_MAPPING: tuple[str, ...] = (
    "throttle: [-1, 1] -> fcs/throttle-cmd-norm = (a + 1) / 2 (f16: 0.5 military, 1 full"
    " burner)",
    "speedbrake: a > 0 -> fcs/speedbrake-cmd-norm = 1 (open), else 0",
    "elevator: [-1, 1] -> fcs/elevator-cmd-norm = a (+1 forward stick, -1 full aft), added"
    " to the trimmed pitch trim",
    "rudder: [-1, 1] -> fcs/rudder-cmd-norm = a (+1 yaws the nose left)",
    "aileron: [-1, 1] -> fcs/aileron-cmd-norm = a (+1 rolls right)",
)
#: Seed-sequence spawn keys: episode seeds and action noise never share a stream.
_EPISODE_STREAM, _NOISE_STREAM = 0, 1


@dataclasses.dataclass(frozen=True)
class EpisodeSummary:
    """What one recorded episode was, for progress reports."""

    index: int
    opponent: str
    start: str
    winner: str
    reason: str
    steps: int
    expert_return: float


def collect_demos(
    expert: Opponent,
    opponents: Mapping[str, Opponent],
    episodes: int,
    *,
    config: DogfightConfig | dict | None = None,
    seed: int = 0,
    noise_sigma: float = 0.0,
    clean_gun_zone: bool = False,
    starts: Sequence[str] | None = None,
    expert_name: str | None = None,
    on_step: Callable[[], None] | None = None,
    on_episode: Callable[[EpisodeSummary], None] | None = None,
    env: F16DogfightEnv | None = None,
    extra_metadata: Mapping[str, Any] | None = None,
) -> DemoDataset:
    """Fly ``episodes`` with ``expert`` in the agent seat and return the recorded dataset.

    Args:
        expert: the pilot to record (the ``Opponent`` protocol).
        opponents: name -> pilot of the other seat; episode ``k`` flies against the
            ``k % len(opponents)``-th, so every opponent gets its share.
        episodes: how many episodes (>= 1).
        config: the env's ``DogfightConfig`` (or a dict of its fields).
        seed: seeds every episode's reset and the noise.
        noise_sigma: standard deviation of the noise added to the executed action (>= 0).
        clean_gun_zone: no noise while the target is in the gun zone (module doc).
        starts: start geometries to cycle through (default: the env draws them).
        expert_name: recorded in the metadata (default: the expert's ``name`` or class).
        on_step / on_episode: progress callbacks (a progress bar, a log line).
        env: an existing env to fly (its config is used); built from ``config`` if absent.
        extra_metadata: added to the dataset's metadata.
    """
    if episodes < 1:
        raise ValueError(f"episodes = {episodes}: record at least one episode")
    if not opponents:
        raise ValueError("opponents is empty: name at least one opponent to fly against")
    if not (noise_sigma >= 0.0 and np.isfinite(noise_sigma)):
        raise ValueError(f"noise_sigma = {noise_sigma} must be a finite number >= 0")
    for name, pilot in {"expert": expert, **opponents}.items():
        if not isinstance(pilot, Opponent):
            raise TypeError(f"{name} {pilot!r} does not implement the Opponent protocol")
    if starts is not None:
        bad = [s for s in starts if s not in START_KINDS]
        if bad or not starts:
            raise ValueError(f"starts {list(starts)}: allowed {', '.join(START_KINDS)}")
    if env is None:
        env = F16DogfightEnv(config=config, opponent=next(iter(opponents.values())))
    names = list(opponents)
    episode_rng, noise_rng = (np.random.default_rng(s)
                              for s in np.random.SeedSequence(seed).spawn(2))
    expert_uses_obs = getattr(expert, "uses_observation", True)

    obs_rows: list[np.ndarray] = []
    next_rows: list[np.ndarray] = []
    clean_rows: list[np.ndarray] = []
    exec_rows: list[np.ndarray] = []
    rewards: list[float] = []
    terminated: list[bool] = []
    truncated: list[bool] = []
    lengths: list[int] = []
    seeds: list[int] = []
    ep_opponents: list[str] = []
    winners: list[str] = []
    reasons: list[str] = []
    start_kinds: list[str] = []
    for k in range(episodes):
        name = names[k % len(names)]
        env.opponent = opponents[name]
        episode_seed = int(episode_rng.integers(2**31 - 1))
        options = {"start": starts[k % len(starts)]} if starts else None
        obs, info = env.reset(seed=episode_seed, options=options)
        expert.reset(episode_seed)
        steps, ret = 0, 0.0
        while True:
            view = env.engagement.views[0]
            clean = np.asarray(expert.act(obs if expert_uses_obs else None, view), dtype=np.float64)
            if clean.shape != (ACTION_DIM,) or not np.isfinite(clean).all():
                raise ValueError(
                    f"expert returned {clean!r}: need {ACTION_DIM} finite numbers {ACTION_FIELDS}"
                )
            clean = np.clip(clean, -1.0, 1.0)
            executed = clean
            if noise_sigma > 0.0:
                # Drawn every step, so that the noise stream does not depend on the zone.
                noise = noise_rng.normal(0.0, noise_sigma, ACTION_DIM)
                if not (clean_gun_zone and _in_gun_zone(view)):
                    executed = np.clip(clean + noise, -1, 1)
            next_obs, reward, term, trunc, info = env.step(executed.astype(np.float32))
            obs_rows.append(obs)
            next_rows.append(next_obs)
            clean_rows.append(clean)
            exec_rows.append(executed)
            rewards.append(float(reward))
            terminated.append(bool(term))
            truncated.append(bool(trunc) and not term)
            steps += 1
            ret += float(reward)
            if on_step is not None:
                on_step()
            obs = next_obs
            if term or trunc:
                break
        lengths.append(steps)
        seeds.append(episode_seed)
        ep_opponents.append(name)
        winners.append(str(info.get("winner") or "draw"))
        reasons.append(str(info.get("reason") or ""))
        start_kinds.append(str(info.get("start") or ""))
        if on_episode is not None:
            on_episode(EpisodeSummary(k, name, start_kinds[-1], winners[-1], reasons[-1],
                                      steps, ret))

    lengths_arr = np.asarray(lengths, dtype=np.int32)
    arrays = {
        "observations": np.asarray(obs_rows, dtype=np.float32),
        "actions": np.asarray(clean_rows, dtype=np.float32),
        "executed_actions": np.asarray(exec_rows, dtype=np.float32),
        "rewards": np.asarray(rewards, dtype=np.float32),
        "next_observations": np.asarray(next_rows, dtype=np.float32),
        "terminated": np.asarray(terminated, dtype=bool),
        "truncated": np.asarray(truncated, dtype=bool),
        "episode_ids": np.repeat(np.arange(episodes, dtype=np.int32), lengths_arr),
        "steps": np.concatenate([np.arange(n, dtype=np.int32) for n in lengths]),
        "episode_lengths": lengths_arr,
        "episode_seeds": np.asarray(seeds, dtype=np.int64),
        "episode_opponents": np.asarray(ep_opponents),
        "episode_winners": np.asarray(winners),
        "episode_reasons": np.asarray(reasons),
        "episode_starts": np.asarray(start_kinds),
    }
    metadata = demo_metadata(env, expert, expert_name, names, seed, noise_sigma, starts)
    metadata["clean_gun_zone"] = bool(clean_gun_zone)
    metadata.update(extra_metadata or {})
    return build_dataset(arrays, metadata)


def _in_gun_zone(view) -> bool:
    g = view.geometry
    return (g.range_m <= GUN_ZONE_MAX_RANGE_M
            and np.degrees(g.gun_angle_rad) <= GUN_ZONE_MAX_ANGLE_DEG)


def demo_metadata(env: F16DogfightEnv, expert: Opponent, expert_name: str | None,
                  opponents: Sequence[str], seed: int, noise_sigma: float,
                  starts: Sequence[str] | None) -> dict[str, Any]:
    """The metadata block of a dataset recorded in ``env`` (see ``bc.dataset``)."""
    import jsbsim

    import flightcombat

    space = env.observation_space
    return {
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        "env_id": ENV_ID,
        "env_config": _jsonable(dataclasses.asdict(env.config)),
        "observation_preset": env.config.observation,
        "observation_fields": list(env.observation_fields),
        "observation_low": [float(x) for x in space.low],
        "observation_high": [float(x) for x in space.high],
        "action_fields": list(ACTION_FIELDS),
        "action_mapping": list(ACTION_MAPPING),
        "expert": expert_name or getattr(expert, "name", type(expert).__name__),
        "opponents": list(opponents),
        "starts": list(starts) if starts else None,
        "seed": int(seed),
        "noise_sigma": float(noise_sigma),
        "decision_dt_s": env.engagement.decision_dt_s,
        "package_version": flightcombat.__version__,
        "jsbsim_version": jsbsim.__version__,
        "numpy_version": np.__version__,
    }


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, float | int | str | bool) or value is None:
        return value
    return str(value)
