"""Loss weighting of the cloning fit: gun-zone weights and a weighted mean squared error."""

import math

import numpy as np
import pytest

from flightcombat.bc.trainer import BCConfig, gun_zone_weights, train_bc
from flightcombat.jsbsim_env.observations import get_preset

FIELDS = [f.name for f in get_preset("extended")]
SCALE = {f.name: f.scale for f in get_preset("extended")}


def _obs(range_m: float, gun_angle_deg: float) -> np.ndarray:
    o = np.zeros(len(FIELDS), dtype=np.float32)
    o[FIELDS.index("range")] = range_m / SCALE["range"]
    o[FIELDS.index("gun_angle")] = math.radians(gun_angle_deg) / SCALE["gun_angle"]
    return o


def test_gun_zone_is_inside_gun_range_and_near_the_nose():
    obs = np.stack([_obs(500, 1), _obs(1100, 5.5), _obs(1500, 1), _obs(500, 8), _obs(3000, 90)])
    np.testing.assert_array_equal(gun_zone_weights(obs, FIELDS, 10.0), [10, 10, 1, 1, 1])
    # The zone is configurable, in metres and degrees.
    np.testing.assert_array_equal(
        gun_zone_weights(obs, FIELDS, 3.0, max_range_m=2000, max_angle_deg=2), [3, 1, 3, 1, 1]
    )


def test_gun_zone_needs_range_and_gun_angle_fields():
    fields = [f.name for f in get_preset("egocentric")]
    with pytest.raises(ValueError, match="gun_angle.*extended"):
        gun_zone_weights(np.zeros((2, len(fields))), fields, 10.0)
    with pytest.raises(ValueError, match="bc.gun_zone_weight"):
        BCConfig(gun_zone_weight=0.5)


def _two_regimes(n_per_episode=200, episodes=6, seed=0):
    """One input bit, two irreconcilable labels in the rare regime: what weights decide."""
    rng = np.random.default_rng(seed)
    n = n_per_episode * episodes
    x = rng.normal(size=(n, 3)).astype(np.float32)
    rare = rng.random(n) < 0.05
    y = np.zeros((n, 5), dtype=np.float32)
    y[:, 0] = np.where(rare, 0.8, -0.2)  # the rare regime's action, not visible in x
    ep = np.repeat(np.arange(episodes), n_per_episode)
    return x, y, ep, rare


def test_weights_pull_the_fit_towards_the_weighted_states():
    x, y, ep, rare = _two_regimes()
    cfg = BCConfig(hidden_sizes=(16,), max_epochs=40, patience=40, learning_rate=3e-3)
    plain = train_bc(x, y, ep, cfg)
    weights = np.where(rare, 19.0, 1.0)  # the rare 5% then carry half the loss
    weighted = train_bc(x, y, ep, cfg, sample_weights=weights)

    def mean_action(result):
        import torch

        with torch.no_grad():
            a = result.actor(torch.as_tensor(result.normaliser.normalise_np(x)))
        return float(a[:, 0].mean())

    # The inputs cannot tell the regimes apart: the fit is the (weighted) mean label.
    assert abs(mean_action(plain) - (-0.2 + 0.05)) < 0.08
    assert abs(mean_action(weighted) - 0.3) < 0.1


def test_unit_weights_change_nothing_and_bad_weights_are_refused():
    x, y, ep, _ = _two_regimes(n_per_episode=50, episodes=4)
    cfg = BCConfig(hidden_sizes=(8,), max_epochs=3, patience=3)
    a = train_bc(x, y, ep, cfg)
    b = train_bc(x, y, ep, cfg, sample_weights=np.ones(len(x)))
    assert a.best_val_loss == pytest.approx(b.best_val_loss, rel=1e-5)
    with pytest.raises(ValueError, match="sample_weights"):
        train_bc(x, y, ep, cfg, sample_weights=np.ones(len(x) - 1))
    with pytest.raises(ValueError, match="sample_weights"):
        train_bc(x, y, ep, cfg, sample_weights=np.zeros(len(x)))
