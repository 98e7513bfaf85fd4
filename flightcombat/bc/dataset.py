"""The demonstration dataset on disk: one ``.npz`` file per dataset, validated on load.

Why ``.npz``: numpy reads and writes it with no extra dependency, it holds many named arrays
in one file (a zip archive, compressed here), it loads with ``allow_pickle=False`` (a
dataset can never run code), and strings fit as fixed-width unicode arrays. HDF5 would add
h5py for no feature this needs.

Schema (format ``flightcombat-demos``, version 1). ``N`` transitions, ``E`` episodes, ``D``
observation fields, 5 actions. Transitions are stored episode after episode, in time order.

| array               | dtype   | shape    | meaning                                              |
|---------------------|---------|----------|------------------------------------------------------|
| `observations`      | float32 | (N, D)   | the expert's seat, before it acts (the env's preset) |
| `actions`           | float32 | (N, 5)   | the expert's clean action (the label to clone)       |
| `executed_actions`  | float32 | (N, 5)   | the action the env executed (action + noise, clipped)|
| `rewards`           | float32 | (N,)     | the expert seat's reward for the step                |
| `next_observations` | float32 | (N, D)   | the expert's seat after the step                     |
| `terminated`        | bool    | (N,)     | the step ended the episode (kill, crash, limits)     |
| `truncated`         | bool    | (N,)     | the step hit the time limit                          |
| `episode_ids`       | int32   | (N,)     | 0 .. E-1, non-decreasing, each episode contiguous    |
| `steps`             | int32   | (N,)     | step index within its episode, 0 .. length-1         |
| `episode_lengths`   | int32   | (E,)     | transitions per episode (sums to N)                  |
| `episode_seeds`     | int64   | (E,)     | the env reset seed of each episode                   |
| `episode_opponents` | unicode | (E,)     | opponent name of each episode                        |
| `episode_winners`   | unicode | (E,)     | ``agent`` (the expert), ``opponent`` or ``draw``     |
| `episode_reasons`   | unicode | (E,)     | why it ended (``killed``, ``time_limit``, ...)       |
| `episode_starts`    | unicode | (E,)     | start geometry (``offensive``, ``neutral``, ...)     |
| `metadata`          | unicode | ()       | JSON: see below                                      |

``metadata`` keys: ``format``, ``format_version``, ``env_id``, ``env_config`` (the
``DogfightConfig`` as a dict), ``observation_preset``, ``observation_fields`` (names, in
column order), ``observation_low`` / ``observation_high`` (the Box bounds), ``action_fields``,
``action_mapping`` (one line per action: range and JSBSim command), ``expert``, ``opponents``,
``seed``, ``noise_sigma``, ``decision_dt_s``, ``package_version``, ``jsbsim_version``,
``numpy_version``; writers may add more.

The last transition of every episode has ``terminated`` or ``truncated`` set, and no other
one does. :func:`load_demos` checks all of this and raises :class:`DatasetError`, a one-line
message naming the file and the problem, on a corrupt, truncated or mismatched file.
Writes are atomic (:func:`save_demos` writes a temporary file beside the target, then
``os.replace``): a crash leaves the old file or the new one, never half of one.
"""

from __future__ import annotations

import json
import math
import os
import struct
import tempfile
import zipfile
import zlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

FORMAT_NAME = "flightcombat-demos"
FORMAT_VERSION = 1
#: Width of the action vector (throttle, speedbrake, elevator, rudder, aileron).
ACTION_DIM = 5

#: (dtype kind, ndim, leading length: "N" transitions or "E" episodes) per array.
_TRANSITION_ARRAYS: dict[str, tuple[str, int]] = {
    "observations": ("f", 2),
    "actions": ("f", 2),
    "executed_actions": ("f", 2),
    "rewards": ("f", 1),
    "next_observations": ("f", 2),
    "terminated": ("b", 1),
    "truncated": ("b", 1),
    "episode_ids": ("i", 1),
    "steps": ("i", 1),
}
_EPISODE_ARRAYS: dict[str, tuple[str, int]] = {
    "episode_lengths": ("i", 1),
    "episode_seeds": ("i", 1),
    "episode_opponents": ("U", 1),
    "episode_winners": ("U", 1),
    "episode_reasons": ("U", 1),
    "episode_starts": ("U", 1),
}
_DTYPES = {
    "observations": np.float32, "actions": np.float32, "executed_actions": np.float32,
    "rewards": np.float32, "next_observations": np.float32, "terminated": np.bool_,
    "truncated": np.bool_, "episode_ids": np.int32, "steps": np.int32,
    "episode_lengths": np.int32, "episode_seeds": np.int64,
}
REQUIRED_METADATA = ("format", "format_version", "observation_preset", "observation_fields",
                     "action_fields")


class DatasetError(ValueError):
    """A demonstration file is missing, corrupt, truncated or not what was expected."""


@dataclass(frozen=True, eq=False)
class DemoDataset:
    """Demonstrations in memory: the arrays of the schema above, and the metadata."""

    observations: np.ndarray
    actions: np.ndarray
    executed_actions: np.ndarray
    rewards: np.ndarray
    next_observations: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    episode_ids: np.ndarray
    steps: np.ndarray
    episode_lengths: np.ndarray
    episode_seeds: np.ndarray
    episode_opponents: np.ndarray
    episode_winners: np.ndarray
    episode_reasons: np.ndarray
    episode_starts: np.ndarray
    metadata: dict[str, Any] = field(default_factory=dict)

    @property
    def n_transitions(self) -> int:
        return int(self.observations.shape[0])

    @property
    def n_episodes(self) -> int:
        return int(self.episode_lengths.shape[0])

    @property
    def observation_fields(self) -> tuple[str, ...]:
        return tuple(self.metadata["observation_fields"])

    @property
    def observation_preset(self) -> str:
        return str(self.metadata["observation_preset"])

    @property
    def dones(self) -> np.ndarray:
        return self.terminated | self.truncated

    def episode_slice(self, episode: int) -> slice:
        """The transitions of one episode."""
        if not 0 <= episode < self.n_episodes:
            raise IndexError(f"episode {episode} out of range (0..{self.n_episodes - 1})")
        start = int(self.episode_lengths[:episode].sum())
        return slice(start, start + int(self.episode_lengths[episode]))

    def arrays(self) -> dict[str, np.ndarray]:
        """The arrays by schema name (no metadata)."""
        return {name: getattr(self, name) for name in (*_TRANSITION_ARRAYS, *_EPISODE_ARRAYS)}

    def check_compatible(self, observation_preset: str,
                         observation_fields: tuple[str, ...] | list[str]) -> None:
        """Raise :class:`DatasetError` unless recorded with this preset and field list."""
        where = self.metadata.get("source", "dataset")
        if self.observation_preset != observation_preset:
            raise DatasetError(
                f"{where}: recorded with observation preset {self.observation_preset!r},"
                f" but {observation_preset!r} is expected"
            )
        if tuple(observation_fields) != self.observation_fields:
            raise DatasetError(
                f"{where}: observation fields differ from the env's ({len(self.observation_fields)}"
                f" recorded vs {len(observation_fields)} expected); re-record the demonstrations"
            )


def build_dataset(arrays: Mapping[str, Any], metadata: Mapping[str, Any]) -> DemoDataset:
    """A validated :class:`DemoDataset` from arrays (cast to the schema's dtypes)."""
    cast: dict[str, np.ndarray] = {}
    for name in (*_TRANSITION_ARRAYS, *_EPISODE_ARRAYS):
        if name not in arrays:
            raise DatasetError(f"dataset: missing array {name!r}")
        value = np.asarray(arrays[name])
        if name in _DTYPES:
            value = value.astype(_DTYPES[name], copy=False)
        else:
            value = value.astype(str)
        cast[name] = value
    meta = dict(metadata)
    meta.setdefault("format", FORMAT_NAME)
    meta.setdefault("format_version", FORMAT_VERSION)
    dataset = DemoDataset(**cast, metadata=meta)
    _validate(dataset, "dataset")
    return dataset


def save_demos(path: str | Path, dataset: DemoDataset) -> Path:
    """Write ``dataset`` to ``path`` (a ``.npz``) atomically; returns the path written."""
    path = Path(path)
    if path.suffix != ".npz":
        raise DatasetError(f"{path}: a demonstration file must end in .npz")
    _validate(dataset, str(path))
    path.parent.mkdir(parents=True, exist_ok=True)
    meta = {k: v for k, v in dataset.metadata.items() if k != "source"}
    payload = dict(dataset.arrays())
    payload["metadata"] = np.array(json.dumps(meta, sort_keys=True))
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez_compressed(f, **payload)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def load_demos(path: str | Path, *, observation_preset: str | None = None,
               observation_fields: tuple[str, ...] | list[str] | None = None) -> DemoDataset:
    """Read and validate a demonstration file.

    Args:
        path: the ``.npz`` file.
        observation_preset, observation_fields: if given, the file must have been recorded
            with them (the env a clone will fly), else :class:`DatasetError`.
    """
    path = Path(path)
    where = str(path)
    if not path.is_file():
        raise DatasetError(f"{where}: no such demonstration file")
    try:
        with np.load(path, allow_pickle=False) as data:
            names = set(data.files)
            if "metadata" not in names:
                raise DatasetError(f"{where}: no 'metadata' entry; not a {FORMAT_NAME} file")
            missing = [n for n in (*_TRANSITION_ARRAYS, *_EPISODE_ARRAYS) if n not in names]
            if missing:
                raise DatasetError(f"{where}: missing array(s) {', '.join(missing)}")
            arrays = {n: data[n] for n in (*_TRANSITION_ARRAYS, *_EPISODE_ARRAYS)}
            raw_meta = data["metadata"]
    except DatasetError:
        raise
    except (zipfile.BadZipFile, zlib.error, struct.error, EOFError, OSError, ValueError,
            KeyError) as exc:
        # A truncated or overwritten zip, a CRC error, a pickled array we refuse to load.
        raise DatasetError(
            f"{where}: not a readable .npz (corrupt or truncated): {_one_line(exc)}"
        ) from exc
    try:
        meta = json.loads(str(raw_meta))
    except (json.JSONDecodeError, TypeError) as exc:
        raise DatasetError(f"{where}: metadata is not valid JSON ({_one_line(exc)})") from exc
    if not isinstance(meta, dict):
        raise DatasetError(f"{where}: metadata must be a JSON object")
    meta["source"] = where
    dataset = DemoDataset(**arrays, metadata=meta)
    _validate(dataset, where)
    if observation_preset is not None or observation_fields is not None:
        dataset.check_compatible(observation_preset or dataset.observation_preset,
                                 observation_fields or dataset.observation_fields)
    return dataset


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def _validate(ds: DemoDataset, where: str) -> None:
    """Every invariant of the schema, or a one-line :class:`DatasetError`."""
    meta = ds.metadata
    for key in REQUIRED_METADATA:
        if key not in meta:
            raise DatasetError(f"{where}: metadata has no {key!r}")
    if meta["format"] != FORMAT_NAME:
        raise DatasetError(f"{where}: format {meta['format']!r}, expected {FORMAT_NAME!r}")
    if meta["format_version"] != FORMAT_VERSION:
        raise DatasetError(
            f"{where}: format version {meta['format_version']!r} is not supported"
            f" (this build reads version {FORMAT_VERSION})"
        )
    fields_ = meta["observation_fields"]
    if not isinstance(fields_, list) or not all(isinstance(f, str) for f in fields_):
        raise DatasetError(f"{where}: metadata observation_fields must be a list of names")
    if len(meta["action_fields"]) != ACTION_DIM:
        raise DatasetError(f"{where}: metadata action_fields must name {ACTION_DIM} actions")
    for name, (kind, ndim) in {**_TRANSITION_ARRAYS, **_EPISODE_ARRAYS}.items():
        a = getattr(ds, name)
        if not isinstance(a, np.ndarray) or a.ndim != ndim or a.dtype.kind not in _kinds(kind):
            got = f"{a.dtype} {a.shape}" if isinstance(a, np.ndarray) else type(a).__name__
            raise DatasetError(f"{where}: array {name!r} has {got}, expected {ndim}-d {kind}")
    n, e, d = ds.observations.shape[0], ds.episode_lengths.shape[0], len(fields_)
    for name in _TRANSITION_ARRAYS:
        if getattr(ds, name).shape[0] != n:
            raise DatasetError(
                f"{where}: array {name!r} has {getattr(ds, name).shape[0]} rows, observations"
                f" {n} (truncated or mismatched)"
            )
    for name in _EPISODE_ARRAYS:
        if getattr(ds, name).shape[0] != e:
            raise DatasetError(
                f"{where}: array {name!r} has {getattr(ds, name).shape[0]} entries for {e}"
                " episodes"
            )
    for name in ("observations", "next_observations"):
        if getattr(ds, name).shape[1] != d:
            raise DatasetError(
                f"{where}: {name} have {getattr(ds, name).shape[1]} columns, metadata names {d}"
                " observation fields"
            )
    for name in ("actions", "executed_actions"):
        a = getattr(ds, name)
        if a.shape[1] != ACTION_DIM:
            raise DatasetError(f"{where}: {name} have {a.shape[1]} columns, expected {ACTION_DIM}")
        if n and (not np.isfinite(a).all() or np.abs(a).max() > 1.0 + 1e-6):
            raise DatasetError(f"{where}: {name} must be finite and within [-1, 1]")
    for name in ("observations", "next_observations", "rewards"):
        if n and not np.isfinite(getattr(ds, name)).all():
            raise DatasetError(f"{where}: {name} contain NaN or infinity")
    if e == 0 or n == 0:
        raise DatasetError(f"{where}: the dataset is empty ({e} episodes, {n} transitions)")
    lengths = ds.episode_lengths.astype(np.int64)
    if (lengths < 1).any() or int(lengths.sum()) != n:
        raise DatasetError(
            f"{where}: episode_lengths sum to {int(lengths.sum())}, but there are {n}"
            " transitions (truncated or mismatched)"
        )
    expected_ids = np.repeat(np.arange(e), lengths)
    if not np.array_equal(ds.episode_ids, expected_ids):
        raise DatasetError(f"{where}: episode_ids are not contiguous 0..{e - 1} runs matching"
                           " episode_lengths")
    starts = np.concatenate(([0], np.cumsum(lengths)[:-1]))
    expected_steps = np.arange(n) - np.repeat(starts, lengths)
    if not np.array_equal(ds.steps, expected_steps):
        raise DatasetError(f"{where}: steps do not count 0, 1, ... within each episode")
    done = ds.terminated | ds.truncated
    last = np.cumsum(lengths) - 1
    if not done[last].all() or int(done.sum()) != e:
        raise DatasetError(
            f"{where}: terminated/truncated must be set on the last step of each episode"
            " and nowhere else"
        )
    if math.isnan(float(meta.get("noise_sigma", 0.0) or 0.0)):
        raise DatasetError(f"{where}: metadata noise_sigma is NaN")


def _kinds(kind: str) -> str:
    return {"f": "f", "b": "b", "i": "iu", "U": "U"}[kind]
