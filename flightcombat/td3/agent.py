"""The TD3 agent: networks, optimisers and one update, top to bottom.

TD3 (Fujimoto, van Hoof & Meger 2018, "Addressing Function Approximation Error in
Actor-Critic Methods"): twin critics and the clipped double-Q target, target-policy smoothing,
an actor (and target) update every ``policy_delay`` critic updates, Polyak targets.

Inside the agent, actions live in ``[-1, 1]`` (the actor's ``tanh`` output): the critics see
them so, and the target and exploration noise are fractions of the action half-range, which
is what Fujimoto's constants mean for ``max_action = 1``. Buffers store env-unit actions;
:meth:`TD3Agent.update` maps them back.

Speed (CPU first): both critics are one batched module; each network's parameters (and each
Adam state) live in one flat buffer, so Adam and the Polyak step are one kernel each; TD3's
own case (ReLU nets, fused Adam) runs :func:`~flightcombat.td3.relu_update.relu_td3_update`
with hand-written gradients, eagerly or, with ``[td3] compile = true``, compiled by
``torch.compile``; the actor loss goes through the first critic with detached weights (no
critic weight gradients), and :meth:`TD3Agent.update` returns its metrics as device tensors,
so it never waits on the device (no ``.item()``).
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
import torch

from flightcombat.td3.buffers import Batch, batch_from_rows, row_width
from flightcombat.td3.config import TD3Config
from flightcombat.td3.networks import (
    OBS_CLIP_STD,
    Actor,
    ObsNormaliser,
    TwinCritic,
    check_state_dict_shapes,
    flatten_parameters,
    parameter_shapes,
)
from flightcombat.td3.relu_update import (
    FlatAdam,
    FlatNets,
    UpdateConstants,
    actor_layers,
    actor_loss_and_grads,
    adam_step,
    concat,
    critic_layers,
    relu_td3_update,
    split,
)


def make_adam(
    params: list[torch.nn.Parameter], lr: float, impl: str, device: torch.device
) -> torch.optim.Adam:
    """Adam with the requested implementation ("fused" falls back to foreach where unsupported)."""
    if impl == "fused":
        try:
            return torch.optim.Adam(params, lr=lr, fused=True)
        except (RuntimeError, ValueError):  # a device without a fused kernel
            impl = "foreach"
    return torch.optim.Adam(params, lr=lr, foreach=impl == "foreach")


def flat_adam(optimizer: torch.optim.Adam, flat: torch.Tensor) -> FlatAdam:
    """A fused Adam's state as flat buffers laid out like ``flat`` (its parameters' buffer).

    ``torch.optim.Adam.step`` spends ~180 us per call in Python bookkeeping on these CPUs
    (measured: 295 us per step against 116 us for the kernel on a 256x256 critic), a few
    percent of a TD3 update, so the agent calls the kernel itself
    (:func:`~flightcombat.td3.relu_update.adam_step`) on one flat buffer. The optimiser's
    per-parameter state becomes views of these buffers (values kept; a fresh optimiser's
    state is created as its first ``step()`` would: zero moments, a float32 step on the
    device), so its ``state_dict`` stays right. Its parameters must be ``flat``'s views, in
    order (``flatten_parameters``). Call again after ``optimizer.load_state_dict``.
    """
    (group,) = optimizer.param_groups
    exp_avg, exp_avg_sq = torch.zeros_like(flat), torch.zeros_like(flat)
    step = torch.zeros((), dtype=torch.float32, device=flat.device)
    params = group["params"]
    shapes = tuple(tuple(p.shape) for p in params)
    views = (split(t, shapes) for t in (flat, exp_avg, exp_avg_sq))
    for p, p_view, m, v in zip(params, *views, strict=True):
        if p.data_ptr() != p_view.data_ptr():
            raise ValueError("flat_adam: the optimiser's parameters are not views of the buffer")
        state = optimizer.state[p]
        if state:
            m.copy_(state["exp_avg"])
            v.copy_(state["exp_avg_sq"])
            step.copy_(state["step"])  # the same count for every parameter
        optimizer.state[p] = {"step": step, "exp_avg": m, "exp_avg_sq": v}
    beta1, beta2 = group["betas"]
    return FlatAdam(
        exp_avg, exp_avg_sq, step, float(group["lr"]), float(beta1), float(beta2),
        float(group["eps"]),
    )


def supports_direct_adam(optimizer: torch.optim.Adam) -> bool:
    """Whether :func:`flat_adam` + ``adam_step`` do exactly what ``optimizer.step()`` does."""
    group = optimizer.param_groups[0]
    return (
        len(optimizer.param_groups) == 1
        and bool(group.get("fused"))
        and not group["amsgrad"]
        and not group["maximize"]
        and group["weight_decay"] == 0
        and not isinstance(group["lr"], torch.Tensor)
        and hasattr(torch, "_fused_adam_")
    )


def compile_update(agent: TD3Agent) -> Callable[..., Any]:
    """:func:`relu_td3_update` compiled by ``torch.compile`` for ``agent``'s shapes, now.

    Compiling takes 20-30 s on two CPU cores (torch caches the result on disk for later
    processes). It happens here, on copies of the agent's tensors, so that a missing C++
    compiler or an unsupported device fails before training starts, naming the fix. Both
    graphs (critic-only and critic-and-actor updates) are built.
    """
    options = {"cpp_wrapper": True} if agent.device.type == "cpu" else None
    fn = torch.compile(relu_td3_update, fullgraph=True, dynamic=False, options=options)
    nets = FlatNets(*(t.clone() for t in agent._flat))
    # A batch in the layout every buffer samples (column views of one block of rows), so the
    # first real batch finds its graph: a different layout would compile again.
    n, o, a = agent.config.batch_size, agent.obs_dim, agent.act_dim
    rows = np.zeros((n, row_width(o, a)), dtype=np.float32)
    example = batch_from_rows(rows, o, a, agent.device)

    norm = agent._norm_params()
    if norm is not None:
        norm = (norm[0].clone(), norm[1].clone(), norm[2])
    try:
        for actor_step in (False, True):
            fn(
                nets,
                _clone_adam(agent._critic_adam),
                _clone_adam(agent._actor_adam),
                agent._consts,
                example.obs,
                example.next_obs,
                example.actions,
                example.rewards,
                example.terminations,
                torch.zeros(n, a, device=agent.device),
                norm,
                actor_step,
                None,  # as update() calls it: the guards check the number of arguments
            )
    except Exception as exc:  # torch raises many kinds (BackendCompilerFailed, OSError...)
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise RuntimeError(
            f"[td3] compile = true: torch.compile failed on {agent.device} ({first}); it "
            "needs a working C++ compiler on a CPU (g++ or clang) or Triton on a GPU. Set "
            "[td3] compile = false to train with the eager update (same numbers, slower)."
        ) from exc
    return fn


def _clone_adam(state: FlatAdam) -> FlatAdam:
    return state._replace(
        exp_avg=state.exp_avg.clone(), exp_avg_sq=state.exp_avg_sq.clone(),
        step=state.step.clone(),
    )


class TD3Agent:
    """Actor, twin critics, their targets and optimisers.

    Args:
        obs_dim, act_dim: flat observation and action sizes.
        action_low, action_high: the ``Box`` bounds of the action space.
        config: hyper-parameters (:class:`TD3Config`).
        device: ``"cpu"``, ``"cuda"``, ...
        seed: seeds this agent's own generators (exploration noise in numpy, target-policy
            noise in torch), so two agents in one process do not share a stream.

    Public calls: :meth:`act`, :meth:`update`, :meth:`state_dict` / :meth:`load_state_dict`.
    """

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        action_low: np.ndarray | float,
        action_high: np.ndarray | float,
        config: TD3Config | None = None,
        device: str | torch.device = "cpu",
        seed: int | None = None,
    ) -> None:
        self.config = cfg = config or TD3Config()
        self.device = torch.device(device)
        self.obs_dim, self.act_dim = int(obs_dim), int(act_dim)
        self.actor = Actor(
            obs_dim, act_dim, cfg.hidden_sizes, action_low, action_high, cfg.activation
        ).to(self.device)
        if cfg.actor_init == "zero_output":
            last = self.actor.net[-2]  # the Linear before the tanh
            torch.nn.init.zeros_(last.weight)
            torch.nn.init.zeros_(last.bias)
        self.critic = TwinCritic(obs_dim, act_dim, cfg.hidden_sizes, 2, cfg.activation).to(
            self.device
        )
        self.actor_target = copy.deepcopy(self.actor).requires_grad_(False)
        #: The actor before its first update, where ``action_l2_anchor = "start"`` pulls it
        #: (refreshed by :meth:`load_actor`); ``None`` otherwise.
        self.actor_anchor: Actor | None = None
        if cfg.action_l2_anchor == "start":
            self.actor_anchor = copy.deepcopy(self.actor).requires_grad_(False)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        # Each network's parameters become views of one flat buffer: Adam and the Polyak
        # step are then one loop each (the modules and their state_dicts see no difference).
        self._flat = FlatNets(
            *(flatten_parameters(getattr(self, name)) for name in FlatNets._fields)
        )
        self.actor_opt = make_adam(
            list(self.actor.parameters()), cfg.actor_lr, cfg.adam_impl, self.device
        )
        self.critic_opt = make_adam(
            list(self.critic.parameters()), cfg.critic_lr, cfg.adam_impl, self.device
        )
        self.action_scale = self.actor.action_scale
        self.action_bias = self.actor.action_bias
        self._scale_np = self.action_scale.cpu().numpy()
        self._bias_np = self.action_bias.cpu().numpy()
        self._low = np.asarray(self.actor.init_kwargs["action_low"], dtype=np.float32)
        self._high = np.asarray(self.actor.init_kwargs["action_high"], dtype=np.float32)
        self.normaliser = ObsNormaliser(obs_dim) if cfg.normalize_obs else None
        self._norm_cache: tuple[float, torch.Tensor, torch.Tensor] | None = None
        self.rng = np.random.default_rng(seed)
        self.torch_gen = torch.Generator(device=self.device)
        self.torch_gen.manual_seed(int(np.random.default_rng(seed).integers(2**62)))
        #: Critic updates done so far; the actor updates when it is a multiple of policy_delay.
        self.n_updates = 0
        # TD3's own case (ReLU nets, fused Adam) runs relu_td3_update: hand-written gradients
        # (equal to autograd's, tested) and the Adam kernel called directly, eager or compiled.
        self._fast = cfg.activation == "relu" and all(
            supports_direct_adam(o) for o in (self.actor_opt, self.critic_opt)
        )
        if cfg.compile and not self._fast:
            raise ValueError(
                '[td3] compile = true needs activation = "relu" and adam_impl = "fused" '
                f"(got {cfg.activation!r}, {cfg.adam_impl!r}, fused Adam "
                f"{'available' if self.actor_opt.param_groups[0].get('fused') else 'unavailable'}"
                f" on {self.device})"
            )
        if self._fast:
            self._critic_adam = flat_adam(self.critic_opt, self._flat.critic)
            self._actor_adam = flat_adam(self.actor_opt, self._flat.actor)
            # The eager update writes its gradients straight into these (flat, like Adam's).
            self._grad_buffers = (
                torch.empty_like(self._flat.critic),
                torch.empty_like(self._flat.actor),
            )
        self._consts = UpdateConstants(
            parameter_shapes(self.actor),
            parameter_shapes(self.critic),
            cfg.gamma,
            cfg.tau,
            cfg.target_noise,
            cfg.target_noise_clip,
            self.obs_dim,
            self.action_bias,
            self.action_scale,
        )
        self._update_fn = relu_td3_update
        if cfg.compile:
            self._update_fn = compile_update(self)

    # ----------------------------------------------------------------------------------------
    @classmethod
    def from_spaces(
        cls,
        observation_space: Any,
        action_space: Any,
        config: TD3Config | None = None,
        device: str | torch.device = "cpu",
        seed: int | None = None,
    ) -> TD3Agent:
        """Build from a flat ``Box`` observation space and a ``Box`` action space."""
        return cls(
            int(np.prod(observation_space.shape)),
            int(np.prod(action_space.shape)),
            action_space.low,
            action_space.high,
            config,
            device,
            seed,
        )

    def _normalise(self, obs: torch.Tensor) -> torch.Tensor:
        params = self._norm_params()
        if params is None:
            return obs
        mean, inv_std, clip = params
        return ((obs - mean) * inv_std).clamp_(-clip, clip)

    @torch.inference_mode()
    def act(self, obs: np.ndarray, noise: float = 0.0) -> np.ndarray:
        """Actions in env units for ``obs`` (one ``(obs_dim,)`` or a batch ``(N, obs_dim)``).

        ``noise`` is the std of Gaussian exploration noise as a fraction of the action
        half-range (0 = deterministic); the result is clipped to the bounds.
        """
        x = np.asarray(obs, dtype=np.float32)
        single = x.ndim == 1
        x2 = x.reshape(1, -1) if single else x
        if x2.ndim != 2 or x2.shape[1] != self.obs_dim:
            raise ValueError(
                f"TD3Agent.act: obs of shape {x.shape}, expected ({self.obs_dim},) or "
                f"(N, {self.obs_dim})"
            )
        a = (
            self.actor.normalised(self._normalise(torch.as_tensor(x2, device=self.device)))
            .cpu()
            .numpy()
        )
        if noise > 0:
            a = a + self.rng.normal(0.0, noise, size=a.shape).astype(np.float32)
        a = np.clip(a, -1.0, 1.0) * self._scale_np + self._bias_np
        a = np.clip(a, self._low, self._high)  # float rounding at the bounds
        return a[0] if single else a

    def random_action(self, n: int) -> np.ndarray:
        """``n`` uniform random actions in the Box (the warm-up), from this agent's generator."""
        return self.rng.uniform(self._low, self._high, size=(n, self.act_dim)).astype(np.float32)

    # ----------------------------------------------------------------------------------------
    def update(self, batch: Batch) -> dict[str, torch.Tensor]:
        """One TD3 gradient step on ``batch``; returns detached 0-d tensors (``float()`` them).

        Keys: ``critic_loss`` (sum of both critics' MSE, as in Fujimoto's code), ``q`` (mean
        Q of the first critic) and, on actor steps, ``actor_loss`` (and ``bc_loss`` when a
        behaviour-cloning term is on, ``action_l2`` when ``action_l2`` is).
        """
        cfg = self.config
        noise = torch.randn(batch.actions.shape, generator=self.torch_gen, device=self.device)
        # Delayed actor and target updates (none during the critic-only warm-up).
        actor_due = (
            self.n_updates >= cfg.actor_warmup_updates and self.n_updates % cfg.policy_delay == 0
        )
        bc_weight = cfg.bc_weight_at(self.n_updates)
        # A q_filter term annealed to 0 is plain TD3: take the cheaper by-hand step.
        plain = (cfg.bc == "none" or (cfg.bc == "q_filter" and bc_weight == 0.0)) and (
            cfg.action_l2 == 0.0
        )
        if self._fast:
            critic_loss, q_mean, actor_loss = self._update_fn(
                self._flat,
                self._critic_adam,
                self._actor_adam,
                self._consts,
                batch.obs,
                batch.next_obs,
                batch.actions,
                batch.rewards,
                batch.terminations,
                noise,
                self._norm_params(),
                actor_due and plain,
                None if cfg.compile else self._grad_buffers,
            )
        else:
            critic_loss, q_mean = self._autograd_critic_step(batch, noise)
            actor_loss = None
        metrics = {"critic_loss": critic_loss.detach(), "q": q_mean.detach()}
        if actor_due and actor_loss is None:
            obs = self._normalise(batch.obs)
            actor_loss = self._autograd_actor_step(
                obs, self._unit_actions(batch), batch.is_demo, metrics, bc_weight
            )
            with torch.no_grad():
                torch._foreach_lerp_(
                    [self._flat.actor_target, self._flat.critic_target],
                    [self._flat.actor, self._flat.critic],
                    cfg.tau,
                )
        if actor_loss is not None:
            metrics["actor_loss"] = actor_loss.detach()
        self.n_updates += 1
        return metrics

    def _unit_actions(self, batch: Batch) -> torch.Tensor:
        """The batch's actions mapped from env units to the actor's ``[-1, 1]``."""
        return (batch.actions - self.action_bias) / self.action_scale

    def _norm_params(self) -> tuple[torch.Tensor, torch.Tensor, float] | None:
        """``(mean, 1/std, clip)`` of the observation normaliser, or ``None``."""
        if self.normaliser is None:
            return None
        if self._norm_cache is None or self._norm_cache[0] != self.normaliser.count:
            mean, inv_std = self.normaliser.torch_params(self.device)
            self._norm_cache = (self.normaliser.count, mean, inv_std)
        _, mean, inv_std = self._norm_cache
        return mean, inv_std, OBS_CLIP_STD

    def _autograd_critic_step(
        self, batch: Batch, noise: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The critic step through autograd (non-ReLU nets or a non-fused Adam)."""
        cfg = self.config
        actions = self._unit_actions(batch)
        obs, next_obs = self._normalise(batch.obs), self._normalise(batch.next_obs)
        with torch.no_grad():
            smoothing = noise.mul(cfg.target_noise).clamp_(
                -cfg.target_noise_clip, cfg.target_noise_clip
            )
            next_actions = self.actor_target.normalised(next_obs).add_(smoothing).clamp_(-1, 1)
            target_q = self.critic_target(next_obs, next_actions).amin(dim=0)
            target = torch.addcmul(
                batch.rewards, 1.0 - batch.terminations, target_q, value=cfg.gamma
            )
        q = self.critic(obs, actions)  # (2, B)
        critic_loss = (q - target).square().mean(dim=1).sum()
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_opt.step()
        return critic_loss, q[0].detach().mean()

    def _autograd_actor_step(
        self,
        obs: torch.Tensor,
        actions: torch.Tensor,
        is_demo: torch.Tensor | None,
        metrics: dict[str, torch.Tensor],
        bc_weight: float,
    ) -> torch.Tensor:
        """Actor loss (Q1 of the actor's action, plus the optional BC term) and its step."""
        cfg = self.config
        pi = self.actor.normalised(obs)
        q_pi = self.critic.q1(obs, pi)
        if cfg.bc == "none" or (cfg.bc == "q_filter" and bc_weight == 0.0):
            if cfg.action_l2 > 0.0:  # TD3+BC's scale-free Q term, towards the range's middle
                actor_loss = -q_pi.mean() / q_pi.abs().mean().detach().clamp_min(1e-6)
            else:
                actor_loss = -q_pi.mean()
        else:
            bc_loss = self._bc_loss(obs, pi, actions, is_demo)
            if cfg.bc == "td3bc":  # Fujimoto & Gu 2021: lambda = alpha / mean|Q|
                lam = cfg.bc_alpha / q_pi.abs().mean().detach().clamp_min(1e-6)
                actor_loss = -lam * q_pi.mean() + bc_weight * bc_loss
            else:  # q_filter: the BC mask already keeps only demos the critic prefers
                actor_loss = -q_pi.mean() + bc_weight * bc_loss
            metrics["bc_loss"] = bc_loss.detach()
        if cfg.action_l2 > 0.0:
            if self.actor_anchor is None:
                l2 = pi.square().sum(dim=1).mean()
            else:
                with torch.no_grad():
                    start = self.actor_anchor.normalised(obs)
                l2 = (pi - start).square().sum(dim=1).mean()
            actor_loss = actor_loss + cfg.action_l2 * l2
            metrics["action_l2"] = l2.detach()
        self.actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        if self._fast:
            with torch.no_grad():
                grads = concat([p.grad for p in self.actor.parameters()])
                adam_step(self._flat.actor, grads, self._actor_adam)
        else:
            self.actor_opt.step()
        return actor_loss

    @torch.no_grad()
    def _actor_loss_and_grads(self, obs: torch.Tensor) -> torch.Tensor:
        """``-mean(Q1(s, pi(s)))``, with its gradient written into each actor ``.grad``.

        The hand-written pass the fast update uses (ReLU nets), for tests and inspection.
        """
        actor_w, actor_b = actor_layers(self._flat.actor, self._consts.actor_shapes)
        critic_w, critic_b = critic_layers(self._flat.critic, self._consts.critic_shapes)
        loss, grads = actor_loss_and_grads(obs, actor_w, actor_b, critic_w, critic_b, self.obs_dim)
        for p, g in zip(self.actor.parameters(), grads, strict=True):
            p.grad = g
        return loss

    def _bc_loss(
        self,
        obs: torch.Tensor,
        pi: torch.Tensor,
        actions: torch.Tensor,
        is_demo: torch.Tensor | None,
    ) -> torch.Tensor:
        """Mean squared error to the demonstrated action over the rows it applies to.

        Rows: the expert rows (``is_demo``; all rows when the batch has no flag, i.e. offline
        TD3+BC), and for ``q_filter`` only those where Q1(s, a_demo) > Q1(s, pi(s)).
        Computed with masks, so there is no host sync.
        """
        mask = torch.ones(obs.shape[0], device=obs.device) if is_demo is None else is_demo.float()
        if self.config.bc == "q_filter":
            with torch.no_grad():
                better = self.critic.q1(obs, actions) > self.critic.q1(obs, pi)
            mask = mask * better
        per_row = (pi - actions).square().sum(dim=1)
        return (per_row * mask).sum() / mask.sum().clamp_min(1.0)

    # ----------------------------------------------------------------------------------------
    def load_actor(self, policy: Any, source: str = "policy") -> None:
        """Start the actor (and its target) from a loaded policy file's actor.

        ``policy`` is a :class:`~flightcombat.td3.networks.Policy` (``load_policy``). Its
        observation normaliser, if any, becomes this agent's: the actor only makes sense on
        inputs scaled as it learned them. Shapes, action bounds and normalisation must match
        this agent's config; a mismatch raises ``ValueError`` naming ``source``.
        """
        actor = policy.actor
        mine = self.actor.init_kwargs
        theirs = actor.init_kwargs
        problems = []
        if (int(theirs["obs_dim"]), int(theirs["act_dim"])) != (self.obs_dim, self.act_dim):
            problems.append(
                f"it maps {theirs['obs_dim']} observations to {theirs['act_dim']} actions, this"
                f" env has {self.obs_dim} and {self.act_dim}"
            )
        if tuple(theirs["hidden_sizes"]) != tuple(mine["hidden_sizes"]):
            problems.append(
                f"hidden_sizes {list(theirs['hidden_sizes'])}, [td3] hidden_sizes is"
                f" {list(mine['hidden_sizes'])}"
            )
        if theirs.get("activation", "relu") != mine["activation"]:
            problems.append(
                f"activation {theirs.get('activation')!r}, [td3] activation is"
                f" {mine['activation']!r}"
            )
        if not problems and not (
            np.allclose(theirs["action_low"], mine["action_low"])
            and np.allclose(theirs["action_high"], mine["action_high"])
        ):
            problems.append("its action bounds differ from the env's")
        has_stats = policy.normaliser is not None
        if not problems and has_stats != (self.normaliser is not None):
            problems.append(
                "it carries an observation normaliser; set [td3] normalize_obs = true (and"
                " freeze_obs_normaliser = true to keep its statistics)"
                if has_stats
                else "it has no observation normaliser (it reads raw observations); set [td3]"
                " normalize_obs = false"
            )
        if problems:
            raise ValueError(f"{source}: cannot initialise the actor: " + "; ".join(problems))
        state = {k: v.to(self.device) for k, v in actor.state_dict().items()}
        self.actor.load_state_dict(state)
        self.actor_target.load_state_dict(state)
        if self.actor_anchor is not None:
            self.actor_anchor.load_state_dict(state)
        if has_stats:
            assert self.normaliser is not None
            self.normaliser.load_state_dict(policy.normaliser.stats())
            self._norm_cache = None

    _MODULES = ("actor", "critic", "actor_target", "critic_target")

    def _modules(self) -> tuple[str, ...]:
        """The networks a state holds: the four of TD3, and the anchor when there is one."""
        return self._MODULES + (("actor_anchor",) if self.actor_anchor is not None else ())

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue training exactly (weights, optimisers, RNGs, counter)."""
        return {
            **{name: getattr(self, name).state_dict() for name in self._modules()},
            "actor_opt": self.actor_opt.state_dict(),
            "critic_opt": self.critic_opt.state_dict(),
            "n_updates": self.n_updates,
            "rng": self.rng.bit_generator.state,
            "torch_gen": self.torch_gen.get_state(),
            "normaliser": self.normaliser.state_dict() if self.normaliser is not None else None,
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Restore :meth:`state_dict`; a wrongly shaped tensor raises ``ValueError`` naming it."""
        for name in self._modules():
            if name not in state:
                hint = (" (written without action_l2_anchor = 'start', which this config sets)"
                        if name == "actor_anchor" else "")
                raise ValueError(f"agent state has no {name!r}{hint}")
            check_state_dict_shapes(getattr(self, name), state[name], name)
        if (state.get("normaliser") is None) != (self.normaliser is None):
            raise ValueError("agent state: normalize_obs differs between the file and this config")
        for name in self._modules():
            getattr(self, name).load_state_dict(state[name])
        self.actor_opt.load_state_dict(state["actor_opt"])
        self.critic_opt.load_state_dict(state["critic_opt"])
        if self._fast:  # the optimisers now hold new state tensors: back into the buffers
            self._critic_adam = flat_adam(self.critic_opt, self._flat.critic)
            self._actor_adam = flat_adam(self.actor_opt, self._flat.actor)
        self.n_updates = int(state["n_updates"])
        self.rng.bit_generator.state = state["rng"]
        self.torch_gen.set_state(state["torch_gen"])
        if self.normaliser is not None:
            self.normaliser.load_state_dict(state["normaliser"])
            self._norm_cache = None
