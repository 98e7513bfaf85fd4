"""DAgger: the mixture policy, expert labels on every visited state, aggregation."""

import numpy as np
import pytest

from flightcombat.bc.dagger import DaggerConfig, clone_policy, collect_round, dagger
from flightcombat.bc.trainer import BCConfig, train_bc
from flightcombat.jsbsim_env.engagement import DogfightConfig
from flightcombat.jsbsim_env.opponents import LevelTurnOpponent, StraightOpponent

ENV = DogfightConfig(max_duration_s=8.0)
BC = BCConfig(hidden_sizes=(32, 32), max_epochs=20, patience=3)


@pytest.fixture(scope="module")
def small_demos(make_demos):
    return make_demos(episodes=4, seconds=8.0)


@pytest.fixture(scope="module")
def clone(small_demos):
    return clone_policy(train_bc(*small_demos, BC))


@pytest.mark.parametrize("beta, share", [(1.0, 0.0), (0.0, 1.0)])
def test_beta_decides_who_flies_and_the_expert_labels_everything(clone, beta, share):
    expert = StraightOpponent()
    obs, labels, ids, stats = collect_round(
        clone, expert, {"straight": StraightOpponent()}, 2, beta, ENV, seed=1, first_episode_id=50
    )
    assert stats["clone_step_share"] == share
    assert len(obs) == len(labels) == len(ids) == stats["labels"] == 160  # 2 x 8 s at 10 Hz
    assert set(ids) == {50, 51}
    assert np.all(np.abs(labels) <= 1.0)


def test_dagger_aggregates_rounds(small_demos):
    obs, act, ep = small_demos
    result = dagger(
        obs,
        act,
        ep,
        StraightOpponent(),
        {"straight": StraightOpponent(), "turn": LevelTurnOpponent()},
        env_config=ENV,
        bc_config=BC,
        config=DaggerConfig(rounds=2, episodes_per_round=2),
    )
    assert [r["round"] for r in result.rounds] == [0, 1, 2]
    assert result.rounds[1]["beta"] == 0.5 and result.rounds[2]["beta"] == 0.25
    assert result.labels == len(act) + result.rounds[1]["labels"] + result.rounds[2]["labels"]
    assert len(np.unique(result.episode_ids)) == len(np.unique(ep)) + 4
    assert np.isfinite(result.clone.best_val_loss)


def test_bad_config():
    with pytest.raises(ValueError, match="beta0"):
        DaggerConfig(beta0=2.0)
    with pytest.raises(ValueError, match="rounds"):
        DaggerConfig(episodes_per_round=0)


class _CountingExpert(StraightOpponent):
    """A straight-and-level expert that counts the re-syncs DAgger asks of it."""

    def __init__(self):
        super().__init__()
        self.tracked = 0

    def track(self, view):
        self.tracked += 1


@pytest.mark.parametrize("beta, sync, calls", [(0.0, True, 79), (1.0, True, 0), (0.0, False, 0)])
def test_expert_is_resynced_after_each_step_the_clone_flew(clone, beta, sync, calls):
    expert = _CountingExpert()
    collect_round(clone, expert, {"straight": StraightOpponent()}, 1, beta, ENV, seed=1,
                  first_episode_id=0, sync_expert=sync)
    # 80 steps (8 s at 10 Hz): after every clone step but the last, one re-sync.
    assert expert.tracked == calls
