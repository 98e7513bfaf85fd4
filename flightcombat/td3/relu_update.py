"""The TD3 update of ReLU networks as one function of tensors, run eagerly or compiled.

:class:`~flightcombat.td3.agent.TD3Agent` calls :func:`relu_td3_update` for TD3's own case
(ReLU actor and critics, fused Adam): the critic step, and on actor steps without a
behaviour-cloning term the actor step and the Polyak step too. Gradients are written by
hand, the same numbers as autograd (tests hold them equal), because for these
three-product-per-layer MLPs the autograd graph's bookkeeping is a measurable share of a
CPU update.

Run eagerly, every line is a few ATen kernels (Adam is PyTorch's fused kernel). With
``[td3] compile = true`` the agent passes this function to ``torch.compile``: Inductor turns
every bias add, ReLU, ReLU backward mask, the target and loss arithmetic, Adam and the
Polyak lerp into a few fused C++ loops around the matrix products, and its C++ wrapper calls
them without Python in between. On a small update the per-op dispatch cost, not the
arithmetic, is what separates a learner from the bare matrix products
(``benchmarks/td3_speed.py``); compiling removes most of it.

Everything here is pure tensor code with no project imports. Each network's parameters
live in one flat buffer (``flatten_parameters``; the modules' parameters are views of it),
in the module's parameter order: the update takes four flat networks and two flat Adam
states, so Adam and the Polyak step are one loop each and a compiled graph guards a dozen
inputs, not seventy. Layouts are the networks' own: actor weights ``(out, in)``
(``nn.Linear``, order ``w0, b0, w1, b1, ...``), critic weights ``(n_critics, in, out)`` and
biases ``(n_critics, 1, out)`` (:class:`TwinCritic`, order ``w0, w1, .., b0, b1, ..``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import torch
from torch import Tensor


class FlatAdam(NamedTuple):
    """One Adam optimiser's state over a flat parameter buffer (the same layout)."""

    exp_avg: Tensor
    exp_avg_sq: Tensor
    #: The step counter every parameter shares (0-d, float32, on the device).
    step: Tensor
    lr: float
    beta1: float
    beta2: float
    eps: float


class FlatNets(NamedTuple):
    """The online and target networks as flat parameter buffers."""

    actor: Tensor
    actor_target: Tensor
    critic: Tensor
    critic_target: Tensor


Shapes = tuple[tuple[int, ...], ...]


def split(flat: Tensor, shapes: Shapes) -> list[Tensor]:
    """Views of ``flat`` with ``shapes``, back to back."""
    out, start = [], 0
    for shape in shapes:
        n = math.prod(shape)
        out.append(flat[start : start + n].view(shape))
        start += n
    return out


def concat(tensors: list[Tensor]) -> Tensor:
    """``tensors`` flattened into one buffer (the inverse of :func:`split`)."""
    return torch.cat([t.reshape(-1) for t in tensors])


def actor_layers(flat: Tensor, shapes: Shapes) -> tuple[list[Tensor], list[Tensor]]:
    """An actor's weights and biases from its flat buffer (``w0, b0, w1, b1, ...``)."""
    views = split(flat, shapes)
    return views[0::2], views[1::2]


def critic_layers(flat: Tensor, shapes: Shapes) -> tuple[list[Tensor], list[Tensor]]:
    """Twin critics' weights and biases from their flat buffer (``w0, w1, .., b0, b1, ..``)."""
    views = split(flat, shapes)
    return views[: len(views) // 2], views[len(views) // 2 :]


class UpdateConstants(NamedTuple):
    """The fixed settings of every update (the floats are constants of a compiled graph)."""

    actor_shapes: Shapes
    critic_shapes: Shapes
    gamma: float
    tau: float
    target_noise: float
    target_noise_clip: float
    obs_dim: int
    #: Env-unit actions map to the actor's [-1, 1] as (a - bias) / scale.
    action_bias: Tensor
    action_scale: Tensor


def relu_backward(grad: Tensor, relu_output: Tensor) -> Tensor:
    """``grad`` where the ReLU passed (its output > 0), else 0: one fused kernel.

    ``grad.mul_(relu_output > 0)`` is three passes over memory (compare, bool-to-float copy,
    multiply); on a 2-core CPU they cost more than some of the update's matrix products.
    """
    return torch.ops.aten.threshold_backward(grad, relu_output, 0.0)


def add_bias(z: Tensor, b: Tensor) -> Tensor:
    """``z + b`` in place, for a layer's product ``z``; compiled, an equal ``z - (-b)``.

    Inductor's CPU pattern pass turns ``add(mm(x, w), b)`` into ``addmm``, whose kernel
    first copies the broadcast bias into its whole output (measured: ~20 us a 256x128 layer,
    6 layers an update, 4% of a 128x128 update). A subtraction of the negated bias (exact in
    IEEE arithmetic) does not match the pattern, so the bias fuses into the pointwise kernel
    that follows (the ReLU, tanh or loss).
    """
    if torch.compiler.is_compiling():
        return z - (-b)
    return z.add_(b)


def actor_forward(
    obs: Tensor, weights: list[Tensor], biases: list[Tensor]
) -> tuple[Tensor, list[Tensor]]:
    """The actor's ``tanh`` output and the input of every layer (for the backward pass)."""
    inputs, h = [], obs
    last = len(weights) - 1
    for i, (w, b) in enumerate(zip(weights, biases, strict=True)):
        inputs.append(h)
        h = add_bias(torch.mm(h, w.t()), b)
        h = h.relu_() if i < last else h.tanh_()
    return h, inputs


def critics_forward(
    x: Tensor, weights: list[Tensor], biases: list[Tensor]
) -> tuple[Tensor, list[Tensor]]:
    """All critics on the same rows ``x`` ``(B, in)``: Q ``(n, B)`` and every layer's input."""
    h = x.expand(weights[0].shape[0], *x.shape)  # a view: every critic reads the same rows
    inputs = [h]
    last = len(weights) - 1
    for i, (w, b) in enumerate(zip(weights, biases, strict=True)):
        h = torch.bmm(h, w).add_(b)
        if i < last:
            h = h.relu_()
            inputs.append(h)
    return h.squeeze(-1), inputs


def _product(a: Tensor, b: Tensor, out: Tensor | None) -> Tensor:
    """``a @ b`` (batched for 3-D), into ``out`` when given (eager: no copy into a buffer)."""
    mm = torch.bmm if a.dim() == 3 else torch.mm
    return mm(a, b) if out is None else mm(a, b, out=out)


def _row_sum(g: Tensor, dim: int, keepdim: bool, out: Tensor | None) -> Tensor:
    if out is None:
        return g.sum(dim=dim, keepdim=keepdim)
    return torch.sum(g, dim=dim, keepdim=keepdim, out=out)


def critic_mse_and_grads(
    x: Tensor,
    weights: list[Tensor],
    biases: list[Tensor],
    target: Tensor,
    out: list[Tensor] | None = None,
) -> tuple[Tensor, Tensor, list[Tensor]]:
    """Sum over critics of ``mean((Q_k - target)^2)``, the first critic's mean Q, and the
    loss's gradients in the order ``[*weights, *biases]`` (the module's parameter order),
    written into ``out`` (views of a flat gradient buffer) when given."""
    q, inputs = critics_forward(x, weights, biases)
    err = q - target  # (n, B)
    loss = err.square().mean(dim=1).sum()
    g = (err * (2.0 / err.shape[1])).unsqueeze(-1)  # dLoss/dQ, (n, B, 1)
    n = len(weights)
    grads: list[Tensor | None] = list(out) if out is not None else [None] * (2 * n)
    for i in range(n - 1, -1, -1):
        grads[i] = _product(inputs[i].transpose(1, 2), g, grads[i])
        grads[n + i] = _row_sum(g, 1, True, grads[n + i])
        if i > 0:  # through the product, then the ReLU (its output > 0 where it passed)
            g = relu_backward(torch.bmm(g, weights[i].transpose(1, 2)), inputs[i])
    return loss, q[0].mean(), grads  # type: ignore[return-value]


def actor_loss_and_grads(
    obs: Tensor,
    actor_w: list[Tensor],
    actor_b: list[Tensor],
    critic_w: list[Tensor],
    critic_b: list[Tensor],
    obs_dim: int,
    out: list[Tensor] | None = None,
) -> tuple[Tensor, list[Tensor]]:
    """``-mean(Q1(s, pi(s)))`` and its gradients on the actor, in the order ``w0, b0, w1, ..``
    (``nn.Sequential``'s), into ``out`` when given. Critic 1's weights only carry the
    gradient back to the action."""
    pi, inputs = actor_forward(obs, actor_w, actor_b)
    ws = [w[0] for w in critic_w]
    z, c_inputs = torch.cat([obs, pi], dim=1), []
    for i, w in enumerate(ws):
        c_inputs.append(z)
        z = add_bias(torch.mm(z, w), critic_b[i][0])
        if i < len(ws) - 1:
            z = z.relu_()
    batch = obs.shape[0]
    # dLoss/dQ = -1/B on every row; back through critic 1 to the action columns.
    g = torch.full((batch, 1), -1.0 / batch, device=obs.device, dtype=obs.dtype)
    for i in range(len(ws) - 1, 0, -1):
        g = relu_backward(torch.mm(g, ws[i].t()), c_inputs[i])
    g = torch.mm(g, ws[0][obs_dim:].t()) * (1.0 - pi * pi)  # dLoss/dpi through the tanh
    grads: list[Tensor | None] = list(out) if out is not None else [None] * (2 * len(actor_w))
    for i in range(len(actor_w) - 1, -1, -1):
        grads[2 * i] = _product(g.t(), inputs[i], grads[2 * i])
        grads[2 * i + 1] = _row_sum(g, 0, False, grads[2 * i + 1])
        if i > 0:
            g = relu_backward(torch.mm(g, actor_w[i]), inputs[i])
    return -z.mean(), grads  # type: ignore[return-value]


def adam_step(param: Tensor, grad: Tensor, opt: FlatAdam) -> None:
    """One Adam step in place on a flat buffer, as ``torch.optim.Adam(fused=True)`` does.

    Eagerly it is PyTorch's fused kernel; under ``torch.compile`` the same formula written
    out, which Inductor fuses (it does not trace the fused kernel's in-place list op).
    """
    opt.step.add_(1)
    if not torch.compiler.is_compiling():
        torch._fused_adam_(
            [param],
            [grad],
            [opt.exp_avg],
            [opt.exp_avg_sq],
            [],
            [opt.step],
            lr=opt.lr,
            beta1=opt.beta1,
            beta2=opt.beta2,
            weight_decay=0.0,
            eps=opt.eps,
            amsgrad=False,
            maximize=False,
            grad_scale=None,
            found_inf=None,
        )
        return
    opt.exp_avg.lerp_(grad, 1.0 - opt.beta1)
    opt.exp_avg_sq.mul_(opt.beta2).addcmul_(grad, grad, value=1.0 - opt.beta2)
    bias1 = 1.0 - opt.beta1**opt.step
    bias2_sqrt = (1.0 - opt.beta2**opt.step).sqrt()
    param.sub_(opt.exp_avg * (opt.lr / bias1) / (opt.exp_avg_sq.sqrt() / bias2_sqrt + opt.eps))


@torch.no_grad()
def relu_td3_update(
    nets: FlatNets,
    critic_opt: FlatAdam,
    actor_opt: FlatAdam,
    consts: UpdateConstants,
    obs: Tensor,
    next_obs: Tensor,
    actions: Tensor,
    rewards: Tensor,
    terminations: Tensor,
    noise: Tensor,
    obs_norm: tuple[Tensor, Tensor, float] | None,
    actor_step: bool,
    grad_buffers: tuple[Tensor, Tensor] | None = None,
) -> tuple[Tensor, Tensor, Tensor | None]:
    """One TD3 update; returns ``(critic_loss, mean Q1, actor_loss or None)``.

    ``actions`` are in env units (as the buffers store them); ``noise`` is standard normal
    of their shape (drawn by the caller from the agent's generator, so eager and compiled
    runs see one stream); ``obs_norm`` is ``(mean, 1/std, clip)`` or ``None``. With
    ``actor_step`` the actor is updated through the (just updated) first critic and every
    target moves by Polyak. ``grad_buffers`` (critic, actor; flat, eager runs only) receive
    the gradients in place; without them (compiled) they are concatenated, which Inductor
    writes in place itself.
    """
    actor_w, actor_b = actor_layers(nets.actor, consts.actor_shapes)
    target_actor_w, target_actor_b = actor_layers(nets.actor_target, consts.actor_shapes)
    critic_w, critic_b = critic_layers(nets.critic, consts.critic_shapes)
    target_critic_w, target_critic_b = critic_layers(nets.critic_target, consts.critic_shapes)
    actions = (actions - consts.action_bias) / consts.action_scale  # env units -> [-1, 1]
    if obs_norm is not None:
        mean, inv_std, clip = obs_norm
        obs = ((obs - mean) * inv_std).clamp(-clip, clip)
        next_obs = ((next_obs - mean) * inv_std).clamp(-clip, clip)
    # Clipped double-Q target with target-policy smoothing.
    smoothing = (noise * consts.target_noise).clamp(
        -consts.target_noise_clip, consts.target_noise_clip
    )
    next_pi, _ = actor_forward(next_obs, target_actor_w, target_actor_b)
    next_actions = (next_pi + smoothing).clamp(-1.0, 1.0)
    target_q, _ = critics_forward(
        torch.cat([next_obs, next_actions], dim=1), target_critic_w, target_critic_b
    )
    target = rewards + consts.gamma * (1.0 - terminations) * target_q.amin(dim=0)
    # Loss = MSE(Q1, y) + MSE(Q2, y), as in Fujimoto's code.
    critic_out = actor_out = None
    if grad_buffers is not None:
        critic_out = split(grad_buffers[0], consts.critic_shapes)
        actor_out = split(grad_buffers[1], consts.actor_shapes)
    critic_loss, q_mean, critic_grads = critic_mse_and_grads(
        torch.cat([obs, actions], dim=1), critic_w, critic_b, target, critic_out
    )
    flat_grad = concat(critic_grads) if grad_buffers is None else grad_buffers[0]
    adam_step(nets.critic, flat_grad, critic_opt)
    if not actor_step:
        return critic_loss, q_mean, None
    actor_loss, actor_grads = actor_loss_and_grads(
        obs, actor_w, actor_b, critic_w, critic_b, consts.obs_dim, actor_out
    )
    flat_grad = concat(actor_grads) if grad_buffers is None else grad_buffers[1]
    adam_step(nets.actor, flat_grad, actor_opt)
    torch._foreach_lerp_(
        [nets.actor_target, nets.critic_target], [nets.actor, nets.critic], consts.tau
    )
    return critic_loss, q_mean, actor_loss
