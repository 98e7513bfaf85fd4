"""The shipped F-16 TD3 policies and their model cards agree (the file, its preset, its wrappers).

Re-measuring a card's table takes 400 engagements (minutes); `flightcombat eval` with the
card's ``eval_command`` does that. These checks catch a policy swapped without its card.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest

from flightcombat.bc.policy_opponent import PolicyOpponent

MODELS = Path(__file__).resolve().parents[2] / "models"
CARDS = ["td3_f16.json", "td3_f16_gunnery.json", "td3_f16_residual.json", "td3_f16_tactics.json",
         "td3_f16_tactics_unprotected.json", "td3_f16_tactics_extend.json",
         "td3_f16_tactics_downhill.json", "td3_f16_tactics_adaptive.json",
         "td3_f16_tactics_split_s.json", "td3_f16_tactics_drag.json",
         "td3_f16_tactics_low.json", "td3_f16_tactics_deep.json",
         "td3_f16_tactics_close.json", "td3_f16_tactics_early.json",
         "td3_f16_tactics_pull.json"]


@pytest.mark.parametrize("card_name", CARDS)
def test_a_shipped_policy_is_the_one_its_card_describes(card_name):
    card = json.loads((MODELS / card_name).read_text())
    path = MODELS.parent / card["policy"]
    assert hashlib.sha256(path.read_bytes()).hexdigest() == card["sha256"], (
        f"{path} is not the policy {card_name} was measured on")
    pilot = PolicyOpponent(path)
    ev = card["eval"]
    assert pilot.observation_preset == ev["env_kwargs"]["observation"]
    assert (pilot.envelope is None) == (ev["protection"] is None)
    if pilot.envelope is not None:
        assert pilot.envelope.protection.to_dict() == ev["protection"]
    assert (pilot.residual.settings.to_dict() if pilot.residual else None) == ev.get("residual")
    rows = {r["opponent"]: r for r in ev["rows"]}
    blocks = ev.get("blocks") or [{"rows": ev["rows"]}]  # one block, or --seed 0,1,2 pooled
    assert all(r["episodes"] == 100 for b in blocks for r in b["rows"]) and "autopilot" in rows
    for name, row in rows.items():  # the pooled table is the sum of its blocks'
        assert row["wins"] == sum(r["wins"] for b in blocks for r in b["rows"]
                                  if r["opponent"] == name)
