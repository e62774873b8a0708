"""Bad requests get typed errors naming the field; plan() turns them into failure results."""

import math

import pytest

from prfi_ros.planning import (
    ErrorCode,
    InvalidArgumentError,
    Planner,
    PlanRequest,
    load_radio_profile,
    load_scene,
)


@pytest.fixture(scope="module")
def city():
    return Planner(load_scene("paper_city"), load_radio_profile("paper"))


GOOD = {"bs": (5, 5, 0), "ue": (95, 95, 0), "rate_bps": 100e6}


@pytest.mark.parametrize(
    ("change", "code", "field"),
    [
        ({"ue": (15, 15, 0)}, ErrorCode.INSIDE_OBSTACLE, "ue"),
        ({"bs": (45, 45, 10)}, ErrorCode.INSIDE_OBSTACLE, "bs"),
        ({"bs": (-5, 5, 0)}, ErrorCode.OUTSIDE_REGION, "bs"),
        ({"ue": (5, 5, 80)}, ErrorCode.OUTSIDE_REGION, "ue"),
        ({"bs": (float("nan"), 5, 0)}, ErrorCode.NON_FINITE_INPUT, "bs[0]"),
        ({"ue": (5, float("inf"), 0)}, ErrorCode.NON_FINITE_INPUT, "ue[1]"),
        ({"bs": (5, 5)}, ErrorCode.INVALID_ARGUMENT, "bs"),
        ({"bs": "here"}, ErrorCode.INVALID_ARGUMENT, "bs"),
        ({"rate_bps": -1.0}, ErrorCode.INVALID_ARGUMENT, "rate_bps"),
        ({"rate_bps": float("nan")}, ErrorCode.NON_FINITE_INPUT, "rate_bps"),
        ({"rate_bps": 1e12}, ErrorCode.UNREACHABLE_RATE, "rate_bps"),
        ({"relays": 0}, ErrorCode.UNSUPPORTED_RELAY_COUNT, "relays"),
        ({"relays": 7}, ErrorCode.UNSUPPORTED_RELAY_COUNT, "relays"),
        ({"relays": 3}, ErrorCode.UNSUPPORTED_RELAY_COUNT, "relays"),  # PRFI: K <= 2
        ({"relays": 7, "planner": "prm"}, ErrorCode.UNSUPPORTED_RELAY_COUNT, "relays"),
        ({"relays": 2, "planner": "benchmark1"}, ErrorCode.UNSUPPORTED_RELAY_COUNT, "relays"),
        ({"planner": "astar"}, ErrorCode.UNKNOWN_PLANNER, "planner"),
        ({"r_cc_bps": -3.0}, ErrorCode.INVALID_ARGUMENT, "r_cc_bps"),
        ({"v_max": 0.0}, ErrorCode.INVALID_ARGUMENT, "v_max"),
        ({"time_budget_s": -1.0}, ErrorCode.INVALID_ARGUMENT, "time_budget_s"),
        ({"seed": -2}, ErrorCode.INVALID_ARGUMENT, "seed"),
        ({"time_budget_s": 1e-7}, ErrorCode.TIMEOUT, "time_budget_s"),
    ],
)
def test_bad_requests_fail_with_code_and_field(city, change, code, field):
    res = city.plan(PlanRequest(**{**GOOD, **change}))
    assert res.status == "failure"
    assert res.error_code == code, res.message
    assert res.field == field
    assert res.message
    assert math.isinf(res.connection_time_s) and res.trajectories == []
    d = res.to_json_dict()
    assert d["error_code"] == int(code) and d["connection_time_s"] is None


def test_validate_raises_typed_errors(city):
    with pytest.raises(InvalidArgumentError) as info:
        city.validate(PlanRequest(**{**GOOD, "rate_bps": 0.0}))
    assert info.value.field == "rate_bps"


@pytest.mark.parametrize(
    ("bs", "ue", "hop"),
    [
        ((5, 5, 0), (95, 95, 0), "BS→UAV-1"),  # ground BS: no grid point within 12.6 m
        ((0, 0, 17.5), (95, 95, 0), "UAV-2→UE"),  # BS on a grid point, UE on the ground
        ((0, 0, 17.5), (91.67, 91.67, 61.25), "between relays"),  # both ends in the air
    ],
)
def test_unreachable_rate_says_which_hop_limits_it(city, bs, ue, hop):
    # 250 Mbit/s needs hops shorter than c⁻¹(250 Mbit/s) ≈ 12.6 m
    res = city.plan(PlanRequest(bs=bs, ue=ue, rate_bps=250e6))
    assert res.error_code == ErrorCode.UNREACHABLE_RATE
    assert res.field == "rate_bps"
    assert hop in res.message, res.message


def test_node_survives_bad_requests_then_plans_a_good_one(city):
    for bad in ({"ue": (15, 15, 0)}, {"relays": 0}, {"rate_bps": -5.0}):
        assert not city.plan(PlanRequest(**{**GOOD, **bad})).ok
    assert city.plan(PlanRequest(**GOOD, seed=1)).ok
