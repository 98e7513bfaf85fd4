"""Evaluation over fixed seeded starts, the ``flightcombat eval`` command, and episode pictures."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from flightcombat.cli import main
from flightcombat.dubins.dogfight import DogfightTask
from flightcombat.dubins.envs import DubinsReachEnv
from flightcombat.dubins.evaluation import (
    eval_seeds,
    evaluate_dogfight,
    evaluate_reach,
    fly_reach_episode,
    seed_ranges,
)
from flightcombat.dubins.opponents import PurePursuit
from flightcombat.dubins.render import save_reach_pictures


def homing(obs):
    """A scripted reach pilot: full throttle, steer at the target (no obstacle avoidance)."""
    o, ag, dg = obs["observation"], obs["achieved_goal"], obs["desired_goal"]
    o, ag, dg = np.atleast_2d(o), np.atleast_2d(ag), np.atleast_2d(dg)
    heading = o[:, 13] * math.pi
    bearing = np.arctan2(dg[:, 1] - ag[:, 1], dg[:, 0] - ag[:, 0])
    err = (bearing - heading + math.pi) % (2 * math.pi) - math.pi
    return np.stack([np.ones(len(o)), np.clip(2 * err, -1, 1)], axis=1)


def parked(obs):
    return np.zeros((len(np.atleast_2d(obs["observation"])), 2))


def test_eval_seeds_are_fixed_and_distinct_blocks():
    assert eval_seeds(3) == [10_000, 10_001, 10_002]
    assert eval_seeds(2, seed=1) == [11_000, 11_001]
    with pytest.raises(ValueError):
        eval_seeds(0)


def test_seed_ranges_name_runs_of_consecutive_seeds():
    assert seed_ranges([10_000, 10_001, 10_002]) == "10000..10002"
    assert (seed_ranges([10_000, 10_001, 11_000, 11_001, 13_000])
            == "10000..10001, 11000..11001, 13000")


def test_batched_evaluation_equals_single_env_episodes():
    seeds = eval_seeds(6)
    report = evaluate_reach(homing, "reach", {}, seeds)
    succ, steps, hits = [], [], 0
    for s in seeds:
        env = DubinsReachEnv()
        obs, _ = env.reset(seed=s)
        while True:
            obs, _, term, trunc, info = env.step(
                homing({k: v[None] for k, v in obs.items()})[0].astype(np.float32))
            hits += info["wall_hit"]
            if term or trunc:
                break
        succ.append(term)
        if term:
            steps.append(info["steps"])
    assert report.success_rate == pytest.approx(np.mean(succ))
    assert report.mean_steps_to_target == pytest.approx(np.mean(steps))
    assert report.total_wall_hits == hits


def test_success_rate_separates_good_and_bad_pilots():
    good = evaluate_reach(homing, "reach", {}, eval_seeds(30))
    bad = evaluate_reach(parked, "reach", {}, eval_seeds(30))
    assert good.success_rate >= 0.9 and good.mean_time_to_target_s < 30.0
    assert bad.success_rate == 0.0 and bad.mean_time_to_target_s is None
    # The homing pilot ignores obstacles: the obstacle world defeats it often.
    blocked = evaluate_reach(homing, "obstacles", {}, eval_seeds(30))
    assert blocked.success_rate < good.success_rate
    assert blocked.total_wall_hits > 0


def test_dogfight_evaluation():
    task = DogfightTask()
    r = evaluate_dogfight(PurePursuit(task).act, "pure_pursuit", {}, eval_seeds(20))
    assert r.draw_rate == 1.0 and r.engagements == 20  # mirror match
    r = evaluate_dogfight(lambda o: np.tile([1.0, 0.0], (len(o), 1)), "pure_pursuit", {},
                          eval_seeds(20))
    assert r.loss_rate >= 0.8


def _tiny_policy(path, obs_dim, env_id, env_kwargs=None):
    import torch

    from flightcombat.td3 import Actor, save_policy

    torch.manual_seed(0)
    actor = Actor(obs_dim, 2, (8,), -1.0, 1.0)
    meta = {"env": env_id}
    if env_kwargs is not None:
        meta["env_kwargs"] = env_kwargs
    if obs_dim == 18:
        meta["obs_keys"] = ["observation", "desired_goal"]
    return save_policy(path, actor, None, meta)


def test_eval_command_on_a_run_dir(tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    _tiny_policy(run / "policy_best.pt", 18, "flightcombat/DubinsObstacles-v0")
    (run / "config.toml").write_text(
        'trainer = "td3"\nenv_id = "flightcombat/DubinsObstacles-v0"\n'
        "[env_kwargs]\nreward_scale = 0.001\nmax_episode_steps = 50\n")
    out = tmp_path / "eval.json"
    assert main(["eval", str(run), "--episodes", "4", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "success rate" in text and "DubinsObstacles-v0" in text
    data = json.loads(out.read_text())
    assert data["episodes"] == 4 and 0.0 <= data["success_rate"] <= 1.0
    assert data["env_kwargs"] == {"reward_scale": 0.001, "max_episode_steps": 50}
    # Training's shorter episodes are not used: a failed episode runs the study's 1000 steps.
    assert main(["eval", str(run), "--episodes", "4", "--json", str(out)]) == 0
    again = json.loads(out.read_text())
    assert again == data  # same starts, same policy: same figures


def test_eval_command_dogfight_policy_file(tmp_path, capsys):
    p = _tiny_policy(tmp_path / "p.pt", 9, "flightcombat/DubinsDogfight-v0", {})
    assert main(["eval", str(p), "--episodes", "3", "--opponent", "straight"]) == 0
    text = capsys.readouterr().out
    assert "against straight" in text and "won" in text


def test_eval_command_pools_blocks_of_starts(tmp_path, capsys):
    p = _tiny_policy(tmp_path / "p.pt", 9, "flightcombat/DubinsDogfight-v0", {})
    outs = {}
    for seed in ("0", "1", "0,1"):
        outs[seed] = tmp_path / f"{seed}.json"
        assert main(["eval", str(p), "--episodes", "3", "--opponent", "straight", "--seed", seed,
                     "--json", str(outs[seed])]) == 0
    assert "seeds 10000..10002, 11000..11002" in capsys.readouterr().out
    a, b, both = (json.loads(outs[s].read_text()) for s in ("0", "1", "0,1"))
    assert both["engagements"] == 6
    assert both["win_rate"] == pytest.approx((a["win_rate"] + b["win_rate"]) / 2)


def test_eval_command_errors(tmp_path, capsys):
    assert main(["eval", str(tmp_path / "missing")]) == 2
    assert "no such run dir or policy file" in capsys.readouterr().err
    p = _tiny_policy(tmp_path / "p.pt", 4, "Pendulum-v1")
    assert main(["eval", str(p)]) == 2
    assert "no evaluation for env 'Pendulum-v1'" in capsys.readouterr().err
    p = _tiny_policy(tmp_path / "q.pt", 18, "flightcombat/DubinsReach-v0")
    assert main(["eval", str(p), "--env-kwargs", "[1]"]) == 2
    assert "JSON object" in capsys.readouterr().err


def test_episode_picture(tmp_path):
    ep = fly_reach_episode(homing, "obstacles", {"max_episode_steps": 200}, seed=10_003,
                           lidar_every_steps=100)
    assert ep["path_m"].shape[1] == 2 and len(ep["lidar"]) >= 2
    png = save_reach_pictures([ep, fly_reach_episode(homing, "reach", seed=10_004)],
                              tmp_path / "ep.png", "test")
    assert png.stat().st_size > 10_000


def test_eval_command_pictures(tmp_path, capsys):
    reach = _tiny_policy(tmp_path / "r.pt", 18, "flightcombat/DubinsObstacles-v0")
    png = tmp_path / "reach.png"
    assert main(["eval", str(reach), "--episodes", "2", "--env-kwargs",
                 '{"max_episode_steps": 60}', "--picture", str(png)]) == 0
    assert png.stat().st_size > 10_000
    fight = _tiny_policy(tmp_path / "d.pt", 9, "flightcombat/DubinsDogfight-v0", {})
    png = tmp_path / "fight.png"
    assert main(["eval", str(fight), "--episodes", "2", "--env-kwargs",
                 '{"max_episode_steps": 60}', "--picture", str(png)]) == 0
    assert png.stat().st_size > 10_000
