"""Arena, obstacle layouts, batched LIDAR and batched wall/obstacle collisions.

Coordinates are metres in the arena frame: the arena is ``[0, width] x [0, height]`` with
the origin at its south-west corner, x east, y north. Obstacles are axis-aligned rectangles
``(x_min, y_min, x_max, y_max)`` inside the arena. Vehicles are points (their reference
point); a vehicle's motion in a step is checked as the straight chord of its arc (a full-
steering, full-speed arc bows at most 3.8 m away from its chord).

A layout is data: a small TOML file (see ``configs/obstacles/``)::

    name = "four_blocks"
    arena_size_m = [4000.0, 4000.0]      # optional, default 4000 x 4000
    target_m = [3300.0, 3300.0]          # optional: the fixed target for this layout

    [[obstacle]]
    x_min_m = 1000.0
    y_min_m = 1000.0
    x_max_m = 1600.0
    y_max_m = 1600.0
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

#: Arena side (study: 4000 m x 4000 m, walls on its boundary).
ARENA_SIZE_M = 4000.0
#: How far a blocked vehicle is put back from the surface it hit, along its path, so that it
#: rests strictly outside (1 cm: far below any other length in the model).
BACKOFF_M = 0.01
#: Number of LIDAR beams (study: 8 beams around the vehicle).
N_BEAMS = 8
#: LIDAR maximum range. The study does not give one; 1000 m (20 vehicle lengths, about three
#: seconds at full speed) keeps the near field resolved when ranges are scaled to [0, 1].
LIDAR_RANGE_M = 1000.0
#: Rounding tolerance at an obstacle face: a ray that starts this far inside a face still
#: counts as entering it (1 um, far above float64 rounding at arena scale, 1e-12 m).
SURFACE_TOL_M = 1e-6
#: "No rectangle entered" in the slab tests: far beyond any range, finite in float32.
_NO_HIT = 1e30

_OBSTACLE_KEYS = ("x_min_m", "y_min_m", "x_max_m", "y_max_m")
_LAYOUT_KEYS = ("name", "arena_size_m", "target_m", "obstacle")
#: Where ``load_layout("name")`` looks for ``name.toml`` (the repository's configs/obstacles).
LAYOUT_DIR = Path(__file__).resolve().parents[2] / "configs" / "obstacles"


@dataclass(frozen=True)
class ObstacleLayout:
    """An arena and its rectangular obstacles (``rects_m``: float64 ``(M, 4)``, may be empty)."""

    rects_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    width_m: float = ARENA_SIZE_M
    height_m: float = ARENA_SIZE_M
    target_m: tuple[float, float] | None = None
    name: str = "empty"

    def __post_init__(self) -> None:
        rects = np.asarray(self.rects_m, dtype=np.float64).reshape(-1, 4)
        object.__setattr__(self, "rects_m", rects)
        where = f"obstacle layout {self.name!r}"
        for side, value in (("width", self.width_m), ("height", self.height_m)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{where}: arena {side} must be a finite number > 0,"
                                 f" got {value!r}")
        for i, (x0, y0, x1, y1) in enumerate(rects):
            if not np.isfinite([x0, y0, x1, y1]).all():
                raise ValueError(f"{where}: obstacle {i} has a non-finite coordinate")
            if not (x0 < x1 and y0 < y1):
                raise ValueError(
                    f"{where}: obstacle {i} needs x_min_m < x_max_m and y_min_m < y_max_m,"
                    f" got x {x0}..{x1}, y {y0}..{y1}"
                )
            if x0 < 0 or y0 < 0 or x1 > self.width_m or y1 > self.height_m:
                raise ValueError(
                    f"{where}: obstacle {i} (x {x0}..{x1}, y {y0}..{y1}) is not inside the"
                    f" {self.width_m:g} m x {self.height_m:g} m arena"
                )
        if self.target_m is not None:
            tx, ty = (float(v) for v in self.target_m)
            object.__setattr__(self, "target_m", (tx, ty))
            if not (0 < tx < self.width_m and 0 < ty < self.height_m):
                raise ValueError(f"{where}: target_m {self.target_m} is not inside the arena")
            if self.inside_obstacle(np.array([tx]), np.array([ty]))[0]:
                raise ValueError(f"{where}: target_m {self.target_m} lies inside an obstacle")

    @property
    def n_obstacles(self) -> int:
        return self.rects_m.shape[0]

    def inside_obstacle(self, x_m: np.ndarray, y_m: np.ndarray,
                        margin_m: float = 0.0) -> np.ndarray:
        """Boolean ``(N,)``: whether each point lies within ``margin_m`` of an obstacle."""
        if self.n_obstacles == 0:
            return np.zeros(np.shape(x_m), dtype=bool)
        r = self.rects_m
        x, y = np.asarray(x_m)[:, None], np.asarray(y_m)[:, None]
        inside = ((x >= r[:, 0] - margin_m) & (x <= r[:, 2] + margin_m)
                  & (y >= r[:, 1] - margin_m) & (y <= r[:, 3] + margin_m))
        return inside.any(axis=1)

    def clearance_ok(self, x_m: np.ndarray, y_m: np.ndarray, margin_m: float) -> np.ndarray:
        """Boolean ``(N,)``: at least ``margin_m`` from every wall and obstacle."""
        x, y = np.asarray(x_m), np.asarray(y_m)
        in_arena = ((x >= margin_m) & (x <= self.width_m - margin_m)
                    & (y >= margin_m) & (y <= self.height_m - margin_m))
        return in_arena & ~self.inside_obstacle(x, y, margin_m)


def layout_from_dict(data: dict, where: str = "layout") -> ObstacleLayout:
    """Build a layout from a parsed TOML table, raising ValueErrors that name the bad key."""
    unknown = sorted(set(data) - set(_LAYOUT_KEYS))
    if unknown:
        raise ValueError(f"{where}: unknown key {unknown[0]!r}"
                         f" (allowed: {', '.join(_LAYOUT_KEYS)})")
    name = data.get("name", Path(where).stem)
    if not isinstance(name, str):
        raise ValueError(f"{where}: 'name' must be a string, got {name!r}")

    def pair(key: str) -> tuple[float, float] | None:
        value = data.get(key)
        if value is None:
            return None
        if (not isinstance(value, list) or len(value) != 2
                or not all(_is_number(v) for v in value)):
            raise ValueError(f"{where}: {key!r} must be a list of two numbers [x, y],"
                             f" got {value!r}")
        return float(value[0]), float(value[1])

    size = pair("arena_size_m") or (ARENA_SIZE_M, ARENA_SIZE_M)
    obstacles = data.get("obstacle", [])
    if not isinstance(obstacles, list):
        raise ValueError(f"{where}: 'obstacle' must be an array of tables ([[obstacle]])")
    rects = []
    for i, ob in enumerate(obstacles):
        if not isinstance(ob, dict):
            raise ValueError(f"{where}: obstacle {i} must be a table with keys {_OBSTACLE_KEYS}")
        missing = [k for k in _OBSTACLE_KEYS if k not in ob]
        extra = sorted(set(ob) - set(_OBSTACLE_KEYS))
        if missing:
            raise ValueError(f"{where}: obstacle {i} is missing key {missing[0]!r}")
        if extra:
            raise ValueError(
                f"{where}: obstacle {i} has unknown key {extra[0]!r} (allowed: {_OBSTACLE_KEYS})"
            )
        for k in _OBSTACLE_KEYS:
            if not _is_number(ob[k]) or not math.isfinite(ob[k]):
                raise ValueError(f"{where}: obstacle {i} key {k!r} must be a finite number,"
                                 f" got {ob[k]!r}")
        rects.append([float(ob[k]) for k in _OBSTACLE_KEYS])
    return ObstacleLayout(rects_m=np.array(rects, dtype=np.float64).reshape(-1, 4),
                          width_m=size[0], height_m=size[1], target_m=pair("target_m"),
                          name=name)


def load_layout(source: str | Path | ObstacleLayout | None) -> ObstacleLayout:
    """A layout from a TOML path, a bare name in ``configs/obstacles/``, or a layout (returned).

    ``None`` means the empty arena.
    """
    if source is None:
        return ObstacleLayout()
    if isinstance(source, ObstacleLayout):
        return source
    path = Path(source)
    if not path.suffix and not path.exists():
        path = LAYOUT_DIR / f"{source}.toml"
    if not path.is_file():
        known = sorted(p.stem for p in LAYOUT_DIR.glob("*.toml")) if LAYOUT_DIR.is_dir() else []
        raise FileNotFoundError(
            f"obstacle layout {str(source)!r} not found (give a .toml path"
            + (f" or one of: {', '.join(known)}" if known else "") + ")"
        )
    try:
        with path.open("rb") as f:
            data = tomllib.load(f)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"obstacle layout {str(path)!r} is not valid TOML: {exc}") from exc
    return layout_from_dict(data, where=str(path))


def _is_number(v: object) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _safe_inverse(d: np.ndarray) -> np.ndarray:
    """``1 / d`` for slab tests, finite everywhere: an exact zero gives a huge value.

    Adding a tiny number with ``d``'s sign changes no nonzero direction component that
    matters and keeps ``0 * (1/d)`` finite (a true ``inf`` would make it NaN).
    """
    tiny = d.dtype.type(1e-30 if d.dtype == np.float32 else 1e-300)
    return 1.0 / (d + np.copysign(tiny, d))


def beam_angles_rad(n_beams: int = N_BEAMS) -> np.ndarray:
    """Beam directions relative to the heading: beam 0 forward, then counter-clockwise."""
    return np.arange(n_beams) * (2.0 * np.pi / n_beams)


def beams_are_paired(beam_offsets_rad: np.ndarray) -> bool:
    """Whether beam ``b + B/2`` points opposite beam ``b`` for every ``b`` (even B)."""
    offsets = np.asarray(beam_offsets_rad, dtype=np.float64)
    half = offsets.size // 2
    return bool(offsets.size % 2 == 0 and offsets.size > 0 and np.allclose(
        np.cos(offsets[half:] - offsets[:half]), -1.0, atol=1e-12))


def lidar_ranges_m(x_m: np.ndarray, y_m: np.ndarray, heading_rad: np.ndarray,
                   layout: ObstacleLayout, beam_offsets_rad: np.ndarray,
                   max_range_m: float = LIDAR_RANGE_M, paired: bool | None = None,
                   cos_sin_heading: tuple[np.ndarray, np.ndarray] | None = None
                   ) -> np.ndarray:
    """Range along each beam to the nearest wall or obstacle, capped at ``max_range_m``.

    Shapes: positions and headings ``(N,)``, offsets ``(B,)``; returns float32 ``(N, B)``.
    Beam ``b`` points along ``heading + offsets[b]``; the vehicle must be in free space.

    Computed in float32 (5 mm resolution at arena scale, far finer than any use of the
    ranges) with the vehicle axis innermost, so that every numpy pass runs over long
    contiguous rows. When the beams come in opposite pairs (an even number, evenly spaced,
    as the default 8), each line through the vehicle is intersected once and serves both
    beams of its pair. ``cos_sin_heading`` may pass the heading's cosine and sine if the
    caller has them already.
    """
    offsets = np.asarray(beam_offsets_rad, dtype=np.float64)
    n_beams = offsets.size
    half = n_beams // 2
    if paired is None:
        paired = beams_are_paired(offsets)
    base = offsets[:half] if paired else offsets
    f32 = np.float32
    # Beam directions (K, N) by rotating the heading's unit vector: two trig calls per
    # vehicle instead of two per beam.
    if cos_sin_heading is None:
        cos_sin_heading = (np.cos(heading_rad), np.sin(heading_rad))
    ch = cos_sin_heading[0].astype(f32)[None, :]
    sh = cos_sin_heading[1].astype(f32)[None, :]
    co, so = np.cos(base).astype(f32)[:, None], np.sin(base).astype(f32)[:, None]
    dx, dy = ch * co - sh * so, sh * co + ch * so
    ix, iy = _safe_inverse(dx), _safe_inverse(dy)
    px, py = x_m.astype(f32)[None, :], y_m.astype(f32)[None, :]
    # Arena walls: the vehicle is inside the box, so its line meets x = 0 and x = width at
    # parameters of opposite signs: the positive one is the range along +d, the negative one
    # (negated) the range along -d. Likewise for y. (Branch-free: np.where is slow here.)
    ta, tb = (f32(layout.width_m) - px) * ix, -px * ix
    tc, td = (f32(layout.height_m) - py) * iy, -py * iy
    fwd = np.minimum(np.maximum(ta, tb), np.maximum(tc, td))
    bwd = None
    if paired:
        bwd = -np.maximum(np.minimum(ta, tb), np.minimum(tc, td))
    if layout.n_obstacles:
        f_obs, b_obs = _line_box_entries(px[0], py[0], ix, iy, layout.rects_m.astype(f32),
                                         backward=paired)
        fwd = np.minimum(fwd, f_obs)
        if paired:
            bwd = np.minimum(bwd, b_obs)
    ranges = fwd if bwd is None else np.concatenate([fwd, bwd], axis=0)
    return np.minimum(np.maximum(ranges, f32(0.0)), f32(max_range_m)).T


def _line_box_entries(px: np.ndarray, py: np.ndarray, ix: np.ndarray, iy: np.ndarray,
                      rects: np.ndarray, backward: bool
                      ) -> tuple[np.ndarray, np.ndarray | None]:
    """Entry distances into rects along ``+d`` (and ``-d``) from N origins, ``(K, N)`` each.

    ``px, py``: ``(N,)``; ``ix, iy``: inverse unit directions ``(K, N)``; rects ``(M, 4)``;
    all of one float dtype. Slab method on ``(M, K, N)`` arrays. A rectangle counts only if
    the ray enters it at or after its origin (within :data:`SURFACE_TOL_M`): a ray that
    starts inside one, which rounding can cause on a face, is not blocked by it on its way
    out but is blocked on its way in. Where no rectangle is entered the result is at least
    :data:`_NO_HIT`; a distance may be down to ``-SURFACE_TOL_M`` (a ray starting on a
    face): callers clip at 0.
    """
    x = px[None, None, :]
    y = py[None, None, :]
    t1 = (rects[:, 0, None, None] - x) * ix
    t2 = (rects[:, 2, None, None] - x) * ix
    t3 = (rects[:, 1, None, None] - y) * iy
    t4 = (rects[:, 3, None, None] - y) * iy
    near = np.maximum(np.minimum(t1, t2), np.minimum(t3, t4))
    far = np.minimum(np.maximum(t1, t2), np.maximum(t3, t4))
    missed = near > far
    tol = rects.dtype.type(SURFACE_TOL_M)
    no_hit = rects.dtype.type(_NO_HIT)
    # Masking by arithmetic (value + huge * flag) rather than np.where: 5x faster here.
    fwd = (near + no_hit * (missed | (near < -tol))).min(axis=0)
    bwd = None
    if backward:  # along -d the line parameter is -t: the interval is [-far, -near]
        bwd = (no_hit * (missed | (far > tol)) - far).min(axis=0)
    return fwd, bwd


def segment_hits(x0_m: np.ndarray, y0_m: np.ndarray, x1_m: np.ndarray, y1_m: np.ndarray,
                 layout: ObstacleLayout) -> tuple[np.ndarray, np.ndarray]:
    """Distance each segment ``p0 -> p1`` travels before it meets a wall or an obstacle.

    Shapes ``(N,)``; ``p0`` must be in free space. Returns ``(distance_m, length_m)``:
    ``distance_m`` is ``inf`` where the segment meets nothing.
    """
    dx, dy = x1_m - x0_m, y1_m - y0_m
    length = np.hypot(dx, dy)
    inv_len = 1.0 / np.maximum(length, 1e-300)
    ix, iy = _safe_inverse(dx * inv_len), _safe_inverse(dy * inv_len)
    # Along +d the wall distance is the positive one of the two parameters (see lidar).
    tx = np.maximum((layout.width_m - x0_m) * ix, -x0_m * ix)
    ty = np.maximum((layout.height_m - y0_m) * iy, -y0_m * iy)
    t = np.minimum(tx, ty)
    if layout.n_obstacles:
        entry, _ = _line_box_entries(x0_m, y0_m, ix[None, :], iy[None, :], layout.rects_m,
                                     backward=False)
        t = np.minimum(t, entry[0])
    t = np.maximum(t, 0.0)
    return np.where((length > 0.0) & (t <= length), t, np.inf), length


def resolve_collisions(x0_m: np.ndarray, y0_m: np.ndarray, x1_m: np.ndarray, y1_m: np.ndarray,
                       layout: ObstacleLayout) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                       np.ndarray]:
    """Block the motion ``p0 -> p1`` of N vehicles at the first wall or obstacle it meets.

    Returns ``(x_m, y_m, hit, fraction)``: the resting positions (``p1`` where nothing was hit,
    otherwise the hit point moved back :data:`BACKOFF_M` along the path), the boolean hit mask
    and the fraction of the step travelled (1 where nothing was hit).
    """
    t, length = segment_hits(x0_m, y0_m, x1_m, y1_m, layout)
    hit = np.isfinite(t)
    frac = np.where(hit, np.maximum(t - BACKOFF_M, 0.0) / np.where(hit, length, 1.0), 1.0)
    x = x0_m + frac * (x1_m - x0_m)
    y = y0_m + frac * (y1_m - y0_m)
    # Belt and braces against rounding at the walls: never leave the arena.
    x = np.clip(x, 0.0, layout.width_m)
    y = np.clip(y, 0.0, layout.height_m)
    return x, y, hit, frac


def as_layout_rects(rects: Sequence[Sequence[float]]) -> np.ndarray:
    """Convenience: a list of ``(x_min, y_min, x_max, y_max)`` as an ``(M, 4)`` array."""
    return np.asarray(rects, dtype=np.float64).reshape(-1, 4)
