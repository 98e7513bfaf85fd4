"""``flightcombat eval`` for the F-16 dogfight: the per-opponent table, JSON, replays, and the
positional TARGET (run dir) path; short engagements through ``--env-kwargs``."""

import json
import textwrap
from pathlib import Path

import pytest
import torch

from flightcombat.cli import main
from flightcombat.jsbsim_env.engagement import DogfightConfig
from flightcombat.jsbsim_env.observations import get_preset, observation_metadata
from flightcombat.td3 import Actor, save_policy

REPO = Path(__file__).resolve().parents[2]
CLONE = REPO / "models" / "bc_opponent.pt"
PRESET = DogfightConfig().observation
SHORT = '{"max_duration_s": 8.0}'


@pytest.fixture(scope="module")
def push(tmp_path_factory):
    """Full forward stick: over-g's (negative g) within seconds, so the pilot wins."""
    actor = Actor(len(get_preset(PRESET)), 5, (4,))
    with torch.no_grad():
        for p in actor.parameters():
            p.zero_()
        actor.net[-2].bias[:] = torch.tensor([10.0, -10.0, 10.0, 0.0, 0.0])
    return save_policy(tmp_path_factory.mktemp("p") / "push.pt", actor, None,
                       observation_metadata(PRESET))


def _eval(*argv):
    return main(["eval", *argv, "--env-kwargs", SHORT])


def test_table_json_and_replays_per_opponent(tmp_path, push, capsys):
    out_json, rec = tmp_path / "e.json", tmp_path / "rec"
    assert _eval("--policy", str(CLONE), "--opponents", f"straight,policy:{push}",
                 "--episodes", "4", "--jobs", "1", "--json", str(out_json),
                 "--record", str(rec)) == 0
    text = capsys.readouterr().out
    assert "| straight | 4 |" in text and f"| policy:{push} | 4 |" in text
    assert "95% CI" in text and "mean time to kill" in text
    data = json.loads(out_json.read_text())
    rows = {r["opponent"]: r for r in data["rows"]}
    pushed = rows[f"policy:{push}"]
    assert pushed["wins"] >= 3 and pushed["losses"] == 0  # it breaks itself, mostly in 8 s
    assert pushed["win_rate_ci95"][0] < pushed["win_rate"] <= pushed["win_rate_ci95"][1]
    assert rows["straight"]["wins"] + rows["straight"]["losses"] + rows["straight"]["draws"] == 4
    eps = [e for e in data["episodes"] if e["opponent"] == "straight"]
    assert [e["start"] for e in eps] == ["offensive", "neutral", "defensive", "head_on"]
    assert [e["seed"] for e in eps] == [10000, 10001, 10002, 10003]
    assert data["wall_s"] > 0
    for name in ("straight", f"policy:{push}"):
        rrd, acmi = map(Path, data["recordings"][name])
        assert rrd.suffix == ".rrd" and rrd.stat().st_size > 0
        assert acmi.read_text().startswith("FileType=text/acmi/tacview")


def test_jobs_do_not_change_the_figures(tmp_path, push):
    files = []
    for jobs in ("1", "2"):
        files.append(tmp_path / f"j{jobs}.json")
        assert _eval("--policy", str(CLONE), "--opponents", f"straight,policy:{push}",
                     "--episodes", "6", "--jobs", jobs, "--json", str(files[-1])) == 0
    a, b = (json.loads(f.read_text()) for f in files)
    assert a["episodes"] == b["episodes"] and a["rows"] == b["rows"]


def test_protection_on_keeps_a_self_destructing_pilot_flying(tmp_path, push, capsys):
    # The push pilot over-g's itself within the 8 s bare; behind envelope protection it
    # survives them all, and the table says that it flew protected.
    outs = {}
    for protection in ("off", "on"):
        out = tmp_path / f"{protection}.json"
        assert _eval("--policy", str(push), "--opponents", "straight", "--episodes", "2",
                     "--jobs", "1", "--protection", protection, "--json", str(out)) == 0
        outs[protection] = json.loads(out.read_text())
    text = capsys.readouterr().out
    assert text.count("behind envelope protection (ground, g_limit, low_speed)") == 1
    assert outs["off"]["rows"][0]["crashes"] == 2 and outs["off"]["protection"] is None
    assert outs["on"]["rows"][0]["crashes"] == 0
    assert outs["on"]["protection"]["g_limit"] is True


def test_the_same_seed_flies_the_same_engagements(tmp_path, push):
    outs = [tmp_path / "a.json", tmp_path / "b.json", tmp_path / "c.json"]
    for out, seed in zip(outs, ("0", "0", "1"), strict=True):
        assert _eval("--policy", str(CLONE), "--opponents", "level_turn", "--episodes", "2",
                     "--jobs", "1", "--seed", seed, "--json", str(out)) == 0
    a, b, c = (json.loads(o.read_text())["episodes"] for o in outs)
    assert a == b
    assert [e["seed"] for e in c] == [11000, 11001] and c != a


def test_several_blocks_pool_the_single_block_evaluations(tmp_path, push, capsys):
    files = {}
    for seed in ("0", "2", "0,2"):
        files[seed] = tmp_path / f"s{seed}.json"
        assert _eval("--policy", str(CLONE), "--opponents", f"level_turn,policy:{push}",
                     "--episodes", "2", "--jobs", "1", "--seed", seed,
                     "--json", str(files[seed])) == 0
    text = capsys.readouterr().out.split("policy ")[-1]  # the pooled run's output
    a, c, pooled = (json.loads(files[s].read_text()) for s in ("0", "2", "0,2"))
    for name in ("level_turn", f"policy:{push}"):
        def eps(d, name=name):
            return [e for e in d["episodes"] if e["opponent"] == name]

        assert eps(pooled) == eps(a) + eps(c)  # the same fights, block by block
    rows = {r["opponent"]: r for r in pooled["rows"]}
    for one in (a, c):
        for r in one["rows"]:
            assert r["episodes"] == 2
    assert rows[f"policy:{push}"]["episodes"] == 4
    assert rows[f"policy:{push}"]["wins"] == sum(
        r["wins"] for d in (a, c) for r in d["rows"] if r["opponent"] == f"policy:{push}")
    assert [b["block"] for b in pooled["blocks"]] == [0, 2]
    assert [b["seed"] for b in pooled["blocks"]] == [10000, 12000]
    assert pooled["blocks"][0]["rows"] == a["rows"] and pooled["blocks"][1]["rows"] == c["rows"]
    assert "--seed 2: level_turn" in text and "seeds 10000..10001, 12000..12001" in text


@pytest.mark.parametrize("seed, match", [("0,0", "names a block twice"), ("one", "block number"),
                                         ("-1", ">= 0")])
def test_bad_blocks_are_refused(seed, match, capsys):
    with pytest.raises(SystemExit):
        _eval("--policy", str(CLONE), "--seed", seed)
    assert match in capsys.readouterr().err


def test_more_starts_than_a_block_holds_are_refused_when_pooling(capsys):
    assert _eval("--policy", str(CLONE), "--seed", "0,1", "--episodes", "1001") == 2
    assert "a block holds 1000 starts" in capsys.readouterr().err


def test_positional_run_dir_of_an_f16_run(tmp_path, push, capsys):
    config = tmp_path / "f16.toml"
    config.write_text(textwrap.dedent(f"""
        trainer = "f16_td3"
        [env]
        max_duration_s = 5.0
        [curriculum]
        stages = ["policy:{push}"]
        [td3]
        hidden_sizes = [16, 16]
        batch_size = 32
        buffer_size = 2000
        warmup = 0
        [train]
        total_steps = 20
        validation_every_episodes = 1
        validation_episodes = 1
        torch_threads = 1
    """))
    run = tmp_path / "run"
    assert main(["train", "--config", str(config), "--run-dir", str(run), "--no-progress"]) == 0
    capsys.readouterr()
    assert _eval(str(run), "--opponents", "straight", "--episodes", "2", "--jobs", "1") == 0
    out = capsys.readouterr().out
    assert f"policy {run / 'policy_best.pt'}" in out and "| straight | 2 |" in out


@pytest.mark.parametrize(
    "argv, match",
    [
        (["--opponents", "straight,nobody"], "unknown opponent 'nobody'"),
        (["--opponents", "straight,straight"], "twice"),
        (["--opponents", "policy:missing.pt"], "no such policy file"),
    ],
)
def test_bad_opponents_are_one_line_errors(argv, match, capsys):
    assert _eval("--policy", str(CLONE), "--episodes", "1", *argv) == 2
    err = capsys.readouterr().err.strip()
    assert match in err and len(err.splitlines()) == 1


def test_target_and_policy_are_alternatives(capsys):
    assert main(["eval", str(CLONE), "--policy", str(CLONE)]) == 2
    assert "one of them" in capsys.readouterr().err
    assert main(["eval"]) == 2
