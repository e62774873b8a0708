"""The paper's BS/UE draws and planning on the tomographic channel itself."""

import numpy as np
import pytest

from prfi_ros.planning import (
    FreeSpaceLosChannel,
    Planner,
    PlannerSettings,
    PlanRequest,
    TomographicChannel,
    load_radio_profile,
    load_scene,
)
from prfi_ros.planning.draws import draw_bs_ue, draw_bs_ue_at_distance, random_ground_points


@pytest.fixture(scope="module")
def paper():
    return load_scene("paper_city"), load_radio_profile("paper")


def test_ground_points_avoid_padded_buildings(paper):
    scene, _ = paper
    pts = random_ground_points(scene, np.random.default_rng(3), 500, pad_m=5.0)
    assert np.all(pts[:, 2] == 0)
    for b in scene.obstacles:
        inside = np.all(
            (pts[:, :2] >= np.subtract(b.lo[:2], 5)) & (pts[:, :2] <= np.add(b.hi[:2], 5)), axis=1
        )
        assert not inside.any()


def test_fig4_draw_needs_relays(paper):
    scene, radio = paper
    tomo = TomographicChannel(scene, radio)
    rng = np.random.default_rng(4)
    for _ in range(20):
        bs, ue = draw_bs_ue(scene, tomo, 100e6, rng)
        assert float(tomo.capacity(bs, ue)[0]) < 100e6


def test_fig5_draw_is_at_the_distance_without_los(paper):
    scene, radio = paper
    los = FreeSpaceLosChannel(scene, radio)
    rng = np.random.default_rng(5)
    for d in (20.0, 50.0):
        bs, ue = draw_bs_ue_at_distance(scene, los, d, rng)
        assert np.linalg.norm(ue - bs) == pytest.approx(d)
        assert not los.line_of_sight(bs, ue)[0]


def test_planning_on_the_tomographic_channel_is_valid_there(paper):
    scene, radio = paper
    planner = Planner(scene, radio, PlannerSettings(planning_channel="tomographic"))
    rng = np.random.default_rng(6)
    for i in range(3):
        bs, ue = draw_bs_ue(scene, planner.evaluation_channel, 160e6, rng)
        req = PlanRequest(bs=bs.tolist(), ue=ue.tolist(), rate_bps=160e6, seed=i)
        res = planner.plan(req)
        assert res.ok, res.message
        ev = planner.evaluate(res.trajectories, planner.validate(req))
        assert ev.valid, ev.problems
