"""Behavioural cloning: fit the TD3 ``Actor`` to expert actions by mean squared error.

The clone is the same class as the TD3 actor (a deterministic MLP with a ``tanh`` output
over the 5 actions), so a clone can initialise TD3 and a TD3 actor can be evaluated like a
clone. Observations are normalised with statistics computed on the *training* split only and
saved with the model. The split is by episode, never by transition: neighbouring transitions
of one episode are nearly identical, and splitting them would let validation loss flatter
the clone.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field

import numpy as np
import torch

from flightcombat.config import check_range, from_dict
from flightcombat.td3.networks import Actor, ObsNormaliser


@dataclass
class BCConfig:
    """Hyper-parameters of the cloning fit (defaults: a small, well-behaved MLP regression)."""

    hidden_sizes: tuple[int, ...] = (256, 256)
    learning_rate: float = 1e-3
    batch_size: int = 512
    max_epochs: int = 200
    #: Stop when the validation loss has not improved for this many epochs.
    patience: int = 15
    #: Share of *episodes* held out for validation.
    val_fraction: float = 0.2
    weight_decay: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        if not self.hidden_sizes or any(h < 1 for h in self.hidden_sizes):
            raise ValueError(f"bc.hidden_sizes = {self.hidden_sizes}: need positive widths")
        check_range("bc.learning_rate", self.learning_rate, 0.0, 1.0, low_open=True)
        check_range("bc.batch_size", self.batch_size, 1, 1_000_000)
        check_range("bc.max_epochs", self.max_epochs, 1, 100_000)
        check_range("bc.patience", self.patience, 1, 100_000)
        check_range("bc.val_fraction", self.val_fraction, 0.0, 0.9, low_open=True)
        check_range("bc.weight_decay", self.weight_decay, 0.0, 1.0)

    @classmethod
    def from_dict(cls, data: dict) -> BCConfig:
        return from_dict(cls, data, "bc")


@dataclass
class BCResult:
    actor: Actor
    normaliser: ObsNormaliser
    train_episodes: list[int]
    val_episodes: list[int]
    best_epoch: int
    best_val_loss: float
    history: list[dict] = field(default_factory=list)

    @property
    def epochs(self) -> int:
        return len(self.history)


def split_by_episode(
    episode_ids: np.ndarray, val_fraction: float, seed: int
) -> tuple[np.ndarray, np.ndarray, list[int], list[int]]:
    """Indices of the training and validation transitions, and the episode ids of each."""
    episodes = np.unique(episode_ids)
    if len(episodes) < 2:
        raise ValueError(
            f"behavioural cloning needs at least 2 episodes to split by episode, got"
            f" {len(episodes)}; record more demonstrations"
        )
    rng = np.random.default_rng(seed)
    order = rng.permutation(episodes)
    n_val = min(len(episodes) - 1, max(1, int(round(val_fraction * len(episodes)))))
    val_eps = np.sort(order[:n_val])
    is_val = np.isin(episode_ids, val_eps)
    train_eps = [int(e) for e in np.sort(order[n_val:])]
    return np.flatnonzero(~is_val), np.flatnonzero(is_val), train_eps, [int(e) for e in val_eps]


def train_bc(
    obs: np.ndarray,
    actions: np.ndarray,
    episode_ids: np.ndarray,
    config: BCConfig | None = None,
    *,
    init_actor: Actor | None = None,
    device: str = "cpu",
    progress=None,
) -> BCResult:
    """Fit a clone; returns the weights of the epoch with the best validation loss.

    ``init_actor`` warm-starts from an earlier clone (DAgger rounds), keeping its shape.
    ``progress(epoch, train_loss, val_loss)`` is called after each epoch when given.
    """
    cfg = config or BCConfig()
    obs = np.asarray(obs, dtype=np.float32)
    actions = np.asarray(actions, dtype=np.float32)
    episode_ids = np.asarray(episode_ids)
    if (
        obs.ndim != 2
        or actions.ndim != 2
        or episode_ids.ndim != 1
        or not len(obs) == len(actions) == len(episode_ids)
    ):
        raise ValueError(
            f"obs {obs.shape}, actions {actions.shape} and episode ids {episode_ids.shape} must"
            " be (N, obs_dim), (N, act_dim) and (N,)"
        )
    if not (np.isfinite(obs).all() and np.isfinite(actions).all()):
        raise ValueError("the demonstrations contain NaN or inf observations or actions")
    torch.manual_seed(cfg.seed)
    train_idx, val_idx, train_eps, val_eps = split_by_episode(
        episode_ids, cfg.val_fraction, cfg.seed
    )
    normaliser = ObsNormaliser(obs.shape[1])
    normaliser.update(obs[train_idx])
    x = torch.as_tensor(normaliser.normalise_np(obs), device=device)
    y = torch.as_tensor(np.clip(actions, -1.0, 1.0), device=device)
    act_dim = actions.shape[1]
    if init_actor is not None:
        actor = copy.deepcopy(init_actor).to(device)
    else:
        actor = Actor(
            obs.shape[1], act_dim, tuple(cfg.hidden_sizes), -np.ones(act_dim), np.ones(act_dim)
        ).to(device)
    opt = torch.optim.Adam(actor.parameters(), lr=cfg.learning_rate, weight_decay=cfg.weight_decay)
    gen = torch.Generator(device="cpu").manual_seed(cfg.seed)
    t_idx = torch.as_tensor(train_idx)
    x_val, y_val = x[val_idx], y[val_idx]

    best = (math.inf, 0, copy.deepcopy(actor.state_dict()))
    history: list[dict] = []
    for epoch in range(1, cfg.max_epochs + 1):
        actor.train()
        perm = t_idx[torch.randperm(len(t_idx), generator=gen)]
        total, count = 0.0, 0
        for start in range(0, len(perm), cfg.batch_size):
            b = perm[start : start + cfg.batch_size]
            loss = torch.mean((actor(x[b]) - y[b]) ** 2)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            total += loss.item() * len(b)
            count += len(b)
        actor.eval()
        with torch.no_grad():
            val_loss = float(torch.mean((actor(x_val) - y_val) ** 2))
        train_loss = total / count
        history.append({"epoch": epoch, "train_loss": train_loss, "val_loss": val_loss})
        if progress:
            progress(epoch, train_loss, val_loss)
        if val_loss < best[0]:
            best = (val_loss, epoch, copy.deepcopy(actor.state_dict()))
        elif epoch - best[1] >= cfg.patience:
            break  # early stopping
    actor.load_state_dict(best[2])
    actor.eval()
    return BCResult(actor.cpu(), normaliser, train_eps, val_eps, best[1], best[0], history)
