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


def _path_length(grid, path):
    pts = grid.points[np.asarray(path)]
    return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())


@pytest.mark.parametrize("req", REQUESTS)
def test_tentative_path_on_demand_is_a_shortest_path_through_the_members(city, req):
    from prfi_ros.planning.extended_search import tentative_path_on_demand
    from prfi_ros.planning.lazy_search import shortest_path
    from prfi_ros.planning.relay_chain import chain_sets

    ctx = city.context(city.validate(req))
    sets = chain_sets(ctx)
    grid = ctx.grid
    s = int(feasible_init.takeoff_points(ctx, sets.allowed[0])[-1])
    full, _ = shortest_path(grid.adjacency_matrix(ctx.n2), s, sets.final)
    # members: N2 without the middle of the shortest path, so the search must go round
    member = ctx.n2.copy()
    middle = np.asarray(full[len(full) // 3 : 2 * len(full) // 3])
    member[middle[~sets.final[middle]]] = False
    asked = []

    def is_member(_ctx, idx):
        asked.append(idx.size)
        return member[idx]

    got = tentative_path_on_demand(ctx, is_member, s, sets.final, Deadline(None), 100)
    want, cost = shortest_path(grid.adjacency_matrix(member), s, sets.final)
    assert got is not None and want is not None
    assert np.all(member[got]) and sets.final[got[-1]] and got[0] == s
    assert _path_length(grid, got) == pytest.approx(cost, rel=1e-12)
    assert len(asked) >= 2  # the first path crossed removed points
    assert sum(asked) < grid.n_points  # only paths' points were tested


@pytest.mark.parametrize("req", REQUESTS[:2])
def test_n2_on_demand_plans_with_the_same_tentative_cost(city, req, monkeypatch):
    from prfi_ros.planning import prepared
    from prfi_ros.planning.relay_chain import chain_sets
    from prfi_ros.planning.sampling import sample_around_path

    full_init = feasible_initialization(city.context(city.validate(req)), Deadline(None))
    monkeypatch.setattr(prepared, "ON_DEMAND_SET_MIN_POINTS", 0)
    ctx = city.context(city.validate(req))
    assert ctx.last_set_on_demand
    init = feasible_initialization(ctx, Deadline(None))
    n2 = city.context(city.validate(req)).n2
    a1 = ctx.r_bs(2 * ctx.r_cc_bps)
    assert (a1.tobytes(), float(ctx.thr_feasible[1]), None) not in ctx._sets  # N2 not built
    assert not any(key[2] is not None for key in ctx._sets)  # nor D2: tested nearest first
    full_sets = chain_sets(city.context(city.validate(req)))
    assert full_sets.final[init.tentative_path[-1]]
    assert np.all(n2[init.tentative_path])
    grid = ctx.grid
    assert _path_length(grid, init.tentative_path) == pytest.approx(
        _path_length(grid, full_init.tentative_path), rel=1e-12
    )
    samples, stats = sample_around_path(
        ctx, init.configs, 500, np.random.default_rng(1), Deadline(None)
    )
    assert samples.shape[0] > 100 and stats.set_sizes[1] == grid.n_points
    assert np.all(n2[samples[:, 1]])  # the chain test keeps only points of N2
    result = city.plan(req)
    assert result.status == "success"


@pytest.mark.parametrize("rate", [150e6, 170e6, 190e6, 400e6])
def test_d2_on_demand_answers_as_the_whole_set(city, rate, monkeypatch):
    """D2 tested nearest first (large grids): the same outcome, error code and message
    as with D2 built, also where it is empty or out of reach."""
    from prfi_ros.planning import prepared, relay_chain

    def outcome():
        out = []
        for seed, (bs, ue) in enumerate([((5, 5, 0), (95, 95, 0)), ((91, 83, 0), (6, 1, 0))]):
            res = city.plan(PlanRequest(bs=bs, ue=ue, rate_bps=rate, seed=seed))
            out.append((res.error_code, res.message, res.connection_time_s))
        return out

    monkeypatch.setattr(prepared, "ON_DEMAND_SET_MIN_POINTS", 0)  # N2 on demand in both
    monkeypatch.setattr(relay_chain, "FINAL_ON_DEMAND", False)
    want = outcome()
    monkeypatch.setattr(relay_chain, "FINAL_ON_DEMAND", True)
    assert outcome() == want
