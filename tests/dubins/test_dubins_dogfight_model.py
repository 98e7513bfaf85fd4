"""The shipped 2D-dogfight policy (models/dubins_dogfight.pt) and its model card.

The default test re-measures the card's figures (100 held-out starts against pure pursuit,
deterministic, a few seconds); the slow one reruns the learning that made the skill (the
behavioural clone of the standoff pilot with its DAgger rounds) and checks the bar.
"""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
MODEL = ROOT / "models" / "dubins_dogfight.pt"
CARD = ROOT / "models" / "dubins_dogfight.json"
CONFIG = ROOT / "configs" / "dubins_dogfight.toml"
#: The issue's bar: at least 70 of 100 engagements against pure pursuit won.
BAR = 0.7


def test_shipped_policy_meets_the_bar_and_its_card():
    import torch

    from flightcombat.dubins.evaluation import eval_seeds, evaluate_dogfight
    from flightcombat.td3 import load_policy

    torch.set_num_threads(1)
    card = json.loads(CARD.read_text())
    policy = load_policy(MODEL)
    kwargs = dict(policy.metadata["env_kwargs"])
    report = evaluate_dogfight(policy, "pure_pursuit", kwargs, eval_seeds(100))
    assert report.win_rate >= BAR, f"{MODEL.name} won {report.win_rate:.0%} of 100"
    ev = card["eval"]
    assert ev["engagements"] == 100 and ev["seeds"] == report.seeds
    assert (ev["win_rate"], ev["loss_rate"], ev["draw_rate"]) == pytest.approx(
        (report.win_rate, report.loss_rate, report.draw_rate)), "the card's figures are stale"
    assert card["config_toml"] == CONFIG.read_text(), "the card's config is not the shipped one"


@pytest.mark.slow
def test_the_behavioural_clone_of_the_config_meets_the_bar(tmp_path):
    """BC + DAgger of the config's demo pilot alone (no self-play steps), ~3-5 min."""
    import torch

    from flightcombat.dubins.dogfight import _make_task
    from flightcombat.dubins.evaluation import eval_seeds, evaluate_dogfight
    from flightcombat.dubins.selfplay import SelfPlayConfig, SelfPlayTrainer
    from flightcombat.td3 import TD3Config

    doc = tomllib.loads(CONFIG.read_text())
    sp = dict(doc["selfplay"], progress=False, total_steps=1, save_buffer=False)
    t = SelfPlayTrainer(_make_task(**doc["env_kwargs"]), TD3Config.from_dict(doc["td3"]),
                        SelfPlayConfig.from_dict(sp), tmp_path / "run",
                        env_kwargs=doc["env_kwargs"])
    agent = t.agents[0]
    with torch.no_grad():
        report = evaluate_dogfight(lambda o: agent.act(o, 0.0), "pure_pursuit",
                                   doc["env_kwargs"], eval_seeds(100))
    assert report.win_rate >= BAR, (report.win_rate, t.pretrain["rounds"])
