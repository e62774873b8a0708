"""The paper's UAV-1 searched on demand through eq. (4)'s graph against the materialised one."""

import itertools

import numpy as np
import pytest

from prfi_ros.planning import (
    Planner,
    PlanRequest,
    extended_search,
    feasible_init,
    load_radio_profile,
    load_scene,
)
from prfi_ros.planning.errors import ConfigError
from prfi_ros.planning.extended_search import follower_path_on_demand
from prfi_ros.planning.feasible_init import feasible_initialization, follower_path
from prfi_ros.planning.lazy_search import ZERO_WEIGHT
from prfi_ros.planning.plan_types import Deadline
from prfi_ros.planning.relay_chain import Leaders

REQUESTS = [
    PlanRequest(bs=(91.06, 83.03, 0), ue=(5.69, 0.47, 0), rate_bps=140e6),  # UAV-2 waits
    PlanRequest(bs=(5, 30, 0), ue=(95, 62, 0), rate_bps=120e6),
    PlanRequest(bs=(5, 5, 0), ue=(95, 95, 0), rate_bps=60e6),
    PlanRequest(bs=(50, 2, 0), ue=(40, 98, 0), rate_bps=100e6),
]


@pytest.fixture(scope="module")
def city():
    planner = Planner(load_scene("paper_city"), load_radio_profile("paper"))
    planner.prepare()
    return planner


def _cost(grid, q2, path, weights):
    pts, p2 = grid.points, grid.points[q2]
    total = 0.0
    for (n, q), (m, r) in itertools.pairwise(path):
        w = float(np.linalg.norm(pts[q] - pts[r]))
        if weights == "time" and m == n + 1:
            w = max(w, float(np.linalg.norm(p2[n] - p2[m])))
        total += max(w, ZERO_WEIGHT)
    return total


def _setup(city, req):
    valid = city.validate(req)
    ctx = city.context(valid)
    init = feasible_initialization(ctx, Deadline(None))
    rcc = ctx.r_cc_bps
    s = int(init.takeoffs[0])
    return ctx, init.tentative_path, ctx.r_bs(2 * rcc), ctx.r_bs(2 * rcc + ctx.rate_bps), s


@pytest.mark.parametrize("weights", ["paper", "time"])
@pytest.mark.parametrize("req", REQUESTS)
def test_on_demand_search_finds_a_path_of_the_materialised_cost_obeying_eq4(city, req, weights):
    ctx, q2, a, a_dest, s = _setup(city, req)
    lead = Leaders.of(ctx, q2)
    ref = follower_path(ctx, lead, a, a_dest, s, weights, Deadline(None), 1000)
    got = follower_path_on_demand(ctx, lead, a, a_dest, s, weights, Deadline(None), 1000)
    assert ref is not None and got is not None
    grid = city.grid
    assert _cost(grid, q2, got, weights) == pytest.approx(_cost(grid, q2, ref, weights), rel=1e-9)
    layers = np.array([n for n, _ in got])
    q1 = np.array([q for _, q in got])
    assert layers[0] == 0 and got[0][1] == s and layers[-1] == q2.size - 1
    assert np.all(np.diff(layers) >= 0) and np.all(np.diff(layers) <= 1)
    assert np.all(np.abs(np.diff(grid.index3[q1], axis=0)) <= 1)
    rcc, rate = ctx.r_cc_bps, ctx.rate_bps
    cap = ctx.pair_capacities(q2[layers], q1)
    assert np.all(ctx.c_bs[q1] >= 2 * rcc) and np.all(cap >= rcc)
    assert ctx.c_bs[q1[-1]] >= 2 * rcc + rate and cap[-1] >= rcc + rate
    qa = np.stack([grid.points[q1[:-1]], grid.points[q2[layers[:-1]]]], axis=1)
    qb = np.stack([grid.points[q1[1:]], grid.points[q2[layers[1:]]]], axis=1)
    assert np.all(ctx.edges_feasible(qa, qb))


def test_planner_uses_the_on_demand_search_above_the_threshold(city, monkeypatch):
    req = REQUESTS[0]
    valid = city.validate(req)
    before = feasible_initialization(city.context(valid), Deadline(None))
    calls = []
    real = feasible_init.follower_path_on_demand
    monkeypatch.setattr(feasible_init, "ON_DEMAND_MIN_NODES", 0)
    monkeypatch.setattr(
        feasible_init, "follower_path_on_demand", lambda *a: calls.append(1) or real(*a)
    )
    after = feasible_initialization(city.context(valid), Deadline(None))
    assert calls
    assert np.array_equal(after.tentative_path, before.tentative_path)
    assert after.nodes[-1, 1] == before.nodes[-1, 1]


def test_on_demand_search_refuses_what_cannot_fit(city, monkeypatch):
    ctx, q2, a, a_dest, s = _setup(city, REQUESTS[0])
    monkeypatch.setattr(extended_search, "CHECK_EVERY", 1)
    monkeypatch.setattr(ctx.prepared, "memory_limit_bytes", 1000.0)
    with pytest.raises(ConfigError) as err:
        follower_path_on_demand(
            ctx, Leaders.of(ctx, q2), a, a_dest, s, "paper", Deadline(None), 1000
        )
    assert err.value.code.name == "INVALID_CONFIG" and "flight_grid" in str(err.value)
