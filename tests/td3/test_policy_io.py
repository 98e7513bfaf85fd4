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


def test_a_feature_constant_in_the_data_is_held_at_zero_not_saturated():
    # Column 1 never moved in the data: a policy trained on it only ever saw 0 there, so a
    # later change must read 0 too, not (x - mean) / 1e-4 clipped to -OBS_CLIP_STD.
    rng = np.random.default_rng(0)
    data = rng.normal(0.0, 1.0, (500, 3))
    data[:, 1] = 1.0
    norm = ObsNormaliser(3)
    norm.update(data)
    assert norm.var[1] == 0.0
    assert norm.constant_features().tolist() == [1]
    moved = np.array([[0.3, 0.5, -0.2]])
    out = norm.normalise_np(moved)
    assert out[0, 1] == 0.0
    np.testing.assert_allclose(out[0, [0, 2]], (moved[0, [0, 2]] - norm.mean[[0, 2]])
                               / np.sqrt(norm.var[[0, 2]]), rtol=1e-5)
    mean, inv_std = norm.torch_params("cpu")  # the learner's path agrees
    assert inv_std[1].item() == 0.0
    np.testing.assert_allclose(((torch.as_tensor(moved, dtype=torch.float32) - mean) * inv_std)
                               .numpy(), out, rtol=1e-5, atol=1e-6)
