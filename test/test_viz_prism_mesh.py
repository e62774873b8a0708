"""Triangle meshes of solids: walls of every ring and a roof that covers the footprint only."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from prfi_ros.planning.geometry import Box
from prfi_ros.viz.prism_mesh import prism_triangles, roof_area, solid_triangles


def _areas(tris: np.ndarray) -> np.ndarray:
    return np.linalg.norm(np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]), axis=1) / 2


def test_courtyard_mesh_has_walls_round_both_rings_and_an_open_roof():
    polygon = shapely.Polygon(
        [(0, 0), (30, 0), (30, 30), (0, 30)], [[(10, 10), (10, 20), (20, 20), (20, 10)]]
    )
    tris = prism_triangles(polygon, 2.0, 12.0)
    walls = tris[~np.all(tris[:, :, 2] == 12.0, axis=1)]
    assert len(walls) == 2 * (4 + 4)
    # Wall area = perimeter of both rings x height; roof area = the footprint's (hole left open).
    assert _areas(walls).sum() == pytest.approx((120 + 40) * 10.0)
    assert roof_area(tris) == pytest.approx(900 - 100)
    assert tris[:, :, 2].min() == 2.0 and tris[:, :, 2].max() == 12.0
    centroids = tris[np.all(tris[:, :, 2] == 12.0, axis=1)].mean(axis=1)
    assert not shapely.contains_xy(polygon.interiors[0].convex_hull, *centroids[:, :2].T).any()


def test_concave_footprint_roof_stays_inside():
    ell = shapely.Polygon([(0, 0), (20, 0), (20, 5), (5, 5), (5, 20), (0, 20)])
    tris = prism_triangles(ell, 0.0, 9.0)
    roof = tris[np.all(tris[:, :, 2] == 9.0, axis=1)]
    assert len(roof) == 4 and roof_area(tris) == pytest.approx(ell.area)
    assert shapely.contains_xy(ell.buffer(1e-9), *roof.mean(axis=1)[:, :2].T).all()


def test_box_mesh_matches_its_extent():
    tris = solid_triangles(Box((1, 2, 0), (4, 6, 3)))
    assert tris.shape == (10, 3, 3)
    assert tris.reshape(-1, 3).min(axis=0).tolist() == [1, 2, 0]
    assert tris.reshape(-1, 3).max(axis=0).tolist() == [4, 6, 3]
