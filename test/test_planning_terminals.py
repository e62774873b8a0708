"""Terminals anywhere: the flight region limits the UAVs, not the BS or the UE.

A BS or UE 0.85 m outside the paper city (what the paper's own draws produce) or 30 m
outside (a mast past the city's edge) is planned for by every planner; the relays take off
at the region's ground point nearest a BS outside it. Plans for terminals inside the
region are unchanged (the take-off point is the BS itself).
"""

from __future__ import annotations

import numpy as np
import pytest

from prfi_ros.planning import ErrorCode, Planner, PlanRequest, load_radio_profile, load_scene
from prfi_ros.planning.scene import Scene
from prfi_ros.planning.validation import launch_point

PLANNERS = (("prfi", 2), ("prm", 2), ("benchmark1", 1), ("benchmark2", 2), ("benchmark3", 2))

#: (BS, UE, where the relays take off): a BS 0.85 m and 30 m west of the city, a UE 0.85 m
#: and 30 m east of it, and one case with both outside.
CASES = (
    ((-0.85, 30.0, 0.0), (95.0, 95.0, 0.0), (0.0, 30.0, 0.0)),
    ((-30.0, 30.0, 0.0), (95.0, 95.0, 0.0), (0.0, 30.0, 0.0)),
    ((-30.0, -30.0, 0.0), (95.0, 95.0, 0.0), (0.0, 0.0, 0.0)),
    ((5.0, 5.0, 0.0), (100.85, 95.0, 0.0), (5.0, 5.0, 0.0)),
    ((5.0, 5.0, 0.0), (130.0, 95.0, 0.0), (5.0, 5.0, 0.0)),
    ((-30.0, 60.0, 0.0), (130.0, 95.0, 0.0), (0.0, 60.0, 0.0)),
)


@pytest.fixture(scope="module")
def city() -> Planner:
    return Planner(load_scene("paper_city"), load_radio_profile("paper"))


@pytest.mark.parametrize(("bs", "ue", "launch"), CASES)
@pytest.mark.parametrize(("planner", "relays"), PLANNERS)
def test_every_planner_plans_for_terminals_outside_the_region(
    city, planner, relays, bs, ue, launch
):
    rate = 20e6 if planner == "benchmark1" else 60e6
    res = city.plan(
        PlanRequest(bs=bs, ue=ue, rate_bps=rate, relays=relays, planner=planner, seed=4)
    )
    assert res.error_code != ErrorCode.OUTSIDE_REGION, res.message
    assert res.bs == bs and res.ue == ue  # the terminals are where they were asked to be
    if planner in ("prfi", "prm"):
        assert res.ok, res.message
        assert res.connection_time_s > 0  # a real flight, not the direct link
    else:  # benchmarks may fall short of the rate; they never leave the region
        assert res.ok or res.error_code == ErrorCode.NO_VALID_TRAJECTORY, res.message
        assert not any("leaves" in p for p in res.diagnostics["evaluation_problems"])
    assert res.trajectories
    scene = city.scene
    for traj in res.trajectories:
        np.testing.assert_allclose(traj.positions[0], launch, atol=1e-9)
        assert scene.in_region(traj.positions).all()
    if res.ok:  # the evaluation (tomographic, from the true BS and UE) agrees
        ev = city.evaluate(
            res.trajectories, city.validate(PlanRequest(bs, ue, rate, relays, planner))
        )
        assert ev.valid and ev.connection_time_s == res.connection_time_s


def test_terminals_inside_the_region_take_off_at_the_bs(city):
    valid = city.validate(PlanRequest(bs=(5, 5, 0), ue=(95, 95, 0), rate_bps=1e8))
    assert valid.launch is valid.bs
    res = city.plan(PlanRequest(bs=(5, 5, 0), ue=(95, 95, 0), rate_bps=1e8, seed=1))
    assert res.ok and all(tuple(t.positions[0]) == (5.0, 5.0, 0.0) for t in res.trajectories)


@pytest.mark.parametrize(
    ("bs", "ue", "code", "field"),
    [
        ((-30, 50, -2), (95, 95, 0), ErrorCode.OUTSIDE_REGION, "bs"),  # below the ground
        ((5, 5, 0), (15, 15, 0), ErrorCode.INSIDE_OBSTACLE, "ue"),
        ((15, 45, 10), (95, 95, 0), ErrorCode.INSIDE_OBSTACLE, "bs"),
    ],
)
def test_only_terminals_in_buildings_or_underground_are_refused(city, bs, ue, code, field):
    res = city.plan(PlanRequest(bs=bs, ue=ue, rate_bps=1e8))
    assert (res.error_code, res.field) == (code, field), res.message


EDGE_CITY = {
    "region": {"min": [0, 0, 0], "max": [100, 100, 60]},
    "fly_heights": {"min": 10, "max": 60},
    "buildings": [{"name": "edge", "min": [0, 0, 0], "max": [40, 20, 30]}],
    "no_fly_zones": [{"name": "yard", "min": [60, 0, 0], "max": [100, 30, 60]}],
}


def test_launch_point_is_the_nearest_free_ground_point_of_the_region():
    scene = Scene.from_dict(EDGE_CITY)
    # Straight below a mast standing above the region's top lies a building: the nearest
    # free ground point is past its north face, 8 m away (to the 0.5 m of the search rings).
    p = launch_point(np.array([20.0, 12.0, 65.0]), scene)
    assert p[2] == 0.0 and p[1] >= 20.0 and 8.0 <= np.hypot(p[0] - 20.0, p[1] - 12.0) <= 8.5
    assert scene.obstacle_index(p)[0] == -1
    # Above a ground-standing no-fly zone: take off just outside it, past its west face.
    p = launch_point(np.array([70.0, 10.0, 65.0]), scene)
    assert p[2] == 0.0 and p[0] <= 60.0 and 10.0 <= np.hypot(p[0] - 70.0, p[1] - 10.0) <= 10.5
    # A BS in the region is its own take-off point.
    bs = np.array([50.0, 50.0, 0.0])
    assert launch_point(bs, scene) is bs


def test_a_bs_behind_a_building_on_the_edge_is_planned_for():
    scene = Scene.from_dict(EDGE_CITY)
    planner = Planner(scene, load_radio_profile("paper"))
    res = planner.plan(PlanRequest(bs=(-30.0, 10.0, 0.0), ue=(50.0, 95.0, 0.0), rate_bps=50e6))
    assert res.ok, res.message
    start = res.trajectories[0].positions[0]
    assert start[0] == 0.0 and start[2] == 0.0  # on the region's edge, against the wall
