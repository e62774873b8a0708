"""The live mission's predictions agree with the planner's own evaluation (paper city)."""

from __future__ import annotations

import numpy as np
import pytest

from prfi_ros.live import ConnectionClock, RatePredictor, ReplanTriggers, planned_positions
from prfi_ros.planning.errors import ErrorCode, PrfiError
from prfi_ros.planning.plan_types import PlanRequest
from prfi_ros.planning.planner import Planner
from prfi_ros.planning.radio import load_radio_profile
from prfi_ros.planning.scene_loader import load_scene


@pytest.fixture(scope="module")
def planned():
    scene, radio = load_scene("paper_city"), load_radio_profile("paper")
    result = Planner(scene, radio).plan(
        PlanRequest(bs=(5, 5, 0), ue=(95, 95, 0), rate_bps=100e6, seed=1)
    )
    assert result.ok, result.message
    return scene, radio, result


def test_the_rate_at_the_planned_positions_is_the_planners(planned):
    scene, radio, result = planned
    predictor = RatePredictor(scene, radio)
    end = max(tr.duration_s for tr in result.trajectories)
    final = planned_positions(result.trajectories, end + 5.0)
    rate = predictor.ue_rate(result.bs, final, result.ue, result.r_cc_bps)
    assert rate == pytest.approx(result.ue_rate_bps, rel=1e-9)
    # Replaying the plan on the clock at 0.1 s steps finds the planner's T_c.
    clock = ConnectionClock(100e6)
    for t in np.arange(0.0, end + 0.1, 0.1):
        positions = planned_positions(result.trajectories, t)
        clock.observe(t, predictor.ue_rate(result.bs, positions, result.ue, result.r_cc_bps))
    assert clock.served
    assert abs(clock.connection_time_s - result.connection_time_s) <= 0.1 + 1e-9
    # At the take-off point the UE is not served (the plan is needed).
    start = planned_positions(result.trajectories, 0.0)
    assert predictor.ue_rate(result.bs, start, result.ue, result.r_cc_bps) < 100e6


def test_no_positions_predict_no_rate(planned):
    scene, radio, result = planned
    predictor = RatePredictor(scene, radio)
    assert predictor.ue_rate(result.bs, np.zeros((0, 3)), result.ue, 1000.0) == 0.0
    nan = np.full((2, 3), np.nan)
    assert predictor.ue_rate(result.bs, nan, result.ue, 1000.0) == 0.0


@pytest.mark.parametrize("distance", [0.0, -1.0, float("nan"), float("inf")])
def test_a_bad_replan_distance_is_refused_naming_it(distance):
    with pytest.raises(PrfiError) as err:
        ReplanTriggers(distance, (0, 0, 0))
    assert err.value.code == ErrorCode.INVALID_ARGUMENT
    assert err.value.field == "replan_distance_m"


def test_triggers_fire_once_per_reason_and_reset_after_a_plan():
    tr = ReplanTriggers(5.0, (0.0, 0.0, 0.0), map_revision=3)
    assert tr.ue_moved((3.0, 4.0, 0.0)) is None  # exactly 5 m: not more
    assert tr.ue_moved((3.0, 4.1, 0.0)) is not None
    tr.planned((3.0, 4.1, 0.0), 4)
    assert tr.ue_moved((3.0, 4.1, 0.0)) is None
    assert tr.map_changed(4) is None and tr.map_changed(5) is not None
    assert tr.relay_lost(1) == "UAV 1 lost" and tr.relay_lost(1) is None
    assert tr.ue_moved((np.nan, 0.0, 0.0)) is None
