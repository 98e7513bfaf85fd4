"""The tactics layer (flightcombat.residual.TacticalPilot, ``[tactics]`` in f16_td3): a
learner's tactic offsets on the ace's pursuit, in real JSBSim engagements."""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from flightcombat.autopilot.guidance import Aim, tilted_up
from flightcombat.autopilot.maneuvers import TacticBias
from flightcombat.bc.policy_opponent import PolicyOpponent
from flightcombat.config import ConfigError, load_toml
from flightcombat.envs import make_opponent
from flightcombat.f16_td3 import make_env_factory, policy_metadata, setup_from_doc, train_f16
from flightcombat.jsbsim_env.engagement import DogfightConfig, Engagement
from flightcombat.jsbsim_env.observations import get_preset
from flightcombat.jsbsim_env.runner import fly_engagement
from flightcombat.residual import (
    METADATA_KEY,
    MODE_FIELDS,
    TACTIC_FIELDS,
    TACTICS_KEY,
    TacticalPilot,
    TacticsConfig,
)
from flightcombat.td3 import Actor, load_policy, save_policy

CONFIG = DogfightConfig(max_duration_s=20.0, observation="gunnery")
TACTICS = TacticsConfig(base="ace", hold_steps=5)
N_OBS = len(get_preset("gunnery"))
#: The repository root (the configs and models the tests read).
REPO = Path(__file__).resolve().parents[2]


def constant_tactics_policy(path, tactic, tactics=TACTICS, config=CONFIG):
    """A tactics policy that always chooses ``tactic`` (pre-tanh output bias)."""
    actor = Actor(N_OBS + len(MODE_FIELDS), len(TACTIC_FIELDS), (8,))
    with torch.no_grad():
        for p in actor.parameters():
            p.zero_()
        last = [m for m in actor.modules() if isinstance(m, torch.nn.Linear)][-1]
        last.bias.copy_(torch.atanh(torch.tensor(tactic, dtype=torch.float32)))
    return save_policy(path, actor, None, policy_metadata(config, None, tactics))


def _fly(blue, seed=3, start="neutral"):
    flown = []
    result = fly_engagement(blue, make_opponent("autopilot", CONFIG), seed=seed, start=start,
                            engagement=Engagement(CONFIG),
                            on_step=lambda e: flown.append(e.views[0].own_last_action))
    return flown, result


def test_zero_tactics_fly_the_ace_exactly(tmp_path):
    policy = PolicyOpponent(constant_tactics_policy(tmp_path / "zero.pt", [0, 0, 0, 0]), CONFIG)
    assert policy.residual.kind == "tactics"
    as_policy, result = _fly(policy)
    as_ace, ace_result = _fly(make_opponent("ace", CONFIG))
    assert len(as_policy) > 100 and as_policy == as_ace  # bit for bit
    assert (result.winner, result.reason) == (ace_result.winner, ace_result.reason)


def test_a_tactic_changes_the_flight_and_base_only_flies_the_ace(tmp_path):
    path = constant_tactics_policy(tmp_path / "climb.pt", [0.0, 0.8, 0.5, -0.5])
    climbing, _ = _fly(PolicyOpponent(path, CONFIG))
    as_ace, _ = _fly(make_opponent("ace", CONFIG))
    assert climbing != as_ace
    base_only, _ = _fly(PolicyOpponent(path, CONFIG, base_only=True))
    assert base_only == as_ace


def test_tilted_up_turns_the_aim_in_its_vertical_plane():
    aim = Aim((1000.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    up = tilted_up(aim, math.radians(30.0))
    x, y, z = up.rel_position_m
    assert math.isclose(math.degrees(math.atan2(z, x)), 30.0) and y == 0.0
    assert math.isclose(up.distance_m, 1000.0)
    steep = tilted_up(Aim((0.0, 100.0, 500.0), (0.0, 0.0, 0.0)), math.radians(60.0))
    assert math.isclose(math.degrees(math.atan2(steep.rel_position_m[2],
                                                steep.rel_position_m[1])), 80.0)


def test_the_knobs_map_to_the_bias_and_bad_actions_are_refused():
    pilot = TacticalPilot(TacticsConfig(lead_bias_s=2.0, climb_deg=30.0, speed_bias_mps=50.0,
                                        min_pull_fraction=0.5), CONFIG)
    assert pilot.bias([0, 0, 0, 0]) == TacticBias()
    b = pilot.bias([1.0, -0.5, 0.2, -1.0])
    assert b.lead_bias_s == 2.0 and math.isclose(b.climb_rad, math.radians(-15.0))
    assert math.isclose(b.speed_bias_mps, 10.0) and b.pull_fraction == 0.5
    assert pilot.bias([0, 0, 0, 0.7]).pull_fraction == 1.0  # u >= 0: no cap
    with pytest.raises(ValueError, match="climb is not finite"):
        pilot.bias([0, np.nan, 0, 0])
    with pytest.raises(ValueError, match=r"expected 4 values .*shape \(5,\)"):
        pilot.bias(np.zeros(5))


def test_the_wrapper_holds_a_tactic_and_shows_the_base_mode():
    env = make_env_factory(CONFIG, "straight", None, TACTICS)()
    obs, _ = env.reset(seed=0, options={"start": "neutral"})
    assert obs.shape == (N_OBS + len(MODE_FIELDS),) == env.observation_space.shape
    assert env.action_space.shape == (4,)
    assert not obs[-len(MODE_FIELDS):].any()  # no mode before the first step
    engagement = env.unwrapped.engagement
    obs, _, terminated, truncated, _ = env.step(np.zeros(4, dtype=np.float32))
    assert engagement.step_count == 5  # one learner step: hold_steps env steps
    assert obs[-len(MODE_FIELDS):].sum() == 1.0 and not (terminated or truncated)
    # The next episode starts without the last one's mode (it used to leak into the first
    # observation, and made a fight depend on the fight before).
    obs, _ = env.reset(seed=1, options={"start": "neutral"})
    assert not obs[-len(MODE_FIELDS):].any()


@pytest.mark.parametrize(
    "table, match",
    [
        ({"tactics": {"base": "straight"}}, "has no pursuit tactics"),
        ({"tactics": {"base": "red_baron"}}, "is not a scripted pilot"),
        ({"tactics": {"hold_steps": 0}}, "tactics.hold_steps"),
        ({"tactics": {"climb_deg": 95.0}}, "tactics.climb_deg"),
        ({"tactics": {"hold": 3}}, "hold"),
        ({"tactics": {}, "residual": {}}, r"\[residual\] and \[tactics\] cannot both"),
        ({"tactics": {}, "demos": {"path": "demos.npz"}}, r"\[demos\] cannot seed a \[tactics\]"),
    ],
)
def test_bad_tactics_tables_name_what_is_wrong(table, match):
    with pytest.raises(ConfigError, match=match):
        setup_from_doc({"trainer": "f16_td3", "curriculum": {"stages": ["straight"]}, **table})


def test_a_policy_with_both_layers_or_the_wrong_size_is_refused(tmp_path):
    path = constant_tactics_policy(tmp_path / "both.pt", [0, 0, 0, 0])
    payload = torch.load(path, weights_only=False)
    payload["metadata"][METADATA_KEY] = {"base": "ace", "scale": 0.5}
    torch.save(payload, path)
    with pytest.raises(ValueError, match=r"both\.pt: metadata has both"):
        PolicyOpponent(path, CONFIG)
    payload["metadata"].pop(METADATA_KEY)
    payload["metadata"][TACTICS_KEY]["base"] = "autopilot"
    torch.save(payload, path)
    assert PolicyOpponent(path, CONFIG).residual.settings.base == "autopilot"
    payload["metadata"].pop(TACTICS_KEY)  # a 4-output policy read as a stick policy
    torch.save(payload, path)
    with pytest.raises(ValueError, match=f"maps {N_OBS + len(MODE_FIELDS)} observations to 4"):
        PolicyOpponent(path, CONFIG)


def test_a_tactics_run_starts_as_the_ace_and_its_policies_carry_the_tactics(tmp_path):
    doc = {
        "env": {"max_duration_s": 3.0, "observation": "gunnery"},
        "tactics": {"base": "ace", "hold_steps": 5},
        "curriculum": {"stages": ["straight"], "advance_win_rate": 0.5},
        "td3": {"hidden_sizes": [16, 16], "batch_size": 8, "buffer_size": 500, "warmup": 0,
                "warmup_unit": "steps"},
        "train": {"total_steps": 12, "validation_every_episodes": 1, "validation_episodes": 1,
                  "log_every_steps": 6, "checkpoint_every_steps": 6, "progress": False},
    }
    setup = setup_from_doc(doc)
    assert setup.residual == TACTICS and setup.td3.actor_init == "zero_output"
    policy = load_policy(train_f16(setup, tmp_path / "run").policy_path)
    assert policy.metadata[TACTICS_KEY] == TACTICS.to_dict()
    assert (policy.obs_dim, policy.act_dim) == (N_OBS + len(MODE_FIELDS), 4)


def test_a_tactics_run_goes_on_from_a_tactics_policy_on_another_base(tmp_path):
    start = [0.3, -0.2, 0.1, 0.5]
    init = constant_tactics_policy(tmp_path / "init.pt", start)
    doc = {
        "env": {"max_duration_s": 3.0, "observation": "gunnery"},
        "init": {"policy": str(init)},
        "tactics": {"base": "ace_adaptive", "hold_steps": 5},
        "curriculum": {"stages": ["straight"], "advance_win_rate": 0.5},
        # The actor waits for the critic, so the saved policy is still the init policy.
        "td3": {"hidden_sizes": [8], "batch_size": 8, "buffer_size": 500, "warmup": 0,
                "warmup_unit": "steps", "actor_warmup_updates": 1000},
        "train": {"total_steps": 12, "validation_every_episodes": 1, "validation_episodes": 1,
                  "log_every_steps": 6, "checkpoint_every_steps": 6, "progress": False},
    }
    setup = setup_from_doc(doc)
    assert setup.td3.actor_init == "default"  # the init policy's weights, not a zero layer
    policy = load_policy(train_f16(setup, tmp_path / "run").policy_path)
    assert policy.metadata[TACTICS_KEY]["base"] == "ace_adaptive"
    chosen = policy(np.zeros(N_OBS + len(MODE_FIELDS), dtype=np.float32))
    assert np.allclose(chosen, start, atol=1e-5)


def test_an_init_policy_of_the_other_layer_or_other_knobs_is_refused(tmp_path):
    from flightcombat.f16_td3 import load_init_policy
    from flightcombat.td3 import PolicyFileError

    tactics = constant_tactics_policy(tmp_path / "t.pt", [0, 0, 0, 0])
    other_scale = TacticsConfig(base="ace", hold_steps=5, climb_deg=20.0)
    with pytest.raises(PolicyFileError, match=r"t\.pt was trained with other tactics knobs:"
                       r" climb_deg 40\.0 \(this run's 20\.0\)"):
        load_init_policy(tactics, CONFIG, other_scale)
    with pytest.raises(PolicyFileError, match="chooses tactic offsets, this run's learner flies"):
        load_init_policy(tactics, CONFIG, None)
    sticks = save_policy(tmp_path / "sticks.pt", Actor(N_OBS, 5, (8,)), None,
                         policy_metadata(CONFIG))
    with pytest.raises(PolicyFileError, match=r"sticks\.pt flies sticks, a \[tactics\]"):
        load_init_policy(sticks, CONFIG, TACTICS)
    assert load_init_policy(tactics, CONFIG, TacticsConfig(base="ace_split_s", hold_steps=5))


def test_the_train_command_accepts_every_table_the_f16_trainer_reads():
    from flightcombat.commands.train import TRAINERS
    from flightcombat.f16_td3 import TOP_LEVEL_KEYS

    assert TRAINERS["f16_td3"][1] == TOP_LEVEL_KEYS


def test_eval_and_the_demo_say_the_policy_chooses_the_base_tactics(tmp_path, capsys):
    import json

    from flightcombat.cli import main
    from flightcombat.commands.demo import _described

    path = constant_tactics_policy(tmp_path / "t.pt", [0.3, -0.2, 0.1, 0.0])
    out = tmp_path / "eval.json"
    assert main(["eval", "--policy", str(path), "--opponents", "straight", "--episodes", "1",
                 "--jobs", "1", "--env-kwargs", '{"max_duration_s": 4.0}',
                 "--json", str(out)]) == 0
    assert "the policy flew tactics (held 5 steps) for the 'ace' pilot" in capsys.readouterr().out
    saved = json.loads(out.read_text())
    assert saved["residual"] == TACTICS.to_dict() and "tactics" in saved["layer"]
    assert _described("t.pt", PolicyOpponent(path)) == "t.pt (choosing the ace pilot's tactics)"


def test_the_tactics_configs_differ_only_in_the_protection():
    configs = REPO / "configs"
    protected = setup_from_doc(load_toml(configs / "f16_vs_bc_tactics.toml"))
    bare = setup_from_doc(load_toml(configs / "f16_vs_bc_tactics_unprotected.toml"))
    assert protected.protection is not None and bare.protection is None
    for field in ("residual", "td3", "train", "curriculum", "env_config", "init", "demos"):
        assert getattr(bare, field) == getattr(protected, field), field


def test_the_split_s_config_goes_on_from_the_main_jobs_policy(monkeypatch):
    from flightcombat.f16_td3 import load_init_policy

    setup = setup_from_doc(load_toml(REPO / "configs" / "f16_vs_bc_tactics_split_s.toml"))
    monkeypatch.chdir(REPO)  # its paths are relative to the repository
    policy = load_init_policy(setup.init.policy, setup.env_config, setup.residual)
    assert setup.residual.base == policy.metadata[TACTICS_KEY]["base"] == "ace_split_s"
    assert setup.td3.freeze_obs_normaliser and setup.td3.actor_init == "default"
    assert setup.curriculum.stages[-1] == "policy:models/bc_opponent.pt"


def test_the_anchored_config_is_the_split_s_run_held_at_its_start():
    configs = REPO / "configs"
    split_s = setup_from_doc(load_toml(configs / "f16_vs_bc_tactics_split_s.toml"))
    anchored = setup_from_doc(load_toml(configs / "f16_vs_bc_tactics_anchored.toml"))
    assert anchored.td3.action_l2_anchor == "start" and anchored.td3.action_l2 == 1.0
    assert dataclasses.replace(
        anchored.td3, action_l2=split_s.td3.action_l2, action_l2_anchor="middle"
    ) == split_s.td3
    assert anchored.train.total_steps == 60_000
    assert dataclasses.replace(anchored.train, total_steps=split_s.train.total_steps) == (
        split_s.train)
    for field in ("residual", "curriculum", "env_config", "init", "demos"):
        assert getattr(anchored, field) == getattr(split_s, field), field


@pytest.mark.parametrize(
    ("name", "preset", "advantage", "energy"),
    [("f16_vs_bc_tactics_energy", "energy", True, True),
     ("f16_vs_bc_tactics_energy_outcomes", "energy", False, True),
     ("f16_vs_bc_tactics_outcomes", "gunnery", False, False)],
)
def test_the_outcome_and_energy_configs_load_as_described(name, preset, advantage, energy):
    setup = setup_from_doc(load_toml(REPO / "configs" / f"{name}.toml"))
    reward = setup.env_config.reward
    assert setup.env_config.observation == preset and setup.residual.base == "ace_split_s"
    assert reward.advantage.enabled is advantage and reward.target_energy.enabled is energy
    assert reward.events.target_failure == 100.0 and reward.damage.enabled
    if energy:  # the learner's 0.99 per 1 s step, per 0.1 s env step
        assert reward.target_energy.gamma == pytest.approx(
            0.99 ** (setup.residual.hold_steps ** -1), abs=1e-4)
