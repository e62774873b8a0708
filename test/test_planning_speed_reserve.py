"""A speed reserve: trajectories planned below v_max, so a vehicle behind can catch up."""

from __future__ import annotations

import math

import numpy as np
import pytest

from prfi_ros.planning.errors import ConfigError, ErrorCode
from prfi_ros.planning.plan_types import PlannerSettings, PlanRequest
from prfi_ros.planning.planner import Planner
from prfi_ros.planning.radio import load_radio_profile
from prfi_ros.planning.scene_loader import load_scene


@pytest.fixture(scope="module")
def planner() -> Planner:
    return Planner(load_scene("paper_city"), load_radio_profile("paper"))


def demo(**fields: object) -> PlanRequest:
    return PlanRequest(bs=(5, 5, 0), ue=(90, 92, 0), rate_bps=1e8, seed=1, **fields)  # type: ignore[arg-type]


def fastest_mps(result) -> float:
    speeds = []
    for tr in result.trajectories:
        steps = np.linalg.norm(np.diff(tr.positions, axis=0), axis=1)
        speeds.append(np.max(steps / np.maximum(np.diff(tr.times), 1e-12)))
    return float(max(speeds))


@pytest.mark.parametrize("planner_name", ["prfi", "prfi_plus", "prm", "benchmark3"])
def test_the_trajectories_fly_at_most_v_max_less_the_reserve(planner, planner_name):
    plain = planner.plan(demo(planner=planner_name))
    kept = planner.plan(demo(planner=planner_name, speed_reserve_mps=0.4))
    assert plain.ok and kept.ok, (plain.message, kept.message)
    assert fastest_mps(plain) == pytest.approx(2.5, abs=1e-6)
    assert fastest_mps(kept) == pytest.approx(2.1, abs=1e-6)
    # The limit stays the request's; the reserve is said; the plan is the later for it.
    assert kept.v_max_mps == plain.v_max_mps == 2.5
    assert (kept.speed_reserve_mps, plain.speed_reserve_mps) == (0.4, 0.0)
    doc = kept.to_json_dict()
    assert (doc["v_max_mps"], doc["speed_reserve_mps"]) == (2.5, 0.4)
    assert kept.connection_time_s > plain.connection_time_s


def test_the_planner_setting_is_the_default_and_a_request_overrides_it():
    planner = Planner(
        load_scene("paper_city"),
        load_radio_profile("paper"),
        PlannerSettings(speed_reserve_mps=0.5),
    )
    assert fastest_mps(planner.plan(demo())) == pytest.approx(2.0, abs=1e-6)
    assert fastest_mps(planner.plan(demo(speed_reserve_mps=0.0))) == pytest.approx(2.5, abs=1e-6)


def test_the_limit_is_the_request_s_v_max_exactly(planner):
    """(2.9 - 0.7) + 0.7 is 2.9000000000000004: the result says the v_max asked for."""
    kept = planner.plan(demo(v_max=2.9, speed_reserve_mps=0.7))
    assert kept.ok, kept.message
    assert kept.v_max_mps == 2.9 and kept.to_json_dict()["v_max_mps"] == 2.9
    assert fastest_mps(kept) == pytest.approx(2.2, abs=1e-6)


@pytest.mark.parametrize("reserve", [-0.1, 2.5, 3.0, math.nan])
def test_a_bad_reserve_is_refused_naming_the_field(planner, reserve):
    result = planner.plan(demo(speed_reserve_mps=reserve))
    assert not result.ok
    assert result.field == "speed_reserve_mps", result.message
    assert result.error_code in (ErrorCode.INVALID_ARGUMENT, ErrorCode.NON_FINITE_INPUT)


def test_a_bad_reserve_setting_names_its_key():
    with pytest.raises(ConfigError) as err:
        PlannerSettings(v_max_mps=2.0, speed_reserve_mps=2.0)
    assert err.value.field == "speed_reserve_mps"


def test_the_demo_paths_stay_the_same_with_their_times_scaled(planner):
    """On the paper city the reserve changes the timing, not the paths: a lower v_max
    scales every time by v_max / (v_max - reserve)."""
    plain, kept = planner.plan(demo()), planner.plan(demo(speed_reserve_mps=0.25))
    for a, b in zip(plain.trajectories, kept.trajectories, strict=True):
        np.testing.assert_allclose(b.positions, a.positions)
        np.testing.assert_allclose(b.times, a.times * 2.5 / 2.25)
