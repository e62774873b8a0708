"""Lazy grid capacities (no N × N matrix) against the all-pairs computation they replace."""

from __future__ import annotations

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
from prfi_ros.planning.capacity_cache import GridCapacities
from prfi_ros.planning.grid import FlightGrid
from prfi_ros.planning.prepared import best_chain


@pytest.fixture(scope="module")
def city():
    return load_scene("paper_city")


@pytest.fixture(scope="module")
def radio():
    return load_radio_profile("paper")


@pytest.fixture(scope="module")
def grid(city):
    return FlightGrid(city)


def _all_pairs(channel, points):
    """The all-pairs matrix as the preparation built it before (upper triangle, inf diagonal)."""
    n = points.shape[0]
    iu, ju = np.triu_indices(n, k=1)
    m = np.full((n, n), np.inf)
    c = channel.capacity(points[iu], points[ju])
    m[iu, ju] = c
    m[ju, iu] = c
    return m


@pytest.mark.parametrize("kind", [FreeSpaceLosChannel, TomographicChannel])
def test_lazy_rows_pairs_and_blocks_equal_the_all_pairs_matrix_bit_for_bit(city, radio, grid, kind):
    channel = kind(city, radio)
    full = _all_pairs(channel, grid.points)
    lazy = GridCapacities(channel, grid.points, grid.kdtree, 1e6, dense_max_points=0)
    assert lazy.dense is None
    rng = np.random.default_rng(0)
    for i in rng.choice(grid.n_points, 25, replace=False):
        assert np.array_equal(lazy.row(int(i)), full[i])
    i, j = rng.integers(0, grid.n_points, (2, 5000))
    i[:10] = j[:10]  # a point with itself: infinite capacity
    assert np.array_equal(lazy.pairs(i, j), full[i, j])
    rows, cols = rng.choice(grid.n_points, 30), rng.choice(grid.n_points, 200)
    assert np.array_equal(lazy.block(rows, cols), full[np.ix_(rows, cols)])
    dense = GridCapacities(channel, grid.points, grid.kdtree, 1e9)
    assert dense.dense is not None and np.array_equal(dense.dense, full)


def test_the_row_cache_stays_within_its_bound(city, radio, grid):
    channel = FreeSpaceLosChannel(city, radio)
    rows_fit = 10
    lazy = GridCapacities(channel, grid.points, grid.kdtree, 8 * grid.n_points * rows_fit, 0)
    first = lazy.row(0).copy()
    for i in range(1, 60):
        lazy.row(i)
        assert lazy.cached_rows <= rows_fit
    assert lazy.cached_row(0) is None and lazy.cached_row(59) is not None
    assert np.array_equal(lazy.row(0), first)  # evicted, computed again, same values
    none = GridCapacities(channel, grid.points, grid.kdtree, 0.0, 0)
    none.row(3)
    assert none.cached_rows == 0


def test_two_hop_sets_equal_the_all_pairs_ones(city, radio, grid):
    """R(q_BS, r, r′) by radius queries and early stops equals any(C[R(q_BS, r)] >= r′)."""
    channel = FreeSpaceLosChannel(city, radio)
    full = _all_pairs(channel, grid.points)
    lazy = GridCapacities(channel, grid.points, grid.kdtree, 0.0, 0)
    rng = np.random.default_rng(1)
    for thr in (1e3, 60e6, 120e6, 180e6, 250e6):
        for fraction in (0.01, 0.2, 0.6):
            sources = rng.random(grid.n_points) < fraction
            targets = rng.random(grid.n_points) < 0.7
            want = np.any(full[sources] >= thr, axis=0) & targets
            radius = float(radio.max_distance_m(thr))
            got = lazy.reach(sources, thr, radius, targets)
            assert np.array_equal(got, want), (thr, fraction)
    assert not lazy.reach(np.zeros(grid.n_points, bool), 1e3, np.inf).any()


def _full_dp_chain(ctx, cap):
    """The max-min programme over all N × N pairs, as prepared.best_chain was written before."""
    k, rcc = ctx.relays, ctx.r_cc_bps
    best = ctx.c_bs - k * rcc
    back, cols = [], np.arange(best.size)
    for hop in range(1, k):
        cand = np.minimum(best[:, None], cap - (k - hop) * rcc)
        arg = np.argmax(cand, axis=0)
        back.append(arg)
        best = cand[arg, cols]
    final = np.minimum(best, ctx.c_ue)
    chain = [int(np.argmax(final))]
    for arg in reversed(back):
        chain.append(int(arg[chain[-1]]))
    return chain[::-1], float(final.max())


@pytest.mark.parametrize(
    "bs, ue, relays, rate",
    [
        ((0, 0, 17.5), (91.67, 91.67, 61.25), 2, 250e6),
        ((5, 5, 0), (95, 95, 0), 2, 230e6),
        ((30, 95, 0), (60, 5, 0), 3, 240e6),
        ((5, 60, 0), (95, 30, 0), 1, 250e6),
    ],
)
def test_restricted_best_chain_equals_the_full_programme(city, radio, bs, ue, relays, rate):
    planner = Planner(city, radio, PlannerSettings(dense_capacity_max_points=0))
    ctx = planner.context(
        planner.validate(PlanRequest(bs=bs, ue=ue, rate_bps=rate, relays=relays, planner="prm"))
    )
    cap = _all_pairs(planner.planning_channel, planner.grid.points)
    want_chain, want_value = _full_dp_chain(ctx, cap)
    got_chain, margins = best_chain(ctx)
    assert got_chain == want_chain
    assert float(margins.min()) == want_value
