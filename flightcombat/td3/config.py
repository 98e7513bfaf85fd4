"""TD3 hyper-parameters and training-schedule settings: two validated dataclasses.

Defaults are the reference ones: Fujimoto et al. (2018) as in the authors' released code
(256x256, Adam 3e-4, batch 256, tau 0.005, target noise 0.2 clipped at 0.5, delay 2,
exploration noise 0.1) and the study's schedule (200 warm-up episodes of random actions,
a 1M replay, validation over 30 noiseless episodes every 100 training episodes).

Both load from a TOML table (``TD3Config.from_dict(doc["td3"])``); an unknown key, a wrong
type or an out-of-range value raises ``ValueError`` naming the key and what is allowed.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, TypeVar, get_args, get_origin, get_type_hints

T = TypeVar("T", bound="_Validated")


def _rng(
    lo: float | None = None,
    hi: float | None = None,
    *,
    lo_open: bool = False,
    hi_open: bool = False,
) -> dict[str, Any]:
    return {"range": (lo, hi, lo_open, hi_open)}


def _choices(*values: str) -> dict[str, Any]:
    return {"choices": values}


def _describe_range(lo: float | None, hi: float | None, lo_open: bool, hi_open: bool) -> str:
    left = "-inf" if lo is None else f"{lo}"
    right = "inf" if hi is None else f"{hi}"
    opening = "(" if lo_open or lo is None else "["
    closing = ")" if hi_open or hi is None else "]"
    return f"{opening}{left}, {right}{closing}"


class _Validated:
    """Shared loading and validation for the config dataclasses."""

    SECTION = ""

    def __post_init__(self) -> None:
        hints = get_type_hints(type(self))
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            value = getattr(self, f.name)
            value = _coerce(self.SECTION, f.name, value, hints[f.name])
            object.__setattr__(self, f.name, value)
            _check_meta(self.SECTION, f.name, value, f.metadata)
        self._check_relations()

    def _check_relations(self) -> None:  # cross-field rules, per class
        pass

    @classmethod
    def from_dict(cls: type[T], table: Mapping[str, Any] | None) -> T:
        """Build from a TOML table; unknown keys are an error that lists the known ones."""
        table = dict(table or {})
        known = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
        unknown = sorted(set(table) - known)
        if unknown:
            raise ValueError(
                f"[{cls.SECTION}] unknown key {unknown[0]!r}"
                + (f" (and {unknown[1:]})" if len(unknown) > 1 else "")
                + f"; known keys: {', '.join(sorted(known))}"
            )
        return cls(**table)

    def to_dict(self) -> dict[str, Any]:
        """A TOML/JSON-friendly dict (tuples become lists, ``None`` values are dropped)."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            v = getattr(self, f.name)
            if v is None:
                continue
            out[f.name] = list(v) if isinstance(v, tuple) else v
        return out

    def replace(self: T, **changes: Any) -> T:
        return dataclasses.replace(self, **changes)  # type: ignore[type-var]


def _coerce(section: str, key: str, value: Any, hint: Any) -> Any:
    """Check ``value`` against its annotation; convert int -> float and list -> tuple."""
    where = f"[{section}] {key}"
    origin, args = get_origin(hint), get_args(hint)
    if value is None:
        if type(None) in args:
            return None
        raise ValueError(f"{where} must not be empty")
    if type(None) in args:  # Optional[X]
        hint = next(a for a in args if a is not type(None))
        origin, args = get_origin(hint), get_args(hint)
    if origin is tuple:
        if not isinstance(value, list | tuple) or not all(
            isinstance(v, int) and not isinstance(v, bool) for v in value
        ):
            raise ValueError(f"{where} must be a list of integers, got {value!r}")
        return tuple(int(v) for v in value)
    if hint is bool:
        if not isinstance(value, bool):
            raise ValueError(f"{where} must be true or false, got {value!r}")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{where} must be an integer, got {value!r}")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ValueError(f"{where} must be a number, got {value!r}")
        if not math.isfinite(value):
            raise ValueError(f"{where} must be finite, got {value!r}")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise ValueError(f"{where} must be a string, got {value!r}")
        return value
    return value


def _check_meta(section: str, key: str, value: Any, meta: Mapping[str, Any]) -> None:
    where = f"[{section}] {key}"
    if value is None:
        return
    if "choices" in meta and value not in meta["choices"]:
        raise ValueError(f"{where} must be one of {list(meta['choices'])}, got {value!r}")
    if "range" in meta:
        lo, hi, lo_open, hi_open = meta["range"]
        values = value if isinstance(value, tuple) else (value,)
        for v in values:
            bad = (lo is not None and (v < lo or (lo_open and v == lo))) or (
                hi is not None and (v > hi or (hi_open and v == hi))
            )
            if bad:
                raise ValueError(
                    f"{where} must be in {_describe_range(lo, hi, lo_open, hi_open)}, got {value!r}"
                )
    if meta.get("non_empty") and len(value) == 0:
        raise ValueError(f"{where} must not be empty")


@dataclass(frozen=True)
class TD3Config(_Validated):
    """Every TD3 hyper-parameter; the defaults are the reference ones (see module doc)."""

    SECTION = "td3"

    # --- networks and optimisation
    hidden_sizes: tuple[int, ...] = field(
        default=(256, 256), metadata={**_rng(1), "non_empty": True}
    )
    activation: str = field(default="relu", metadata=_choices("relu", "tanh", "elu"))
    #: "default" (``nn.Linear``'s) or "zero_output": the actor's last layer starts at zero, so
    #: the first policy outputs the middle of every action range (a residual learner starts by
    #: adding nothing to its base pilot; the hidden layers learn once that layer has moved).
    actor_init: str = field(default="default", metadata=_choices("default", "zero_output"))
    actor_lr: float = field(default=3e-4, metadata=_rng(0, 1, lo_open=True))
    critic_lr: float = field(default=3e-4, metadata=_rng(0, 1, lo_open=True))
    #: Adam implementation: "fused" (one kernel for all parameters), "foreach" or "plain".
    adam_impl: str = field(default="fused", metadata=_choices("fused", "foreach", "plain"))
    #: Compile the update with torch.compile (ReLU nets and fused Adam only): 20-30 s of
    #: compilation when the agent is built, then about 1.2-1.5x faster updates on a CPU
    #: (benchmarks/td3_speed.py); needs a C++ compiler. Worth it for runs of 10k+ updates.
    compile: bool = False
    batch_size: int = field(default=256, metadata=_rng(1))
    gamma: float = field(default=0.99, metadata=_rng(0, 1))
    #: Polyak factor of the target networks: target <- (1 - tau) target + tau online.
    tau: float = field(default=0.005, metadata=_rng(0, 1, lo_open=True))
    #: Critic updates per actor (and target) update.
    policy_delay: int = field(default=2, metadata=_rng(1))
    #: Target-policy smoothing: std and clip of the noise on the target action, as a fraction
    #: of the action half-range (Fujimoto's values are for max_action = 1).
    target_noise: float = field(default=0.2, metadata=_rng(0))
    target_noise_clip: float = field(default=0.5, metadata=_rng(0))
    # --- exploration
    #: Gaussian exploration noise std, as a fraction of the action half-range.
    exploration_noise: float = field(default=0.1, metadata=_rng(0))
    #: Optional linear decay to ``exploration_noise_final`` over this many steps after warm-up
    #: (0 keeps the noise fixed, as the study did).
    exploration_decay_steps: int = field(default=0, metadata=_rng(0))
    exploration_noise_final: float = field(default=0.1, metadata=_rng(0))
    #: Random actions (uniform in the Box) before learning starts, counted in ``warmup_unit``.
    warmup: int = field(default=200, metadata=_rng(0))
    warmup_unit: str = field(default="episodes", metadata=_choices("episodes", "steps"))
    #: Gradient updates per collected transition.
    updates_per_step: float = field(default=1.0, metadata=_rng(0, 64, lo_open=True))
    # --- replay
    buffer_size: int = field(default=1_000_000, metadata=_rng(1))
    #: Running mean/std normalisation of observations (off in TD3; common with HER).
    normalize_obs: bool = False
    #: Keep the normaliser's statistics fixed (no running updates): with an actor initialised
    #: from a policy file (e.g. a behavioural clone), its inputs stay scaled as it learned them.
    freeze_obs_normaliser: bool = False
    #: Hindsight Experience Replay for goal-dict envs; k relabels per real transition.
    her: bool = False
    her_strategy: str = field(default="future", metadata=_choices("future", "final", "episode"))
    her_k: int = field(default=4, metadata=_rng(1, 64))
    # --- learning from demonstrations (used when demonstrations are given to the trainer)
    #: Share of every batch drawn from the expert transitions.
    demo_share: float = field(default=0.25, metadata=_rng(0, 1))
    #: Behaviour-cloning term on the actor: "none", "td3bc" (Fujimoto & Gu 2021: the Q term is
    #: scaled by bc_alpha / mean|Q| and an MSE to the demo action added) or "q_filter" (Nair et
    #: al. 2018: MSE to the demo action only where the critic rates it above the actor's).
    bc: str = field(default="none", metadata=_choices("none", "td3bc", "q_filter"))
    bc_alpha: float = field(default=2.5, metadata=_rng(0, lo_open=True))
    bc_weight: float = field(default=1.0, metadata=_rng(0))
    #: Anneal the BC term away: its weight falls linearly from ``bc_weight`` to 0 over this
    #: many updates (counted in critic updates, the agent's ``n_updates``; 0 keeps it fixed).
    bc_anneal_updates: int = field(default=0, metadata=_rng(0))
    #: Pull the actor towards the middle of its action range (or its start, below):
    #: ``action_l2 * mean(|pi(s)|^2)`` (normalised actions) is added to the actor loss, whose
    #: Q term is then divided by ``mean|Q|`` as in TD3+BC so that the weight means the same at
    #: any reward scale (0.4 is TD3+BC's balance, 1 / 2.5). For a residual learner the middle
    #: is its base pilot: the term is TD3+BC towards the base, which keeps the actor near what
    #: works while the critic is still wrong (without it a residual run on the ace drifted to
    #: |u| ~ 0.65 on every axis in 20k updates and won 20% where the ace wins 50%+). 0: off.
    action_l2: float = field(default=0.0, metadata=_rng(0))
    #: Where ``action_l2`` pulls: "middle" (the range's middle, as above) or "start" (the
    #: actor as it was before its first update: the ``[init]`` policy when a run starts from
    #: one). "start" is a trust region for fine-tuning a policy that already flies well: an
    #: F-16 tactics run from the main job, pulled to the middle at 0.05, moved its knobs by
    #: ~0.45 RMS within 5,000 updates and lost 13-16 fights of 100; held at its start at 1.0
    #: they moved by 0.1-0.2 at first and by 0.03-0.06 later, and its actors won 79 of 100 on
    #: average where the main job wins 80 (docs/f16_td3_log.md, "A trust region towards the
    #: main job").
    action_l2_anchor: str = field(default="middle", metadata=_choices("middle", "start"))
    #: Critic-only updates before the first actor update, so that a pretrained actor is not
    #: dragged about by an untrained critic's gradients (0: the actor learns from the start).
    actor_warmup_updates: int = field(default=0, metadata=_rng(0))

    def _check_relations(self) -> None:
        if self.target_noise > 0 and self.target_noise_clip == 0:
            raise ValueError("[td3] target_noise_clip must be > 0 when target_noise > 0")
        if self.action_l2_anchor != "middle" and self.action_l2 == 0.0:
            raise ValueError(
                f"[td3] action_l2_anchor = {self.action_l2_anchor!r} has no effect with"
                " action_l2 = 0: set action_l2 > 0 (the pull's weight) or drop the anchor"
            )

    def bc_weight_at(self, n_updates: int) -> float:
        """The weight of the BC term after ``n_updates`` critic updates (fixed or annealed)."""
        if self.bc_anneal_updates == 0:
            return self.bc_weight
        return self.bc_weight * max(0.0, 1.0 - n_updates / self.bc_anneal_updates)

    def exploration_std(self, steps_after_warmup: int) -> float:
        """The exploration noise after ``steps_after_warmup`` learning steps (fixed or linear)."""
        if self.exploration_decay_steps == 0:
            return self.exploration_noise
        frac = min(1.0, max(0, steps_after_warmup) / self.exploration_decay_steps)
        return self.exploration_noise + frac * (
            self.exploration_noise_final - self.exploration_noise
        )


@dataclass(frozen=True)
class TrainConfig(_Validated):
    """The training schedule: budget, vector envs, validation, logging and checkpoints."""

    SECTION = "train"

    #: Environment transitions to collect (summed over vector envs).
    total_steps: int = field(default=1_000_000, metadata=_rng(1))
    num_envs: int = field(default=1, metadata=_rng(1, 1024))
    vector_mode: str = field(default="sync", metadata=_choices("sync", "async"))
    #: Validation every K training episodes over M noiseless episodes (the study: 30 every 100).
    validation_every_episodes: int = field(default=100, metadata=_rng(0))
    validation_episodes: int = field(default=30, metadata=_rng(1))
    #: A CSV / TensorBoard row every this many transitions.
    log_every_steps: int = field(default=1000, metadata=_rng(1))
    #: Checkpoint cadence; with a single env the checkpoint waits for the episode to end so
    #: that a resumed run continues exactly (same numbers as an uninterrupted one).
    checkpoint_every_steps: int = field(default=10_000, metadata=_rng(1))
    #: Put the replay buffer into the checkpoint (needed for an exact resume; large).
    save_buffer: bool = True
    #: Also write the actor of every checkpoint as ``policies/policy_step<N>.pt`` (a policy
    #: file each, ~0.3 MB at 256x256): candidates to pick from on held-out fights afterwards.
    keep_policies: bool = False
    seed: int = field(default=0, metadata=_rng(0, 2**31 - 1))
    #: Torch intra-op threads; 0 picks the CPUs this process may use, capped at 8 (the
    #: products of a TD3 update gain nothing from more).
    torch_threads: int = field(default=0, metadata=_rng(0, 256))
    progress: bool = True
    #: The info key that flags success (read from the final info of each episode).
    success_key: str = "is_success"
