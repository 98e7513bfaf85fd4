"""Demonstration collection: what is recorded, from whose seat, with what noise."""

import numpy as np
import pytest

from flightcombat.bc.demos import collect_demos
from flightcombat.jsbsim_env.actions import ACTION_FIELDS
from flightcombat.jsbsim_env.dogfight import F16DogfightEnv
from flightcombat.jsbsim_env.engagement import DogfightConfig
from flightcombat.jsbsim_env.opponents import LevelTurnOpponent, StraightOpponent

CONFIG = DogfightConfig(max_duration_s=12.0)


class Recorder:
    """An expert (the straight pilot) that also keeps what it was shown and did."""

    name = "recorder"
    uses_observation = True

    def __init__(self):
        self.pilot = StraightOpponent()
        self.seen, self.did = [], []

    def reset(self, seed=None):
        self.pilot.reset(seed)

    def act(self, observation, view):
        a = self.pilot.act(None, view)
        self.seen.append(np.array(observation))
        self.did.append(a)
        return a


def opponents():
    return {"straight": StraightOpponent(), "level_turn": LevelTurnOpponent()}


@pytest.fixture(scope="module")
def recorded():
    expert = Recorder()
    ds = collect_demos(expert, opponents(), 3, config=CONFIG, seed=7, noise_sigma=0.1)
    return expert, ds


def test_the_schema_is_filled(recorded):
    _, ds = recorded
    n = ds.n_transitions
    assert ds.n_episodes == 3
    assert ds.observations.shape == (n, 23) and ds.observations.dtype == np.float32
    assert ds.actions.shape == (n, 5) and ds.executed_actions.shape == (n, 5)
    assert ds.episode_lengths.sum() == n and (ds.episode_lengths == 120).all()  # 12 s
    assert ds.truncated[ds.episode_lengths.cumsum() - 1].all()
    assert list(ds.episode_opponents) == ["straight", "level_turn", "straight"]
    assert set(ds.episode_winners) <= {"agent", "opponent", "draw"}


def test_observations_are_the_experts_seat_and_labels_its_clean_action(recorded):
    expert, ds = recorded
    np.testing.assert_array_equal(ds.observations, np.array(expert.seen, dtype=np.float32))
    np.testing.assert_allclose(ds.actions, np.clip(expert.did, -1, 1), atol=1e-7)
    # The next observation of a step is the observation of the next step in the episode.
    first = ds.episode_slice(0)
    np.testing.assert_array_equal(ds.next_observations[first][:-1], ds.observations[first][1:])


def test_noise_goes_into_the_executed_action_only(recorded):
    _, ds = recorded
    diff = ds.executed_actions - ds.actions
    free = np.abs(ds.actions) < 0.6  # clean actions far enough from the clip at +-1
    assert abs(diff[free].std() - 0.1) < 0.01
    assert abs(diff[free].mean()) < 0.01


def test_first_observation_is_the_env_reset_for_the_recorded_seed(recorded):
    _, ds = recorded
    env = F16DogfightEnv(config=CONFIG, opponent=StraightOpponent())
    obs, _ = env.reset(seed=int(ds.episode_seeds[1]))
    np.testing.assert_array_equal(obs, ds.observations[ds.episode_slice(1)][0])


def test_metadata_describes_the_recording(recorded):
    _, ds = recorded
    m = ds.metadata
    env = F16DogfightEnv(config=CONFIG)
    assert m["observation_preset"] == "egocentric"
    assert m["observation_fields"] == list(env.observation_fields)
    assert m["action_fields"] == list(ACTION_FIELDS) and len(m["action_mapping"]) == 5
    assert m["env_id"] == "flightcombat/F16Dogfight-v0"
    assert m["env_config"]["max_duration_s"] == 12.0
    assert m["opponents"] == ["straight", "level_turn"]
    assert m["expert"] == "recorder" and m["seed"] == 7 and m["noise_sigma"] == 0.1
    assert m["package_version"] and m["jsbsim_version"] and m["numpy_version"]
    # The env config round-trips: a trainer rebuilds the exact env from the metadata.
    assert DogfightConfig.from_dict(m["env_config"]) == CONFIG


def test_same_seed_same_dataset_without_noise_clean_equals_executed():
    a = collect_demos(StraightOpponent(), opponents(), 2, config=CONFIG, seed=3)
    b = collect_demos(StraightOpponent(), opponents(), 2, config=CONFIG, seed=3)
    for name, arr in a.arrays().items():
        np.testing.assert_array_equal(arr, b.arrays()[name], err_msg=name)
    np.testing.assert_array_equal(a.actions, a.executed_actions)


def test_starts_are_cycled_when_given():
    ds = collect_demos(StraightOpponent(), opponents(), 2, config=CONFIG, seed=1,
                       starts=["head_on", "defensive"])
    assert list(ds.episode_starts) == ["head_on", "defensive"]


@pytest.mark.parametrize("kwargs, err, match", [
    ({"episodes": 0}, ValueError, "episodes"),
    ({"opponents": {}}, ValueError, "opponents"),
    ({"noise_sigma": -0.1}, ValueError, "noise_sigma"),
    ({"expert": object()}, TypeError, "Opponent protocol"),
    ({"starts": ["sideways"]}, ValueError, "starts"),
])
def test_bad_arguments_are_clear_errors(kwargs, err, match):
    args = {"expert": StraightOpponent(), "opponents": opponents(), "episodes": 1,
            "config": CONFIG, **kwargs}
    with pytest.raises(err, match=match):
        collect_demos(**args)


def test_clean_gun_zone_switches_the_noise_off_near_a_gun_solution():
    """An offensive start puts the target near the nose, inside gun range: there the
    executed action is the clean one; elsewhere the noise stays (same noise stream)."""
    from flightcombat.autopilot.maneuvers import PursuitExpert
    from flightcombat.bc.demos import collect_demos
    from flightcombat.bc.trainer import gun_zone_weights
    from flightcombat.jsbsim_env.opponents import StraightOpponent

    cfg = {"max_duration_s": 30.0, "observation": "extended"}
    kwargs = dict(config=cfg, seed=3, noise_sigma=0.3, starts=["offensive"])
    noisy = collect_demos(PursuitExpert(), {"straight": StraightOpponent()}, 1, **kwargs)
    clean = collect_demos(PursuitExpert(), {"straight": StraightOpponent()}, 1,
                          clean_gun_zone=True, **kwargs)
    assert clean.metadata["clean_gun_zone"] and not noisy.metadata["clean_gun_zone"]
    fields = clean.metadata["observation_fields"]
    zone = gun_zone_weights(clean.observations, fields, 2.0) > 1.0
    assert zone.any() and (~zone).any()
    same = np.all(clean.executed_actions == clean.actions, axis=1)
    np.testing.assert_array_equal(same, zone)
    # Outside the zone both fly with noise until the first zone entry: identical so far.
    first = int(np.argmax(zone))
    np.testing.assert_array_equal(noisy.executed_actions[:first], clean.executed_actions[:first])
