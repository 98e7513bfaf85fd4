"""The F-16 opponent curriculum and ``trainer = "f16_td3"``: real JSBSim envs, tiny networks,
short engagements. The "push" opponent (full forward stick) over-g's itself within seconds,
which gives the learner real wins to advance on."""

import csv
import textwrap
from pathlib import Path

import numpy as np
import pytest
import torch

from flightcombat.bc.dataset import DatasetError, save_demos
from flightcombat.bc.demos import collect_demos
from flightcombat.bc.policy_opponent import PolicyOpponent
from flightcombat.config import ConfigError, load_toml
from flightcombat.curriculum import CurriculumConfig, OpponentCurriculum, OpponentPool
from flightcombat.envs import make_opponent
from flightcombat.f16_td3 import (
    load_demo_buffer,
    load_init_policy,
    make_env_factory,
    setup_from_doc,
    train_f16,
)
from flightcombat.jsbsim_env.engagement import DogfightConfig
from flightcombat.jsbsim_env.observations import get_preset, observation_metadata
from flightcombat.jsbsim_env.opponents import LevelTurnOpponent, StraightOpponent
from flightcombat.td3 import Actor, PolicyFileError, read_checkpoint, save_policy

REPO = Path(__file__).resolve().parents[2]
PRESET = DogfightConfig().observation  # whatever the env's default preset is


def constant_policy(path, action, preset=PRESET):
    """A policy file that always outputs ``action`` (tanh of a large bias), for ``preset``."""
    n = len(get_preset(preset))
    actor = Actor(n, 5, (4,))
    with torch.no_grad():
        for p in actor.parameters():
            p.zero_()
        actor.net[-2].bias[:] = torch.tensor(action, dtype=torch.float32) * 10.0
    return save_policy(path, actor, None, observation_metadata(preset))


@pytest.fixture(scope="module")
def push(tmp_path_factory):
    """Full throttle, full forward stick: over-g's (negative g) within seconds."""
    return constant_policy(tmp_path_factory.mktemp("p") / "push.pt", [1, -1, 1, 0, 0])


def _rows(run_dir):
    with open(Path(run_dir) / "progress.csv", newline="") as f:
        return list(csv.DictReader(f))


def test_unknown_opponent_in_the_curriculum_is_a_clear_error(tmp_path):
    cfg = CurriculumConfig(stages=("straight", "stright"))
    with pytest.raises(ConfigError, match="curriculum.stages: opponent 'stright'.*unknown"):
        OpponentCurriculum(cfg, DogfightConfig(), tmp_path)
    with pytest.raises(ConfigError, match="no such policy file"):
        OpponentCurriculum(CurriculumConfig(stages=("policy:nope.pt",)), DogfightConfig(),
                           tmp_path)


@pytest.mark.parametrize(
    "doc, match",
    [
        ({"curriculum": {"stagez": ["straight"]}}, "curriculum.stagez"),
        ({"curriculum": {"advance_win_rate": 1.5}}, "advance_win_rate"),
        ({"td3": {"bc_anneal": 10}}, "bc_anneal"),
        ({"env": {"max_duration": 10}}, "env.max_duration"),
        ({"demos": {"file": "x.npz"}}, "demos.file"),
        ({"opponent": "straight"}, "unknown top-level key 'opponent'"),
        ({"train": {"validation_every_episodes": 0}}, "validation_every_episodes"),
        ({"protection": {"g_limt": True}}, "protection.g_limt"),
        ({"protection": {"min_load_factor_g": 3.0}}, "min_load_factor_g"),
    ],
)
def test_bad_config_keys_name_themselves(doc, match):
    with pytest.raises(ValueError, match=match):
        setup_from_doc({"trainer": "f16_td3", **doc})


@pytest.mark.parametrize("name", ["f16_vs_bc.toml", "f16_vs_bc_protected.toml",
                                  "f16_vs_bc_ace.toml", "f16_vs_bc_gunnery.toml"])
def test_the_shipped_config_is_valid(tmp_path, monkeypatch, name):
    setup = setup_from_doc(load_toml(REPO / "configs" / name))
    assert (setup.protection is not None) == (name != "f16_vs_bc.toml")
    assert "policy:models/bc_opponent.pt" in setup.curriculum.stages
    assert setup.train.torch_threads == 1
    monkeypatch.chdir(REPO)  # its paths are relative to the repository
    OpponentCurriculum(setup.curriculum, setup.env_config, tmp_path)  # every stage builds
    load_init_policy(setup.init.policy, setup.env_config)


def test_pool_switches_the_opponent_at_reset_and_reports_wins(push):
    env = make_env_factory(DogfightConfig(max_duration_s=20.0), "straight")()
    _, info = env.reset(seed=1)
    assert isinstance(env.unwrapped.opponent, StraightOpponent) and info["opponent"] == "straight"
    env.get_wrapper_attr("set_opponents")([f"policy:{push}"], [1.0])
    assert isinstance(env.unwrapped.opponent, StraightOpponent)  # not before the next reset
    env.reset(seed=1)
    assert isinstance(env.unwrapped.opponent, PolicyOpponent)
    done, info = False, {}
    while not done:
        _, _, term, trunc, info = env.step(np.zeros(5, np.float32))
        done = term or trunc
    assert info["winner"] == "agent" and info["is_success"] == 1.0


def test_pool_draw_depends_on_the_reset_seed_only():
    env = OpponentPool(make_env_factory(DogfightConfig(max_duration_s=1.0), "straight")())
    env.set_opponents(["straight", "level_turn"], [0.5, 0.5])
    first = [env.reset(seed=s)[1]["opponent"] for s in range(12)]
    again = [env.reset(seed=s)[1]["opponent"] for s in reversed(range(12))][::-1]
    assert first == again and set(first) == {"straight", "level_turn"}


def _curriculum(tmp_path, stages, **kw):
    cur = OpponentCurriculum(CurriculumConfig(stages=stages, **kw), DogfightConfig(), tmp_path,
                             log=lambda msg: None)
    env = make_env_factory(DogfightConfig(max_duration_s=1.0), stages[0])()
    return cur, env


def _saver(path):
    return constant_policy(path, [0, -1, 0, 0, 0])


def test_curriculum_advances_only_at_the_threshold(tmp_path):
    cur, env = _curriculum(tmp_path, ("straight", "level_turn"), advance_win_rate=0.6)
    import gymnasium as gym

    vec = gym.vector.SyncVectorEnv([lambda: make_env_factory(DogfightConfig(), "straight")()],
                                   autoreset_mode=gym.vector.AutoresetMode.DISABLED)
    cur.attach(vec, env)
    assert cur.after_validation(0.0, 0.59, _saver, 100) is False and cur.stage == 0
    assert cur.after_validation(0.0, 0.6, _saver, 200) is True and cur.stage == 1
    vec.reset(seed=[3])
    env.reset(seed=3)
    assert isinstance(vec.envs[0].unwrapped.opponent, LevelTurnOpponent)
    assert isinstance(env.unwrapped.opponent, LevelTurnOpponent)  # validation: the stage's
    assert cur.log_fields() == {"curriculum_stage": 1.0, "opponent_pool_size": 1.0}


def test_past_selves_join_once_the_last_stage_is_beaten(tmp_path):
    cur, env = _curriculum(tmp_path, ("straight",), max_snapshots=2,
                           snapshot_every_validations=1, snapshot_share=0.5)
    cur.attach(None, env)
    assert cur.after_validation(0.0, 0.9, _saver, 100) and cur.graduated
    names, weights = cur.training_pool()
    assert names[0] == "straight" and names[1].startswith("policy:") and weights == [0.5, 0.5]
    assert Path(names[1][len("policy:"):]).is_file()
    for step in (200, 300, 400):  # a snapshot every round, only the latest 2 in the pool
        assert cur.after_validation(0.0, 0.1, _saver, step)
    names, weights = cur.training_pool()
    assert len(names) == 3 and names[-1].endswith("policy_step000000400.pt")
    assert weights == [0.5, 0.25, 0.25]
    assert isinstance(make_opponent(names[-1], DogfightConfig()), PolicyOpponent)
    assert cur.log_fields()["curriculum_stage"] == 1.0  # = len(stages): graduated


def test_beaten_stages_are_reviewed_beside_the_current_one_and_past_selves(tmp_path):
    cur, env = _curriculum(tmp_path, ("straight", "level_turn", "ap_straight"),
                           advance_win_rate=0.5, max_snapshots=1, snapshot_share=0.2,
                           review_share=0.4)
    cur.attach(None, env)
    assert cur.training_pool() == (["straight"], [1.0])  # nothing beaten yet
    cur.after_validation(0.0, 0.6, _saver, 100)
    assert cur.training_pool() == (["level_turn", "straight"], [0.6, 0.4])
    cur.after_validation(0.0, 0.6, _saver, 200)
    cur.after_validation(0.0, 0.6, _saver, 300)  # graduated: a past self joins
    names, weights = cur.training_pool()
    assert names[:3] == ["ap_straight", "straight", "level_turn"]
    assert names[3].startswith("policy:")
    assert weights == pytest.approx([0.4, 0.2, 0.2, 0.2])


def test_review_and_snapshot_shares_must_leave_room_for_the_stage():
    with pytest.raises(ConfigError, match="review_share"):
        CurriculumConfig(stages=("straight",), snapshot_share=0.5, review_share=0.5)


def test_curriculum_state_round_trips_and_checks_its_stages(tmp_path):
    cur, _ = _curriculum(tmp_path, ("straight", "level_turn"))
    cur.after_validation(0.0, 1.0, _saver, 10)
    other, _ = _curriculum(tmp_path, ("straight", "level_turn"))
    other.load_state_dict(cur.state_dict())
    assert other.stage == 1 and other.history == cur.history
    wrong, _ = _curriculum(tmp_path, ("level_turn", "straight"))
    with pytest.raises(ValueError, match="stages"):
        wrong.load_state_dict(cur.state_dict())


def _setup(push, **tables):
    doc = {
        "env": {"max_duration_s": 20.0},
        "curriculum": {"stages": [f"policy:{push}", "straight"], "advance_win_rate": 0.5},
        "td3": {"hidden_sizes": [16, 16], "batch_size": 32, "buffer_size": 5000, "warmup": 0,
                "warmup_unit": "steps"},
        "train": {"total_steps": 60, "validation_every_episodes": 1, "validation_episodes": 1,
                  "log_every_steps": 30, "checkpoint_every_steps": 30, "progress": False},
    }
    for k, v in tables.items():
        doc[k] = {**doc.get(k, {}), **v}
    return setup_from_doc(doc)


def test_training_advances_the_curriculum_logs_it_and_resumes_at_that_stage(tmp_path, push):
    run = tmp_path / "run"
    train_f16(_setup(push), run)
    rows = _rows(run)
    validated = [r for r in rows if r["validation_success_rate"]]
    assert validated[0]["validation_success_rate"] == "1.0"  # the push opponent over-g'd
    assert [float(r["curriculum_stage"]) for r in rows][-1] == 1.0
    ck = read_checkpoint(run / "checkpoint.pt")
    assert ck["hook"]["stage"] == 1 and ck["hook"]["history"][0][1:] == [0, 1.0]
    assert ck["config"]["extra"]["curriculum"]["stages"][1] == "straight"
    train_f16(_setup(push, train={"total_steps": 120}), run, resume=True)
    rows = _rows(run)
    assert all(float(r["curriculum_stage"]) >= 1.0 for r in rows if int(r["step"]) > 60)
    # Validation after the advance is against straight: not a self-destructing opponent,
    # and policy_best.pt is the best against straight (returns across stages do not compare).
    ck = read_checkpoint(run / "checkpoint.pt")
    assert ck["hook"]["history"][-1][1] == 1
    assert ck["counters"]["best_validation_id"] == "straight"


def test_policies_of_an_f16_run_fly_as_policy_opponents(tmp_path, push):
    setup = _setup(push, curriculum={"stages": [f"policy:{push}"], "max_snapshots": 2})
    result = train_f16(setup, tmp_path / "run")
    snaps = sorted((tmp_path / "run" / "snapshots").glob("*.pt"))
    assert snaps, "graduating from the last stage saves a past self"
    for path in (result.policy_path, snaps[0]):
        assert isinstance(make_opponent(f"policy:{path}", DogfightConfig()), PolicyOpponent)
    assert float(_rows(tmp_path / "run")[-1]["opponent_pool_size"]) == 2.0


def test_init_policy_of_another_preset_is_refused(tmp_path):
    other = next(p for p in ("paper", "egocentric") if p != PRESET)
    path = constant_policy(tmp_path / "other.pt", [0, -1, 0, 0, 0], preset=other)
    with pytest.raises(PolicyFileError, match=f"trained on the '{other}' observation preset"):
        load_init_policy(path, DogfightConfig())


def test_clone_with_other_hidden_sizes_is_refused_before_training(tmp_path, push):
    clone = REPO / "models" / "bc_opponent.pt"
    from flightcombat.td3 import load_policy

    preset = load_policy(clone).metadata["observation_preset"]  # the clone's, so only sizes differ
    setup = _setup(push, init={"policy": str(clone)}, td3={"normalize_obs": True},
                   env={"observation": preset})
    with pytest.raises(PolicyFileError, match=r"bc_opponent.pt.*hidden_sizes \[256, 256\]"):
        train_f16(setup, tmp_path / "run")


@pytest.fixture(scope="module")
def demos_file(tmp_path_factory):
    def record(preset, path, **config):
        cfg = DogfightConfig(max_duration_s=2.0, observation=preset, **config)
        ds = collect_demos(StraightOpponent(), {"straight": StraightOpponent()}, 2, config=cfg,
                           seed=0, expert_name="straight")
        return save_demos(path, ds)

    return record


def test_demos_seed_the_buffer_with_executed_actions(tmp_path, demos_file):
    path = demos_file(PRESET, tmp_path / "d.npz")
    buf = load_demo_buffer(path, DogfightConfig(), [f.name for f in get_preset(PRESET)])
    assert len(buf) == 40 and buf.obs_dim == len(get_preset(PRESET))


def test_demos_of_another_preset_are_refused(tmp_path, demos_file):
    other = next(p for p in ("paper", "egocentric") if p != PRESET)
    path = demos_file(other, tmp_path / "d.npz")
    with pytest.raises(DatasetError, match=f"observation preset '{other}'"):
        load_demo_buffer(path, DogfightConfig(), [f.name for f in get_preset(PRESET)])


def test_demos_with_another_reward_are_refused(tmp_path, demos_file):
    path = demos_file(PRESET, tmp_path / "d.npz")
    env_cfg = DogfightConfig.from_dict({"reward": {"events": {"kill": 50.0}}})
    with pytest.raises(DatasetError, match="reward"):
        load_demo_buffer(path, env_cfg, [f.name for f in get_preset(PRESET)])


def test_train_command_runs_the_f16_trainer(tmp_path, push, capsys):
    from flightcombat.cli import main

    config = tmp_path / "f16.toml"
    config.write_text(textwrap.dedent(f"""
        trainer = "f16_td3"
        [env]
        max_duration_s = 20.0
        [curriculum]
        stages = ["policy:{push}", "straight"]
        [td3]
        hidden_sizes = [16, 16]
        batch_size = 32
        buffer_size = 5000
        warmup = 0
        [train]
        total_steps = 40
        validation_every_episodes = 1
        validation_episodes = 1
        torch_threads = 1
    """))
    argv = ["train", "--config", str(config), "--no-progress", "--run-dir"]
    assert main([*argv, str(tmp_path / "run")]) == 0
    out = capsys.readouterr()
    assert "curriculum: won 100% of validation" in out.err
    assert "f16_td3: 40 steps" in out.out
    # --resume RUN_DIR continues it (a longer budget is the one change a resume may make).
    config.write_text(config.read_text().replace("total_steps = 40", "total_steps = 60"))
    assert main(["train", "--resume", str(tmp_path / "run"), "--config", str(config),
                 "--no-progress"]) == 0
    out = capsys.readouterr()
    assert "resuming f16_td3" in out.err and "f16_td3: 60 steps" in out.out
    assert read_checkpoint(tmp_path / "run" / "checkpoint.pt")["hook"]["stage"] == 1
    config.write_text(config.read_text().replace('"straight"]', '"straigth"]'))
    assert main([*argv, str(tmp_path / "run2")]) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert "unknown opponent 'straigth'" in err[-1]


def test_the_learner_flies_behind_the_protection_table_and_its_policy_carries_it(tmp_path, push):
    from flightcombat.autopilot.envelope import METADATA_KEY, EnvelopeProtectionConfig

    # Full forward stick over-g's (negative g) within seconds bare; behind the protection the
    # same actions fly the whole 20 s and the step info names the limiter.
    config = DogfightConfig(max_duration_s=20.0)
    push_action = np.array([1.0, -1.0, 1.0, 0.0, 0.0], dtype=np.float32)
    reasons = {}
    for protection in (None, EnvelopeProtectionConfig()):
        env = make_env_factory(config, "straight", protection)()
        env.reset(seed=0, options={"start": "neutral"})
        engaged = set()
        for _ in range(200):
            _, _, terminated, truncated, info = env.step(push_action)
            engaged.add(info.get("protection"))
            if terminated or truncated:
                break
        reasons[protection is None] = (info["reason"], engaged)
    assert reasons[True][0] == "over_g"
    assert reasons[False][0] == "time_limit" and "g_limit" in reasons[False][1]

    setup = _setup(push, protection={})
    assert setup.protection == EnvelopeProtectionConfig()
    result = train_f16(setup, tmp_path / "run")
    from flightcombat.td3 import load_policy

    assert load_policy(result.policy_path).metadata[METADATA_KEY] == setup.protection.to_dict()
    assert PolicyOpponent(result.policy_path).envelope is not None
    assert read_checkpoint(tmp_path / "run" / "checkpoint.pt")["config"]["extra"]["protection"]
