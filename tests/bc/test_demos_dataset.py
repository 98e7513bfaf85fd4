"""The .npz dataset: round trip, atomic writes, and clear errors on bad files."""

import json
import os
import zipfile

import numpy as np
import pytest

from flightcombat.bc import dataset as ds_mod
from flightcombat.bc.dataset import DatasetError, load_demos, save_demos
from flightcombat.bc.demos import collect_demos
from flightcombat.jsbsim_env.engagement import DogfightConfig
from flightcombat.jsbsim_env.opponents import StraightOpponent


@pytest.fixture(scope="module")
def dataset():
    return collect_demos(StraightOpponent(), {"straight": StraightOpponent()}, 2,
                         config=DogfightConfig(max_duration_s=6.0), seed=1, noise_sigma=0.05)


@pytest.fixture
def saved(dataset, tmp_path):
    return save_demos(tmp_path / "demos.npz", dataset)


def one_line_naming(exc_info, path):
    msg = str(exc_info.value)
    assert "\n" not in msg and str(path) in msg, msg
    return msg


def test_round_trip(dataset, saved):
    back = load_demos(saved)
    for name, arr in dataset.arrays().items():
        np.testing.assert_array_equal(arr, back.arrays()[name], err_msg=name)
        assert arr.dtype == back.arrays()[name].dtype
    meta = {k: v for k, v in back.metadata.items() if k != "source"}
    assert meta == json.loads(json.dumps(dataset.metadata))
    assert back.metadata["source"] == str(saved)
    assert back.n_episodes == 2 and back.observation_preset == "egocentric"


def test_writes_are_atomic_and_leave_no_temporary_file(dataset, saved, monkeypatch):
    before = saved.read_bytes()

    def explode(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(ds_mod.np, "savez_compressed", explode)
    with pytest.raises(OSError, match="disk full"):
        save_demos(saved, dataset)
    assert saved.read_bytes() == before  # the old file is intact
    assert os.listdir(saved.parent) == [saved.name]  # no temporary left behind


def test_the_file_name_must_end_in_npz(dataset, tmp_path):
    with pytest.raises(DatasetError, match=r"\.npz"):
        save_demos(tmp_path / "demos.h5", dataset)


def test_missing_file(tmp_path):
    with pytest.raises(DatasetError, match="no such demonstration file"):
        load_demos(tmp_path / "nope.npz")


def test_garbage_bytes(tmp_path):
    bad = tmp_path / "garbage.npz"
    bad.write_bytes(os.urandom(4096))
    with pytest.raises(DatasetError) as e:
        load_demos(bad)
    assert "corrupt or truncated" in one_line_naming(e, bad)


def test_truncated_file(saved):
    data = saved.read_bytes()
    saved.write_bytes(data[: len(data) // 2])
    with pytest.raises(DatasetError) as e:
        load_demos(saved)
    assert "corrupt or truncated" in one_line_naming(e, saved)


def test_flipped_bytes_inside_an_array(saved):
    data = bytearray(saved.read_bytes())
    with zipfile.ZipFile(saved) as z:
        info = z.getinfo("observations.npy")
    middle = info.header_offset + 100 + info.compress_size // 2
    for i in range(middle, middle + 64):
        data[i] ^= 0xFF
    saved.write_bytes(bytes(data))
    with pytest.raises(DatasetError) as e:
        load_demos(saved)
    one_line_naming(e, saved)


def rewrite(path, dataset, **changes):
    """Write the dataset's arrays with some replaced (bypassing the writer's checks)."""
    payload = dict(dataset.arrays())
    meta = {k: v for k, v in dataset.metadata.items() if k != "source"}
    meta.update(changes.pop("metadata", {}))
    payload.update(changes)
    payload["metadata"] = np.array(json.dumps(meta))
    np.savez(path, **{k: v for k, v in payload.items() if v is not None})
    return path


@pytest.mark.parametrize("changes, match", [
    ({"actions": None}, "missing array"),
    ({"metadata": {"format_version": 99}}, "format version 99"),
    ({"metadata": {"format": "something-else"}}, "format"),
    ({"rewards": np.zeros(3, np.float32)}, "rows"),
    ({"episode_lengths": np.array([5, 5], np.int32)}, "episode_lengths sum"),
    ({"terminated": None}, "missing array"),
])
def test_mismatched_files_name_the_problem(dataset, tmp_path, changes, match):
    path = rewrite(tmp_path / "bad.npz", dataset, **changes)
    with pytest.raises(DatasetError, match=match) as e:
        load_demos(path)
    one_line_naming(e, path)


def test_broken_episode_ends_are_caught(dataset, tmp_path):
    truncated = dataset.truncated.copy()
    truncated[3] = True
    path = rewrite(tmp_path / "ends.npz", dataset, truncated=truncated)
    with pytest.raises(DatasetError, match="last step of each episode"):
        load_demos(path)


def test_observation_columns_must_match_the_field_list(dataset, tmp_path):
    path = rewrite(tmp_path / "cols.npz", dataset,
                   observations=dataset.observations[:, :10])
    with pytest.raises(DatasetError, match="columns"):
        load_demos(path)


def test_actions_out_of_range_or_nan(dataset, tmp_path):
    acts = dataset.actions.copy()
    acts[0, 0] = np.nan
    path = rewrite(tmp_path / "nan.npz", dataset, actions=acts)
    with pytest.raises(DatasetError, match="finite"):
        load_demos(path)


def test_pickled_arrays_are_refused(dataset, tmp_path):
    path = rewrite(tmp_path / "pickle.npz", dataset,
                   episode_opponents=np.array([{"a": 1}, {"b": 2}], dtype=object))
    with pytest.raises(DatasetError) as e:
        load_demos(path)
    one_line_naming(e, path)


def test_expected_preset_and_fields(saved, dataset):
    load_demos(saved, observation_preset="egocentric",
               observation_fields=dataset.observation_fields)
    with pytest.raises(DatasetError, match="preset 'egocentric'.*'paper'"):
        load_demos(saved, observation_preset="paper")
    with pytest.raises(DatasetError, match="observation fields differ"):
        load_demos(saved, observation_fields=dataset.observation_fields[:-1])
