"""TD3Agent: the update is TD3's (clipped double Q, smoothing, delay, Polyak) and it learns."""

import copy

import numpy as np
import pytest
import torch

from flightcombat.td3 import Actor, Batch, TD3Agent, TD3Config, TwinCritic

OBS, ACT = 5, 2


def _batch(n=128, seed=0, demo=None, smooth=False):
    """Random transitions; with ``smooth``, rewards and actions are learnable functions of obs."""
    g = torch.Generator().manual_seed(seed)
    obs = torch.randn(n, OBS, generator=g)
    actions = torch.rand(n, ACT, generator=g) * 4 - 2
    rewards = torch.randn(n, generator=g)
    if smooth:
        actions, rewards = 1.5 * torch.tanh(obs[:, :ACT]), obs[:, 0] - 0.5 * obs[:, 1] ** 2
    return Batch(
        obs,
        actions,
        rewards,
        torch.randn(n, OBS, generator=g),
        (torch.rand(n, generator=g) < 0.1).float(),
        demo,
    )


def _agent(**kw):
    cfg = TD3Config(hidden_sizes=(32, 32), batch_size=128, **kw)
    return TD3Agent(OBS, ACT, [-2.0, -2.0], [2.0, 2.0], cfg, seed=0)


def test_batched_critics_equal_two_separate_mlps():
    critic = TwinCritic(OBS, ACT, (16, 8))
    obs, act = torch.randn(10, OBS), torch.rand(10, ACT) * 2 - 1
    q = critic(obs, act)
    assert q.shape == (2, 10)
    x = torch.cat([obs, act], 1)
    for k in range(2):
        h = x
        for i, (w, b) in enumerate(zip(critic.weights, critic.biases, strict=True)):
            h = h @ w[k] + b[k]
            if i < 2:
                h = torch.relu(h)
        torch.testing.assert_close(q[k], h.squeeze(-1))
    torch.testing.assert_close(critic.q1(obs, act), q[0])


def test_actor_respects_asymmetric_bounds():
    actor = Actor(OBS, 3, (16,), action_low=[-1, 0, 10], action_high=[1, 5, 20])
    a = actor(torch.randn(1000, OBS) * 100)
    lo, hi = torch.tensor([-1.0, 0, 10]), torch.tensor([1.0, 5, 20])
    assert torch.all(a >= lo) and torch.all(a <= hi)
    with pytest.raises(ValueError, match="finite"):
        Actor(OBS, 1, (8,), action_low=-np.inf, action_high=1)


def test_act_noise_is_clipped_to_bounds():
    agent = _agent()
    a = agent.act(np.random.default_rng(0).standard_normal((500, OBS)), noise=5.0)
    assert a.shape == (500, ACT) and a.min() >= -2 and a.max() <= 2
    assert agent.act(np.zeros(OBS)).shape == (ACT,)
    with pytest.raises(ValueError, match="obs of shape"):
        agent.act(np.zeros(OBS + 1))


def test_critic_loss_is_the_clipped_double_q_target():
    agent = _agent(target_noise=0.0, gamma=0.9)
    batch = _batch()
    a = (batch.actions - agent.action_bias) / agent.action_scale
    with torch.no_grad():
        q_next = agent.critic_target(batch.next_obs, agent.actor_target.normalised(batch.next_obs))
        y = batch.rewards + 0.9 * (1 - batch.terminations) * torch.minimum(q_next[0], q_next[1])
        q = agent.critic(batch.obs, a)
        expected = ((q[0] - y) ** 2).mean() + ((q[1] - y) ** 2).mean()
    metrics = agent.update(batch)
    torch.testing.assert_close(metrics["critic_loss"], expected)


def test_delayed_actor_and_polyak_targets():
    agent = _agent(policy_delay=2, tau=0.1)
    batch = _batch()
    m0 = agent.update(batch)  # update 0: critic + actor + targets
    assert "actor_loss" in m0
    actor_before = copy.deepcopy(agent.actor.state_dict())
    targets_before = copy.deepcopy(agent.critic_target.state_dict())
    m1 = agent.update(batch)  # update 1: critic only
    assert "actor_loss" not in m1
    for k, v in agent.actor.state_dict().items():
        torch.testing.assert_close(v, actor_before[k])
    for k, v in agent.critic_target.state_dict().items():
        torch.testing.assert_close(v, targets_before[k])
    agent.update(batch)  # update 2: targets move by tau toward the online nets
    for (k, t_new), c in zip(
        agent.critic_target.state_dict().items(), agent.critic.state_dict().values(), strict=True
    ):
        torch.testing.assert_close(t_new, 0.9 * targets_before[k] + 0.1 * c)


def test_actor_loss_leaves_critic_gradients_alone():
    agent = _agent(activation="tanh")  # the autograd path; the ReLU path keeps no .grad
    agent.update(_batch())
    # After an actor step the critic's grads are those of the critic loss alone: recompute.
    grads = [p.grad.clone() for p in agent.critic.parameters()]
    assert all(g is not None for g in grads)
    pi = agent.actor.normalised(_batch().obs)
    agent.critic.q1(_batch().obs, pi).mean().backward()
    for g, p in zip(grads, agent.critic.parameters(), strict=True):
        torch.testing.assert_close(p.grad, g)


def test_a_few_hundred_updates_lower_the_critic_loss_on_a_fixed_batch():
    torch.manual_seed(0)
    agent = _agent(critic_lr=1e-3)
    batch = _batch(256, smooth=True)
    losses = [float(agent.update(batch)["critic_loss"]) for _ in range(300)]
    first, last = np.mean(losses[:10]), np.mean(losses[-10:])
    assert last < 0.3 * first, (first, last)


@pytest.mark.parametrize("mode", ["td3bc", "q_filter"])
def test_behaviour_cloning_term_pulls_the_actor_to_demo_actions(mode):
    torch.manual_seed(0)
    agent = _agent(bc=mode, bc_weight=10.0, actor_lr=1e-3, critic_lr=1e-3, gamma=0.0)
    base = _batch(256)
    expert = 1.5 * torch.tanh(base.obs[:, :ACT])  # the demonstrator's (learnable) policy
    is_demo = torch.arange(256) < 128
    actions = torch.where(is_demo[:, None], expert, base.actions)
    # Reward for acting like the expert, so the critic rates demo actions higher (Q-filter).
    rewards = -((actions - expert) ** 2).sum(1)
    batch = base._replace(actions=actions, rewards=rewards, is_demo=is_demo)
    target = expert / agent.action_scale

    def mse():
        with torch.no_grad():
            return float(((agent.actor.normalised(batch.obs) - target) ** 2).mean())

    before = mse()
    seen_bc = False
    for _ in range(400):
        seen_bc |= "bc_loss" in agent.update(batch)
    assert seen_bc
    assert mse() < 0.3 * before, (before, mse())


def test_state_dict_round_trip_continues_identically():
    a = _agent()
    for i in range(5):
        a.update(_batch(seed=i))
    b = _agent(tau=0.005)
    b.load_state_dict(copy.deepcopy(a.state_dict()))
    for i in range(4):
        ma, mb = a.update(_batch(seed=10 + i)), b.update(_batch(seed=10 + i))
        torch.testing.assert_close(ma["critic_loss"], mb["critic_loss"], rtol=0, atol=0)
    np.testing.assert_array_equal(a.act(np.ones(OBS), noise=0.3), b.act(np.ones(OBS), noise=0.3))


def test_wrong_shape_state_is_named():
    small = _agent()
    big = TD3Agent(OBS, ACT, -2.0, 2.0, TD3Config(hidden_sizes=(64, 64)))
    with pytest.raises(
        ValueError,
        match=r"actor does not match: .*net.0.weight: file has \(32, 5\), "
        r"this config builds \(64, 5\)",
    ):
        big.load_state_dict(small.state_dict())


@pytest.mark.parametrize("hidden", [(16, 8), (12,), (8, 8, 8)])
def test_hand_written_critic_gradients_equal_autograd(hidden):
    critic = TwinCritic(OBS, ACT, hidden)
    obs, act, y = torch.randn(64, OBS), torch.rand(64, ACT) * 2 - 1, torch.randn(64)
    loss = (critic(obs, act) - y).square().mean(dim=1).sum()
    loss.backward()
    expected = [p.grad.clone() for p in critic.parameters()]
    for p in critic.parameters():
        p.grad = torch.full_like(p, 123.0)  # stale values must be overwritten, not added to
    manual_loss, q1_mean = critic.mse_and_grads(obs, act, y)
    torch.testing.assert_close(manual_loss, loss.detach())
    torch.testing.assert_close(q1_mean, critic(obs, act)[0].mean().detach())
    for p, g in zip(critic.parameters(), expected, strict=True):
        torch.testing.assert_close(p.grad, g, rtol=1e-5, atol=1e-6)


def test_tanh_critics_take_the_autograd_path():
    agent = _agent(activation="tanh")
    m = agent.update(_batch())
    assert torch.isfinite(m["critic_loss"]) and torch.isfinite(m["q"])


def test_hand_written_actor_gradients_equal_autograd():
    agent = _agent()
    obs = torch.randn(64, OBS)
    pi = agent.actor.normalised(obs)
    loss = -agent.critic.q1(obs, pi).mean()
    loss.backward()
    expected = [p.grad.clone() for p in agent.actor.parameters()]
    for p in agent.actor.parameters():
        p.grad = torch.full_like(p, 123.0)
    manual = agent._actor_loss_and_grads(obs)
    torch.testing.assert_close(manual, loss.detach())
    for p, g in zip(agent.actor.parameters(), expected, strict=True):
        torch.testing.assert_close(p.grad, g, rtol=1e-5, atol=1e-7)
    assert all(p.grad is None or not p.grad.eq(123.0).any() for p in agent.critic.parameters())


def test_direct_fused_adam_step_on_a_flat_buffer_equals_optimizer_step():
    from flightcombat.td3.agent import flat_adam, supports_direct_adam
    from flightcombat.td3.networks import flatten_parameters
    from flightcombat.td3.relu_update import adam_step, concat

    torch.manual_seed(0)
    a, b = TwinCritic(OBS, ACT, (16, 16)), TwinCritic(OBS, ACT, (16, 16))
    b.load_state_dict(a.state_dict())
    flat_b = flatten_parameters(b)
    torch.testing.assert_close(b.state_dict()["weights.1"], a.state_dict()["weights.1"])
    opt_a = torch.optim.Adam(a.parameters(), lr=1e-2, fused=True)
    opt_b = torch.optim.Adam(b.parameters(), lr=1e-2, fused=True)
    assert supports_direct_adam(opt_b)
    state_b = flat_adam(opt_b, flat_b)
    for _ in range(5):
        obs, act, y = torch.randn(32, OBS), torch.rand(32, ACT), torch.randn(32)
        a.mse_and_grads(obs, act, y)
        opt_a.step()
        b.mse_and_grads(obs, act, y)
        with torch.no_grad():
            adam_step(flat_b, concat([p.grad for p in b.parameters()]), state_b)
    for pa, pb in zip(a.parameters(), b.parameters(), strict=True):
        torch.testing.assert_close(pa, pb, rtol=0, atol=0)
    sa, sb = opt_a.state_dict()["state"], opt_b.state_dict()["state"]
    for k in sa:
        assert float(sa[k]["step"]) == float(sb[k]["step"]) == 5
        torch.testing.assert_close(sa[k]["exp_avg_sq"], sb[k]["exp_avg_sq"], rtol=0, atol=0)
    # A state loaded into the optimiser goes back into the flat buffers, values kept.
    opt_b.load_state_dict(opt_a.state_dict())
    state_b = flat_adam(opt_b, flat_b)
    torch.testing.assert_close(state_b.exp_avg, concat([sa[k]["exp_avg"] for k in sorted(sa)]))
    assert float(state_b.step) == 5


def test_zero_output_init_starts_at_the_middle_of_the_action_range_and_still_learns():
    agent = TD3Agent(OBS, ACT, [-2.0, 0.0], [2.0, 1.0], TD3Config(hidden_sizes=(32, 32),
                     batch_size=128, actor_init="zero_output", policy_delay=1), seed=0)
    obs = torch.randn(64, OBS)
    with torch.no_grad():
        assert torch.equal(agent.actor(obs), torch.tensor([0.0, 0.5]).expand(64, 2))
    default = _agent()
    with torch.no_grad():
        assert default.actor(obs).std(0).min() > 0  # nn.Linear's init: the output varies
    before = copy.deepcopy(agent.actor.state_dict())
    for _ in range(5):
        agent.update(_batch(smooth=True))
    after = agent.actor.state_dict()
    for layer in ("net.4.weight", "net.2.weight"):  # the output layer, then a hidden one
        assert not torch.equal(before[layer], after[layer])


def test_action_l2_pulls_the_actor_to_the_middle_of_its_range():
    obs = torch.randn(64, OBS)
    sizes = {}
    for weight in (0.0, 10.0):
        agent = _agent(action_l2=weight, policy_delay=1)
        for i in range(60):
            metrics = agent.update(_batch(seed=i, smooth=True))
        with torch.no_grad():
            sizes[weight] = agent.actor.normalised(obs).abs().mean().item()
        assert ("action_l2" in metrics) == (weight > 0)
    assert sizes[10.0] < 0.5 * sizes[0.0], sizes


def test_action_l2_anchored_at_the_start_holds_the_actor_where_it_began():
    obs = torch.randn(64, OBS)
    moved = {}
    for anchor in ("middle", "start"):
        agent = _agent(action_l2=10.0, action_l2_anchor=anchor, policy_delay=1)
        with torch.no_grad():
            start = agent.actor.normalised(obs)
        first = agent.update(_batch(seed=0, smooth=True))
        # Before its first step the actor is its own anchor: no pull yet.
        assert (first["action_l2"].item() == 0.0) == (anchor == "start")
        for i in range(1, 60):
            agent.update(_batch(seed=i, smooth=True))
        with torch.no_grad():
            moved[anchor] = (agent.actor.normalised(obs) - start).abs().mean().item()
    assert moved["start"] < 0.5 * moved["middle"], moved


def test_the_start_anchor_is_the_loaded_actor_and_resumes_with_the_agent():
    from flightcombat.td3.networks import Policy

    source = _agent()
    for i in range(6):
        source.update(_batch(seed=i, smooth=True))
    agent = _agent(action_l2=1.0, action_l2_anchor="start", policy_delay=1)
    agent.load_actor(Policy(copy.deepcopy(source.actor), None, {}))
    for name, tensor in source.actor.state_dict().items():
        torch.testing.assert_close(agent.actor_anchor.state_dict()[name], tensor, rtol=0, atol=0)
    for i in range(10):
        agent.update(_batch(seed=20 + i, smooth=True))
    resumed = _agent(action_l2=1.0, action_l2_anchor="start", policy_delay=1)
    resumed.load_state_dict(copy.deepcopy(agent.state_dict()))
    for name, tensor in source.actor.state_dict().items():
        torch.testing.assert_close(resumed.actor_anchor.state_dict()[name], tensor, rtol=0, atol=0)
    assert not torch.equal(resumed.actor.state_dict()["net.4.weight"],
                           source.actor.state_dict()["net.4.weight"])  # the actor moved on
    with pytest.raises(ValueError, match="no 'actor_anchor'.*action_l2_anchor"):
        resumed.load_state_dict(_agent().state_dict())
