"""PRFI with K = 1 … 6 relays on the paper city: valid plans in continuous time, the chain's
feasible initialisation (each UAV-j serving the ones above it), its sets and its samples."""

from __future__ import annotations

import numpy as np
import pytest

from prfi_ros.planning import (
    FreeSpaceLosChannel,
    Planner,
    PlanRequest,
    load_radio_profile,
    load_scene,
)
from prfi_ros.planning.feasible_init import feasible_initialization
from prfi_ros.planning.plan_types import MAX_RELAYS, Deadline
from prfi_ros.planning.rates import hop_capacities
from prfi_ros.planning.relay_chain import chain_sets
from prfi_ros.planning.sampling import sample_around_path, sampling_sets

#: BS, UE (m) and rate (bit/s): across the city, and around the middle row of towers.
PAIRS = [
    ((5.0, 5.0, 0.0), (95.0, 95.0, 0.0), 100e6),
    ((91.06, 83.03, 0.0), (5.69, 0.47, 0.0), 140e6),
]


@pytest.fixture(scope="module")
def city():
    planner = Planner(load_scene("paper_city"), load_radio_profile("paper"))
    planner.prepare()
    return planner


def _breakpoints(trajectories):
    """Every waypoint time of any UAV and the CPs there: between two, every UAV flies straight."""
    times = np.unique(np.concatenate([tr.times for tr in trajectories]))
    return times, np.stack([tr.position_at(times) for tr in trajectories], axis=1)


@pytest.mark.parametrize("pair", PAIRS, ids=["diagonal", "towers"])
@pytest.mark.parametrize("relays", range(1, MAX_RELAYS + 1))
def test_k_relay_plans_are_valid_in_continuous_time(city, relays, pair):
    bs, ue, rate = pair
    if relays == 1 and rate > 100e6:
        rate = 60e6  # one relay cannot carry 140 Mbit/s here
    req = PlanRequest(bs=bs, ue=ue, rate_bps=rate, relays=relays, seed=relays)
    res = city.plan(req)
    assert res.status == "success", res.message
    assert len(res.trajectories) == relays and res.relays == relays
    valid = city.validate(req)
    los = FreeSpaceLosChannel(city.scene, city.radio)
    ev = city.evaluate(res.trajectories, valid, channel=los)
    # on the model PRFI plans with: r_k >= r_CC at every sample, speeds, F̄, and it connects
    assert ev.valid, ev.problems
    assert ev.max_speed_mps <= valid.v_max_mps * (1 + 1e-9)
    # continuous time: between breakpoints every UAV flies straight; the exact swept-LOS
    # check of every hop along every piece, and the rates of eqs. (1)–(2) at every breakpoint
    ctx = city.context(valid)
    times, cps = _breakpoints(res.trajectories)
    assert np.all(ctx.edges_feasible(cps[:-1], cps[1:]))
    caps = hop_capacities(los, valid.bs, cps, valid.ue)
    thr = ctx.thr_feasible
    assert np.all(caps[:, :relays] >= thr[:relays] * (1 - 1e-12))
    assert np.all(caps[-1] >= ctx.thr_connect * (1 - 1e-12))  # the last CP serves the UE
    assert np.isfinite(ev.connection_time_s) and ev.connection_time_s <= times[-1] + 1e-9


@pytest.mark.parametrize("relays", [3, 4])
def test_chain_initialisation_serves_each_uav_from_the_one_below(city, relays):
    """UAV-K runs through its tentative path in order (waiting at some waypoints); every UAV
    steps between 26-neighbours of F̄_G or stays; UAV-j ∈ A_j serves UAV-(j+1) with
    (K − j)·r_CC at every waypoint, and the last CP connects."""
    bs, ue, rate = PAIRS[1]
    ctx = city.context(city.validate(PlanRequest(bs=bs, ue=ue, rate_bps=rate, relays=relays)))
    init = feasible_initialization(ctx, Deadline(None))
    sets = chain_sets(ctx)
    nodes = init.nodes[1:]  # row 0: every relay at the take-off
    assert nodes.shape[1] == relays
    assert np.array_equal(nodes[0], init.takeoffs)
    last = nodes[:, -1]
    assert np.array_equal(last[np.r_[True, last[1:] != last[:-1]]], init.tentative_path)
    grid = city.grid
    for j in range(relays):
        assert np.all(np.abs(np.diff(grid.index3[nodes[:, j]], axis=0)) <= 1)
        assert np.all(sets.allowed[j][nodes[:, j]])
    assert np.all(ctx.c_bs[nodes[:, 0]] >= relays * ctx.r_cc_bps)
    for j in range(1, relays):
        cap = ctx.pair_capacities(nodes[:, j - 1], nodes[:, j])
        assert np.all(cap >= ctx.thr_feasible[j])
    assert ctx.is_destination(init.nodes[-1:])[0]
    assert sets.final[nodes[-1, -1]]
    assert np.all(ctx.edges_feasible(init.configs[:-1], init.configs[1:]))


def test_chain_sets_for_two_relays_are_the_papers(city):
    """A₁ = R(q_BS, 2r_CC), A₂ = N₂, B₁ = R(q_BS, 2r_CC + r), D₂ ⊂ N₂ ∩ R(q_UE, r)."""
    bs, ue, rate = PAIRS[0]
    ctx = city.context(city.validate(PlanRequest(bs=bs, ue=ue, rate_bps=rate)))
    sets = chain_sets(ctx)
    rcc = ctx.r_cc_bps
    assert np.array_equal(sets.allowed[0], ctx.c_bs >= 2 * rcc)
    assert np.array_equal(sets.allowed[1], ctx.n2)
    assert np.array_equal(sets.dest[0], ctx.c_bs >= 2 * rcc + rate)
    pts, los = city.grid.points, city.planning_channel
    b1 = pts[ctx.c_bs >= 2 * rcc + rate]
    d2 = np.array([np.any(los.capacity(b1, q) >= rcc + rate) for q in pts])
    assert np.array_equal(sets.final, d2 & (ctx.c_ue_near >= rate) & ctx.n2)


def test_k_relay_samples_keep_every_hop_of_the_chain(city):
    """Three relays: q̃_k ∈ A_k, and c(q̃_{k−1}, q̃_k) >= (K − k + 1)·r_CC for k = 2, 3."""
    bs, ue, rate = PAIRS[1]
    ctx = city.context(city.validate(PlanRequest(bs=bs, ue=ue, rate_bps=rate, relays=3)))
    init = feasible_initialization(ctx, Deadline(None))
    samples, stats = sample_around_path(
        ctx, init.configs, 500, np.random.default_rng(5), Deadline(None)
    )
    n_tilde = init.configs.shape[0]
    assert samples.shape == (n_tilde * (500 // n_tilde), 3)
    sets = sampling_sets(ctx)
    assert [s.size for s in sets] == stats.set_sizes
    for k in range(3):
        assert np.all(np.isin(samples[:, k], sets[k]))
    for k in (1, 2):
        cap = ctx.pair_capacities(samples[:, k - 1], samples[:, k])
        assert np.all(cap >= ctx.thr_feasible[k])
    assert len({tuple(s) for s in samples.tolist()}) > 0.5 * samples.shape[0]


@pytest.mark.parametrize("relays", [0, 7, -2])
def test_a_relay_count_out_of_range_names_the_field(city, relays):
    res = city.plan(PlanRequest(bs=(5, 5, 0), ue=(95, 95, 0), rate_bps=1e8, relays=relays))
    assert res.error_code.name == "UNSUPPORTED_RELAY_COUNT" and res.field == "relays"
    assert f"not {relays}" in res.message and "1, 2, 3, 4, 5, 6" in res.message
