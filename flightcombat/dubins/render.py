"""Pictures of Dubins episodes: arena, obstacles, target, path and LIDAR beams (matplotlib).

matplotlib is imported inside the functions (Agg backend), so importing this module is free.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from flightcombat.dubins.geometry import ObstacleLayout


def _figure(figsize: tuple[float, float] = (6.0, 6.0)):
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=figsize, dpi=100)
    return fig, ax


def draw_arena(ax: Any, layout: ObstacleLayout) -> None:
    """Walls and obstacles on ``ax`` (metres; x east, y north)."""
    from matplotlib.patches import Rectangle

    ax.add_patch(Rectangle((0, 0), layout.width_m, layout.height_m, fill=False, lw=2.5,
                           ec="black"))
    for x0, y0, x1, y1 in layout.rects_m:
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fc="0.55", ec="0.25"))
    pad = 0.03 * max(layout.width_m, layout.height_m)
    ax.set_xlim(-pad, layout.width_m + pad)
    ax.set_ylim(-pad, layout.height_m + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def draw_lidar(ax: Any, x_m: float, y_m: float, heading_rad: float, ranges_m: np.ndarray,
               beam_offsets_rad: np.ndarray, color: str = "tab:orange",
               max_range_m: float | None = None) -> None:
    """The beams of one vehicle as rays ending at the measured range: solid with a dot where
    a beam returned from a wall or obstacle, faint and dashed where it saw nothing in range."""
    for r, off in zip(np.asarray(ranges_m, dtype=float), beam_offsets_rad, strict=True):
        a = heading_rad + off
        end = (x_m + r * np.cos(a), y_m + r * np.sin(a))
        if max_range_m is not None and r >= max_range_m - 1e-3:
            ax.plot([x_m, end[0]], [y_m, end[1]], "--", color=color, lw=0.6, alpha=0.35)
        else:
            ax.plot([x_m, end[0]], [y_m, end[1]], color=color, lw=0.9, alpha=0.9)
            ax.plot(*end, ".", color=color, ms=4)


def draw_episode(ax: Any, layout: ObstacleLayout, path_m: np.ndarray,
                 target_m: Sequence[float] | None, target_radius_m: float = 100.0,
                 lidar: Sequence[tuple[float, float, float, np.ndarray]] = (),
                 beam_offsets_rad: np.ndarray | None = None, hits_m: np.ndarray | None = None,
                 label: str = "path", color: str = "tab:blue",
                 lidar_range_m: float | None = None) -> None:
    """One episode: its path (``(T, 2)`` metres), start, end, target, LIDAR snapshots
    (``(x, y, heading, ranges)`` each) and wall-hit points."""
    from matplotlib.patches import Circle

    path_m = np.asarray(path_m, dtype=float).reshape(-1, 2)
    if target_m is not None:
        ax.add_patch(Circle(tuple(target_m), target_radius_m, fc="tab:green", alpha=0.35,
                            ec="tab:green"))
        ax.plot(*target_m, "*", color="tab:green", ms=14, label="target")
    for x, y, h, ranges in lidar:
        assert beam_offsets_rad is not None
        draw_lidar(ax, x, y, h, ranges, beam_offsets_rad, max_range_m=lidar_range_m)
    ax.plot(path_m[:, 0], path_m[:, 1], "-", color=color, lw=1.6, label=label)
    ax.plot(*path_m[0], "o", color=color, ms=7, mfc="white", label="start")
    ax.plot(*path_m[-1], "o", color=color, ms=6)
    if hits_m is not None and len(hits_m):
        hits_m = np.asarray(hits_m).reshape(-1, 2)
        ax.plot(hits_m[:, 0], hits_m[:, 1], "x", color="tab:red", ms=8, mew=2, label="wall hit")


def _usual_mode(path: str) -> None:
    """mkstemp makes 0600 files; give the file the mode a plain open() would."""
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(path, 0o666 & ~umask)


def save_figure(fig: Any, path: str | Path) -> Path:
    """Save atomically (temporary file in the same folder, then rename) and close."""
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(suffix=path.suffix, dir=path.parent)
    os.close(fd)
    try:
        fig.savefig(tmp, bbox_inches="tight")
        _usual_mode(tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
        plt.close(fig)
    return path


def episode_rgb(task: Any, path_m: np.ndarray, state: Any, target_m: np.ndarray,
                ranges_m: np.ndarray, beam_offsets_rad: np.ndarray) -> np.ndarray:
    """An ``(H, W, 3)`` uint8 frame of the episode so far (the env's ``render()``)."""
    import matplotlib.pyplot as plt

    fig, ax = _figure((5.0, 5.0))
    draw_arena(ax, task.layout)
    x, y, h = float(state.x_m[0]), float(state.y_m[0]), float(state.heading_rad[0])
    draw_episode(ax, task.layout, path_m, target_m, task.target_radius_m,
                 lidar=[(x, y, h, ranges_m)], beam_offsets_rad=beam_offsets_rad,
                 lidar_range_m=task.lidar_range_m)
    fig.canvas.draw()
    frame = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    plt.close(fig)
    return frame


def save_reach_pictures(episodes: Sequence[Mapping[str, Any]], path: str | Path,
                        title: str = "") -> Path:
    """Episodes of :func:`flightcombat.dubins.evaluation.fly_reach_episode`, side by side."""
    import matplotlib.pyplot as plt

    n = len(episodes)
    if n == 0:
        raise ValueError("save_reach_pictures needs at least one episode")
    _figure()  # selects the Agg backend
    plt.close("all")
    fig, axes = plt.subplots(1, n, figsize=(5.2 * n, 5.4), dpi=100, squeeze=False)
    for ax, ep in zip(axes[0], episodes, strict=True):
        draw_arena(ax, ep["layout"])
        draw_episode(ax, ep["layout"], ep["path_m"], ep["target_m"], ep["target_radius_m"],
                     lidar=ep["lidar"], beam_offsets_rad=ep["beam_offsets_rad"],
                     hits_m=ep["hits_m"], lidar_range_m=ep.get("lidar_range_m"))
        outcome = (f"reached in {ep['steps'] * 0.1:.1f} s" if ep["success"]
                   else f"not reached in {ep['steps'] * 0.1:.0f} s")
        ax.set_title(f"seed {ep['seed']}: {outcome}, {len(ep['hits_m'])} wall hits",
                     fontsize=10)
    axes[0][0].legend(loc="lower right", fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path)


def save_dogfight_picture(paths_m: Sequence[np.ndarray], layout: ObstacleLayout,
                          path: str | Path, labels: Sequence[str] = ("agent", "opponent"),
                          title: str = "", kill_point_m: np.ndarray | None = None) -> Path:
    """The two vehicles' paths of one engagement (``(T, 2)`` metres each)."""
    fig, ax = _figure((6.0, 6.0))
    draw_arena(ax, layout)
    for p, label, color in zip(paths_m, labels, ("tab:blue", "tab:red"), strict=False):
        p = np.asarray(p).reshape(-1, 2)
        ax.plot(p[:, 0], p[:, 1], "-", color=color, lw=1.4, label=label)
        ax.plot(*p[0], "o", color=color, mfc="white", ms=7)
        ax.plot(*p[-1], "o", color=color, ms=6)
    if kill_point_m is not None:
        ax.plot(*kill_point_m, "X", color="black", ms=11, label="kill")
    ax.legend(loc="lower right", fontsize=8)
    if title:
        ax.set_title(title, fontsize=10)
    return save_figure(fig, path)
