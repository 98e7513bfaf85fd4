"""Atomic checkpoint files and clear errors when one cannot be used.

A checkpoint is one ``torch.save`` file readable with ``weights_only=True`` (tensors, dicts,
lists, numbers, strings: no pickled code), written to a temporary file in the same folder,
fsynced, then ``os.replace``-d over the old one, so a kill at any instant leaves either the
old or the new checkpoint, never half of one.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any

import torch

CHECKPOINT_FORMAT = "flightcombat.td3.checkpoint"
CHECKPOINT_FORMAT_VERSION = 1
#: The latest checkpoint of a run, inside its run dir.
CHECKPOINT_NAME = "checkpoint.pt"


class CheckpointError(ValueError):
    """A checkpoint is missing, corrupt, or does not fit the run that loads it."""


def atomic_torch_save(obj: Any, path: str | os.PathLike[str]) -> None:
    """``torch.save`` to ``path`` via a temporary file and ``os.replace`` (atomic on POSIX)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            torch.save(obj, f)
            f.flush()
            os.fsync(f.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the file the usual mode
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def save_checkpoint(path: str | os.PathLike[str], payload: dict[str, Any]) -> None:
    atomic_torch_save(
        {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_FORMAT_VERSION, **payload}, path
    )


def read_checkpoint(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read and check the envelope of a checkpoint; raises :class:`CheckpointError` clearly."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(
            f"{path}: no checkpoint here (was the run started with this run dir?)"
        )
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises several types for truncated or foreign files
        raise CheckpointError(
            f"{path}: corrupt or not a checkpoint ({type(exc).__name__}: "
            f"{str(exc).splitlines()[0][:200]})"
        ) from exc
    if not isinstance(payload, dict) or payload.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointError(f"{path}: not a flightcombat TD3 checkpoint (format tag missing)")
    if payload.get("version") != CHECKPOINT_FORMAT_VERSION:
        raise CheckpointError(
            f"{path}: checkpoint format version {payload.get('version')}, this code "
            f"reads {CHECKPOINT_FORMAT_VERSION}"
        )
    return payload


def restore(path: str | os.PathLike[str], what: str, target: Any, state: Any) -> None:
    """``target.load_state_dict(state)``, turning any mismatch into a :class:`CheckpointError`."""
    try:
        target.load_state_dict(state)
    except (ValueError, KeyError, RuntimeError, TypeError, IndexError) as exc:
        raise CheckpointError(f"{path}: {what} does not fit this run: {exc}") from exc
