"""The bundled paper_city_voxels scene: the paper city as the authors' 2 m voxels see it."""

from __future__ import annotations

import numpy as np

from prfi_ros.planning import FlightGrid, Planner, PlanRequest, load_radio_profile, load_scene
from prfi_ros.planning.config_paths import bundled_names


def test_voxel_city_widens_every_building_and_keeps_the_flight_grid():
    exact, vox = load_scene("paper_city"), load_scene("paper_city_voxels")
    assert "paper_city_voxels" in bundled_names("scenes")
    assert len(vox.obstacles) == len(exact.obstacles) == 9
    for a, b in zip(exact.obstacles, vox.obstacles, strict=True):
        lo_a, hi_a, lo_b, hi_b = (np.asarray(x, dtype=float) for x in (a.lo, a.hi, b.lo, b.hi))
        assert np.allclose(lo_b[:2], lo_a[:2] - 1.0) and hi_b[2] == 40.25
        assert np.allclose(hi_b[:2], hi_a[:2] + np.where(hi_a[:2] == 85.0, 0.0, 1.0))
    assert vox.tallest_obstacle_m == 40.25
    g_exact, g_vox = FlightGrid(exact), FlightGrid(vox)
    assert np.array_equal(g_exact.points, g_vox.points) and g_vox.h_max == g_exact.h_max


def test_voxel_city_blocks_links_the_exact_boxes_leave_clear():
    radio = load_radio_profile("paper")
    # a link grazing 0.5 m past a building corner: clear on the boxes, blocked on the voxels
    p, q = np.array([[0.0, 20.5, 20.0]]), np.array([[30.0, 20.5, 20.0]])
    assert load_scene("paper_city").line_of_sight(p, q)[0]
    assert not load_scene("paper_city_voxels").line_of_sight(p, q)[0]
    planner = Planner(load_scene("paper_city_voxels"), radio)
    res = planner.plan(PlanRequest(bs=(5, 5, 0), ue=(95, 95, 0), rate_bps=100e6, seed=1))
    assert res.status == "success" and res.diagnostics["evaluation_valid"]
