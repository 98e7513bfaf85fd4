"""``flightcombat plot RUN_DIR``: the study's four-panel training figure as a PNG.

Panels: actor loss, critic loss, mean reward of the last 100 episodes, validation reward;
all against environment steps, read from ``RUN_DIR/progress.csv``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

#: Default file name of the figure inside the run dir.
FIGURE_NAME = "training.png"
FIGURE_DPI = 120


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "plot", help="draw a run's four-panel training figure (PNG)", description=__doc__
    )
    p.add_argument("run_dir", type=Path, metavar="RUN_DIR")
    p.add_argument("--out", type=Path, help=f"output file (default: RUN_DIR/{FIGURE_NAME})")
    p.set_defaults(func=run)


def plot_run(run_dir: Path, out: Path | None = None) -> Path:
    import math

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter, MaxNLocator

    from flightcombat.td3.run_log import read_progress

    cols = read_progress(run_dir)
    if not cols["step"]:
        raise ValueError(f"{run_dir}/progress.csv has no rows yet")
    panels = [
        ("actor_loss", "Actor loss"),
        ("critic_loss", "Critic loss"),
        ("mean_reward_100", "Mean reward (last 100 episodes)"),
        ("validation_reward", "Validation reward"),
    ]
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    for ax, (key, title) in zip(axes.flat, panels, strict=True):
        pts = [(s, v) for s, v in zip(cols["step"], cols[key], strict=True) if not math.isnan(v)]
        if pts:
            xs, ys = zip(*pts, strict=True)
            ax.plot(xs, ys, marker="o" if key == "validation_reward" else None, markersize=3)
        else:
            ax.text(0.5, 0.5, "no data", ha="center", va="center", transform=ax.transAxes)
        ax.set_title(title)
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("environment steps")
    # Thousands as "k" and at most 6 ticks: raw labels of 6 digits ran into each other.
    axes[1][0].xaxis.set_major_locator(MaxNLocator(6))
    axes[1][0].xaxis.set_major_formatter(FuncFormatter(_steps_label))
    fig.suptitle(f"TD3 training: {run_dir.name}")
    fig.tight_layout()
    out = out or run_dir / FIGURE_NAME
    fig.savefig(out, dpi=FIGURE_DPI)
    plt.close(fig)
    return out


def _steps_label(x: float, _pos: object = None) -> str:
    """A step count for an axis: 950, 25k, 1.5M."""
    if abs(x) >= 1e6:
        return f"{x / 1e6:g}M"
    if abs(x) >= 1e3:
        return f"{x / 1e3:g}k"
    return f"{x:g}"


def run(args: argparse.Namespace) -> int:
    if not args.run_dir.is_dir():
        raise FileNotFoundError(f"{args.run_dir}: no such run dir")
    print(plot_run(args.run_dir, args.out))
    return 0
