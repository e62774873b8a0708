"""PRFI+'s destination search on a fine lattice (``planning/lattice_search.py``).

The lattice and its edges against the scene's own exact checks; the timing of the relays'
own paths against eq. (5); the candidate paths of a high-rate Fig. 4 draw (where PRFI's
grid is coarse) through the library's edge check; and ``prfi_plus`` with the search against
itself without it (the search only ever replaces a path by one that connects sooner).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from prfi_ros.experiments import Draw, ExperimentConfig, draw_request
from prfi_ros.experiments.runner import Worker
from prfi_ros.planning import ConfigError, Planner, PlanRequest, evaluate, paper_settings
from prfi_ros.planning.lattice_search import (
    MAX_LATTICE_SLOTS,
    _timed,
    lattice_candidates,
    lattice_of,
    lattice_slots,
    prepare_lattice,
)
from prfi_ros.planning.refine import path_times, paths_feasible, sampled_keys

RATE_MBPS = 190.0


@pytest.fixture(scope="module")
def worker() -> Worker:
    return Worker(ExperimentConfig(figure="fig4", points=(RATE_MBPS,), mc=4, seed=0))


def _request(worker: Worker, i: int, planner: str) -> tuple[PlanRequest, Draw]:
    seed, d = worker.draw(RATE_MBPS, i)
    return draw_request(d, seed, RATE_MBPS * 1e6, planner=planner), d


def test_lattice_points_are_in_fbar_and_edges_clear(worker: Worker) -> None:
    planner = worker.planner
    scene = planner.scene
    lat = lattice_of(planner.prepared, 5.0)
    assert lat.points.shape[0] > 100
    assert np.all(scene.in_flight_region(lat.points))
    g = lat.graph.tocoo()
    assert g.nnz > 0
    a, b = lat.points[g.row], lat.points[g.col]
    assert not np.any(scene.segments_blocked_flight(a, b))
    np.testing.assert_allclose(g.data, np.linalg.norm(b - a, axis=1))
    assert np.all(np.linalg.norm(b - a, axis=1) <= 5.0 * math.sqrt(3) + 1e-9)
    # below F̄: in free space, under the minimum fly height
    assert lat.low.shape[0] > 0
    assert np.all(scene.in_free_space(lat.low))
    assert np.all(lat.low[:, 2] < scene.min_fly_height)


def test_own_paths_are_timed_exactly_by_eq5() -> None:
    v = 2.5
    p1 = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 10.0]])
    p2 = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 10.0], [20.0, 0.0, 10.0], [20.0, 15.0, 10.0]])
    free = _timed([p1, p2], v, lockstep=False)
    t = path_times(free, v)
    # UAV-1 arrives after 10 m, UAV-2 after 45 m, each at v_max; nobody faster than v_max
    assert t[-1] == pytest.approx(45.0 / v)
    i1 = int(np.argmax(np.all(np.isclose(free[:, 0], p1[-1]), axis=1)))
    assert t[i1] == pytest.approx(10.0 / v)
    step = np.linalg.norm(np.diff(free, axis=0), axis=2) / np.diff(t)[:, None]
    assert np.all(step <= v * (1 + 1e-9))
    locked = _timed([p1, p2], v, lockstep=True)
    tl = path_times(locked, v)
    assert tl[-1] == pytest.approx(45.0 / v)
    np.testing.assert_allclose(locked[-1], [p1[-1], p2[-1]])
    # in lockstep UAV-1 arrives only at the end
    assert not np.allclose(locked[-2, 0], p1[-1])


def test_candidates_of_a_high_rate_draw_pass_the_edge_check(worker: Worker) -> None:
    planner = worker.planner
    req, _ = _request(worker, 1, "prfi")
    prfi = planner.plan(req)
    assert prfi.status == "success"
    ctx = planner.context(planner.validate(req))
    judge = planner.evaluation_channel
    cands = lattice_candidates(ctx, 2.5, prfi.connection_time_s, judge)
    assert cands
    for c in cands:
        np.testing.assert_allclose(c[0], ctx.starts)
    ok = paths_feasible(ctx, cands)
    assert np.any(ok)
    keys = sampled_keys(ctx, [cands[i] for i in np.nonzero(ok)[0]], 0.1, judge)
    # some checked candidate connects sooner than PRFI's plan
    assert min(k[0] for k in keys) < prfi.connection_time_s


def test_search_makes_prfi_plus_sooner_and_stays_valid(worker: Worker) -> None:
    base = worker.planner
    off = Planner(base.scene, base.radio, paper_settings(refine_lattice_m=0.0))
    off.prepare()
    scene = base.scene
    gained = 0
    for i in range(4):
        req, d = _request(worker, i, "prfi_plus")
        with_search = base.plan(req)
        without = off.plan(req)
        assert with_search.status == without.status
        if with_search.status != "success":
            continue
        prfi = base.plan(_request(worker, i, "prfi")[0])
        assert with_search.connection_time_s <= prfi.connection_time_s + 1e-9
        gained += with_search.connection_time_s < without.connection_time_s - 1e-6
        for channel in (base.planning_channel, base.evaluation_channel):
            ev = evaluate(
                with_search.trajectories, channel, d.bs, d.ue, req.rate_bps, 1e3, 2.5, 0.02, scene
            )
            assert ev.feasible_rates and ev.speed_ok and ev.positions_ok, ev.problems
        ends = np.array([tr.positions[-1] for tr in with_search.trajectories])
        assert np.all(scene.in_flight_region(ends))
    assert gained >= 1


def test_bad_lattice_spacing_names_the_field() -> None:
    with pytest.raises(ConfigError) as err:
        paper_settings(refine_lattice_m=-1.0)
    assert err.value.field == "refine_lattice_m"


def test_no_lattice_is_built_for_a_city_sized_grid(worker: Worker) -> None:
    planner = worker.planner
    req, _ = _request(worker, 1, "prfi")
    ctx = planner.context(planner.validate(req))
    fine = 0.25  # 400 × 400 × 280 slots over the paper city: above the cap
    assert lattice_slots(planner.scene, fine) > MAX_LATTICE_SLOTS
    assert lattice_of(planner.prepared, fine) is None
    assert lattice_candidates(ctx, fine, 30.0, planner.evaluation_channel) == []


def test_preparation_builds_the_lattice_when_prfi_plus_is_named(worker: Worker) -> None:
    """The planner node prepares for its default planner at start-up: with prfi_plus its
    first request does not build the lattice; other planners do not pay for it."""
    scene, radio = worker.planner.scene, worker.planner.radio
    spacing = worker.planner.settings.refine_lattice_m
    plain = Planner(scene, radio)
    plain.prepare(["prfi", "benchmark2"])
    assert prepare_lattice(plain.prepared, spacing)  # it was not built: built now
    plus = Planner(scene, radio)
    plus.prepare(["prfi_plus"])
    assert not prepare_lattice(plus.prepared, spacing)  # built by preparation
    # named later (the node's planner parameter changed): built then, once, and counted
    later = Planner(scene, radio)
    before = later.prepare()
    after = later.prepare(["prfi_plus"])
    assert after > before and later.prepare(["prfi_plus"]) == after
    assert not prepare_lattice(later.prepared, spacing)


def test_one_relay_prfi_plus_is_sooner_and_valid() -> None:
    w = Worker(ExperimentConfig(figure="fig4", points=(150.0,), mc=3, seed=3))
    planner = w.planner
    scene = planner.scene
    for i in (1, 2):
        seed, d = w.draw(150.0, i)
        prfi = planner.plan(draw_request(d, seed, 150e6, relays=1, planner="prfi"))
        plus = planner.plan(draw_request(d, seed, 150e6, relays=1, planner="prfi_plus"))
        assert prfi.status == plus.status == "success"
        assert plus.connection_time_s < prfi.connection_time_s
        for channel in (planner.planning_channel, planner.evaluation_channel):
            ev = evaluate(plus.trajectories, channel, d.bs, d.ue, 150e6, 1e3, 2.5, 0.02, scene)
            assert ev.feasible_rates and ev.speed_ok and ev.positions_ok, ev.problems
