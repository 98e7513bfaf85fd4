"""Actor, twin critics, observation normaliser and the policy file format.

* :class:`Actor` is a deterministic MLP whose ``tanh`` output is scaled to the ``Box`` action
  bounds. It is usable on its own (behavioural cloning reuses it) and is saved with
  :func:`save_policy` / loaded with :func:`load_policy` as a numpy-in, numpy-out callable.
* :class:`TwinCritic` holds both TD3 critics in one module and evaluates them in one batched
  pass: the first layer of both critics is one matrix product, the deeper layers are one
  batched product (``baddbmm``) each. The critics see actions normalised to ``[-1, 1]``.
* :class:`ObsNormaliser` keeps running mean / variance of observations (optional).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from flightcombat.td3.relu_update import critic_mse_and_grads, split

#: Format tag written into every policy file; load_policy refuses anything else.
POLICY_FORMAT = "flightcombat.td3.policy"
POLICY_FORMAT_VERSION = 1

#: Normalised observations are clipped to +-this many standard deviations (the value the
#: HER baselines use); it keeps a rare outlier from saturating the first layer.
OBS_CLIP_STD = 5.0
#: A feature whose variance in the normaliser's data is below this carried no information:
#: it is held at 0 (its training value) instead of divided by a near-zero std. Dividing
#: saturated it at -OBS_CLIP_STD the first time it moved: the shipped clone's
#: ``own_health`` and ``target_rounds`` were 1.0 in every demonstration (the straight and
#: level-turn targets never fire), and from the first round fired at it the clone flew an
#: input no demonstration had shaped (docs/f16_td3_log.md, "Inputs the clone never saw").
OBS_VAR_EPS = 1e-8

ACTIVATIONS: dict[str, type[nn.Module]] = {"relu": nn.ReLU, "tanh": nn.Tanh, "elu": nn.ELU}
_FUNCTIONAL = {"relu": torch.relu, "tanh": torch.tanh, "elu": nn.functional.elu}


def flatten_parameters(module: nn.Module) -> torch.Tensor:
    """Move ``module``'s parameters into one flat buffer and make them views of it.

    The parameters stay the same ``nn.Parameter`` objects (optimisers and ``state_dict``
    see no difference; ``load_state_dict`` copies into the views), in the order of
    ``module.parameters()``. Returns the buffer: an update can then run Adam or a Polyak
    step as one loop over it (``flightcombat.td3.relu_update``).
    """
    params = list(module.parameters())
    flat = torch.empty(
        sum(p.numel() for p in params), dtype=params[0].dtype, device=params[0].device
    )
    for p, view in zip(params, split(flat, parameter_shapes(module)), strict=True):
        view.copy_(p.detach())
        p.data = view
    return flat


def parameter_shapes(module: nn.Module) -> tuple[tuple[int, ...], ...]:
    """The shapes of ``module.parameters()``, in order (the layout of its flat buffer)."""
    return tuple(tuple(p.shape) for p in module.parameters())


class PolicyFileError(ValueError):
    """A policy file is missing, corrupt or does not match what was asked for."""


def _as_bound(value: float | Sequence[float] | np.ndarray, act_dim: int, name: str) -> torch.Tensor:
    arr = np.broadcast_to(np.asarray(value, dtype=np.float64), (act_dim,)).astype(np.float32)
    if not np.all(np.isfinite(arr)):
        raise ValueError(
            f"Actor: {name} must be finite (a tanh actor needs a bounded Box), got {arr}"
        )
    return torch.as_tensor(arr.copy())


class Actor(nn.Module):
    """Deterministic policy ``obs -> action``: MLP, ``tanh``, then scaled to ``[low, high]``.

    Args:
        obs_dim: length of the (flat) observation vector.
        act_dim: length of the action vector.
        hidden_sizes: widths of the hidden layers, e.g. ``(256, 256)``.
        action_low, action_high: the ``Box`` bounds (scalars broadcast); must be finite.
        activation: ``"relu"`` (TD3's), ``"tanh"`` or ``"elu"``.

    ``forward(obs)`` returns actions in env units; :meth:`normalised` returns the ``tanh``
    output in ``[-1, 1]`` (what the critics and the TD3 noise work in).
    """

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        hidden_sizes: Sequence[int] = (256, 256),
        action_low: float | Sequence[float] | np.ndarray = -1.0,
        action_high: float | Sequence[float] | np.ndarray = 1.0,
        activation: str = "relu",
    ) -> None:
        super().__init__()
        if int(obs_dim) < 1 or int(act_dim) < 1:
            raise ValueError(f"Actor: obs_dim and act_dim must be >= 1, got {obs_dim}, {act_dim}")
        if activation not in ACTIVATIONS:
            raise ValueError(
                f"Actor: activation must be one of {sorted(ACTIVATIONS)}, got {activation!r}"
            )
        hidden_sizes = tuple(int(h) for h in hidden_sizes)
        if not hidden_sizes or min(hidden_sizes) < 1:
            raise ValueError(
                f"Actor: hidden_sizes must be non-empty positive ints, got {hidden_sizes}"
            )
        low = _as_bound(action_low, act_dim, "action_low")
        high = _as_bound(action_high, act_dim, "action_high")
        if not torch.all(high > low):
            raise ValueError(f"Actor: action_high must exceed action_low, got {low} / {high}")
        self.obs_dim, self.act_dim = int(obs_dim), int(act_dim)
        #: What the constructor needs to rebuild this actor (saved in policy files).
        self.init_kwargs: dict[str, Any] = {
            "obs_dim": self.obs_dim,
            "act_dim": self.act_dim,
            "hidden_sizes": list(hidden_sizes),
            "action_low": low.tolist(),
            "action_high": high.tolist(),
            "activation": activation,
        }
        layers: list[nn.Module] = []
        sizes = (self.obs_dim, *hidden_sizes)
        for fan_in, fan_out in zip(sizes[:-1], sizes[1:], strict=True):
            layers += [nn.Linear(fan_in, fan_out), ACTIVATIONS[activation]()]
        layers += [nn.Linear(sizes[-1], self.act_dim), nn.Tanh()]
        self.net = nn.Sequential(*layers)
        self.register_buffer("action_scale", (high - low) / 2.0)
        self.register_buffer("action_bias", (high + low) / 2.0)

    @classmethod
    def from_spaces(cls, observation_space: Any, action_space: Any, **kwargs: Any) -> Actor:
        """Build from a flat ``Box`` observation space and a ``Box`` action space."""
        return cls(
            int(np.prod(observation_space.shape)),
            int(np.prod(action_space.shape)),
            action_low=action_space.low,
            action_high=action_space.high,
            **kwargs,
        )

    def normalised(self, obs: torch.Tensor) -> torch.Tensor:
        """The ``tanh`` output, in ``[-1, 1]``."""
        return self.net(obs)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """Actions in env units."""
        return torch.addcmul(self.action_bias, self.net(obs), self.action_scale)


class TwinCritic(nn.Module):
    """``n_critics`` independent Q-networks ``(obs, action) -> Q`` evaluated in one pass.

    Parameters are stacked on a leading critic axis, so every layer of all critics is one
    batched product ``(n, B, fan_in) @ (n, fan_in, fan_out)`` (``baddbmm``, bias fused) and
    activations stay contiguous in ``(n, B, h)``: no transposes, no copies. Initialisation
    matches ``nn.Linear``'s default, so this module and ``n`` separate critics start from the
    same distribution.
    """

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        hidden_sizes: Sequence[int] = (256, 256),
        n_critics: int = 2,
        activation: str = "relu",
    ) -> None:
        super().__init__()
        if activation not in ACTIVATIONS:
            raise ValueError(
                f"TwinCritic: activation must be one of {sorted(ACTIVATIONS)}, got {activation!r}"
            )
        hidden_sizes = tuple(int(h) for h in hidden_sizes)
        if not hidden_sizes or min(hidden_sizes) < 1:
            raise ValueError(
                f"TwinCritic: hidden_sizes must be non-empty positive ints, got {hidden_sizes}"
            )
        self.obs_dim, self.act_dim, self.n_critics = int(obs_dim), int(act_dim), int(n_critics)
        self.hidden_sizes = hidden_sizes
        self.activation = _FUNCTIONAL[activation]
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        sizes = (self.obs_dim + self.act_dim, *hidden_sizes, 1)
        for fan_in, fan_out in zip(sizes[:-1], sizes[1:], strict=True):
            bound = 1.0 / math.sqrt(fan_in)  # nn.Linear's default init
            self.weights.append(
                nn.Parameter(torch.empty(n_critics, fan_in, fan_out).uniform_(-bound, bound))
            )
            self.biases.append(
                nn.Parameter(torch.empty(n_critics, 1, fan_out).uniform_(-bound, bound))
            )

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Q-values of all critics, shape ``(n_critics, B)``; ``action`` normalised to [-1, 1]."""
        x = torch.cat([obs, action], dim=1)
        h = x.expand(self.n_critics, *x.shape)  # a view: every critic reads the same rows
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            h = torch.baddbmm(b, h, w)
            if i < last:
                h = self.activation(h)
        return h.squeeze(-1)

    @torch.no_grad()
    def mse_and_grads(
        self, obs: torch.Tensor, action: torch.Tensor, target: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Sum over critics of ``mean((Q_k - target)^2)``, with its gradients written by hand.

        Returns ``(loss, mean Q of the first critic)``.

        The same numbers as ``forward`` + ``backward()`` (a test holds them equal), without
        the autograd graph: for this 3-product-per-layer MLP the bookkeeping of autograd and
        its fresh allocations are a measurable share of a CPU update. ReLU only; each
        parameter's ``.grad`` is overwritten (no zeroing needed).
        """
        if self.activation is not torch.relu:
            raise ValueError("mse_and_grads is written for ReLU critics")
        loss, q1_mean, grads = critic_mse_and_grads(
            torch.cat([obs, action], dim=1),
            [w.detach() for w in self.weights],
            [b.detach() for b in self.biases],
            target,
        )
        for p, g in zip(self.parameters(), grads, strict=True):
            p.grad = g
        return loss, q1_mean

    def q1(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """The first critic only, with its parameters detached, shape ``(B,)``.

        This is what the actor loss needs: gradients reach the action (hence the actor)
        but no critic weight, so no weight-gradient products are computed for the critic.
        """
        h = torch.cat([obs, action], dim=1)
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            h = torch.addmm(b[0].detach(), h, w[0].detach())
            if i < last:
                h = self.activation(h)
        return h.squeeze(-1)


class ObsNormaliser:
    """Running mean and variance of observations (Chan et al.'s parallel update).

    ``normalise`` maps ``x`` to ``clip((x - mean) / std, +-OBS_CLIP_STD)``, and a feature that
    was constant in the data to 0 (``OBS_VAR_EPS``). Stats are plain
    lists in :meth:`state_dict` so that they load with ``torch.load(weights_only=True)``.
    """

    def __init__(self, dim: int) -> None:
        self.dim = int(dim)
        self.mean = np.zeros(self.dim, dtype=np.float64)
        self.var = np.ones(self.dim, dtype=np.float64)
        self.count = 0.0
        self._inv_std: tuple[np.ndarray, np.ndarray] | None = None  # (the var it is of, 1/std)

    def update(self, x: np.ndarray) -> None:
        x = np.asarray(x, dtype=np.float64).reshape(-1, self.dim)
        n = x.shape[0]
        if n == 0:
            return
        b_mean, b_var = x.mean(axis=0), x.var(axis=0)
        total = self.count + n
        delta = b_mean - self.mean
        self.mean = self.mean + delta * (n / total)
        m2 = self.var * self.count + b_var * n + delta**2 * (self.count * n / total)
        self.var = m2 / total
        self.count = total

    def stats(self) -> dict[str, Any]:
        return {"mean": self.mean.tolist(), "var": self.var.tolist(), "count": float(self.count)}

    state_dict = stats

    def load_state_dict(self, stats: Mapping[str, Any]) -> None:
        mean = np.asarray(stats["mean"], dtype=np.float64)
        var = np.asarray(stats["var"], dtype=np.float64)
        if mean.shape != (self.dim,) or var.shape != (self.dim,):
            raise ValueError(
                f"ObsNormaliser: stats have shape {mean.shape}, this normaliser expects "
                f"({self.dim},)"
            )
        self.mean, self.var, self.count = mean, var, float(stats["count"])

    def inv_std(self) -> np.ndarray:
        """``1/std`` per feature; 0 for a feature constant in the data (``OBS_VAR_EPS``)."""
        cached = self._inv_std
        if cached is None or cached[0] is not self.var:  # update/load replace the array
            informative = self.var >= OBS_VAR_EPS
            inv = np.where(informative, 1.0 / np.sqrt(np.where(informative, self.var, 1.0)), 0.0)
            self._inv_std = cached = (self.var, inv)
        return cached[1]

    def constant_features(self) -> np.ndarray:
        """Indices of the features held at 0: constant in the data (``OBS_VAR_EPS``)."""
        return np.flatnonzero(self.inv_std() == 0.0)

    def torch_params(self, device: torch.device | str) -> tuple[torch.Tensor, torch.Tensor]:
        """``(mean, 1/std)`` as float32 tensors on ``device``."""
        inv_std = self.inv_std()
        return (
            torch.as_tensor(self.mean, dtype=torch.float32, device=device),
            torch.as_tensor(inv_std, dtype=torch.float32, device=device),
        )

    def normalise_np(self, x: np.ndarray) -> np.ndarray:
        return np.clip((x - self.mean) * self.inv_std(), -OBS_CLIP_STD,
                       OBS_CLIP_STD).astype(np.float32)


# --------------------------------------------------------------------------------------------
# Policy files
# --------------------------------------------------------------------------------------------


def save_policy(
    path: str | os.PathLike[str],
    actor: Actor,
    obs_normaliser_stats: Mapping[str, Any] | None = None,
    metadata: Mapping[str, Any] | None = None,
) -> Path:
    """Write ``actor`` (and the observation normaliser's stats, if any) to ``path`` atomically.

    ``metadata`` is any ``torch.load(weights_only=True)``-safe mapping (str, numbers, lists,
    dicts). The key ``"obs_keys"`` (a list of dict keys) makes the loaded policy accept dict
    observations, concatenating those keys in that order (how goal envs are flattened).
    """
    path = Path(path)
    payload = {
        "format": POLICY_FORMAT,
        "version": POLICY_FORMAT_VERSION,
        "actor_kwargs": dict(actor.init_kwargs),
        "state_dict": {k: v.detach().cpu() for k, v in actor.state_dict().items()},
        "obs_normaliser": dict(obs_normaliser_stats) if obs_normaliser_stats is not None else None,
        "metadata": dict(metadata or {}),
    }
    from flightcombat.td3.checkpoint import atomic_torch_save

    atomic_torch_save(payload, path)
    return path


#: Products held at once by :func:`exact_forward` (N rows x fan_out x fan_in doubles): the
#: batch is cut into chunks of at most this many, ~16 MB of temporaries.
_EXACT_CHUNK_ELEMENTS = 1 << 21


def exact_forward(layers: Sequence[tuple[np.ndarray, np.ndarray]], activation: str,
                  scale: np.ndarray, bias: np.ndarray, x: np.ndarray) -> np.ndarray:
    """The actor's float32 forward pass, computed so that every CPU gets the same bits.

    A BLAS picks its kernels by the CPU (AVX2, AVX-512, another vendor's), each summing a
    dot product in its own order, and a 180 s dogfight turns the last bit of an action into
    another fight. Here each product of two float32 numbers is formed in float64, where it is
    exact (24 + 24 bits of mantissa fit in 53), the products are summed by NumPy's pairwise
    summation (a fixed order, whatever the CPU), the bias added, and the sum rounded to
    float32: the layer a float32 network computes, to within its rounding, with nothing
    left to the CPU. The activations: ReLU is exact; tanh and ELU are evaluated in float64
    and rounded to float32 (a libm's last-bit difference there survives only if it straddles
    a float32 rounding boundary, about one value in 10^8).

    ``layers``: (weight (fan_out, fan_in), bias (fan_out,)) per ``nn.Linear``, float64
    holding float32 values; ``x``: float32 ``(N, fan_in)``. Returns float32 ``(N, act_dim)``.
    """
    h = np.asarray(x, dtype=np.float32).astype(np.float64)
    last = len(layers) - 1
    for i, (w, b) in enumerate(layers):
        fan_out, fan_in = w.shape
        rows = max(1, _EXACT_CHUNK_ELEMENTS // (fan_out * fan_in))
        z = np.empty((len(h), fan_out), dtype=np.float64)
        for r in range(0, len(h), rows):
            # (n, 1, fan_in) * (fan_out, fan_in): exact products; sum over the contiguous
            # last axis: pairwise, in the same order on every CPU.
            z[r:r + rows] = (h[r:r + rows, None, :] * w).sum(axis=-1)
        z = (z + b).astype(np.float32).astype(np.float64)
        if i == last:
            z = np.tanh(z)
        elif activation == "relu":
            z = np.maximum(z, 0.0)
        elif activation == "tanh":
            z = np.tanh(z)
        else:  # elu (alpha 1)
            z = np.where(z > 0.0, z, np.expm1(np.minimum(z, 0.0)))
        h = z.astype(np.float32).astype(np.float64)
    return (bias + h * scale).astype(np.float32)


class Policy:
    """A loaded policy: ``policy(obs) -> action`` with numpy in and out.

    ``obs`` may be one observation ``(obs_dim,)`` or a batch ``(N, obs_dim)``; with
    ``metadata["obs_keys"]`` set, also a dict observation (or a dict of batches).

    One observation (a seat of a dogfight acting) is computed on the CPU by
    :func:`exact_forward`, from the actor's weights as they were when this object was made:
    the same action, to the bit, on every CPU, so that a seeded evaluation is the same fights
    on any machine. A batch (a vector env's observations at once) takes the torch module's
    pass, ~20x faster per row (its bits may depend on the CPU's BLAS kernels), as does any
    input on another device.
    """

    def __init__(
        self,
        actor: Actor,
        obs_normaliser_stats: Mapping[str, Any] | None,
        metadata: Mapping[str, Any],
        device: str | torch.device = "cpu",
    ) -> None:
        self.device = torch.device(device)
        self.actor = actor.to(self.device).eval()
        self.metadata = dict(metadata)
        self.obs_dim, self.act_dim = actor.obs_dim, actor.act_dim
        self.normaliser: ObsNormaliser | None = None
        if obs_normaliser_stats is not None:
            self.normaliser = ObsNormaliser(self.obs_dim)
            self.normaliser.load_state_dict(obs_normaliser_stats)
        self.obs_keys: list[str] | None = self.metadata.get("obs_keys")
        self._exact: tuple[Any, ...] | None = None
        if self.device.type == "cpu":
            linears = [m for m in actor.net if isinstance(m, nn.Linear)]
            f64 = lambda t: t.detach().cpu().double().numpy()  # noqa: E731
            self._exact = ([(f64(m.weight), f64(m.bias)) for m in linears],
                           actor.init_kwargs["activation"], f64(actor.action_scale),
                           f64(actor.action_bias))

    def _flatten(self, obs: Any) -> np.ndarray:
        if isinstance(obs, Mapping):
            if not self.obs_keys:
                raise ValueError(
                    "Policy: got a dict observation but the policy file names no obs_keys"
                )
            obs = np.concatenate(
                [np.asarray(obs[k], dtype=np.float32) for k in self.obs_keys], axis=-1
            )
        return np.asarray(obs, dtype=np.float32)

    def __call__(self, obs: Any) -> np.ndarray:
        x = self._flatten(obs)
        single = x.ndim == 1
        x2 = x.reshape(1, -1) if single else x
        if x2.ndim != 2 or x2.shape[1] != self.obs_dim:
            raise ValueError(
                f"Policy: observation of shape {x.shape} does not fit obs_dim={self.obs_dim} "
                f"(expected ({self.obs_dim},) or (N, {self.obs_dim}))"
            )
        if not np.all(np.isfinite(x2)):
            raise ValueError("Policy: observation contains NaN or inf")
        if self.normaliser is not None:
            x2 = self.normaliser.normalise_np(x2)
        if single and self._exact is not None:
            layers, activation, scale, bias = self._exact
            act = exact_forward(layers, activation, scale, bias, x2)
        else:
            with torch.no_grad():
                act = self.actor(torch.as_tensor(x2, device=self.device)).cpu().numpy()
        return act[0] if single else act


def load_policy(path: str | os.PathLike[str], device: str | torch.device = "cpu") -> Policy:
    """Load a policy written by :func:`save_policy`; raises :class:`PolicyFileError` clearly."""
    path = Path(path)
    if not path.is_file():
        raise PolicyFileError(f"{path}: no such policy file")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises several types for truncated / foreign files
        raise PolicyFileError(
            f"{path}: not a readable policy file ({type(exc).__name__}: {exc})"
        ) from exc
    if not isinstance(payload, dict) or payload.get("format") != POLICY_FORMAT:
        raise PolicyFileError(f"{path}: not a flightcombat TD3 policy file (format tag missing)")
    if payload.get("version") != POLICY_FORMAT_VERSION:
        raise PolicyFileError(
            f"{path}: policy format version {payload.get('version')}, this code reads "
            f"{POLICY_FORMAT_VERSION}"
        )
    try:
        actor = Actor(**payload["actor_kwargs"])
    except (KeyError, TypeError, ValueError) as exc:
        raise PolicyFileError(f"{path}: bad actor description ({exc})") from exc
    try:
        check_state_dict_shapes(actor, payload["state_dict"], "actor")
    except ValueError as exc:
        raise PolicyFileError(f"{path}: {exc}") from exc
    actor.load_state_dict(payload["state_dict"])
    try:
        return Policy(actor, payload.get("obs_normaliser"), payload.get("metadata") or {}, device)
    except ValueError as exc:
        raise PolicyFileError(f"{path}: {exc}") from exc


def check_state_dict_shapes(module: nn.Module, state: Mapping[str, Any], what: str) -> None:
    """Raise ``ValueError`` listing every missing, unexpected or wrongly shaped tensor."""
    if not isinstance(state, Mapping):
        raise ValueError(f"{what}: expected a state dict, found {type(state).__name__}")
    own = module.state_dict()
    problems = []
    missing = sorted(set(own) - set(state))
    unexpected = sorted(set(state) - set(own))
    if missing:
        problems.append(f"missing {missing}")
    if unexpected:
        problems.append(f"unexpected {unexpected}")
    for key in sorted(set(own) & set(state)):
        theirs = tuple(getattr(state[key], "shape", ()))
        if theirs != tuple(own[key].shape):
            problems.append(f"{key}: file has {theirs}, this config builds {tuple(own[key].shape)}")
    if problems:
        raise ValueError(f"{what} does not match: " + "; ".join(problems))
