"""``flightcombat demos``: the autopilot expert recorded end to end, and bad input."""

import time

import pytest

from flightcombat.bc.dataset import load_demos
from flightcombat.cli import main

#: The issue's bar: 20 episodes in under 2 minutes on 2 cores.
TWENTY_EPISODES_WALL_S = 120.0


def test_records_the_autopilot_expert(tmp_path, capsys):
    out = tmp_path / "demos.npz"
    rc = main(["demos", "--episodes", "2", "--duration", "20", "--out", str(out),
               "--opponents", "straight,level_turn", "--noise", "0.05", "--seed", "3",
               "--no-progress"])
    assert rc == 0
    assert "wrote" in capsys.readouterr().out
    ds = load_demos(out)
    assert ds.n_episodes == 2
    assert ds.metadata["expert"] == "autopilot"
    assert ds.metadata["opponents"] == ["straight", "level_turn"]
    assert ds.metadata["noise_sigma"] == 0.05 and ds.metadata["seed"] == 3
    assert list(ds.episode_opponents) == ["straight", "level_turn"]
    # --check validates the file and summarises it.
    assert main(["demos", "--check", str(out)]) == 0
    assert "2 episodes" in capsys.readouterr().out


def test_env_config_records_under_a_training_configs_env(tmp_path, capsys):
    """--env-config takes a training config's [env] table, so TD3 can replay the rewards."""
    from flightcombat.f16_td3 import load_demo_buffer
    from flightcombat.jsbsim_env.engagement import DogfightConfig
    from flightcombat.jsbsim_env.observations import get_preset

    config = tmp_path / "train.toml"
    config.write_text('trainer = "f16_td3"\n[env]\nmax_duration_s = 120.0\n'
                      '[env.reward.events]\ntarget_failure = 100.0\n')
    out = tmp_path / "demos.npz"
    assert main(["demos", "--episodes", "1", "--duration", "5", "--out", str(out),
                 "--env-config", str(config), "--no-progress"]) == 0
    ds = load_demos(out)
    assert ds.metadata["env_config"]["reward"]["events"]["target_failure"] == 100.0
    assert ds.metadata["env_config"]["max_duration_s"] == 5.0  # --duration still overrides
    fields = [f.name for f in get_preset(DogfightConfig().observation)]
    trained = DogfightConfig.from_dict({"reward": {"events": {"target_failure": 100.0}}})
    assert len(load_demo_buffer(out, trained, fields)) > 0  # the run's reward: accepted
    with pytest.raises(ValueError, match="reward"):
        load_demo_buffer(out, DogfightConfig(), fields)  # the default reward: refused
    bad = tmp_path / "bad.toml"
    bad.write_text("[env]\nno_such_key = 1\n")
    assert main(["demos", "--episodes", "1", "--out", str(out), "--env-config", str(bad),
                 "--no-progress"]) == 2
    assert "no_such_key" in capsys.readouterr().err


def test_a_corrupt_file_is_a_one_line_error(tmp_path, capsys):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip at all" * 10)
    assert main(["demos", "--check", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(bad) in err and "corrupt" in err


@pytest.mark.parametrize("argv, match", [
    (["--episodes", "1", "--out", "x.npz", "--opponents", "nobody"], "unknown opponent"),
    (["--episodes", "0", "--out", "x.npz"], "--episodes"),
    (["--episodes", "1", "--out", "x.h5"], ".npz"),
    (["--episodes", "1"], "--out"),
])
def test_bad_arguments(tmp_path, capsys, argv, match, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["demos", *argv, "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert match in err and len(err.strip().splitlines()) == 1


@pytest.mark.slow
def test_twenty_episodes_in_under_two_minutes(tmp_path, capsys):
    out = tmp_path / "demos20.npz"
    t0 = time.perf_counter()
    assert main(["demos", "--episodes", "20", "--out", str(out), "--no-progress"]) == 0
    wall_s = time.perf_counter() - t0
    ds = load_demos(out)
    print(f"\nflightcombat demos --episodes 20: {wall_s:.1f} s, {ds.n_transitions} transitions,"
          f" {out.stat().st_size / 1e6:.1f} MB; {capsys.readouterr().out.strip()}")
    assert ds.n_episodes == 20
    assert wall_s < TWENTY_EPISODES_WALL_S
