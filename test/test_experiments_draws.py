"""The Monte Carlo draws of the paper's experiments and the per-realization seeds."""

from __future__ import annotations

import numpy as np
import pytest

from prfi_ros.experiments import ExperimentConfig, draw_at_distance, draw_below_rate
from prfi_ros.experiments.config import draw_rng, planner_seed, realization_seed
from prfi_ros.experiments.draws import draw_ground_points, outside_padded_footprints
from prfi_ros.planning import (
    ErrorCode,
    FreeSpaceLosChannel,
    InvalidArgumentError,
    TomographicChannel,
    load_radio_profile,
    load_scene,
)


@pytest.fixture(scope="module")
def channel() -> TomographicChannel:
    return TomographicChannel(load_scene("paper_city"), load_radio_profile("paper"))


def test_padded_footprints_follow_the_paper_city(channel):
    scene = channel.scene
    # building b00 is [10, 20]^2: padded it covers [5, 25]^2
    pts = np.array([[4.9, 15.0], [5.0, 15.0], [15.0, 15.0], [25.1, 25.1], [30.0, 30.0]])
    assert outside_padded_footprints(scene, pts, 5.0).tolist() == [True, False, False, True, True]
    assert outside_padded_footprints(scene, pts, 0.0).tolist() == [True, True, False, True, True]


def test_ground_points_avoid_padded_buildings(channel):
    scene = channel.scene
    pts = draw_ground_points(np.random.default_rng(3), scene, 500, padding_m=5.0)
    assert pts.shape == (500, 3)
    assert np.all(pts[:, 2] == 0)
    assert np.all(scene.in_region(pts))
    for b in scene.obstacles:
        inside = np.all(
            (pts[:, :2] >= np.subtract(b.lo[:2], 5)) & (pts[:, :2] <= np.add(b.hi[:2], 5)), axis=1
        )
        assert not inside.any()
    assert draw_ground_points(np.random.default_rng(3), scene, 0).shape == (0, 3)
    with pytest.raises(InvalidArgumentError) as err:
        draw_ground_points(np.random.default_rng(3), scene, 2, padding_m=1000.0)
    assert err.value.field == "padding_m"


@pytest.mark.parametrize("rate_mbps", [10.0, 100.0, 200.0])
def test_below_rate_draws_need_relays(channel, rate_mbps):
    scene = channel.scene
    for i in range(20):
        d = draw_below_rate(np.random.default_rng(i), channel, rate_mbps * 1e6)
        assert d.bs[2] == d.ue[2] == scene.region_lo[2]
        assert np.all(scene.in_region(np.stack([d.bs, d.ue])))
        assert outside_padded_footprints(scene, np.stack([d.bs[:2], d.ue[:2]]), 5.0).all()
        direct = float(channel.capacity(d.bs, d.ue)[0])
        assert direct < rate_mbps * 1e6
        assert d.direct_rate_bps == pytest.approx(direct)


def test_below_rate_draws_are_uniform_enough(channel):
    # at a high rate almost every pair qualifies: the BS x coordinate spreads over the city
    xs = [draw_below_rate(np.random.default_rng(i), channel, 250e6).bs[0] for i in range(200)]
    hist, _ = np.histogram(xs, bins=4, range=(0, 100))
    assert hist.min() > 20, hist


@pytest.mark.parametrize("distance", [20.0, 35.0, 50.0])
def test_distance_draws_are_on_the_circle_and_not_in_los(channel, distance):
    scene = channel.scene
    los = FreeSpaceLosChannel(scene, channel.radio)
    for i in range(15):
        d = draw_at_distance(np.random.default_rng(i), channel, distance)
        assert np.linalg.norm(d.ue - d.bs) == pytest.approx(distance)
        assert d.distance_m == pytest.approx(distance)
        assert np.all(scene.in_region(np.stack([d.bs, d.ue])))
        assert outside_padded_footprints(scene, np.stack([d.bs[:2], d.ue[:2]]), 5.0).all()
        assert d.absorption_db > 0
        assert not los.line_of_sight(d.bs, d.ue)[0]


def test_draws_depend_only_on_the_generator_state(channel):
    a = draw_below_rate(draw_rng(123), channel, 90e6)
    b = draw_below_rate(draw_rng(123), channel, 90e6)
    c = draw_below_rate(draw_rng(124), channel, 90e6)
    assert np.array_equal(a.bs, b.bs) and np.array_equal(a.ue, b.ue)
    assert not np.array_equal(a.bs, c.bs)


def test_impossible_draws_fail_with_a_named_field(channel):
    with pytest.raises(InvalidArgumentError) as err:
        draw_at_distance(np.random.default_rng(0), channel, 500.0)
    assert err.value.field == "distance_m" and err.value.code == ErrorCode.INVALID_ARGUMENT
    with pytest.raises(InvalidArgumentError) as err:
        draw_below_rate(np.random.default_rng(0), channel, -1.0)
    assert err.value.field == "rate_bps"
    with pytest.raises(InvalidArgumentError) as err:
        draw_below_rate(np.random.default_rng(0), channel, 1e8, padding_m=float("nan"))
    assert err.value.field == "padding_m"


def test_realization_seeds_are_distinct_and_stable():
    seeds = {
        realization_seed(0, kind, key, r)
        for kind in ("below_rate", "at_distance")
        for key in (10_000_000, 20_000)
        for r in range(50)
    }
    assert len(seeds) == 200
    assert realization_seed(0, "below_rate", 10_000_000, 3) != realization_seed(
        1, "below_rate", 10_000_000, 3
    )
    assert planner_seed(5) == planner_seed(5) != planner_seed(6)


def test_fig3_and_fig4_share_draws_at_the_same_rate():
    f3 = ExperimentConfig(figure="fig3", points=(100.0,), mc=2)
    f4 = ExperimentConfig(figure="fig4", points=(50.0, 100.0), mc=2)
    f5 = ExperimentConfig(figure="fig5", points=(100.0,), mc=2)
    assert f3.seed_of(100.0, 1) == f4.seed_of(100.0, 1)
    assert f5.seed_of(100.0, 1) != f4.seed_of(100.0, 1)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"figure": "fig6"}, "figure"),
        ({"figure": "fig3", "points": (50.0, 100.0)}, "rates"),
        ({"figure": "fig4", "points": (50.0, -1.0)}, "rates"),
        ({"figure": "fig4", "points": (50.0, 50.0)}, "rates"),
        ({"figure": "fig5", "points": (0.0,)}, "distances"),
        ({"figure": "fig4", "rate_mbps": 100.0}, "rate"),
        ({"figure": "fig4", "mc": 0}, "mc"),
        ({"figure": "fig4", "seed": -3}, "seed"),
        ({"figure": "fig4", "methods": ("prfi", "rrt")}, "methods"),
        ({"figure": "fig4", "time_budget_s": 0.0}, "time_budget_s"),
    ],
)
def test_bad_configurations_name_the_field(kwargs, field):
    with pytest.raises(InvalidArgumentError) as err:
        ExperimentConfig(**kwargs)
    assert err.value.field == field
