"""Behavioural cloning fits a real expert and the clone flies like it."""

import numpy as np
import pytest

from flightcombat.bc.trainer import BCConfig, split_by_episode, train_bc
from flightcombat.jsbsim_env.engagement import DogfightConfig, Engagement
from flightcombat.jsbsim_env.opponents import StraightOpponent


@pytest.fixture(scope="module")
def demos(make_demos):
    return make_demos()


def test_split_is_by_episode(demos):
    _, _, ep = demos
    tr, va, tr_eps, va_eps = split_by_episode(ep, 0.25, seed=0)
    assert set(ep[tr]) == set(tr_eps) and set(ep[va]) == set(va_eps)
    assert not set(tr_eps) & set(va_eps)
    assert len(va_eps) == 2 and len(tr) + len(va) == len(ep)
    with pytest.raises(ValueError, match="at least 2 episodes"):
        split_by_episode(np.zeros(10), 0.2, 0)


def test_clone_fits_the_expert_and_stops_early(demos):
    obs, act, ep = demos
    result = train_bc(obs, act, ep, BCConfig(hidden_sizes=(64, 64), max_epochs=60, patience=5))
    first = result.history[0]["val_loss"]
    assert result.best_val_loss < 0.2 * first
    # Not ~0: the expert holds its *start* altitude, which no observation shows.
    assert result.best_val_loss < 0.03
    assert result.epochs <= 60 and result.best_epoch <= result.epochs
    # Statistics come from the training episodes only.
    tr = np.isin(ep, result.train_episodes)
    np.testing.assert_allclose(result.normaliser.mean, obs[tr].mean(axis=0), rtol=1e-5, atol=1e-6)


def test_the_clone_flies_straight_in_closed_loop(demos):
    obs, act, ep = demos
    result = train_bc(obs, act, ep, BCConfig(hidden_sizes=(64, 64), max_epochs=60, patience=5))
    actor, norm = result.actor, result.normaliser
    import torch

    eng = Engagement(DogfightConfig(max_duration_s=30.0))
    eng.reset(np.random.default_rng(123), kind="neutral")
    red = StraightOpponent()
    red.reset(0)
    h0 = eng.fighters[0].sim.state.altitude_m
    while True:
        with torch.no_grad():
            a = actor(torch.as_tensor(norm.normalise_np(eng.observation(0)[None])))[0].numpy()
        out = eng.step(a, red.act(None, eng.views[1]))
        if out.terminated or out.truncated:
            break
    assert out.truncated and out.reason == "time_limit"  # no crash, no over-g, no stall
    s = eng.fighters[0].sim.state
    # Wings level and roughly level flight (the start altitude it cannot see drifts).
    assert abs(s.roll_rad) < 0.1
    assert abs(s.altitude_m - h0) < 500.0


def test_bad_inputs_are_clear_errors(demos):
    obs, act, ep = demos
    with pytest.raises(ValueError, match="must be"):
        train_bc(obs, act[:-1], ep)
    bad = obs.copy()
    bad[3, 2] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        train_bc(bad, act, ep)
    with pytest.raises(ValueError, match="bc.learning_rate"):
        BCConfig(learning_rate=0.0)


def test_the_clone_normaliser_names_the_features_that_never_vary(demos):
    obs, act, ep = demos
    obs = obs.copy()
    obs[:, 1] = 1.0
    obs[:, 2] = 0.0
    result = train_bc(obs, act, ep, BCConfig(max_epochs=1, hidden_sizes=(8,)))
    constant = set(result.normaliser.constant_features().tolist())
    assert {1, 2} <= constant
    assert 0 not in constant and np.var(obs[:, 0]) > 0  # a feature that varies is kept
