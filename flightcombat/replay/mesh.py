"""A simple fighter mesh and a gun-cone wireframe, built in code, in body axes.

Body axes are the simulator's: x forward (the nose), y right wing, z down. The mesh is a
low-polygon F-16-like shape, 15 m long (the F-16's length is 15.0 m, span 9.4 m): a lofted
diamond fuselage, cropped-delta wings, tailplanes, a fin and a dark canopy (so that the top
and the bank are readable at a glance). Triangles are flat-shaded (each has its own three
vertices and normal) and rendered double-sided, so winding does not matter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Vertex colour of the canopy (RGBA).
CANOPY_RGBA = (25, 25, 35, 255)

# Fuselage stations (x, half-width, depth above the datum, depth below): nose to tail (m).
_NOSE = (7.5, 0.0, 0.0)
_STATIONS = ((4.5, 0.55, 0.6, 0.5), (1.0, 0.8, 0.9, 0.7), (-5.5, 0.7, 0.7, 0.5))
_TAIL = (-7.4, 0.0, -0.1)
# Right wing, leading root -> leading tip -> trailing tip -> trailing root (x, y, z).
_WING = ((2.0, 0.75, 0.0), (-3.2, 4.7, 0.0), (-4.4, 4.7, 0.0), (-4.8, 0.75, 0.0))
_TAILPLANE = ((-5.6, 0.65, 0.1), (-7.2, 2.9, 0.1), (-7.9, 2.9, 0.1), (-7.6, 0.65, 0.1))
# Fin (in the x-z plane, z negative = up): root LE -> tip LE -> tip TE -> root TE.
_FIN = ((-3.8, 0.0, -0.7), (-6.6, 0.0, -4.2), (-7.7, 0.0, -4.2), (-7.5, 0.0, -0.6))
_CANOPY = ((3.8, 0.0, -0.6), (1.0, 0.0, -1.45), (-0.6, 0.0, -0.9), (1.6, 0.38, -0.75),
           (1.6, -0.38, -0.75))


@dataclass(frozen=True)
class TriangleMesh:
    """Flat-shaded triangles: ``vertices`` (3k, 3), ``triangles`` (k, 3), per-vertex
    ``normals`` (3k, 3) and ``colors`` (3k, 4) uint8."""

    vertices: np.ndarray
    triangles: np.ndarray
    normals: np.ndarray
    colors: np.ndarray

    @property
    def nose_index(self) -> int:
        """Index of the most forward vertex (the nose tip)."""
        return int(np.argmax(self.vertices[:, 0]))


def _quad(a, b, c, d) -> list[tuple]:
    return [(a, b, c), (a, c, d)]


def _mirror(p: tuple[float, float, float]) -> tuple[float, float, float]:
    return (p[0], -p[1], p[2])


def _fuselage() -> list[tuple]:
    rings = []
    for x, half_w, up, down in _STATIONS:
        # top, right, bottom, left (z down)
        rings.append(((x, 0.0, -up), (x, half_w, 0.0), (x, 0.0, down), (x, -half_w, 0.0)))
    tris = []
    first, last = rings[0], rings[-1]
    for i in range(4):
        j = (i + 1) % 4
        tris.append((_NOSE, first[i], first[j]))
        tris.append((_TAIL, last[j], last[i]))
    for ra, rb in zip(rings, rings[1:], strict=False):
        for i in range(4):
            j = (i + 1) % 4
            tris.extend(_quad(ra[i], rb[i], rb[j], ra[j]))
    return tris


def aircraft_mesh(rgba: tuple[int, int, int, int], scale: float = 1.0) -> TriangleMesh:
    """The fighter in body axes (m, times ``scale``), painted ``rgba`` with a dark canopy."""
    body = _fuselage()
    for surface in (_WING, _TAILPLANE):
        body.extend(_quad(*surface))
        body.extend(_quad(*(_mirror(p) for p in surface)))
    body.extend(_quad(*_FIN))
    n0, top, back, right, left = _CANOPY
    canopy = [(n0, right, top), (n0, top, left), (top, right, back), (top, back, left)]
    tris = body + canopy
    v = np.asarray(tris, dtype=np.float64).reshape(-1, 3, 3)
    n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    colors = np.empty((len(tris) * 3, 4), dtype=np.uint8)
    colors[: len(body) * 3] = rgba
    colors[len(body) * 3:] = CANOPY_RGBA
    return TriangleMesh(
        vertices=(v * scale).reshape(-1, 3),
        triangles=np.arange(len(tris) * 3, dtype=np.uint32).reshape(-1, 3),
        normals=np.repeat(n, 3, axis=0),
        colors=colors,
    )


def gun_cone_strips(half_angle_deg: float, min_range_m: float, max_range_m: float,
                    generators: int = 8, ring_segments: int = 32) -> list[np.ndarray]:
    """Wireframe of the gun's firing envelope in body axes: lines from the nose along the
    cone's surface to ``max_range_m`` and rings at the minimum and maximum ranges."""
    tan_half = math.tan(math.radians(half_angle_deg))
    strips = []
    for k in range(generators):
        a = 2.0 * math.pi * k / generators
        r = max_range_m * tan_half
        strips.append(np.array([[0.0, 0.0, 0.0],
                                [max_range_m, r * math.cos(a), r * math.sin(a)]]))
    a = np.linspace(0.0, 2.0 * math.pi, ring_segments + 1)
    for x in (min_range_m, max_range_m):
        r = x * tan_half
        strips.append(np.stack([np.full_like(a, x), r * np.cos(a), r * np.sin(a)], axis=1))
    return strips
