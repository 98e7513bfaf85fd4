"""Population: members trained, evaluated on the same held-out episodes, ranked."""

import json

import numpy as np
import pytest

from flightcombat.cli import main
from flightcombat.population import (
    PopulationConfig,
    elo_ratings,
    member_doc,
    spearman,
)
from flightcombat.td3.networks import load_policy

POINT_MASS = "flightcombat.td3.testing_envs:flightcombat/PointMassGoal-v0"


def test_member_docs_differ_by_seed_and_overrides():
    base = {
        "env_id": "X",
        "td3": {"actor_lr": 1e-3},
        "train": {"total_steps": 10},
        "population": {},
    }
    cfg = PopulationConfig(
        members=3, base_seed=5, seed_stride=10, variations=({}, {"td3": {"actor_lr": 3e-4}})
    )
    docs = [member_doc(base, cfg, k) for k in range(3)]
    assert [seed for _, _, seed in docs] == [5, 15, 25]
    assert docs[1][0]["td3"]["actor_lr"] == 3e-4 and docs[2][0]["td3"]["actor_lr"] == 1e-3
    assert "population" not in docs[0][0] and base["td3"]["actor_lr"] == 1e-3


def test_bad_population_config():
    with pytest.raises(ValueError, match="population.members"):
        PopulationConfig(members=1)
    with pytest.raises(ValueError, match="unknown key 'population.size'"):
        PopulationConfig.from_dict({"size": 3})
    with pytest.raises(ValueError, match="unknown table 'net'"):
        PopulationConfig(variations=({"net": {}},))


def test_elo_orders_players_by_results():
    # 0 beats 1 beats 2; everyone beats the fixed pool half the time.
    games = (
        [(0, 1, 1.0)] * 5 + [(1, 2, 1.0)] * 5 + [(0, 2, 1.0)] * 5 + [(k, -1, 0.5) for k in range(3)]
    )
    r = elo_ratings(3, games)
    assert r[0] > r[1] > r[2]
    assert elo_ratings(2, [(0, 1, 0.5)] * 4) == pytest.approx([1500.0, 1500.0], abs=1e-9)


def test_spearman():
    assert spearman([1, 2, 3, 4], [10, 20, 30, 40]) == pytest.approx(1.0)
    assert spearman([1, 2, 3, 4], [4, 3, 2, 1]) == pytest.approx(-1.0)


def test_a_small_population_on_a_goal_task_is_ranked_by_held_out_success(tmp_path):
    """Members differ in budget (one barely trains), so the ranking has something to find."""
    cfg = tmp_path / "pop.toml"
    cfg.write_text(f'''
env_id = "{POINT_MASS}"
[td3]
hidden_sizes = [32, 32]
her = true
warmup = 200
warmup_unit = "steps"
batch_size = 64
[train]
total_steps = 1500
validation_every_episodes = 20
validation_episodes = 10
log_every_steps = 500
checkpoint_every_steps = 5000
torch_threads = 1
[population]
eval_episodes = 30
variations = [{{}}, {{train = {{total_steps = 250}}}}, {{}}]
''')
    out = tmp_path / "pop"
    assert (
        main(
            [
                "population",
                "--config",
                str(cfg),
                "--members",
                "3",
                "--out",
                str(out),
                "--no-progress",
            ]
        )
        == 0
    )
    report = json.loads((out / "population.json").read_text())
    members = report["members"]
    assert len(members) == 3 and sorted(report["ranking"]) == [0, 1, 2]
    rates = [m["success_rate"] for m in members]
    # The ranking is sorted by the held-out success rate.
    assert [rates[k] for k in report["ranking"]] == sorted(rates, reverse=True)
    assert (out / "population.png").stat().st_size > 0
    best = load_policy(out / "best_policy.pt")
    assert best.obs_dim == 4
    # Each member is judged by the policy `flightcombat eval RUN_DIR` would evaluate: the
    # one its validation picked where it wrote one.
    for k, m in enumerate(members):
        run = out / f"member_{k}"
        best_file = run / "policy_best.pt"
        expected = best_file if best_file.is_file() else run / "policy.pt"
        assert m["policy"] == str(expected)
    assert any(m["policy"].endswith("policy_best.pt") for m in members)
    assert np.isfinite(rates).all()
