"""Training logs: one CSV (``progress.csv``) and TensorBoard events (``tb/``) per run dir.

Both are resumable: on resume, CSV rows past the checkpoint's step are dropped and
TensorBoard events past it are purged, so a killed run's logs read as one run.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Mapping
from pathlib import Path

CSV_NAME = "progress.csv"
TB_DIR = "tb"

#: CSV columns, in order. Empty cells mean "not measured in this interval".
COLUMNS: tuple[str, ...] = (
    "step",
    "episodes",
    "updates",
    "time_s",
    "steps_per_s",
    "actor_loss",
    "critic_loss",
    "q",
    "bc_loss",
    "mean_reward_100",
    "success_rate_100",
    "validation_reward",
    "validation_success_rate",
    "exploration_noise",
    "bc_weight",
    # Filled by a training hook such as the opponent curriculum.
    "curriculum_stage",
    "opponent_pool_size",
)


class RunLog:
    """Append rows to ``progress.csv`` and the same scalars to TensorBoard."""

    def __init__(
        self,
        run_dir: str | os.PathLike[str],
        resume_step: int | None = None,
        tensorboard: bool = True,
    ) -> None:
        self.run_dir = Path(run_dir)
        self.csv_path = self.run_dir / CSV_NAME
        if resume_step is not None and self.csv_path.exists():
            self._truncate(resume_step)
        new = not self.csv_path.exists() or self.csv_path.stat().st_size == 0
        self._file = open(self.csv_path, "a", newline="")  # noqa: SIM115 (closed in close())
        self._csv = csv.DictWriter(self._file, fieldnames=COLUMNS)
        if new:
            self._csv.writeheader()
            self._file.flush()
        self._tb = None
        if tensorboard:
            from torch.utils.tensorboard import SummaryWriter

            self._tb = SummaryWriter(
                str(self.run_dir / TB_DIR),
                purge_step=None if resume_step is None else resume_step + 1,
            )

    def _truncate(self, step: int) -> None:
        """Keep the header and the rows at or before ``step`` (written before the checkpoint)."""
        with open(self.csv_path, newline="") as f:
            rows = list(csv.DictReader(f))
        tmp = self.csv_path.with_suffix(".csv.tmp")
        with open(tmp, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=COLUMNS)
            w.writeheader()
            w.writerows(r for r in rows if r.get("step") and int(r["step"]) <= step)
        os.replace(tmp, self.csv_path)

    def write(self, row: Mapping[str, float | int | None]) -> None:
        clean = {
            k: ("" if v is None or (isinstance(v, float) and math.isnan(v)) else v)
            for k, v in row.items()
        }
        self._csv.writerow({k: clean.get(k, "") for k in COLUMNS})
        self._file.flush()
        if self._tb is not None:
            step = int(row["step"])
            for k, v in clean.items():
                if k != "step" and v != "":
                    self._tb.add_scalar(f"td3/{k}", float(v), step)

    def flush(self) -> None:
        self._file.flush()
        if self._tb is not None:
            self._tb.flush()

    def close(self) -> None:
        self.flush()
        self._file.close()
        if self._tb is not None:
            self._tb.close()


def read_progress(run_dir: str | os.PathLike[str]) -> dict[str, list[float]]:
    """``progress.csv`` as columns of floats (NaN for empty cells)."""
    path = Path(run_dir) / CSV_NAME
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no progress.csv (is {run_dir} a TD3 run dir?)")
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return {
        c: [float(r[c]) if r.get(c) not in (None, "") else math.nan for r in rows] for c in COLUMNS
    }
