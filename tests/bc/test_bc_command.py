"""``flightcombat bc`` end to end: demos in, a model and its card out, the model flies."""

import json

import gymnasium as gym
import numpy as np
import pytest

import flightcombat  # noqa: F401
from flightcombat.bc.policy_opponent import PolicyOpponent
from flightcombat.cli import main


@pytest.fixture(scope="module")
def demos_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("demos") / "demos.npz"
    assert (
        main(
            [
                "demos",
                "--episodes",
                "4",
                "--duration",
                "10",
                "--out",
                str(path),
                "--noise",
                "0.1",
                "--no-progress",
            ]
        )
        == 0
    )
    return path


@pytest.mark.parametrize("dagger_rounds", [0, 1])
def test_bc_writes_a_model_and_card_that_fly(demos_file, tmp_path, dagger_rounds):
    out = tmp_path / "clone.pt"
    argv = [
        "bc",
        "--demos",
        str(demos_file),
        "--out",
        str(out),
        "--epochs",
        "5",
        "--hidden",
        "32,32",
        "--eval-episodes",
        "1",
        "--dagger-rounds",
        str(dagger_rounds),
        "--dagger-episodes",
        "1",
    ] + (["--no-expert-eval"] if dagger_rounds else [])
    assert main(argv) == 0
    card = json.loads((tmp_path / "clone.pt.card.json").read_text())
    assert card["kind"] == ("dagger" if dagger_rounds else "bc")
    assert len(card["dataset"]["sha256"]) == 64
    assert card["split"]["val_episodes"] and card["split"]["train_episodes"]
    assert not set(card["split"]["val_episodes"]) & set(card["split"]["train_episodes"])
    assert set(card["closed_loop"]) == ({"clone"} if dagger_rounds else {"clone", "expert"})
    assert card["epochs"] >= 1 and np.isfinite(card["val_loss"])
    # The straight target never fires: the clone's health and the target's rounds never
    # move in these demonstrations, and the card names them.
    assert {"own_health", "target_rounds"} <= set(card["constant_features"])
    assert "range" not in card["constant_features"]
    if dagger_rounds:
        assert card["labels"] > card["dataset"]["transitions"]
    env = gym.make("flightcombat/F16Dogfight-v0", opponent=f"policy:{out}", max_duration_s=3.0)
    assert isinstance(env.unwrapped.opponent, PolicyOpponent)
    env.reset(seed=0)
    for _ in range(5):
        env.step(np.zeros(5, dtype=np.float32))


def test_a_corrupt_demo_file_is_a_one_line_error(tmp_path, capsys):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"PK\x03\x04 truncated")
    assert main(["bc", "--demos", str(bad), "--out", str(tmp_path / "m.pt")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bad.npz" in err[0]


def test_gun_zone_weight_needs_the_extended_preset(demos_file, tmp_path, capsys):
    argv = ["bc", "--demos", str(demos_file), "--out", str(tmp_path / "m.pt"),
            "--gun-zone-weight", "10"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "gun_angle" in err[0] and "extended" in err[0]


def test_gun_zone_weighted_dagger_with_expert_sync_on_extended_demos(tmp_path):
    """... and DAgger labels with the expert the demos are of (here the ace)."""
    demos = tmp_path / "ext.npz"
    assert main(["demos", "--episodes", "2", "--duration", "6", "--out", str(demos),
                 "--observation", "extended", "--noise", "0.2", "--no-progress",
                 "--expert", "ace"]) == 0
    out = tmp_path / "clone.pt"
    argv = ["bc", "--demos", str(demos), "--out", str(out), "--epochs", "3", "--hidden", "16",
            "--gun-zone-weight", "10", "--gun-zone-angle-deg", "20", "--dagger-rounds", "1",
            "--dagger-episodes", "1", "--dagger-beta0", "0.8", "--dagger-warm-start",
            "--eval-episodes", "0"]
    assert main(argv) == 0
    card = json.loads((tmp_path / "clone.pt.card.json").read_text())
    assert card["bc_config"]["gun_zone_weight"] == 10.0
    assert card["bc_config"]["gun_zone_angle_deg"] == 20.0
    assert card["dagger_rounds"][1]["beta"] == 0.8 and card["dagger_expert_sync"] is True
    assert card["labels"] > card["dataset"]["transitions"]
    assert card["expert"] == "ace"
