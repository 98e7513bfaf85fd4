"""Behavioural cloning: fit the TD3 ``Actor`` to expert actions by mean squared error.

The clone is the same class as the TD3 actor (a deterministic MLP with a ``tanh`` output
over the 5 actions), so a clone can initialise TD3 and a TD3 actor can be evaluated like a
clone. Observations are normalised with statistics computed on the *training* split only and
saved with the model. The split is by episode, never by transition: neighbouring transitions
of one episode are nearly identical, and splitting them would let validation loss flatter
the clone.

Optional per-sample weights (``sample_weights``) turn the loss into a weighted mean. The
autopilot's fine corrections near a gun solution (a degree of aim, a few hundredths of
stick) are a sliver of the squared error that the big recovery actions of noisy demos
dominate; weighting those states (:func:`gun_zone_weights`) is how they get fitted.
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
    #: Loss weight of states near a gun solution, relative to 1 elsewhere (1: unweighted;
    #: see :func:`gun_zone_weights`). Used by callers that build the weights from it.
    gun_zone_weight: float = 1.0

    def __post_init__(self) -> None:
        if not self.hidden_sizes or any(h < 1 for h in self.hidden_sizes):
            raise ValueError(f"bc.hidden_sizes = {self.hidden_sizes}: need positive widths")
        check_range("bc.learning_rate", self.learning_rate, 0.0, 1.0, low_open=True)
        check_range("bc.batch_size", self.batch_size, 1, 1_000_000)
        check_range("bc.max_epochs", self.max_epochs, 1, 100_000)
        check_range("bc.patience", self.patience, 1, 100_000)
        check_range("bc.val_fraction", self.val_fraction, 0.0, 0.9, low_open=True)
        check_range("bc.weight_decay", self.weight_decay, 0.0, 1.0)
        check_range("bc.gun_zone_weight", self.gun_zone_weight, 1.0, 1000.0)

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


#: The gun zone of :func:`gun_zone_weights`: inside the gun's longest range (the f16 profile's
#: ``[gun] max_range_m``) and within the autopilot's fine-tracking angle of the nose (its
#: ``guidance.fine_tracking_deg``), where a degree of aim decides whether rounds hit.
GUN_ZONE_MAX_RANGE_M = 1200.0
GUN_ZONE_MAX_ANGLE_DEG = 6.0


def gun_zone_weights(
    obs: np.ndarray,
    fields: list[str] | tuple[str, ...],
    weight: float,
    *,
    max_range_m: float = GUN_ZONE_MAX_RANGE_M,
    max_angle_deg: float = GUN_ZONE_MAX_ANGLE_DEG,
) -> np.ndarray:
    """Per-sample loss weights: ``weight`` inside the gun zone, 1 elsewhere.

    ``obs`` are observations of a preset whose fields (``fields``, in order) include
    ``range`` and ``gun_angle`` (the ``extended`` preset); their scales come from the
    preset tables, so the zone is in metres and degrees whatever the normalisation.
    """
    from flightcombat.jsbsim_env.observations import PRESETS

    names = list(fields)
    missing = [n for n in ("range", "gun_angle") if n not in names]
    if missing:
        raise ValueError(
            f"gun-zone weights need the observation fields {missing}, which this preset"
            " lacks: record the demonstrations with --observation extended"
        )
    scales = {f.name: f.scale for preset in PRESETS.values() for f in preset}
    obs = np.asarray(obs)
    range_m = obs[:, names.index("range")] * scales["range"]
    angle_deg = np.degrees(obs[:, names.index("gun_angle")] * scales["gun_angle"])
    inside = (range_m <= max_range_m) & (angle_deg <= max_angle_deg)
    return np.where(inside, float(weight), 1.0).astype(np.float32)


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
    sample_weights: np.ndarray | None = None,
    device: str = "cpu",
    progress=None,
) -> BCResult:
    """Fit a clone; returns the weights of the epoch with the best validation loss.

    ``init_actor`` warm-starts from an earlier clone (DAgger rounds), keeping its shape.
    ``sample_weights`` (N,), positive, weight each transition's squared error in training
    and in the validation loss that picks the epoch.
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
    if sample_weights is None:
        weights_np = np.ones(len(obs), dtype=np.float32)
    else:
        weights_np = np.asarray(sample_weights, dtype=np.float32)
        if weights_np.shape != (len(obs),) or not (np.isfinite(weights_np).all()
                                                   and (weights_np > 0).all()):
            raise ValueError(
                f"sample_weights {weights_np.shape} must be ({len(obs)},) finite numbers > 0"
            )
    torch.manual_seed(cfg.seed)
    train_idx, val_idx, train_eps, val_eps = split_by_episode(
        episode_ids, cfg.val_fraction, cfg.seed
    )
    normaliser = ObsNormaliser(obs.shape[1])
    normaliser.update(obs[train_idx])
    x = torch.as_tensor(normaliser.normalise_np(obs), device=device)
    y = torch.as_tensor(np.clip(actions, -1.0, 1.0), device=device)
    w = torch.as_tensor(weights_np, device=device)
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
    x_val, y_val, w_val = x[val_idx], y[val_idx], w[val_idx]

    best = (math.inf, 0, copy.deepcopy(actor.state_dict()))
    history: list[dict] = []
    for epoch in range(1, cfg.max_epochs + 1):
        actor.train()
        perm = t_idx[torch.randperm(len(t_idx), generator=gen)]
        total, count = 0.0, 0
        for start in range(0, len(perm), cfg.batch_size):
            b = perm[start : start + cfg.batch_size]
            loss = _weighted_mse(actor(x[b]), y[b], w[b])
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            total += loss.item() * len(b)
            count += len(b)
        actor.eval()
        with torch.no_grad():
            val_loss = float(_weighted_mse(actor(x_val), y_val, w_val))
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


def _weighted_mse(pred: torch.Tensor, target: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    """Mean over samples (weighted) of the mean squared error over the action axes."""
    per_sample = torch.mean((pred - target) ** 2, dim=1)
    return torch.sum(weight * per_sample) / torch.sum(weight)
