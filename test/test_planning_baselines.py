"""The paper's benchmarks 1–3: geometry at 41 m, stop at the best UE rate, evaluation."""

import numpy as np
import pytest

from prfi_ros.planning import (
    Planner,
    PlanRequest,
    benchmark_height,
    benchmark_trajectories,
    load_radio_profile,
    load_scene,
)


@pytest.fixture(scope="module")
def city():
    return Planner(load_scene("paper_city"), load_radio_profile("paper"))


def test_benchmark_height_is_41_m_in_the_paper_city(city):
    assert benchmark_height(city.scene) == 41.0
    assert benchmark_height(load_scene("downtown")) == 96.0


def test_benchmark_geometry_matches_section_iv(city):
    bs, ue = np.array([5.0, 5.0, 0.0]), np.array([95.0, 65.0, 0.0])
    top_bs, top_ue = np.array([5, 5, 41.0]), np.array([95, 65, 41.0])
    (b1,) = benchmark_trajectories("benchmark1", city.scene, bs, ue, 1, 2.5)
    assert np.allclose(b1.positions, [bs, top_bs, (top_bs + top_ue) / 2])
    assert b1.times[1] == pytest.approx(41 / 2.5)
    u1, u2 = benchmark_trajectories("benchmark2", city.scene, bs, ue, 2, 2.5)
    assert np.allclose(u1.positions[-1], 2 / 3 * top_bs + 1 / 3 * top_ue)
    assert np.allclose(u2.positions[-1], 1 / 3 * top_bs + 2 / 3 * top_ue)
    v1, v2 = benchmark_trajectories("benchmark3", city.scene, bs, ue, 2, 2.5)
    assert np.allclose(v1.positions[-1], top_bs) and np.allclose(v2.positions[-1], top_ue)
    for tr in (b1, u1, u2, v1, v2):
        assert np.all(tr.leg_speeds() <= 2.5 + 1e-9)


def test_benchmarks_stop_where_the_ue_rate_is_maximum(city):
    req = PlanRequest(bs=(5, 5, 0), ue=(95, 65, 0), rate_bps=50e6, planner="benchmark3")
    res = city.plan(req)
    ev = city.evaluate(res.trajectories, city.validate(req))
    assert ev.ue_rate_bps[-1] == pytest.approx(ev.ue_rate_bps.max())
    full = benchmark_trajectories(
        "benchmark3", city.scene, np.array([5, 5, 0.0]), np.array([95, 65, 0.0]), 2, 2.5
    )
    assert res.trajectories[1].duration_s <= full[1].duration_s + 1e-9


def test_benchmark3_succeeds_under_proposition_1_and_benchmark1_may_fail(city):
    ok = city.plan(PlanRequest(bs=(5, 5, 0), ue=(95, 95, 0), rate_bps=100e6, planner="benchmark3"))
    assert ok.ok and np.isfinite(ok.connection_time_s)
    bad = city.plan(
        PlanRequest(bs=(5, 5, 0), ue=(95, 95, 0), rate_bps=100e6, relays=1, planner="benchmark1")
    )
    assert bad.status == "failure" and bad.error_code.name == "NO_VALID_TRAJECTORY"
    assert np.isinf(bad.connection_time_s)
    assert len(bad.trajectories) == 1  # kept for rate-vs-time curves
