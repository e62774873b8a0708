"""Triangle meshes of a scene's solids (boxes and polygon prisms), for RViz and 3-D pictures.

A solid is drawn as its extruded footprint: two triangles per wall edge of every ring
(outer ring and holes) and the roof triangulated inside the footprint, holes left open
(shapely's constrained Delaunay triangulation). No floor: solids stand on the ground.

>>> from prfi_ros.planning.geometry import Box
>>> tris = solid_triangles(Box((0, 0, 0), (10, 20, 5)))
>>> tris.shape, float(roof_area(tris))
((10, 3, 3), 200.0)
"""

from __future__ import annotations

from typing import Any

import numpy as np
import shapely


def solid_footprint(solid: Any) -> shapely.Polygon:
    """The footprint polygon (x–y m) of a box (``lo``/``hi``) or a prism (``polygon``)."""
    polygon = getattr(solid, "polygon", None)
    if polygon is not None:
        return polygon
    (x0, y0, _), (x1, y1, _) = solid.lo, solid.hi
    return shapely.box(x0, y0, x1, y1)


def footprint_rings(polygon: shapely.Polygon) -> list[np.ndarray]:
    """The rings (outer first, then holes) as (N, 2) vertex arrays, not closed."""
    rings = [polygon.exterior, *polygon.interiors]
    return [np.asarray(r.coords, dtype=float)[:-1, :2] for r in rings]


def prism_triangles(polygon: shapely.Polygon, z0: float, z1: float) -> np.ndarray:
    """Triangles (T, 3, 3) in m of the walls and roof of ``polygon`` extruded z0..z1."""
    tris: list[np.ndarray] = []
    for ring in footprint_rings(polygon):
        a, b = ring, np.roll(ring, -1, axis=0)
        lo_a, lo_b = np.c_[a, np.full(len(a), z0)], np.c_[b, np.full(len(b), z0)]
        hi_a, hi_b = np.c_[a, np.full(len(a), z1)], np.c_[b, np.full(len(b), z1)]
        tris.append(np.stack([lo_a, lo_b, hi_b], axis=1))
        tris.append(np.stack([lo_a, hi_b, hi_a], axis=1))
    roof = shapely.get_parts(shapely.constrained_delaunay_triangles(polygon))
    if len(roof):
        xy = np.stack([np.asarray(t.exterior.coords)[:3, :2] for t in roof])
        tris.append(np.concatenate([xy, np.full((len(roof), 3, 1), z1)], axis=2))
    return np.concatenate(tris, axis=0)


def solid_triangles(solid: Any) -> np.ndarray:
    """Triangles (T, 3, 3) in m of a box or prism (``lo``/``hi`` give its z range)."""
    return prism_triangles(solid_footprint(solid), float(solid.lo[2]), float(solid.hi[2]))


def roof_area(triangles: np.ndarray) -> float:
    """Area (m²) of the horizontal triangles at the top of a mesh (a check of the roof)."""
    top = triangles[:, :, 2].max()
    flat = np.all(triangles[:, :, 2] == top, axis=1)
    t = triangles[flat]
    u, v = t[:, 1, :2] - t[:, 0, :2], t[:, 2, :2] - t[:, 0, :2]
    return float(np.abs(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]).sum() / 2.0)
