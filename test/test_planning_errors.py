"""Bad requests get typed errors naming the field; plan() turns them into failure results."""

import math

import numpy as np
import pytest

from prfi_ros.planning import (
    ConfigError,
    ErrorCode,
    InvalidArgumentError,
    Planner,
    PlannerSettings,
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
        ({"bs": (-5, 5, -0.5)}, ErrorCode.OUTSIDE_REGION, "bs"),  # below the ground
        ({"ue": (5, 5, -1)}, ErrorCode.OUTSIDE_REGION, "ue"),
        ({"bs": (float("nan"), 5, 0)}, ErrorCode.NON_FINITE_INPUT, "bs[0]"),
        ({"ue": (5, float("inf"), 0)}, ErrorCode.NON_FINITE_INPUT, "ue[1]"),
        ({"bs": (5, 5)}, ErrorCode.INVALID_ARGUMENT, "bs"),
        ({"bs": "here"}, ErrorCode.INVALID_ARGUMENT, "bs"),
        ({"rate_bps": -1.0}, ErrorCode.INVALID_ARGUMENT, "rate_bps"),
        ({"rate_bps": float("nan")}, ErrorCode.NON_FINITE_INPUT, "rate_bps"),
        ({"rate_bps": 1e12}, ErrorCode.UNREACHABLE_RATE, "rate_bps"),
        ({"relays": 0}, ErrorCode.UNSUPPORTED_RELAY_COUNT, "relays"),
        ({"relays": 7}, ErrorCode.UNSUPPORTED_RELAY_COUNT, "relays"),
        ({"relays": -1}, ErrorCode.UNSUPPORTED_RELAY_COUNT, "relays"),
        ({"relays": 7, "planner": "prfi_plus"}, ErrorCode.UNSUPPORTED_RELAY_COUNT, "relays"),
        ({"relays": 2.0}, ErrorCode.INVALID_ARGUMENT, "relays"),
        ({"relays": True}, ErrorCode.INVALID_ARGUMENT, "relays"),
        ({"relays": 3, "planner": "benchmark3"}, ErrorCode.UNSUPPORTED_RELAY_COUNT, "relays"),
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
    ],
)
def test_unreachable_rate_says_which_hop_limits_it(city, bs, ue, hop):
    # 250 Mbit/s needs hops shorter than c⁻¹(250 Mbit/s) ≈ 12.6 m
    res = city.plan(PlanRequest(bs=bs, ue=ue, rate_bps=250e6))
    assert res.error_code == ErrorCode.UNREACHABLE_RATE
    assert res.field == "rate_bps"
    assert hop in res.message, res.message


def _brute_force_best_chain(planner, bs, ue, relays, r_cc=1e3):
    """Every grid chain of 1 or 2 relays: (best r_UE, its weakest hop's name) by enumeration."""
    grid = planner.grid
    ch = planner.planning_channel
    c_bs = ch.capacity(np.asarray(bs, float), grid.points)
    c_ue = ch.capacity(grid.points, np.asarray(ue, float))
    if relays == 1:
        margins = np.stack([c_bs - r_cc, c_ue], axis=-1)  # (G, 2)
        names = ["BS→UAV-1", "UAV-1→UE"]
    else:
        g = grid.n_points
        ii, jj = np.meshgrid(np.arange(g), np.arange(g), indexing="ij")
        cap = ch.capacity(grid.points[ii.ravel()], grid.points[jj.ravel()]).reshape(g, g)
        margins = np.stack(
            [
                np.broadcast_to((c_bs - 2 * r_cc)[:, None], (g, g)),
                cap - r_cc,
                np.broadcast_to(c_ue[None, :], (g, g)),
            ],
            axis=-1,
        ).reshape(-1, 3)
        names = ["BS→UAV-1", "UAV-1→UAV-2", "UAV-2→UE"]
    r_ue = margins.min(axis=1)
    best = int(np.argmax(r_ue))
    return float(r_ue[best]), names[int(np.argmin(margins[best]))]


@pytest.mark.parametrize("relays", [1, 2])
def test_unreachable_rate_names_the_weakest_hop_of_the_best_chain(city, relays):
    """Both ends in the air, every single hop can reach the rate: the chain limits it.

    With one relay there is no hop between relays: the message must name a real hop of
    the best chain, checked against an enumeration of every chain of grid points.
    """
    bs, ue = (0, 0, 17.5), (91.67, 91.67, 61.25)
    res = city.plan(PlanRequest(bs=bs, ue=ue, rate_bps=250e6, relays=relays))
    assert res.error_code == ErrorCode.UNREACHABLE_RATE, res.message
    best, weakest = _brute_force_best_chain(city, bs, ue, relays)
    assert best < 250e6
    assert f"limited by the {weakest} hop of the best chain" in res.message, res.message
    assert f"reaches {best:.4g} bit/s" in res.message, res.message
    if relays == 1:
        assert "UAV-1→UAV-2" not in res.message


def test_node_survives_bad_requests_then_plans_a_good_one(city):
    for bad in ({"ue": (15, 15, 0)}, {"relays": 0}, {"rate_bps": -5.0}):
        assert not city.plan(PlanRequest(**{**GOOD, **bad})).ok
    assert city.plan(PlanRequest(**GOOD, seed=1)).ok


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("eval_dt_s", 0.0),  # was a ZeroDivisionError inside plan(), reported as UNKNOWN
        ("eval_dt_s", float("nan")),
        ("n_samples", -5),
        ("n_samples", 2.5),
        ("neighbours", 0),
        ("neighbours", True),
        ("r_cc_bps", -1.0),
        ("v_max_mps", 0.0),
        ("edge_check_spacing_m", -0.1),
        ("benchmark_height_m", float("inf")),
        ("max_lazy_iterations", 0),
        ("max_sampling_rounds", 0),
        ("planning_channel", "ray_tracing"),
        ("evaluation_channel", "LOS"),
        ("extended_graph_weights", "tme"),  # was silently taken as "paper"
    ],
)
def test_bad_planner_settings_fail_at_construction_naming_the_key(key, value):
    with pytest.raises(ConfigError) as info:
        PlannerSettings(**{key: value})
    assert info.value.field == key
    assert info.value.code == ErrorCode.INVALID_CONFIG
    assert repr(value) in info.value.message


def test_default_and_alternative_planner_settings_are_accepted():
    PlannerSettings()
    PlannerSettings(
        n_samples=0,
        planning_channel="tomographic",
        extended_graph_weights="time",
        edge_check_spacing_m=0.5,
        benchmark_height_m=45,
        r_cc_bps=0,
    )
    PlannerSettings(n_samples=np.int64(500), neighbours=np.int32(50), eval_dt_s=np.float32(0.1))


@pytest.mark.parametrize("planner", ["prfi", "prm", "benchmark3"])
def test_bs_inside_a_no_fly_zone_is_rejected_naming_the_zone(planner):
    """Was NO_VALID_TRAJECTORY "no clear straight climb" (or a roadmap with no path)."""
    field = Planner(load_scene("open_field"), load_radio_profile("paper"))
    for bs in ((200, 100, 0), (200, 100, 30)):  # on the ground under it, and inside it
        res = field.plan(PlanRequest(bs=bs, ue=(350, 250, 0), rate_bps=1e8, planner=planner))
        assert res.error_code == ErrorCode.INSIDE_OBSTACLE and res.field == "bs", res.message
        assert "no-fly zone helipad_approach" in res.message
    # on its face is outside; a UE under it is fine (the relays do not fly there)
    assert field.plan(PlanRequest(bs=(180, 100, 0), ue=(350, 250, 0), rate_bps=1e8)).ok
    res = field.plan(PlanRequest(bs=(100, 100, 0), ue=(200, 100, 0), rate_bps=1e8, seed=1))
    assert res.ok, res.message
