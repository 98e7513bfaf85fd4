"""Residual control (flightcombat.residual, ``[residual]`` in f16_td3): the learner's
corrections on a scripted pilot's sticks, in real JSBSim engagements."""

from pathlib import Path

import numpy as np
import pytest
import torch

from flightcombat.bc.policy_opponent import PolicyOpponent
from flightcombat.config import ConfigError, load_toml
from flightcombat.envs import make_opponent
from flightcombat.f16_td3 import make_env_factory, policy_metadata, setup_from_doc, train_f16
from flightcombat.jsbsim_env.engagement import DogfightConfig, Engagement
from flightcombat.jsbsim_env.observations import get_preset
from flightcombat.jsbsim_env.runner import fly_engagement
from flightcombat.residual import METADATA_KEY, ResidualConfig
from flightcombat.td3 import Actor, load_policy, save_policy

REPO = Path(__file__).resolve().parents[2]
CONFIG = DogfightConfig(max_duration_s=20.0, observation="gunnery")
RESIDUAL = ResidualConfig(base="ace", scale=0.5)


def zero_residual_policy(path, residual=RESIDUAL, config=CONFIG, protection=None):
    """A residual policy whose correction is always 0 (every parameter zero)."""
    actor = Actor(len(get_preset(config.observation)) + 5, 5, (8,))
    with torch.no_grad():
        for p in actor.parameters():
            p.zero_()
    return save_policy(path, actor, None, policy_metadata(config, protection, residual))


def _flown_actions(blue, config, seed=3, start="neutral"):
    flown = []
    result = fly_engagement(blue, make_opponent("autopilot", config), seed=seed, start=start,
                            engagement=Engagement(config),
                            on_step=lambda e: flown.append(e.views[0].own_last_action))
    return flown, result


def test_a_zero_correction_flies_the_base_pilot_exactly(tmp_path):
    policy = PolicyOpponent(zero_residual_policy(tmp_path / "zero.pt"), CONFIG)
    assert policy.residual is not None and policy.envelope is None
    as_policy, result = _flown_actions(policy, CONFIG)
    as_ace, ace_result = _flown_actions(make_opponent("ace", CONFIG), CONFIG)
    assert len(as_policy) > 100
    assert as_policy == as_ace  # every step's five axes, bit for bit
    assert (result.winner, result.reason) == (ace_result.winner, ace_result.reason)


def test_the_wrapper_shows_the_base_action_and_flies_base_plus_scaled_correction():
    env = make_env_factory(CONFIG, "straight", None, RESIDUAL)()
    n = len(get_preset("gunnery"))
    obs, _ = env.reset(seed=0, options={"start": "neutral"})
    assert obs.shape == (n + 5,) == env.observation_space.shape
    assert env.action_space.shape == (5,) and np.all(env.action_space.low == -1.0)
    view = env.unwrapped.engagement.views[0]
    fresh_ace = make_opponent("ace", CONFIG)
    fresh_ace.reset(0)
    # What the ace flies now, as the observation's float32.
    np.testing.assert_array_equal(obs[-5:], np.float32(fresh_ace.act(None, view)))
    for correction in ([0, 0, 1, 0, -1], [1, -1, -0.4, 0.2, 0.6]):
        shown = obs[-5:].copy()
        obs, _, terminated, truncated, info = env.step(np.array(correction, dtype=np.float32))
        base = info["base_action"]  # what the base flew this step: the action shown before it
        np.testing.assert_array_equal(np.float32(base), shown)
        expected = np.clip(base + 0.5 * np.array(correction, dtype=np.float32), -1, 1)
        np.testing.assert_allclose(env.unwrapped.engagement.views[0].own_last_action, expected,
                                   atol=1e-6)
        assert not (terminated or truncated)


def test_a_nan_correction_is_refused_and_names_the_axis():
    env = make_env_factory(CONFIG, "straight", None, RESIDUAL)()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"learner residual action\[2\] \(elevator\) is nan"):
        env.step(np.array([0, 0, np.nan, 0, 0], dtype=np.float32))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(4, dtype=np.float32))


@pytest.mark.parametrize(
    "table, match",
    [
        ({"residual": {"base": "red_baron"}}, "base 'red_baron' is not a scripted pilot"),
        ({"residual": {"base": "policy:models/bc_opponent.pt"}}, "is not a scripted pilot"),
        ({"residual": {"scale": 0.0}}, "residual.scale"),
        ({"residual": {"scale": 3.0}}, "residual.scale"),
        ({"residual": {"bse": "ace"}}, "bse"),
        ({"residual": {}, "demos": {"path": "demos.npz"}}, r"\[demos\] cannot seed a \[residual\]"),
    ],
)
def test_bad_residual_tables_name_what_is_wrong(table, match):
    with pytest.raises(ConfigError, match=match):
        setup_from_doc({"trainer": "f16_td3", "curriculum": {"stages": ["straight"]}, **table})


def test_a_policy_file_with_a_bad_residual_base_is_refused_naming_the_file(tmp_path):
    path = zero_residual_policy(tmp_path / "bad.pt", ResidualConfig(base="autopilot"))
    payload = torch.load(path, weights_only=False)
    payload["metadata"][METADATA_KEY]["base"] = "red_baron"
    torch.save(payload, path)
    with pytest.raises(ValueError, match=r"bad\.pt: metadata residual base 'red_baron'"):
        PolicyOpponent(path, CONFIG)


def test_a_residual_run_starts_as_its_base_and_its_policies_carry_the_residual(tmp_path):
    doc = {
        # 3 s fights (30 steps): one episode per checkpoint, which waits for an episode's end.
        "env": {"max_duration_s": 3.0, "observation": "gunnery"},
        "residual": {"base": "ace", "scale": 0.5},
        "curriculum": {"stages": ["straight"], "advance_win_rate": 0.5},
        "td3": {"hidden_sizes": [16, 16], "batch_size": 32, "buffer_size": 5000, "warmup": 0,
                "warmup_unit": "steps"},
        "train": {"total_steps": 60, "validation_every_episodes": 1, "validation_episodes": 1,
                  "log_every_steps": 30, "checkpoint_every_steps": 30, "progress": False,
                  "keep_policies": True},
    }
    setup = setup_from_doc(doc)
    assert setup.residual == RESIDUAL and setup.td3.actor_init == "zero_output"
    result = train_f16(setup, tmp_path / "run")
    policy = load_policy(result.policy_path)
    assert policy.metadata[METADATA_KEY] == RESIDUAL.to_dict()
    assert policy.obs_dim == len(get_preset("gunnery")) + 5
    kept = sorted((tmp_path / "run" / "policies").glob("policy_step*.pt"))
    assert [p.name for p in kept] == ["policy_step30.pt", "policy_step60.pt"]
    assert isinstance(make_opponent(f"policy:{kept[0]}", CONFIG).residual.base,
                      type(make_opponent("ace")))


def test_the_shipped_residual_config_is_valid():
    setup = setup_from_doc(load_toml(REPO / "configs" / "f16_vs_bc_residual.toml"))
    assert setup.residual is not None and setup.protection is not None
    assert setup.td3.actor_init == "zero_output" and setup.train.keep_policies
    assert "policy:models/bc_opponent.pt" in setup.curriculum.stages


def test_eval_and_the_demo_say_the_policy_corrects_its_base(tmp_path, capsys):
    import json

    from flightcombat.cli import main
    from flightcombat.commands.demo import _described

    path = zero_residual_policy(tmp_path / "zero.pt")
    out = tmp_path / "eval.json"
    assert main(["eval", "--policy", str(path), "--opponents", "straight", "--episodes", "2",
                 "--jobs", "1", "--env-kwargs", '{"max_duration_s": 8.0}',
                 "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "corrections (up to 0.5 per axis) on the 'ace' pilot's sticks" in text
    assert json.loads(out.read_text())["residual"] == RESIDUAL.to_dict()
    shown = _described("zero.pt", PolicyOpponent(path))
    assert shown == "zero.pt (correcting the ace pilot's sticks)"


def test_base_only_flies_the_base_pilot_alone_and_eval_says_so(tmp_path, capsys):
    import json

    from flightcombat.cli import main

    torch.manual_seed(0)
    actor = Actor(len(get_preset(CONFIG.observation)) + 5, 5, (8,))  # random: corrects a lot
    busy = save_policy(tmp_path / "busy.pt", actor, None, policy_metadata(CONFIG, None, RESIDUAL))
    alone, _ = _flown_actions(PolicyOpponent(busy, CONFIG, base_only=True), CONFIG)
    assert alone == _flown_actions(make_opponent("ace", CONFIG), CONFIG)[0]
    assert _flown_actions(PolicyOpponent(busy, CONFIG), CONFIG)[0] != alone
    out = tmp_path / "eval.json"
    assert main(["eval", "--policy", str(busy), "--opponents", "straight", "--episodes", "1",
                 "--jobs", "1", "--env-kwargs", '{"max_duration_s": 4.0}', "--base-only",
                 "--json", str(out)]) == 0
    assert "the 'ace' pilot flew alone" in capsys.readouterr().out
    assert json.loads(out.read_text())["base_only"] is True


def test_base_only_refuses_a_policy_without_a_base(tmp_path):
    clone = save_policy(tmp_path / "clone.pt", Actor(len(get_preset("gunnery")), 5, (8,)), None,
                        policy_metadata(CONFIG, None, None))
    with pytest.raises(ValueError, match=r"clone\.pt is not a residual or tactics policy"):
        PolicyOpponent(clone, CONFIG, base_only=True)
