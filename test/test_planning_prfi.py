"""PRFI (Algorithm 1) and plain PR on real scenes: validity, guarantees and special cases."""

import math
import time

import numpy as np
import pytest
from scipy.stats import chisquare

from prfi_ros.experiments.draws import draw_below_rate
from prfi_ros.planning import (
    FreeSpaceLosChannel,
    GridSpec,
    Planner,
    PlannerSettings,
    PlanRequest,
    Scene,
    Trajectory,
    evaluate,
    load_radio_profile,
    load_scene,
    relay_rates,
    sampling,
    trajectories_from_configs,
    waypoint_times,
)
from prfi_ros.planning.feasible_init import _lift_path, feasible_initialization
from prfi_ros.planning.plan_types import Deadline
from prfi_ros.planning.sampling import sample_around_path, sampling_sets


@pytest.fixture(scope="module")
def radio():
    return load_radio_profile("paper")


@pytest.fixture(scope="module")
def city(radio):
    planner = Planner(load_scene("paper_city"), radio)
    planner.prepare()
    return planner


def _valid_on(planner, result, request, channel):
    valid = planner.validate(request)
    return planner.evaluate(result.trajectories, valid, channel=channel)


CASES = [(100e6, 11), (100e6, 12), (140e6, 13), (160e6, 14), (50e6, 15), (180e6, 16)]


@pytest.mark.parametrize(("rate", "seed"), CASES)
def test_prfi_is_valid_on_its_model_and_never_worse_than_its_initialisation(
    city, radio, rate, seed
):
    scene = city.scene
    los = FreeSpaceLosChannel(scene, radio)
    rng = np.random.default_rng(seed)
    d = draw_below_rate(rng, city.evaluation_channel, rate)
    bs, ue = d.bs, d.ue
    req = PlanRequest(bs=bs.tolist(), ue=ue.tolist(), rate_bps=rate, seed=seed)
    res = city.plan(req)
    assert res.ok, res.message  # every case is reachable on the grid
    ev = _valid_on(city, res, req, los)
    assert ev.valid, ev.problems
    assert ev.connection_time_s <= res.planned_cost_s + 1e-9
    assert res.planned_cost_s <= res.initial_cost_s + 1e-9
    # T_W^V itself, rebuilt and judged here: a valid trajectory on the LOS model, and PRFI
    # connects no later than T_W^V reaches its first waypoint that serves the UE (eq. 5)
    valid = city.validate(req)
    init = feasible_initialization(city.context(valid), Deadline(None))
    init_trajs = trajectories_from_configs(init.configs, valid.v_max_mps)
    init_ev = city.evaluate(init_trajs, valid, channel=los)
    assert init_ev.valid, init_ev.problems
    _, r_ue = relay_rates(los, bs, init.configs, ue, valid.r_cc_bps)
    first = int(np.argmax(r_ue >= rate * (1 - 1e-9)))
    assert r_ue[first] >= rate * (1 - 1e-9)
    t_init = waypoint_times(init.configs, valid.v_max_mps)[first]
    assert res.initial_cost_s == pytest.approx(t_init)
    assert ev.connection_time_s <= t_init + 1e-9
    # and it stays valid when judged on the tomographic channel, as in the paper
    assert _valid_on(city, res, req, city.evaluation_channel).valid
    assert res.connection_time_s <= ev.connection_time_s + 1e-9
    # trajectories start at the BS and share the eq. (5) timing
    for tr in res.trajectories:
        assert np.allclose(tr.positions[0], bs)
        assert np.allclose(tr.times, res.trajectories[0].times)


def test_prfi_succeeds_on_every_paper_draw_at_100_mbps(city):
    rng = np.random.default_rng(99)
    for i in range(8):
        d = draw_below_rate(rng, city.evaluation_channel, 100e6)
        bs, ue = d.bs, d.ue
        res = city.plan(PlanRequest(bs=bs.tolist(), ue=ue.tolist(), rate_bps=100e6, seed=i))
        assert res.ok, res.message
        assert 0 <= res.connection_time_s < 60


def test_prfi_is_deterministic_given_a_seed(city):
    req = PlanRequest(bs=(5, 30, 0), ue=(95, 62, 0), rate_bps=120e6, seed=42)
    a, b = city.plan(req), city.plan(req)
    assert a.to_json_dict()["trajectories"] == b.to_json_dict()["trajectories"]
    c = city.plan(PlanRequest(bs=(5, 30, 0), ue=(95, 62, 0), rate_bps=120e6, seed=43))
    assert c.ok


def test_plain_pr_plans_valid_trajectories_for_several_relay_counts(city, radio):
    los = FreeSpaceLosChannel(city.scene, radio)
    for k in (1, 2, 3):
        req = PlanRequest(
            bs=(5, 5, 0), ue=(60, 60, 0), rate_bps=60e6, relays=k, planner="prm", seed=3
        )
        res = city.plan(req)
        assert res.ok, res.message
        assert len(res.trajectories) == k
        assert _valid_on(city, res, req, los).valid


def test_prfi_with_one_relay(city, radio):
    req = PlanRequest(bs=(5, 5, 0), ue=(30, 60, 0), rate_bps=100e6, relays=1, seed=2)
    res = city.plan(req)
    assert res.ok, res.message
    assert len(res.trajectories) == 1
    assert _valid_on(city, res, req, FreeSpaceLosChannel(city.scene, radio)).valid


def test_proposition_1_construction_and_prfi_within_its_bound(city, radio):
    """Prop. 1: h < min(z_UE + c⁻¹(r), z_BS + c⁻¹(r + 2r_CC)), d <= c⁻¹(r + r_CC)."""
    scene = city.scene
    los = FreeSpaceLosChannel(scene, radio)
    rcc, v = 1e3, 2.5
    rate = float(radio.capacity_bps(60.0))  # c⁻¹(rate) = 60 m, so z = 60 m < 70 m
    z = min(0 + radio.max_distance_m(rate), 0 + radio.max_distance_m(rate + 2 * rcc))
    h = scene.tallest_obstacle_m
    rng = np.random.default_rng(5)
    checked = 0
    while checked < 4:
        draw = draw_below_rate(rng, city.evaluation_channel, rate)
        bs, ue = draw.bs, draw.ue
        d = float(np.hypot(*(ue - bs)[:2]))
        if d > radio.max_distance_m(rate + rcc):
            continue
        assert h < z <= scene.max_fly_height
        # the proposition's trajectory: UAV-1 climbs to q1; UAV-2 climbs, then flies to q2
        q1 = np.array([bs[0], bs[1], z])
        q2 = np.array([ue[0], ue[1], z])
        t1 = (z - bs[2]) / v
        traj = [
            Trajectory([0.0, t1], [bs, q1]),
            Trajectory([0.0, t1, t1 + d / v], [bs, q1, q2]),
        ]
        ev = evaluate(traj, los, bs, ue, rate, rcc, v)
        assert ev.valid, ev.problems
        bound = (z - bs[2] + d) / v
        assert ev.connection_time_s <= bound + 1e-9
        res = city.plan(PlanRequest(bs=bs.tolist(), ue=ue.tolist(), rate_bps=rate, seed=checked))
        assert res.ok, res.message
        planned = _valid_on(city, res, PlanRequest(bs=bs, ue=ue, rate_bps=rate), los)
        assert planned.valid
        assert planned.connection_time_s <= bound
        checked += 1


def test_single_element_sampling_case(city, radio):
    """R(q_BS, 2 r_CC) holds one grid point: UAV-1's samples are that point."""
    c = lambda d: float(radio.capacity_bps(d))  # noqa: E731
    d_nearest = math.sqrt(1 + 1 + 17.5**2)  # BS (1, 1, 0) to grid point (0, 0, 17.5)
    r_cc = c(18.3) / 2  # only points closer than 18.3 m get 2 r_CC from the BS
    rate = 0.8 * (c(d_nearest) - c(18.3))
    req = PlanRequest(bs=(1, 1, 0), ue=(60, 30, 0), rate_bps=rate, r_cc_bps=r_cc, seed=0)
    res = city.plan(req)
    assert res.ok, res.message
    assert res.diagnostics["single_element_uavs"] == [1]
    assert res.diagnostics["sampling_set_sizes"][0] == 1
    assert res.diagnostics["samples"] > 0
    assert _valid_on(city, res, req, FreeSpaceLosChannel(city.scene, radio)).valid


def test_lifting_case(radio):
    """In downtown, UAV-1 cannot follow UAV-2's tentative path until it is lifted."""
    planner = Planner(load_scene("downtown"), radio)
    req = PlanRequest(bs=(150.1, 115.3, 0), ue=(115.3, 311.8, 0), rate_bps=100e6, seed=0)
    res = planner.plan(req)
    assert res.ok, res.message
    assert res.diagnostics["lifts"] >= 1
    assert res.planned_cost_s <= res.initial_cost_s + 1e-9
    los = FreeSpaceLosChannel(planner.scene, radio)
    assert _valid_on(planner, res, req, los).valid
    # h_max is the lowest grid level over all towers
    levels = planner.grid.axes[2]
    assert planner.grid.h_max > planner.scene.tallest_obstacle_m
    assert not np.any((levels > planner.scene.tallest_obstacle_m) & (levels < planner.grid.h_max))
    # T_W^V's UAV-2 path is the lifted one: it starts and ends where the tentative path did
    valid = planner.validate(req)
    init = feasible_initialization(planner.context(valid), Deadline(None))
    assert init.lifts == res.diagnostics["lifts"]
    assert init.tentative_path[0] == init.takeoffs[1]
    assert init.nodes[-1, 1] == init.tentative_path[-1]


def test_lifting_rule_with_h_max(city):
    """L(q) = q + δz if z + δz <= h_max else q; lifted path q[0], L(q[0]), …, L(q[N-1]), q[N-1]."""
    grid = city.grid
    assert grid.h_max == pytest.approx(43.75)  # lowest of 8.75·k above the 40 m buildings
    dz = grid.spacing[2]
    # a straight row of grid points at 17.5 m between the first two rows of buildings
    row = [grid.nearest([[25.0, y, 17.5]])[0] for y in (0.0, 100 / 12, 200 / 12, 300 / 12)]
    path = np.asarray(row)
    assert np.allclose(grid.points[path, 2], 17.5)
    ctx = city.context(city.validate(PlanRequest(bs=(5, 5, 0), ue=(95, 95, 0), rate_bps=1e8)))
    lifted = _lift_path(ctx, path)
    pts = grid.points[lifted]
    assert lifted[0] == path[0] and lifted[-1] == path[-1]  # start and end appended
    assert np.allclose(pts[1:-1, 2], 17.5 + dz)  # every waypoint one level up
    assert np.allclose(pts[1:-1, :2], grid.points[path, :2])
    # repeated lifts climb to h_max and stop there: (43.75 − 17.5) / 8.75 = 3 lifts
    for _ in range(3):
        path, before = _lift_path(ctx, path), path
        assert not np.array_equal(path, before)
    # the row now runs at h_max, reached by a climb at the start and left by a descent
    z = grid.points[path, 2]
    assert np.allclose(z, [17.5, 26.25, 35.0, 43.75, 43.75, 43.75, 43.75, 35.0, 26.25, 17.5])
    assert np.allclose(grid.points[path[3:7], :2], grid.points[row, :2])
    assert np.array_equal(_lift_path(ctx, path), path)  # a fourth lift changes nothing
    # a point above h_max is neither lifted nor lowered
    high = grid.nearest([[25.0, 0.0, 52.5]])
    assert grid.points[high[0], 2] == pytest.approx(52.5)
    assert np.array_equal(grid.lift(high), high)


def test_time_budget_is_honoured(city):
    res = city.plan(PlanRequest(bs=(5, 5, 0), ue=(95, 95, 0), rate_bps=100e6, time_budget_s=1e-6))
    assert res.error_code.name == "TIMEOUT" and res.field == "time_budget_s"
    assert res.planning_time_s < 1.0
    ok = city.plan(PlanRequest(bs=(5, 5, 0), ue=(95, 95, 0), rate_bps=100e6, time_budget_s=30))
    assert ok.ok


def test_larger_sample_count_and_time_weights_still_valid(radio):
    settings = PlannerSettings(n_samples=1500, neighbours=30, extended_graph_weights="time")
    planner = Planner(load_scene("paper_city"), radio, settings)
    req = PlanRequest(bs=(30, 95, 0), ue=(60, 5, 0), rate_bps=150e6, seed=4)
    res = planner.plan(req)
    assert res.ok, res.message
    assert _valid_on(planner, res, req, FreeSpaceLosChannel(planner.scene, radio)).valid
    assert res.planned_cost_s <= res.initial_cost_s + 1e-9


def test_time_budget_is_honoured_inside_a_large_roadmap(city):
    """With C = 10 000 the nearest-neighbour stage alone takes seconds; the budget stops it."""
    big = Planner(city.scene, city.radio, PlannerSettings(n_samples=10_000))
    big.prepare()
    started = time.monotonic()
    res = big.plan(
        PlanRequest(bs=(5, 5, 0), ue=(95, 95, 0), rate_bps=100e6, time_budget_s=0.05, seed=1)
    )
    elapsed = time.monotonic() - started
    assert res.error_code.name == "TIMEOUT", res.message
    # Stopped within one chunk of the kNN stage, not after the whole roadmap (seconds).
    assert elapsed < 1.5, elapsed


def test_planning_on_the_tomographic_channel_is_valid_there(radio):
    scene = load_scene("paper_city")
    planner = Planner(scene, radio, PlannerSettings(planning_channel="tomographic"))
    rng = np.random.default_rng(6)
    for i in range(3):
        d = draw_below_rate(rng, planner.evaluation_channel, 160e6)
        req = PlanRequest(bs=d.bs.tolist(), ue=d.ue.tolist(), rate_bps=160e6, seed=i)
        res = planner.plan(req)
        assert res.ok, res.message
        ev = planner.evaluate(res.trajectories, planner.validate(req))
        assert ev.valid, ev.problems


def test_direct_link_is_decided_on_the_planning_channel(city, radio):
    """The relays stay at the BS exactly when the planning (LOS) model says the BS suffices.

    Out of LOS, with a tomographic direct rate above the requirement, PRFI (planning on
    LOS, as in the paper) still flies; judged on the tomographic channel its T_c is 0.
    """
    los, tomo = FreeSpaceLosChannel(city.scene, radio), city.evaluation_channel
    rate = 160e6
    # in line of sight, 25 m apart along x = 5 m (the buildings start at x = 10 m)
    bs, ue = np.array([5.0, 5.0, 0.0]), np.array([5.0, 30.0, 0.0])
    assert float(los.capacity(bs, ue)[0]) >= rate
    res = city.plan(PlanRequest(bs=bs.tolist(), ue=ue.tolist(), rate_bps=rate, seed=1))
    assert res.ok and res.diagnostics["direct_link"]
    assert res.connection_time_s == 0.0 and res.planned_cost_s == 0.0
    for tr in res.trajectories:
        assert tr.positions.shape == (1, 3) and np.allclose(tr.positions[0], bs)
    # 25 m apart across a corner of building [70, 85] × [40, 50]: no LOS, 5.3 dB absorbed
    bs, ue = np.array([89.17, 58.52, 0.0]), np.array([81.77, 34.64, 0.0])
    assert float(los.capacity(bs, ue)[0]) == 0.0
    assert float(tomo.capacity(bs, ue)[0]) >= rate
    req = PlanRequest(bs=bs.tolist(), ue=ue.tolist(), rate_bps=rate, seed=1)
    res = city.plan(req)
    assert res.ok, res.message
    assert not res.diagnostics.get("direct_link")
    assert res.planned_cost_s > 0  # the relays fly to a destination of the LOS model
    assert res.connection_time_s == 0.0  # ... but the tomographic rate is met at t = 0
    assert res.ue_rate_bps >= rate
    assert _valid_on(city, res, req, los).valid
    # planning on the tomographic model, the BS suffices and the relays stay there
    tomo_planner = Planner(city.scene, radio, PlannerSettings(planning_channel="tomographic"))
    res = tomo_planner.plan(req)
    assert res.ok and res.diagnostics["direct_link"] and res.connection_time_s == 0.0


@pytest.mark.parametrize("draws", ["cumulative", "blocks"])
def test_sampling_draws_in_proportion_to_inverse_distance(radio, draws, monkeypatch):
    """Sec. III-B: q̃_k from its set minus {q_k}, with probability ∝ 1/‖q̃_k − q_k‖.

    An open scene, so no pair is rejected and each UAV's marginal is exactly that law;
    drawn from the cumulative weights (small sets) or by rejection over blocks (large ones).
    """
    if draws == "blocks":
        monkeypatch.setattr(sampling, "BLOCK_DRAWS_MIN_POINTS", 0)
    scene = Scene(
        region_lo=(0, 0, 0),
        region_hi=(50, 50, 30),
        min_fly_height=5,
        max_fly_height=30,
        grid=GridSpec(counts=(6, 6, 4)),
    )
    planner = Planner(scene, radio)
    ctx = planner.context(planner.validate(PlanRequest(bs=(1, 1, 0), ue=(45, 45, 0), rate_bps=1e9)))
    grid = planner.grid
    assert [s.size for s in sampling_sets(ctx)] == [grid.n_points] * 2
    own = (5, 40)
    samples, stats = sample_around_path(
        ctx, grid.points[[list(own)]], 30_000, np.random.default_rng(0), Deadline(None)
    )
    assert samples.shape == (30_000, 2) and stats.accepted == 30_000
    for k, q in enumerate(own):
        count = np.bincount(samples[:, k], minlength=grid.n_points)
        assert count[q] == 0  # the CP's own position is excluded
        d = np.linalg.norm(grid.points - grid.points[q], axis=1)
        others = d > 0
        inverse = 1 / d[others]
        expected = inverse / inverse.sum() * count.sum()
        assert chisquare(count[others], expected).pvalue > 0.01
        # the test can tell: a uniform or a 1/d² law is rejected outright
        for law in (np.ones_like(inverse), inverse**2):
            assert chisquare(count[others], law / law.sum() * count.sum()).pvalue < 1e-9


def test_sampling_counts_and_sets_around_t_w_v(city):
    """⌊C/Ñ⌋ CPs per CP of T_W^V; q̃₁ ∈ R(q_BS, 2r_CC), q̃₂ ∈ N₂, q̃₂ ∈ R(q̃₁, r_CC)."""
    req = PlanRequest(bs=(5, 30, 0), ue=(95, 62, 0), rate_bps=120e6, seed=3)
    ctx = city.context(city.validate(req))
    init = feasible_initialization(ctx, Deadline(None))
    n_tilde = init.configs.shape[0]
    samples, _ = sample_around_path(
        ctx, init.configs, 500, np.random.default_rng(3), Deadline(None)
    )
    assert samples.shape == (n_tilde * (500 // n_tilde), 2)
    rcc = ctx.r_cc_bps
    r_bs = ctx.c_bs >= 2 * rcc
    pts, los = city.grid.points, city.planning_channel
    n2 = np.array([np.any(los.capacity(pts[r_bs], q) >= rcc) for q in pts])
    assert np.all(r_bs[samples[:, 0]]) and np.all(n2[samples[:, 1]])
    assert np.all(los.capacity(pts[samples[:, 0]], pts[samples[:, 1]]) >= rcc)
    assert len({tuple(s) for s in samples.tolist()}) > 0.5 * samples.shape[0]


def test_uav1_path_through_the_extended_graph_lets_uav2_wait(city, radio):
    """Eq. (4): UAV-1 moves to an adjacent grid point (or stays) at every step, UAV-2 either
    advances one waypoint of its tentative path or waits; N₁[n] throughout, D₁ at the end."""
    rate = 140e6
    req = PlanRequest(bs=(91.06, 83.03, 0), ue=(5.69, 0.47, 0), rate_bps=rate)
    valid = city.validate(req)
    ctx = city.context(valid)
    init = feasible_initialization(ctx, Deadline(None))
    q1, q2 = init.nodes[1:, 0], init.nodes[1:, 1]  # row 0 is the BS
    # UAV-2 runs through its tentative path in order, waiting at some waypoints
    advances = q2[1:] != q2[:-1]
    assert np.array_equal(q2[np.r_[True, advances]], init.tentative_path)
    waits = ~advances & (q1[1:] != q1[:-1])
    assert np.any(waits), "this case needs UAV-2 to wait while UAV-1 repositions"
    # UAV-1 steps between 26-neighbours of F̄_G (or stays)
    step = np.abs(city.grid.index3[q1[1:]] - city.grid.index3[q1[:-1]])
    assert np.all(step <= 1)
    # N₁[n] = R(q_BS, 2r_CC) ∩ R(q₂[n], r_CC) throughout, D₁ when UAV-2 arrives
    rcc = valid.r_cc_bps
    pts, los = city.grid.points, city.planning_channel
    assert np.all(ctx.c_bs[q1] >= 2 * rcc) and np.all(los.capacity(pts[q1], pts[q2]) >= rcc)
    assert ctx.c_bs[q1[-1]] >= 2 * rcc + rate
    assert los.capacity(pts[q1[-1]], pts[q2[-1]])[0] >= rcc + rate
    assert ctx.c_ue[q2[-1]] >= rate
    # and T_W^V is a valid trajectory in continuous time on the LOS model
    trajs = trajectories_from_configs(init.configs, valid.v_max_mps)
    ev = city.evaluate(trajs, valid, channel=FreeSpaceLosChannel(city.scene, radio))
    assert ev.valid, ev.problems
