"""Policy files: save_policy / load_policy round trip and clear errors."""

import numpy as np
import pytest
import torch

from flightcombat.td3 import Actor, ObsNormaliser, PolicyFileError, load_policy, save_policy


def test_round_trip_numpy_in_numpy_out(tmp_path):
    actor = Actor(4, 2, (16, 16), action_low=[-1, 0], action_high=[1, 3])
    norm = ObsNormaliser(4)
    norm.update(np.random.default_rng(0).normal(5.0, 2.0, (100, 4)))
    path = save_policy(tmp_path / "p.pt", actor, norm.stats(), {"env": "X-v0"})
    policy = load_policy(path)
    obs = np.random.default_rng(1).normal(5.0, 2.0, (7, 4)).astype(np.float32)
    with torch.no_grad():
        expected = actor(torch.as_tensor(norm.normalise_np(obs))).numpy()
    np.testing.assert_allclose(policy(obs), expected, rtol=1e-6)
    assert policy(obs[0]).shape == (2,)
    assert policy.metadata["env"] == "X-v0"
    assert not list(tmp_path.glob(".*tmp"))  # atomic write left no temporary file


def test_dict_observations_with_obs_keys(tmp_path):
    actor = Actor(4, 2, (8,))
    save_policy(tmp_path / "p.pt", actor, None, {"obs_keys": ["observation", "desired_goal"]})
    policy = load_policy(tmp_path / "p.pt")
    obs = {"observation": np.ones(2), "desired_goal": np.zeros(2), "achieved_goal": np.ones(2)}
    np.testing.assert_allclose(policy(obs), policy(np.array([1, 1, 0, 0.0])))


def test_shape_mismatch_is_clear(tmp_path):
    save_policy(tmp_path / "p.pt", Actor(4, 2, (8,)), None, {})
    policy = load_policy(tmp_path / "p.pt")
    with pytest.raises(ValueError, match=r"observation of shape \(5,\) does not fit obs_dim=4"):
        policy(np.zeros(5))
    with pytest.raises(ValueError, match="NaN"):
        policy(np.full(4, np.nan))


def test_corrupt_and_foreign_files_are_clear(tmp_path):
    path = save_policy(tmp_path / "p.pt", Actor(4, 2, (8,)), None, {})
    data = path.read_bytes()
    (tmp_path / "cut.pt").write_bytes(data[: len(data) // 2])
    with pytest.raises(PolicyFileError, match=r"cut.pt: not a readable policy file"):
        load_policy(tmp_path / "cut.pt")
    torch.save({"weights": torch.zeros(3)}, tmp_path / "other.pt")
    with pytest.raises(PolicyFileError, match=r"other.pt: not a flightcombat TD3 policy file"):
        load_policy(tmp_path / "other.pt")
    with pytest.raises(PolicyFileError, match="no such policy file"):
        load_policy(tmp_path / "missing.pt")


def test_tampered_shapes_are_named(tmp_path):
    path = save_policy(tmp_path / "p.pt", Actor(4, 2, (8,)), None, {})
    payload = torch.load(path, weights_only=True)
    payload["actor_kwargs"]["hidden_sizes"] = [16]
    torch.save(payload, path)
    with pytest.raises(
        PolicyFileError, match=r"net.0.weight: file has \(8, 4\), this config builds \(16, 4\)"
    ):
        load_policy(path)
