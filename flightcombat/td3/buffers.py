"""Replay buffers on preallocated arrays: uniform, HER, and demo-seeded.

All three expose the same two calls, so a trainer (this package's, or the Dubins self-play
one that trains two agents on one buffer) can compose them freely:

* ``add(obs, action, reward, next_obs, terminated, ...)``: a batch of transitions with a
  leading ``num_envs`` axis (a single transition may omit it). Actions are stored in env
  units, exactly what ``env.step`` received.
* ``sample(batch_size) -> Batch``: tensors on the buffer's device.
* ``sample_rows(batch_size, out=None)``: the same draw as one numpy block of rows
  (:func:`batch_from_rows`), written into ``out`` when given; :class:`BatchSampler` uses it
  to refill one preallocated batch.

Every buffer draws indices from its own ``numpy.random.Generator`` whose state goes into
``state_dict`` (so a resumed run samples the same batches).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, NamedTuple

import numpy as np
import torch

#: The dict keys of a goal env, and the order in which the actor sees them (flattened).
GOAL_OBS_KEYS: tuple[str, str] = ("observation", "desired_goal")


class Batch(NamedTuple):
    """A batch of transitions. ``actions`` are in env units; ``terminations`` are 0/1 floats."""

    obs: torch.Tensor  # (B, obs_dim)
    actions: torch.Tensor  # (B, act_dim)
    rewards: torch.Tensor  # (B,)
    next_obs: torch.Tensor  # (B, obs_dim)
    terminations: torch.Tensor  # (B,)
    #: True for expert transitions (demo-seeded buffer only; None elsewhere).
    is_demo: torch.Tensor | None = None


def flatten_goal_obs(obs: Mapping[str, np.ndarray]) -> np.ndarray:
    """``observation`` and ``desired_goal`` concatenated on the last axis (what the actor sees)."""
    return np.concatenate([np.asarray(obs[k], dtype=np.float32) for k in GOAL_OBS_KEYS], axis=-1)


def _rows(x: Any, dim: int, name: str, n: int | None = None) -> np.ndarray:
    """``x`` as a float32 ``(n, dim)`` array (a single row may come without the batch axis)."""
    arr = np.asarray(x, dtype=np.float32)
    if arr.ndim == 1 and (n is None or n == 1) and arr.shape[0] == dim:
        arr = arr[None]
    if arr.ndim != 2 or arr.shape[1] != dim or (n is not None and arr.shape[0] != n):
        want = f"({n if n is not None else 'n'}, {dim})"
        raise ValueError(f"{name} has shape {np.shape(x)}, expected {want}")
    return arr


def _flags(x: Any, n: int, name: str) -> np.ndarray:
    arr = np.asarray(x, dtype=np.float32).reshape(-1)
    if arr.shape[0] != n:
        raise ValueError(f"{name} has {arr.shape[0]} entries, expected {n}")
    return arr


class ReplayBuffer:
    """Uniform replay of flat transitions in circular, preallocated float32 arrays."""

    def __init__(
        self,
        capacity: int,
        obs_dim: int,
        act_dim: int,
        device: str | torch.device = "cpu",
        seed: int | None = None,
    ) -> None:
        if capacity < 1:
            raise ValueError(f"ReplayBuffer: capacity must be >= 1, got {capacity}")
        self.capacity, self.obs_dim, self.act_dim = int(capacity), int(obs_dim), int(act_dim)
        self.device = torch.device(device)
        self.rng = np.random.default_rng(seed)
        # One row per transition, [obs | action | reward | next_obs | terminated]: sampling is
        # one gather instead of five, and the fields below are column views of it.
        o, a = self.obs_dim, self.act_dim
        self._rows = np.zeros((self.capacity, 2 * o + a + 2), dtype=np.float32)
        self.obs = self._rows[:, :o]
        self.actions = self._rows[:, o : o + a]
        self.rewards = self._rows[:, o + a]
        self.next_obs = self._rows[:, o + a + 1 : 2 * o + a + 1]
        self.terminations = self._rows[:, 2 * o + a + 1]
        self.pos = 0
        self.size = 0

    @classmethod
    def from_arrays(
        cls,
        obs: np.ndarray,
        actions: np.ndarray,
        rewards: np.ndarray,
        next_obs: np.ndarray,
        terminations: np.ndarray,
        device: str | torch.device = "cpu",
        seed: int | None = None,
    ) -> ReplayBuffer:
        """A buffer holding exactly these transitions (e.g. a demonstration dataset)."""
        obs = np.asarray(obs, dtype=np.float32)
        actions = np.asarray(actions, dtype=np.float32)
        if obs.ndim != 2 or actions.ndim != 2 or len(obs) == 0:
            raise ValueError(
                "from_arrays: obs and actions must be non-empty 2-D arrays, got "
                f"{obs.shape}, {actions.shape}"
            )
        buf = cls(len(obs), obs.shape[1], actions.shape[1], device=device, seed=seed)
        buf.add(obs, actions, rewards, next_obs, terminations)
        return buf

    def __len__(self) -> int:
        return self.size

    def add(
        self,
        obs: np.ndarray,
        action: np.ndarray,
        reward: np.ndarray | float,
        next_obs: np.ndarray,
        terminated: np.ndarray | bool,
        truncated: np.ndarray | bool | None = None,
        infos: Any = None,
    ) -> None:
        """Store a batch of transitions; ``truncated`` and ``infos`` are accepted and unused."""
        obs = _rows(obs, self.obs_dim, "obs")
        n = obs.shape[0]
        action = _rows(action, self.act_dim, "action", n)
        next_obs = _rows(next_obs, self.obs_dim, "next_obs", n)
        reward = _flags(reward, n, "reward")
        terminated = _flags(terminated, n, "terminated")
        if not (
            np.isfinite(obs).all()
            and np.isfinite(action).all()
            and np.isfinite(reward).all()
            and np.isfinite(next_obs).all()
        ):
            raise ValueError("ReplayBuffer.add: transition contains NaN or inf")
        idx = (self.pos + np.arange(n)) % self.capacity
        self.obs[idx], self.actions[idx], self.rewards[idx] = obs, action, reward
        self.next_obs[idx], self.terminations[idx] = next_obs, terminated
        self.pos = int((self.pos + n) % self.capacity)
        self.size = min(self.size + n, self.capacity)

    def sample_indices(self, batch_size: int) -> np.ndarray:
        if self.size == 0:
            raise ValueError("ReplayBuffer.sample: the buffer is empty")
        return self.rng.integers(0, self.size, size=batch_size)

    def get(self, idx: np.ndarray) -> Batch:
        """The transitions at ``idx`` as a :class:`Batch` on the buffer's device."""
        return batch_from_rows(self.get_rows(idx), self.obs_dim, self.act_dim, self.device)

    def get_rows(self, idx: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """The rows at ``idx``, ``[obs | action | reward | next_obs | terminated]``: one gather.

        With ``out`` the indices are not range-checked (numpy's checking mode would gather
        through a temporary): pass only indices below ``len(self)``, as ``sample_rows`` does.
        """
        if out is None:
            return np.take(self._rows, idx, axis=0)
        return np.take(self._rows, idx, axis=0, out=out, mode="clip")

    def sample_rows(self, batch_size: int, out: np.ndarray | None = None) -> np.ndarray:
        return self.get_rows(self.sample_indices(batch_size), out)

    def sample(self, batch_size: int) -> Batch:
        return self.get(self.sample_indices(batch_size))

    # --- checkpointing
    _ARRAYS = ("obs", "next_obs", "actions", "rewards", "terminations")

    def state_dict(self) -> dict[str, Any]:
        n = self.size
        return {
            "kind": type(self).__name__,
            "capacity": self.capacity,
            "dims": [self.obs_dim, self.act_dim],
            "pos": self.pos,
            "size": self.size,
            "rng": self.rng.bit_generator.state,
            "arrays": {k: torch.from_numpy(getattr(self, k)[:n].copy()) for k in self._ARRAYS},
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        _check_kind(self, state, [self.obs_dim, self.act_dim])
        for k in self._ARRAYS:
            getattr(self, k)[: state["size"]] = state["arrays"][k].numpy()
        self.pos, self.size = int(state["pos"]), int(state["size"])
        self.rng.bit_generator.state = state["rng"]


def _check_kind(buf: Any, state: Mapping[str, Any], dims: list[int]) -> None:
    if state.get("kind") != type(buf).__name__:
        raise ValueError(
            f"replay buffer: file holds a {state.get('kind')}, this run uses {type(buf).__name__}"
        )
    if list(state["dims"]) != dims or int(state["capacity"]) != buf.capacity:
        raise ValueError(
            f"replay buffer: file has capacity {state['capacity']} and dims {list(state['dims'])}, "
            f"this run builds capacity {buf.capacity} and dims {dims}"
        )


def row_width(obs_dim: int, act_dim: int) -> int:
    """Floats per transition row: ``[obs | action | reward | next_obs | terminated]``."""
    return 2 * obs_dim + act_dim + 2


def batch_from_rows(
    rows: np.ndarray,
    obs_dim: int,
    act_dim: int,
    device: torch.device | str = "cpu",
    is_demo: torch.Tensor | None = None,
) -> Batch:
    """A :class:`Batch` of column views of a ``(B, row_width)`` float32 block of rows.

    Every buffer hands out batches in this one layout (the fields are not contiguous;
    torch's products take the row stride as it is), so a compiled update meets one layout.
    On the CPU the block is sliced in numpy and each view wrapped without a copy: five torch
    slicing ops would cost more than the gather itself.
    """
    o, a = obs_dim, act_dim
    if rows.ndim != 2 or rows.shape[1] != row_width(o, a) or rows.dtype != np.float32:
        raise ValueError(
            f"batch_from_rows: rows of shape {rows.shape} and dtype {rows.dtype}, expected "
            f"(B, {row_width(o, a)}) float32"
        )
    cuts = (slice(0, o), slice(o, o + a), o + a, slice(o + a + 1, 2 * o + a + 1), 2 * o + a + 1)
    device = torch.device(device)
    if device.type == "cpu":
        fields = [torch.from_numpy(rows[:, c]) for c in cuts]
    else:  # one transfer, then views on the device
        block = torch.from_numpy(rows).to(device, non_blocking=True)
        fields = [block[:, c] for c in cuts]
    return Batch(*fields, is_demo=is_demo)


# --------------------------------------------------------------------------------------------
# Hindsight Experience Replay
# --------------------------------------------------------------------------------------------

GoalFn = Callable[[np.ndarray, np.ndarray, Any], np.ndarray]


class HerReplayBuffer:
    """HER (Andrychowicz et al. 2017) for goal-dict envs, on preallocated arrays.

    Transitions are staged per env and written contiguously when their episode ends, so each
    stored transition knows its episode's start and length. A sampled batch has a share
    ``k / (k + 1)`` of relabelled transitions whose desired goal is replaced by an achieved
    goal of the same episode, chosen by ``strategy``:

    * ``future``: the goal achieved at a uniformly drawn step ``t' >= t`` (never before the
      transition; ``t' = t`` is the goal the transition itself reached);
    * ``final``: the goal achieved at the episode's last step;
    * ``episode``: the goal achieved at any step of the episode.

    A relabelled transition gets its reward *and* its termination recomputed for the new goal
    with ``compute_reward(achieved_goal, desired_goal, info)`` and
    ``compute_terminated(achieved_goal, desired_goal, info)`` (both vectorised, the
    Gymnasium-Robotics ``GoalEnv`` API). Keeping the old ``terminated`` would be wrong both
    ways: a goal reached in hindsight must end the bootstrap, and a real success under the old
    goal need not be one under the new.

    Only complete episodes are sampled. ``sample`` returns flat observations
    ``[observation, desired_goal]`` (see :func:`flatten_goal_obs`).
    """

    def __init__(
        self,
        capacity: int,
        obs_dim: int,
        goal_dim: int,
        act_dim: int,
        compute_reward: GoalFn,
        compute_terminated: GoalFn,
        strategy: str = "future",
        k: int = 4,
        num_envs: int = 1,
        store_info: bool = False,
        device: str | torch.device = "cpu",
        seed: int | None = None,
    ) -> None:
        if strategy not in ("future", "final", "episode"):
            raise ValueError(
                f"HerReplayBuffer: strategy must be future, final or episode, got {strategy!r}"
            )
        if k < 1:
            raise ValueError(f"HerReplayBuffer: k must be >= 1, got {k}")
        if not callable(compute_reward) or not callable(compute_terminated):
            raise ValueError(
                "HerReplayBuffer: compute_reward and compute_terminated must be callables"
            )
        self.capacity, self.obs_dim, self.goal_dim, self.act_dim = (
            int(capacity),
            int(obs_dim),
            int(goal_dim),
            int(act_dim),
        )
        self.compute_reward, self.compute_terminated = compute_reward, compute_terminated
        self.strategy, self.k, self.num_envs = strategy, int(k), int(num_envs)
        #: Share of each batch that is relabelled (SB3's and the HER paper's k / (k + 1)).
        self.relabel_share = self.k / (self.k + 1)
        self.store_info = store_info
        self.device = torch.device(device)
        self.rng = np.random.default_rng(seed)
        c = self.capacity
        self.observation = np.zeros((c, obs_dim), dtype=np.float32)
        self.achieved_goal = np.zeros((c, goal_dim), dtype=np.float32)
        self.desired_goal = np.zeros((c, goal_dim), dtype=np.float32)
        self.actions = np.zeros((c, act_dim), dtype=np.float32)
        self.rewards = np.zeros(c, dtype=np.float32)
        self.terminations = np.zeros(c, dtype=np.float32)
        self.next_observation = np.zeros((c, obs_dim), dtype=np.float32)
        self.next_achieved_goal = np.zeros((c, goal_dim), dtype=np.float32)
        self.ep_start = np.zeros(c, dtype=np.int64)
        self.ep_len = np.zeros(c, dtype=np.int64)
        self.valid = np.zeros(c, dtype=bool)
        self.infos = np.empty(c, dtype=object) if store_info else None
        self.pos = 0
        self.size = 0  # slots ever written (<= capacity)
        self.n_valid = 0
        self._staged: list[list[tuple[Any, ...]]] = [[] for _ in range(self.num_envs)]

    def __len__(self) -> int:
        """Transitions of complete episodes (what can be sampled)."""
        return self.n_valid

    # --- adding
    def add(
        self,
        obs: Mapping[str, np.ndarray],
        action: np.ndarray,
        reward: np.ndarray | float,
        next_obs: Mapping[str, np.ndarray],
        terminated: np.ndarray | bool,
        truncated: np.ndarray | bool,
        infos: Any = None,
    ) -> None:
        """Stage one step of every env (leading axis ``num_envs``); write finished episodes.

        ``next_obs`` must be the true last observation at episode end (not the reset one).
        ``infos`` is a list of per-env dicts (kept only with ``store_info``).
        """
        n = self.num_envs
        o = _rows(obs["observation"], self.obs_dim, "obs['observation']", n)
        ag = _rows(obs["achieved_goal"], self.goal_dim, "obs['achieved_goal']", n)
        dg = _rows(obs["desired_goal"], self.goal_dim, "obs['desired_goal']", n)
        no = _rows(next_obs["observation"], self.obs_dim, "next_obs['observation']", n)
        nag = _rows(next_obs["achieved_goal"], self.goal_dim, "next_obs['achieved_goal']", n)
        a = _rows(action, self.act_dim, "action", n)
        r, term = _flags(reward, n, "reward"), _flags(terminated, n, "terminated")
        done = np.logical_or(term > 0, _flags(truncated, n, "truncated") > 0)
        for i in range(n):
            info = infos[i] if (self.store_info and infos is not None) else None
            self._staged[i].append((o[i], ag[i], dg[i], a[i], r[i], term[i], no[i], nag[i], info))
            if done[i]:
                self._write_episode(self._staged[i])
                self._staged[i] = []

    def _write_episode(self, steps: list[tuple[Any, ...]]) -> None:
        length = len(steps)
        if length > self.capacity:
            raise ValueError(
                f"HerReplayBuffer: an episode of {length} steps exceeds capacity {self.capacity}"
            )
        idx = (self.pos + np.arange(length)) % self.capacity
        # Slots about to be overwritten may belong to (the head of) old episodes: drop them.
        self.n_valid -= int(self.valid[idx].sum())
        cols = list(zip(*steps, strict=True))
        for arr, col in zip(
            (
                self.observation,
                self.achieved_goal,
                self.desired_goal,
                self.actions,
                self.rewards,
                self.terminations,
                self.next_observation,
                self.next_achieved_goal,
            ),
            cols[:8],
            strict=True,
        ):
            arr[idx] = np.stack(col)
        if self.infos is not None:
            for j, info in zip(idx, cols[8], strict=True):
                self.infos[j] = info
        self.ep_start[idx], self.ep_len[idx], self.valid[idx] = self.pos, length, True
        self.n_valid += length
        self.pos = int((self.pos + length) % self.capacity)
        self.size = min(self.size + length, self.capacity)
        # An old episode whose head was just overwritten has a tail right after: invalidate it
        # (its goals and length no longer exist). Episodes are written in order, so only the
        # slot right after this episode can start such a tail.
        j = self.pos
        if self.valid[j] and self.ep_start[j] != j:
            end = int(self.ep_start[j] + self.ep_len[j])
            tail = np.arange(j if j >= self.ep_start[j] else j + self.capacity, end) % self.capacity
            self.n_valid -= int(self.valid[tail].sum())
            self.valid[tail] = False

    def clear_staged(self) -> None:
        """Drop episodes in progress (a resumed run restarts its envs)."""
        self._staged = [[] for _ in range(self.num_envs)]

    # --- sampling
    def sample_indices(self, batch_size: int) -> np.ndarray:
        if self.n_valid == 0:
            raise ValueError("HerReplayBuffer.sample: no complete episode stored yet")
        idx = self.rng.integers(0, self.size, size=batch_size)
        bad = ~self.valid[idx]
        while bad.any():  # rare: at most one partly overwritten episode is invalid
            idx[bad] = self.rng.integers(0, self.size, size=int(bad.sum()))
            bad = ~self.valid[idx]
        return idx

    def relabel_goal_indices(self, idx: np.ndarray) -> np.ndarray:
        """Storage index of the achieved goal that replaces the desired goal of each ``idx``."""
        start, length = self.ep_start[idx], self.ep_len[idx]
        t = (idx - start) % self.capacity  # step of the transition inside its episode
        if self.strategy == "future":
            offset = self.rng.integers(t, length)  # uniform in [t, length - 1]
        elif self.strategy == "final":
            offset = length - 1
        else:  # "episode"
            offset = self.rng.integers(0, length)
        return (start + offset) % self.capacity

    def sample(self, batch_size: int) -> Batch:
        return batch_from_rows(
            self.sample_rows(batch_size), *batch_dims(self), self.device
        )

    def sample_rows(self, batch_size: int, out: np.ndarray | None = None) -> np.ndarray:
        """A batch as one block of rows (see :func:`batch_from_rows`), goals relabelled."""
        idx = self.sample_indices(batch_size)
        goals = self.desired_goal[idx]  # fancy indexing copies: safe to overwrite rows
        rewards = self.rewards[idx]
        terms = self.terminations[idx]
        n_her = int(round(batch_size * self.relabel_share))
        if n_her > 0:
            her = idx[:n_her]
            goals[:n_her] = self.next_achieved_goal[self.relabel_goal_indices(her)]
            rewards[:n_her], terms[:n_her] = self.recompute(her, goals[:n_her])
        o, g, a = self.obs_dim, self.goal_dim, self.act_dim
        rows = np.empty((batch_size, row_width(o + g, a)), dtype=np.float32) if out is None else out
        rows[:, :o], rows[:, o : o + g] = self.observation[idx], goals
        rows[:, o + g : o + g + a], rows[:, o + g + a] = self.actions[idx], rewards
        nxt = o + g + a + 1
        rows[:, nxt : nxt + o], rows[:, nxt + o : nxt + o + g] = self.next_observation[idx], goals
        rows[:, -1] = terms
        return rows

    def recompute(self, idx: np.ndarray, goals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Reward and termination of transitions ``idx`` under ``goals`` (both float32, (n,))."""
        achieved = self.next_achieved_goal[idx]
        info = (
            self.infos[idx] if self.infos is not None else np.array([{}] * len(idx), dtype=object)
        )
        out = []
        for name, fn in (
            ("compute_reward", self.compute_reward),
            ("compute_terminated", self.compute_terminated),
        ):
            val = np.asarray(fn(achieved, goals, info), dtype=np.float32)
            if val.shape == ():  # a non-goal-terminating env may answer one False for all
                val = np.full(len(idx), val, dtype=np.float32)
            if val.shape != (len(idx),):
                raise ValueError(
                    f"HerReplayBuffer: {name} returned shape {val.shape} for a batch of "
                    f"{len(idx)}; "
                    "it must be vectorised over the leading axis"
                )
            out.append(val)
        return out[0], out[1]

    # --- checkpointing
    _ARRAYS = (
        "observation",
        "achieved_goal",
        "desired_goal",
        "actions",
        "rewards",
        "terminations",
        "next_observation",
        "next_achieved_goal",
        "ep_start",
        "ep_len",
        "valid",
    )

    def state_dict(self) -> dict[str, Any]:
        if self.store_info:
            raise ValueError("HerReplayBuffer: a buffer with store_info cannot be checkpointed")
        n = self.size
        return {
            "kind": type(self).__name__,
            "capacity": self.capacity,
            "dims": [self.obs_dim, self.goal_dim, self.act_dim],
            "pos": self.pos,
            "size": self.size,
            "n_valid": self.n_valid,
            "rng": self.rng.bit_generator.state,
            "arrays": {k: torch.from_numpy(getattr(self, k)[:n].copy()) for k in self._ARRAYS},
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        _check_kind(self, state, [self.obs_dim, self.goal_dim, self.act_dim])
        for k in self._ARRAYS:
            getattr(self, k)[: state["size"]] = state["arrays"][k].numpy()
        self.pos, self.size, self.n_valid = (
            int(state["pos"]),
            int(state["size"]),
            int(state["n_valid"]),
        )
        self.rng.bit_generator.state = state["rng"]
        self.clear_staged()


# --------------------------------------------------------------------------------------------
# Demonstrations
# --------------------------------------------------------------------------------------------


class DemoSeededReplayBuffer:
    """Online replay plus a fixed set of expert transitions, mixed in every batch.

    Each batch holds ``round(batch_size * demo_share)`` expert transitions (Vecerik et al.
    2017, Nair et al. 2018 keep such a share) and the rest from ``online``; ``Batch.is_demo``
    marks the expert rows for a behaviour-cloning term. ``add`` goes to ``online``.
    """

    def __init__(
        self, online: ReplayBuffer | HerReplayBuffer, demos: ReplayBuffer, demo_share: float
    ) -> None:
        if not 0.0 <= demo_share <= 1.0:
            raise ValueError(
                f"DemoSeededReplayBuffer: demo_share must be in [0, 1], got {demo_share}"
            )
        if len(demos) == 0:
            raise ValueError("DemoSeededReplayBuffer: the demonstration buffer is empty")
        online_dim, online_act = batch_dims(online)
        if (demos.obs_dim, demos.act_dim) != (online_dim, online_act):
            raise ValueError(
                f"DemoSeededReplayBuffer: demos have obs/act dims ({demos.obs_dim}, "
                f"{demos.act_dim}), "
                f"the online buffer ({online_dim}, {online_act})"
            )
        self.online, self.demos, self.demo_share = online, demos, float(demo_share)
        self.device = online.device

    def __len__(self) -> int:
        return len(self.online)

    def add(self, *args: Any, **kwargs: Any) -> None:
        self.online.add(*args, **kwargs)

    def n_demo(self, batch_size: int) -> int:
        """Expert rows in a batch of ``batch_size`` (the first ones)."""
        return int(round(batch_size * self.demo_share))

    def is_demo(self, batch_size: int) -> torch.Tensor:
        is_demo = torch.zeros(batch_size, dtype=torch.bool, device=self.device)
        is_demo[: self.n_demo(batch_size)] = True
        return is_demo

    def sample_rows(self, batch_size: int, out: np.ndarray | None = None) -> np.ndarray:
        """Expert rows first, then online ones, as one block (see :func:`batch_from_rows`)."""
        n_demo = self.n_demo(batch_size)
        if out is None:
            out = np.empty((batch_size, row_width(*batch_dims(self))), dtype=np.float32)
        if n_demo > 0:
            self.demos.sample_rows(n_demo, out[:n_demo])
        if batch_size - n_demo > 0:
            self.online.sample_rows(batch_size - n_demo, out[n_demo:])
        return out

    def sample(self, batch_size: int) -> Batch:
        return batch_from_rows(
            self.sample_rows(batch_size), *batch_dims(self), self.device,
            is_demo=self.is_demo(batch_size),
        )

    def state_dict(self) -> dict[str, Any]:
        # The demonstrations are an input of the run, not state: only their sampler's RNG.
        return {"online": self.online.state_dict(), "demo_rng": self.demos.rng.bit_generator.state}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.online.load_state_dict(state["online"])
        self.demos.rng.bit_generator.state = state["demo_rng"]


# --------------------------------------------------------------------------------------------


def batch_dims(buffer: ReplayBuffer | HerReplayBuffer | DemoSeededReplayBuffer) -> tuple[int, int]:
    """``(obs_dim, act_dim)`` of the batches ``buffer`` samples (HER: observation + goal)."""
    if isinstance(buffer, DemoSeededReplayBuffer):
        return buffer.demos.obs_dim, buffer.demos.act_dim
    if isinstance(buffer, HerReplayBuffer):
        return buffer.obs_dim + buffer.goal_dim, buffer.act_dim
    return buffer.obs_dim, buffer.act_dim


class BatchSampler:
    """Draws batches from ``buffer`` into one preallocated block of rows.

    ``sampler()`` draws exactly what ``buffer.sample(batch_size)`` would (the same generator
    calls) but returns the *same* :class:`Batch` every time, its tensors views of the block,
    refilled: a batch is valid until the next call. The trainers use each batch once, in
    the update that follows, and save the block's allocation and the five tensor wrappers
    of every batch (~30 us: 1-2% of a compiled 128x128 update on 2 cores). Off the CPU it
    is ``buffer.sample`` (the block would be copied to the device anyway).
    """

    def __init__(
        self, buffer: ReplayBuffer | HerReplayBuffer | DemoSeededReplayBuffer, batch_size: int
    ) -> None:
        if batch_size < 1:
            raise ValueError(f"BatchSampler: batch_size must be >= 1, got {batch_size}")
        self.buffer, self.batch_size = buffer, batch_size
        self._on_cpu = torch.device(buffer.device).type == "cpu"
        if self._on_cpu:
            o, a = batch_dims(buffer)
            self._block = np.empty((batch_size, row_width(o, a)), dtype=np.float32)
            is_demo = (
                buffer.is_demo(batch_size) if isinstance(buffer, DemoSeededReplayBuffer) else None
            )
            self._batch = batch_from_rows(self._block, o, a, is_demo=is_demo)

    def __call__(self) -> Batch:
        if not self._on_cpu:
            return self.buffer.sample(self.batch_size)
        self.buffer.sample_rows(self.batch_size, self._block)
        return self._batch
