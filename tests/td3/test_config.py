"""TD3Config / TrainConfig: reference defaults, TOML loading, and errors that name the key."""

import tomllib

import pytest

from flightcombat.td3 import TD3Config, TrainConfig


def test_defaults_are_the_reference_ones():
    c = TD3Config()
    # Fujimoto et al. (2018), authors' code; the study's warm-up, noise and replay size.
    assert c.hidden_sizes == (256, 256)
    assert (c.actor_lr, c.critic_lr, c.batch_size, c.gamma) == (3e-4, 3e-4, 256, 0.99)
    assert (c.tau, c.policy_delay, c.target_noise, c.target_noise_clip) == (0.005, 2, 0.2, 0.5)
    assert c.exploration_noise == 0.1 and c.exploration_decay_steps == 0
    assert (c.warmup, c.warmup_unit, c.buffer_size) == (200, "episodes", 1_000_000)
    t = TrainConfig()
    assert (t.validation_every_episodes, t.validation_episodes) == (100, 30)


def test_from_toml_table_and_round_trip():
    doc = tomllib.loads("""
[td3]
hidden_sizes = [64, 32]
actor_lr = 1e-3
warmup = 1000
warmup_unit = "steps"
[train]
total_steps = 5000
""")
    c = TD3Config.from_dict(doc["td3"])
    assert c.hidden_sizes == (64, 32) and c.actor_lr == 1e-3 and c.warmup_unit == "steps"
    assert TD3Config.from_dict(c.to_dict()) == c
    assert TrainConfig.from_dict(doc["train"]).total_steps == 5000


def test_unknown_key_is_named():
    with pytest.raises(ValueError, match=r"\[td3\] unknown key 'learning_rate'.*actor_lr"):
        TD3Config.from_dict({"learning_rate": 1e-3})
    with pytest.raises(ValueError, match=r"\[train\] unknown key 'steps'"):
        TrainConfig.from_dict({"steps": 10})


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("tau", 0.0, r"\[td3\] tau must be in \(0, 1\]"),
        ("tau", 1.5, r"\[td3\] tau must be in \(0, 1\]"),
        ("gamma", -0.1, r"\[td3\] gamma must be in \[0, 1\]"),
        ("batch_size", 0, r"\[td3\] batch_size must be in \[1, inf\)"),
        ("hidden_sizes", [64, 0], r"\[td3\] hidden_sizes must be in \[1, inf\)"),
        ("hidden_sizes", [], r"hidden_sizes must not be empty"),
        ("hidden_sizes", [64.5], r"hidden_sizes must be a list of integers"),
        ("warmup_unit", "minutes", r"warmup_unit must be one of \['episodes', 'steps'\]"),
        ("her_strategy", "random", r"her_strategy must be one of"),
        ("policy_delay", 1.5, r"policy_delay must be an integer"),
        ("normalize_obs", 1, r"normalize_obs must be true or false"),
        ("actor_lr", float("nan"), r"actor_lr must be finite"),
        ("demo_share", 1.2, r"demo_share must be in \[0, 1\]"),
        ("action_l2_anchor", "init", r"action_l2_anchor must be one of \['middle', 'start'\]"),
        ("action_l2_anchor", "start", r"action_l2_anchor = 'start' has no effect with"),
    ],
)
def test_bad_values_name_key_and_range(key, value, message):
    with pytest.raises(ValueError, match=message):
        TD3Config.from_dict({key: value})


def test_train_config_ranges():
    with pytest.raises(ValueError, match=r"\[train\] num_envs must be in \[1, 1024\]"):
        TrainConfig(num_envs=0)
    with pytest.raises(ValueError, match=r"\[train\] vector_mode must be one of"):
        TrainConfig(vector_mode="threads")


def test_exploration_decay_schedule():
    fixed = TD3Config()
    assert fixed.exploration_std(0) == fixed.exploration_std(10**6) == 0.1
    decay = TD3Config(
        exploration_noise=0.3, exploration_noise_final=0.1, exploration_decay_steps=1000
    )
    assert decay.exploration_std(0) == pytest.approx(0.3)
    assert decay.exploration_std(500) == pytest.approx(0.2)
    assert decay.exploration_std(5000) == pytest.approx(0.1)
