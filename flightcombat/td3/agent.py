"""The TD3 agent: networks, optimisers and one update, top to bottom.

TD3 (Fujimoto, van Hoof & Meger 2018, "Addressing Function Approximation Error in
Actor-Critic Methods"): twin critics and the clipped double-Q target, target-policy smoothing,
an actor (and target) update every ``policy_delay`` critic updates, Polyak targets.

Inside the agent, actions live in ``[-1, 1]`` (the actor's ``tanh`` output): the critics see
them so, and the target and exploration noise are fractions of the action half-range, which
is what Fujimoto's constants mean for ``max_action = 1``. Buffers store env-unit actions;
:meth:`TD3Agent.update` maps them back.

Speed (CPU first): both critics are one batched module, Adam is fused, the Polyak step is one
``foreach`` lerp over all parameters, the actor loss goes through the first critic with
detached weights (no critic weight gradients), and :meth:`TD3Agent.update` returns its
metrics as device tensors, so it never waits on the device (no ``.item()``).
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import Any

import numpy as np
import torch

from flightcombat.td3.buffers import Batch
from flightcombat.td3.config import TD3Config
from flightcombat.td3.networks import (
    OBS_CLIP_STD,
    Actor,
    ObsNormaliser,
    TwinCritic,
    check_state_dict_shapes,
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


class AdamStep:
    """``optimizer.step()`` for a fused Adam, calling its kernel directly.

    ``torch.optim.Adam.step`` spends ~180 us per call in Python bookkeeping on these CPUs
    (measured: 295 us per step against 116 us for the kernel on a 256x256 critic), a few
    percent of a TD3 update. After one ordinary step has created the optimizer's state, this
    does what that step does for fused Adam without weight decay or AMSGrad: add 1 to each
    step counter, then one ``_fused_adam_`` over all parameters, on the optimizer's own state
    tensors (so its ``state_dict`` stays right). Anything else goes through ``step()``.
    """

    def __init__(self, optimizer: torch.optim.Adam) -> None:
        self.opt = optimizer
        group = optimizer.param_groups[0]
        self._direct = (
            len(optimizer.param_groups) == 1
            and bool(group.get("fused"))
            and not group["amsgrad"]
            and not group["maximize"]
            and group["weight_decay"] == 0
            and not isinstance(group["lr"], torch.Tensor)
            and hasattr(torch, "_fused_adam_")
        )
        self._state: tuple[list[torch.Tensor], ...] | None = None

    def reset(self) -> None:
        """Forget the bound state tensors (after ``optimizer.load_state_dict``)."""
        self._state = None

    def __call__(self) -> None:
        if not self._direct or self._state is None:
            self.opt.step()
            if self._direct:
                params = self.opt.param_groups[0]["params"]
                states = [self.opt.state[p] for p in params]
                self._state = (
                    params,
                    [s["exp_avg"] for s in states],
                    [s["exp_avg_sq"] for s in states],
                    [s["step"] for s in states],
                )
            return
        params, exp_avgs, exp_avg_sqs, steps = self._state
        group = self.opt.param_groups[0]
        beta1, beta2 = group["betas"]
        torch._foreach_add_(steps, 1)
        torch._fused_adam_(
            params,
            [p.grad for p in params],
            exp_avgs,
            exp_avg_sqs,
            [],
            steps,
            lr=group["lr"],
            beta1=beta1,
            beta2=beta2,
            weight_decay=0.0,
            eps=group["eps"],
            amsgrad=False,
            maximize=False,
            grad_scale=None,
            found_inf=None,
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
        self.critic = TwinCritic(obs_dim, act_dim, cfg.hidden_sizes, 2, cfg.activation).to(
            self.device
        )
        self.actor_target = copy.deepcopy(self.actor).requires_grad_(False)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.actor_opt = make_adam(
            list(self.actor.parameters()), cfg.actor_lr, cfg.adam_impl, self.device
        )
        self.critic_opt = make_adam(
            list(self.critic.parameters()), cfg.critic_lr, cfg.adam_impl, self.device
        )
        # One foreach lerp updates every target parameter.
        self._online_params = [*self.actor.parameters(), *self.critic.parameters()]
        self._target_params = [*self.actor_target.parameters(), *self.critic_target.parameters()]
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
        # ReLU nets get hand-written backward passes (equal to autograd's, tested).
        self._by_hand = cfg.activation == "relu"
        self._actor_linears = [m for m in self.actor.net if isinstance(m, torch.nn.Linear)]
        self._actor_step = AdamStep(self.actor_opt)
        self._critic_step = AdamStep(self.critic_opt)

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
        if self.normaliser is None:
            return obs
        if self._norm_cache is None or self._norm_cache[0] != self.normaliser.count:
            mean, inv_std = self.normaliser.torch_params(self.device)
            self._norm_cache = (self.normaliser.count, mean, inv_std)
        _, mean, inv_std = self._norm_cache
        return ((obs - mean) * inv_std).clamp_(-OBS_CLIP_STD, OBS_CLIP_STD)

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
        behaviour-cloning term is on).
        """
        cfg = self.config
        obs, next_obs = self._normalise(batch.obs), self._normalise(batch.next_obs)
        actions = (batch.actions - self.action_bias) / self.action_scale  # env units -> [-1, 1]

        # --- critics: clipped double-Q target with target-policy smoothing
        with torch.no_grad():
            noise = torch.randn(actions.shape, generator=self.torch_gen, device=self.device)
            noise = noise.mul_(cfg.target_noise).clamp_(
                -cfg.target_noise_clip, cfg.target_noise_clip
            )
            next_actions = self.actor_target.normalised(next_obs).add_(noise).clamp_(-1.0, 1.0)
            target_q = self.critic_target(next_obs, next_actions).amin(dim=0)
            target = torch.addcmul(
                batch.rewards, 1.0 - batch.terminations, target_q, value=cfg.gamma
            )
        # Loss = MSE(Q1, y) + MSE(Q2, y), as in Fujimoto's code. ReLU critics get their
        # gradients from a hand-written backward pass (same numbers, less overhead on a CPU).
        if self._by_hand:
            critic_loss, q_mean = self.critic.mse_and_grads(obs, actions, target)
        else:
            q = self.critic(obs, actions)  # (2, B)
            critic_loss = (q - target).square().mean(dim=1).sum()
            q_mean = q[0].detach().mean()
            self.critic_opt.zero_grad(set_to_none=True)
            critic_loss.backward()
        self._critic_step()
        metrics = {"critic_loss": critic_loss.detach(), "q": q_mean}

        # --- delayed actor and target updates (none during the critic-only warm-up)
        if self.n_updates >= cfg.actor_warmup_updates and self.n_updates % cfg.policy_delay == 0:
            bc_weight = cfg.bc_weight_at(self.n_updates)
            # A q_filter term annealed to 0 is plain TD3: take the cheaper by-hand step.
            plain = cfg.bc == "none" or (cfg.bc == "q_filter" and bc_weight == 0.0)
            if self._by_hand and plain:
                actor_loss = self._actor_loss_and_grads(obs)
                self._actor_step()
            else:
                actor_loss = self._autograd_actor_step(
                    obs, actions, batch.is_demo, metrics, bc_weight
                )
            with torch.no_grad():
                torch._foreach_lerp_(self._target_params, self._online_params, cfg.tau)
            metrics["actor_loss"] = actor_loss.detach()
        self.n_updates += 1
        return metrics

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
            actor_loss = -q_pi.mean()
        else:
            bc_loss = self._bc_loss(obs, pi, actions, is_demo)
            if cfg.bc == "td3bc":  # Fujimoto & Gu 2021: lambda = alpha / mean|Q|
                lam = cfg.bc_alpha / q_pi.abs().mean().detach().clamp_min(1e-6)
                actor_loss = -lam * q_pi.mean() + bc_weight * bc_loss
            else:  # q_filter: the BC mask already keeps only demos the critic prefers
                actor_loss = -q_pi.mean() + bc_weight * bc_loss
            metrics["bc_loss"] = bc_loss.detach()
        self.actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        self._actor_step()
        return actor_loss

    @torch.no_grad()
    def _actor_loss_and_grads(self, obs: torch.Tensor) -> torch.Tensor:
        """``-mean(Q1(s, pi(s)))`` and its gradient on the actor's parameters, by hand.

        The same numbers as autograd through ``actor.normalised`` and ``critic.q1`` (a test
        holds them equal); ReLU actor and critic only. Overwrites each actor ``.grad``.
        """
        linears = self._actor_linears
        inputs, h = [], obs  # the input of every actor layer
        for i, lin in enumerate(linears):
            inputs.append(h)
            h = torch.addmm(lin.bias, h, lin.weight.t())
            if i < len(linears) - 1:
                h = h.relu_()
        pi = h.tanh_()
        # Critic 1 forward, keeping the (post-ReLU) input of each of its layers.
        ws = [w[0] for w in self.critic.weights]
        bs = [b[0] for b in self.critic.biases]
        c_inputs, z = [], torch.cat([obs, pi], dim=1)
        for i, (w, b) in enumerate(zip(ws, bs, strict=True)):
            c_inputs.append(z)
            z = torch.addmm(b, z, w)
            if i < len(ws) - 1:
                z = z.relu_()
        q = z.squeeze(-1)
        batch = obs.shape[0]
        # dLoss/dQ = -1/B on every row; back through critic 1 to the action columns.
        g = torch.full((batch, 1), -1.0 / batch, device=obs.device)
        for i in range(len(ws) - 1, 0, -1):
            g = torch.mm(g, ws[i].t()).mul_(c_inputs[i] > 0)
        g = torch.mm(g, ws[0][self.obs_dim :].t())  # dLoss/dpi, (B, act)
        g = g.mul_(1.0 - pi * pi)  # through tanh
        for i in range(len(linears) - 1, -1, -1):
            lin = linears[i]
            if lin.weight.grad is None:
                lin.weight.grad, lin.bias.grad = (
                    torch.empty_like(lin.weight),
                    torch.empty_like(lin.bias),
                )
            torch.mm(g.t(), inputs[i], out=lin.weight.grad)
            torch.sum(g, dim=0, out=lin.bias.grad)
            if i > 0:
                g = torch.mm(g, lin.weight).mul_(inputs[i] > 0)
        return -q.mean()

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
        if has_stats:
            assert self.normaliser is not None
            self.normaliser.load_state_dict(policy.normaliser.stats())
            self._norm_cache = None

    _MODULES = ("actor", "critic", "actor_target", "critic_target")

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue training exactly (weights, optimisers, RNGs, counter)."""
        return {
            **{name: getattr(self, name).state_dict() for name in self._MODULES},
            "actor_opt": self.actor_opt.state_dict(),
            "critic_opt": self.critic_opt.state_dict(),
            "n_updates": self.n_updates,
            "rng": self.rng.bit_generator.state,
            "torch_gen": self.torch_gen.get_state(),
            "normaliser": self.normaliser.state_dict() if self.normaliser is not None else None,
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Restore :meth:`state_dict`; a wrongly shaped tensor raises ``ValueError`` naming it."""
        for name in self._MODULES:
            if name not in state:
                raise ValueError(f"agent state has no {name!r}")
            check_state_dict_shapes(getattr(self, name), state[name], name)
        if (state.get("normaliser") is None) != (self.normaliser is None):
            raise ValueError("agent state: normalize_obs differs between the file and this config")
        for name in self._MODULES:
            getattr(self, name).load_state_dict(state[name])
        self.actor_opt.load_state_dict(state["actor_opt"])
        self.critic_opt.load_state_dict(state["critic_opt"])
        self._actor_step.reset()
        self._critic_step.reset()
        self.n_updates = int(state["n_updates"])
        self.rng.bit_generator.state = state["rng"]
        self.torch_gen.set_state(state["torch_gen"])
        if self.normaliser is not None:
            self.normaliser.load_state_dict(state["normaliser"])
            self._norm_cache = None
