"""Initial geometries of a 1v1 engagement, from the first seat's ("blue") point of view.

| kind        | blue                       | red                            | blue's AA, ATA |
|-------------|----------------------------|--------------------------------|----------------|
| `offensive` | behind red, pointing at it | ahead, flying away             | ~0, ~0         |
| `defensive` | ahead of red, flying away  | behind blue, pointing at it    | ~180, ~180     |
| `neutral`   | line abreast, same heading | on blue's left or right        | ~90, ~90       |
| `head_on`   | pointing at red            | pointing at blue               | ~180, ~0       |

The range is uniform in [range_min_m, range_max_m]; each aircraft's altitude and speed are
uniform within its envelope (the altitude gap capped at ``max_altitude_gap_m``); headings get
up to ``heading_jitter_deg`` of noise; and the whole picture is rotated by a uniform random
bearing and centred on the arena origin, so the fight never starts in the same place twice
("sides randomised").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flightcombat.config import ConfigError, check_range
from flightcombat.jsbsim_env.profiles import AircraftProfile
from flightcombat.jsbsim_env.simulator import InitialCondition
from flightcombat.jsbsim_env.units import DEG_TO_RAD

START_KINDS: tuple[str, ...] = ("offensive", "defensive", "neutral", "head_on")


@dataclass(frozen=True)
class StartConfig:
    kinds: tuple[str, ...] = START_KINDS
    range_min_m: float = 1000.0
    range_max_m: float = 5000.0
    heading_jitter_deg: float = 15.0
    max_altitude_gap_m: float = 1000.0
    #: Rotate and place the whole picture at random (off: blue starts heading north).
    randomise_sides: bool = True

    def __post_init__(self) -> None:
        if not self.kinds:
            raise ConfigError("start.kinds must name at least one start geometry")
        for k in self.kinds:
            if k not in START_KINDS:
                raise ConfigError(
                    f"start.kinds: unknown start geometry {k!r} (allowed: {', '.join(START_KINDS)})"
                )
        check_range("start.range_min_m", self.range_min_m, 0.0, 50000.0, low_open=True)
        check_range("start.range_max_m", self.range_max_m, self.range_min_m, 50000.0)
        check_range("start.heading_jitter_deg", self.heading_jitter_deg, 0.0, 180.0)
        check_range("start.max_altitude_gap_m", self.max_altitude_gap_m, 0.0, 20000.0)


def sample_start(
    rng: np.random.Generator,
    cfg: StartConfig,
    blue: AircraftProfile,
    red: AircraftProfile,
    kind: str | None = None,
) -> tuple[str, InitialCondition, InitialCondition]:
    """Draw (kind, blue start, red start). ``kind`` forces a geometry; else uniform."""
    if kind is None:
        kind = cfg.kinds[int(rng.integers(len(cfg.kinds)))]
    elif kind not in START_KINDS:
        raise ValueError(f"unknown start geometry {kind!r} (allowed: {', '.join(START_KINDS)})")
    rng_m = float(rng.uniform(cfg.range_min_m, cfg.range_max_m))
    jitter = cfg.heading_jitter_deg * DEG_TO_RAD
    # Picture in a frame where blue heads north (+y) from (0, 0).
    if kind == "offensive":
        red_xy, blue_hdg, red_hdg = (0.0, rng_m), 0.0, 0.0
    elif kind == "defensive":
        red_xy, blue_hdg, red_hdg = (0.0, -rng_m), 0.0, 0.0
    elif kind == "neutral":
        side = 1.0 if rng.random() < 0.5 else -1.0
        red_xy, blue_hdg, red_hdg = (side * rng_m, 0.0), 0.0, 0.0
    else:  # head_on
        red_xy, blue_hdg, red_hdg = (0.0, rng_m), 0.0, math.pi
    blue_hdg += float(rng.uniform(-jitter, jitter))
    red_hdg += float(rng.uniform(-jitter, jitter))

    lo = max(blue.envelope.altitude_min_m, red.envelope.altitude_min_m)
    hi = min(blue.envelope.altitude_max_m, red.envelope.altitude_max_m)
    if lo > hi:
        raise ValueError(f"the envelopes of {blue.name} and {red.name} share no altitude band")
    blue_alt = float(rng.uniform(lo, hi))
    gap = cfg.max_altitude_gap_m
    red_alt = float(rng.uniform(max(lo, blue_alt - gap), min(hi, blue_alt + gap)))
    blue_speed = float(rng.uniform(blue.envelope.speed_min_mps, blue.envelope.speed_max_mps))
    red_speed = float(rng.uniform(red.envelope.speed_min_mps, red.envelope.speed_max_mps))

    bearing = float(rng.uniform(0.0, 2.0 * math.pi)) if cfg.randomise_sides else 0.0
    cb, sb = math.cos(bearing), math.sin(bearing)

    def place(x: float, y: float) -> tuple[float, float]:
        # Rotate clockwise by the bearing (headings are clockwise from north), then centre.
        cx, cy = 0.5 * red_xy[0], 0.5 * red_xy[1]
        x, y = x - cx, y - cy
        return (x * cb + y * sb, -x * sb + y * cb)

    be, bn = place(0.0, 0.0)
    re, rn = place(*red_xy)
    return (
        kind,
        InitialCondition(be, bn, blue_alt, (blue_hdg + bearing) % (2 * math.pi), blue_speed),
        InitialCondition(re, rn, red_alt, (red_hdg + bearing) % (2 * math.pi), red_speed),
    )
