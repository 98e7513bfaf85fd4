"""Saved policies plug into the dogfight env as opponents, each on the preset it was trained on."""

import gymnasium as gym
import numpy as np
import pytest

import flightcombat  # noqa: F401
from flightcombat.bc.policy_opponent import PolicyOpponent
from flightcombat.jsbsim_env.observations import get_preset, observation_metadata
from flightcombat.td3.networks import Actor, save_policy


def _save(tmp_path, preset="egocentric", obs_dim=None, metadata=None, name="p.pt"):
    obs_dim = obs_dim or len(get_preset(preset))
    actor = Actor(obs_dim, 5, (32, 32), -np.ones(5), np.ones(5))
    path = tmp_path / name
    meta = observation_metadata(preset) if metadata is None else metadata
    save_policy(path, actor, None, meta)
    return path


def test_a_policy_flies_the_opponent_seat(tmp_path):
    path = _save(tmp_path)
    env = gym.make("flightcombat/F16Dogfight-v0", opponent=f"policy:{path}", max_duration_s=5.0)
    opp = env.unwrapped.opponent
    assert isinstance(opp, PolicyOpponent)
    env.reset(seed=0)
    for _ in range(10):
        env.step(np.zeros(5, dtype=np.float32))
    # The opponent acted on its own seat's observation: same policy, same input, same output.
    obs = env.unwrapped.opponent_observation
    assert obs is not None and obs.shape == (len(get_preset("egocentric")),)
    np.testing.assert_array_equal(opp.act(obs, None), opp.policy(obs))


def test_a_policy_from_another_preset_sees_its_own_preset(tmp_path):
    # A 'paper' policy against an 'extended' learner: its seat gets the 'paper' vector it
    # was trained on, not the learner's, and the learner's seat keeps its own.
    path = _save(tmp_path, preset="paper")
    env = gym.make("flightcombat/F16Dogfight-v0", opponent=f"policy:{path}",
                   observation="extended", max_duration_s=5.0)
    opp = env.unwrapped.opponent
    assert opp.observation_preset == "paper"
    obs, _ = env.reset(seed=0)
    assert obs.shape == (len(get_preset("extended")),)
    obs, *_ = env.step(np.zeros(5, dtype=np.float32))
    seen = env.unwrapped.opponent_observation
    from flightcombat.jsbsim_env.observations import ObservationBuilder

    expected = ObservationBuilder("paper")(env.unwrapped.engagement.views[1])
    np.testing.assert_array_equal(seen, expected)


def test_a_policy_of_an_unknown_preset_is_refused(tmp_path):
    meta = observation_metadata("egocentric")
    meta["observation_preset"] = "radar_only"
    with pytest.raises(ValueError, match="preset 'radar_only'.*does not have"):
        PolicyOpponent(_save(tmp_path, metadata=meta))


def test_a_policy_without_observation_metadata_is_refused(tmp_path):
    path = _save(tmp_path, metadata={})
    with pytest.raises(ValueError, match="metadata lacks observation_preset"):
        PolicyOpponent(path)


def test_changed_fields_are_refused(tmp_path):
    meta = observation_metadata("egocentric")
    meta["observation_fields"] = meta["observation_fields"][::-1]
    with pytest.raises(ValueError, match="another version of the env"):
        PolicyOpponent(_save(tmp_path, metadata=meta))


def test_wrong_width_is_refused(tmp_path):
    with pytest.raises(ValueError, match="maps 7 observations"):
        PolicyOpponent(_save(tmp_path, obs_dim=7))


def test_missing_and_corrupt_files_are_clear_errors(tmp_path):
    with pytest.raises(ValueError, match="no such policy file"):
        PolicyOpponent(tmp_path / "nope.pt")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a torch file")
    with pytest.raises(ValueError, match="not a readable policy file"):
        PolicyOpponent(bad)


def test_the_shipped_bc_opponent_loads_and_flies():
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "models" / "bc_opponent.pt"
    env = gym.make("flightcombat/F16Dogfight-v0", opponent=f"policy:{path}", max_duration_s=5.0)
    assert isinstance(env.unwrapped.opponent, PolicyOpponent)
    assert env.unwrapped.opponent.policy.metadata["kind"] in ("bc", "dagger")  # a clone
    env.reset(seed=0)
    for _ in range(20):
        _, _, terminated, truncated, _ = env.step(np.zeros(5, dtype=np.float32))
        if terminated or truncated:
            break
    assert np.isfinite(env.unwrapped.opponent_observation).all()


def test_protection_comes_from_the_metadata_unless_overridden(tmp_path):
    from flightcombat.autopilot.envelope import METADATA_KEY

    bare = _save(tmp_path, name="bare.pt")
    meta = {**observation_metadata("egocentric"), METADATA_KEY: {"ground": False}}
    protected = _save(tmp_path, metadata=meta, name="protected.pt")
    assert PolicyOpponent(bare).envelope is None
    assert PolicyOpponent(bare, protection=True).envelope is not None
    envelope = PolicyOpponent(protected).envelope
    assert envelope is not None and envelope.protection.ground is False
    assert PolicyOpponent(protected, protection=False).envelope is None
    with pytest.raises(ValueError, match="protection must be"):
        PolicyOpponent(bare, protection="yes")


def test_bad_protection_metadata_names_the_file(tmp_path):
    from flightcombat.autopilot.envelope import METADATA_KEY

    for settings, match in (("on", "must be a table"), ({"g_limt": True}, "g_limt")):
        meta = {**observation_metadata("egocentric"), METADATA_KEY: settings}
        path = _save(tmp_path, metadata=meta, name="bad.pt")
        with pytest.raises(ValueError, match=match) as err:
            PolicyOpponent(path)
        assert "bad.pt" in str(err.value)


def test_a_protected_policy_flies_a_start_the_same_whatever_it_flew_before():
    from pathlib import Path

    from flightcombat.jsbsim_env.engagement import DogfightConfig
    from flightcombat.jsbsim_env.opponents import LevelTurnOpponent
    from flightcombat.jsbsim_env.runner import fly_engagement

    clone = Path(__file__).resolve().parents[2] / "models" / "bc_opponent.pt"
    config = DogfightConfig(max_duration_s=15.0, observation="extended")
    used = PolicyOpponent(clone, config, protection=True)
    fly_engagement(used, LevelTurnOpponent(), config, seed=5, start="defensive")
    results = []
    for pilot in (used, PolicyOpponent(clone, config, protection=True)):
        on_step_g = []
        r = fly_engagement(pilot, LevelTurnOpponent(), config, seed=7, start="offensive",
                           on_step=lambda e, g=on_step_g: g.append(e.views[0].own.load_factor_g))
        results.append((r.reason, r.steps, on_step_g))
    assert results[0] == results[1]


def test_the_shipped_clone_ignores_inputs_its_demonstrations_never_varied():
    # models/bc_opponent.pt learned from the expert against targets that never fire: its own
    # health and the target's rounds were 1.0 in every demonstration. The expert does not
    # read them either, so the clone must fly the same whatever they are (before the
    # normaliser held such features at 0, the first round fired at it saturated them).
    from pathlib import Path

    from flightcombat.td3 import load_policy

    path = Path(__file__).resolve().parents[2] / "models" / "bc_opponent.pt"
    policy = load_policy(path)
    fields = [f.name for f in get_preset(policy.metadata["observation_preset"])]
    env = gym.make("flightcombat/F16Dogfight-v0", opponent=f"policy:{path}", max_duration_s=5.0)
    env.reset(seed=3)
    for _ in range(20):
        env.step(np.zeros(5, dtype=np.float32))
    obs = env.unwrapped.opponent_observation.copy()
    hit = obs.copy()
    hit[fields.index("own_health")] = 0.6
    hit[fields.index("target_rounds")] = 0.4
    np.testing.assert_array_equal(policy(hit), policy(obs))
    # A feature that did vary in the demonstrations still steers it.
    far = obs.copy()
    far[fields.index("target_health")] = 0.2
    assert not np.array_equal(policy(far), policy(obs))
