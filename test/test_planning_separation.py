"""Take-off ring, minimum separation in continuous time, and plans from the air.

The closest approach of two timed piecewise-linear trajectories is computed exactly per
common time interval; hypothesis checks it against dense sampling (never above the
sampled minimum, and within the sampling's reach of it). Plans on the paper city with the
ring and a 5 m separation keep it at every time, start where the request says, and a plan
can start from a configuration in the air taken from another plan in flight.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from prfi_ros.planning import (
    RING_TAKEOFF,
    ErrorCode,
    Planner,
    PlannerSettings,
    PlanRequest,
    Trajectory,
    closest_approach,
    load_radio_profile,
    load_scene,
)
from prfi_ros.planning.separation import (
    config_min_distance,
    configs_separated,
    edge_min_distance,
    edges_separated,
    start_separation,
)
from prfi_ros.planning.takeoff import free_takeoff, ring_offsets, takeoff_ring

coord = st.floats(-50, 50, allow_nan=False)
point = st.tuples(coord, coord, coord)


@settings(max_examples=100, deadline=None)
@given(st.integers(2, 5), st.lists(point, min_size=10, max_size=10))
def test_edge_closest_approach_is_exact_against_dense_sampling(k, pts):
    """Never above any sampled distance, and within the samples' reach of their minimum."""
    p = np.asarray(pts, dtype=float)
    a, b = p[:k][None], p[5 : 5 + k][None]
    exact = float(edge_min_distance(a, b)[0])
    s = np.linspace(0.0, 1.0, 4001)[:, None, None]
    sampled = float(config_min_distance((1 - s) * a + s * b).min())
    # between two samples a pair's separation changes by at most the step times its rate
    rate = float(np.linalg.norm((b - a)[:, :, None] - (b - a)[:, None, :], axis=-1).max())
    assert exact <= sampled + 1e-9
    assert sampled - exact <= rate / 4000 + 1e-9


# legs of 0.1–5 s (a zero-length leg would be a jump, which no planner flies)
timed = st.lists(st.tuples(st.floats(0.1, 5.0), point), min_size=1, max_size=5)


def _trajectory(legs) -> Trajectory:
    times = np.cumsum([dt for dt, _ in legs])
    return Trajectory(times, np.asarray([p for _, p in legs], dtype=float))


@settings(max_examples=100, deadline=None)
@given(st.lists(timed, min_size=2, max_size=4))
def test_trajectory_closest_approach_is_exact_against_dense_sampling(legs):
    """Trajectories with their own waypoint times (hover before and after), any K."""
    trajs = [_trajectory(x) for x in legs]
    c = closest_approach(trajs)
    t_end = max(tr.duration_s for tr in trajs)
    t = np.linspace(0.0, t_end + 1.0, 8001)
    pos = np.stack([tr.position_at(t) for tr in trajs], axis=1)
    sampled = config_min_distance(pos)
    assert c.distance_m <= float(sampled.min()) + 1e-9
    # the reported time and pair really are that close
    i, j = c.uavs
    at = np.linalg.norm(trajs[i].position_at(c.time_s) - trajs[j].position_at(c.time_s))
    assert at == pytest.approx(c.distance_m, abs=1e-6)
    speeds = [tr.leg_speeds() for tr in trajs]
    vmax = max((float(v.max()) if v.size else 0.0) for v in speeds)
    step = (t_end + 1.0) / 8000
    assert float(sampled.min()) - c.distance_m <= 2 * vmax * step + 1e-6


def test_closest_approach_finds_a_crossing_between_waypoints():
    """Two UAVs swapping sides meet half-way: waypoints alone are 10 m apart."""
    a = Trajectory(np.array([0.0, 4.0]), np.array([[0, 0, 20], [10, 0, 20]]))
    b = Trajectory(np.array([0.0, 4.0]), np.array([[10, 0, 20], [0, 0, 20]]))
    c = closest_approach([a, b])
    assert c.distance_m == pytest.approx(0.0, abs=1e-12)
    assert c.time_s == pytest.approx(2.0)
    assert math.isinf(closest_approach([a]).distance_m)


@settings(max_examples=100, deadline=None)
@given(st.integers(2, 6), st.floats(0.5, 20.0), st.floats(-math.pi, math.pi))
def test_ring_neighbours_are_the_spacing_apart_and_face_the_heading(k, spacing, heading):
    off = ring_offsets(k, spacing, heading)
    assert np.allclose(np.linalg.norm(off - np.roll(off, 1, axis=0), axis=1), spacing)
    q = np.concatenate([off, np.zeros((k, 1))], axis=1)[None]
    assert float(config_min_distance(q)[0]) == pytest.approx(spacing)
    assert np.allclose(off.mean(axis=0), 0.0, atol=1e-9)  # centred on the launch point
    # UAV-K is the point farthest along the heading
    along = off @ np.array([math.cos(heading), math.sin(heading)])
    assert int(np.argmax(along)) == k - 1 or np.isclose(along.max(), along[k - 1])


CITY = load_scene("paper_city")


@settings(max_examples=60, deadline=None)
@given(st.integers(2, 6), st.floats(1.0, 15.0), st.floats(0.0, 100.0), st.floats(0.0, 100.0))
def test_ring_points_are_free_in_the_region_and_apart(k, spacing, x, y):
    """Wherever the launch point is (next to or between buildings), the ring is free."""
    launch = np.array([x, y, 0.0])
    if not free_takeoff(launch, CITY)[0]:
        launch = np.array([5.0, 5.0, 0.0])
    ring = takeoff_ring(launch, np.array([95.0, 95.0, 0.0]), k, spacing, CITY)
    assert ring.shape == (k, 3)
    assert np.all(free_takeoff(ring, CITY))
    assert float(config_min_distance(ring[None])[0]) >= spacing - 1e-6
    assert np.allclose(ring[:, 2], 0.0)


def test_ring_next_to_a_building_moves_off_it():
    """A launch point on a building's wall: the ring turns or moves, never into it."""
    launch = np.array([9.9, 15.0, 0.0])  # the footprint [10, 20]² starts 0.1 m away
    ring = takeoff_ring(launch, np.array([95.0, 15.0, 0.0]), 3, 6.0, CITY)
    assert np.all(free_takeoff(ring, CITY))
    assert np.linalg.norm(ring.mean(axis=0) - launch) < 15.0


@pytest.fixture(scope="module")
def ring_city():
    return Planner(CITY, load_radio_profile("paper"), PlannerSettings(**RING_TAKEOFF))


def _assert_separated(res, d):
    c = closest_approach(res.trajectories)
    assert c.distance_m >= d - 1e-6, c
    assert res.min_relay_distance_m == pytest.approx(c.distance_m)


@pytest.mark.parametrize(
    ("planner", "relays", "rate"),
    [
        ("prfi", 2, 100e6),
        ("prfi", 2, 160e6),
        ("prfi", 3, 160e6),
        ("prfi", 4, 120e6),
        ("prfi_plus", 2, 120e6),
        ("prm", 3, 100e6),
    ],
)
def test_plans_from_the_ring_keep_the_separation_at_every_time(ring_city, planner, relays, rate):
    req = PlanRequest(
        bs=(5, 5, 0), ue=(95, 80, 0), rate_bps=rate, relays=relays, planner=planner, seed=3
    )
    res = ring_city.plan(req)
    assert res.ok, res.message
    starts = np.asarray(res.starts)
    assert starts.shape == (relays, 3)
    assert float(config_min_distance(starts[None])[0]) >= 6.0 - 1e-6
    for tr, s in zip(res.trajectories, starts, strict=True):
        assert np.array_equal(tr.positions[0], s)
    _assert_separated(res, 5.0)
    assert res.diagnostics["evaluation_valid"]
    out = res.to_json_dict()
    assert out["starts"] == res.starts and out["min_separation_m"] == 5.0


def test_explicit_take_off_points_are_where_the_trajectories_begin(ring_city):
    pts = [[2.0, 5.0, 0.0], [5.0, 30.0, 0.0]]
    res = ring_city.plan(
        PlanRequest(bs=(5, 5, 0), ue=(95, 95, 0), rate_bps=100e6, seed=1, takeoff_points=pts)
    )
    assert res.ok, res.message
    assert [tr.positions[0].tolist() for tr in res.trajectories] == pts
    _assert_separated(res, 5.0)


def test_a_plan_starts_from_the_relays_in_the_air(ring_city):
    """Replanning in flight: the configuration at t = 6 s of a plan is a new plan's start."""
    first = ring_city.plan(PlanRequest(bs=(5, 5, 0), ue=(95, 80, 0), rate_bps=140e6, seed=2))
    assert first.ok, first.message
    t = min(6.0, 0.5 * first.connection_time_s)
    config = [tr.position_at(t).tolist() for tr in first.trajectories]
    for planner in ("prfi", "prfi_plus"):
        again = ring_city.plan(
            PlanRequest(
                bs=(5, 5, 0),
                ue=(95, 80, 0),
                rate_bps=140e6,
                seed=2,
                planner=planner,
                start_config=config,
            )
        )
        assert again.ok, again.message
        assert again.airborne and again.to_json_dict()["airborne"] is True
        for tr, p in zip(again.trajectories, config, strict=True):
            assert np.array_equal(tr.positions[0], p)
        _assert_separated(again, 5.0)
        # it is already on its way: no later than the rest of the first plan
        assert again.connection_time_s <= first.connection_time_s - t + 1.0


def test_a_start_in_the_air_that_already_serves_the_ue_hovers_there(ring_city):
    res = ring_city.plan(PlanRequest(bs=(5, 5, 0), ue=(95, 80, 0), rate_bps=140e6, seed=2))
    end = [tr.positions[-1].tolist() for tr in res.trajectories]
    again = ring_city.plan(
        PlanRequest(bs=(5, 5, 0), ue=(95, 80, 0), rate_bps=140e6, seed=2, start_config=end)
    )
    assert again.ok and again.connection_time_s == 0.0
    assert [tr.positions.tolist() for tr in again.trajectories] == [[p] for p in end]


def test_a_pair_starting_closer_keeps_its_start_distance_others_the_separation():
    """start_separation: the float itself when every pair starts far enough apart (the
    checks are the plain ones); else a matrix with the close pair's start distance."""
    apart = np.array([[0.0, 0.0, 10.0], [6.0, 0.0, 10.0], [0.0, 6.0, 10.0]])
    assert start_separation(apart, 5.0) == 5.0 and isinstance(start_separation(apart, 5.0), float)
    close = np.array([[0.0, 0.0, 10.0], [4.5, 0.0, 10.0], [0.0, 6.0, 10.0]])
    need = start_separation(close, 5.0)
    assert need[0, 1] == need[1, 0] == pytest.approx(4.5)
    assert need[0, 2] == need[1, 2] == 5.0
    # moving the close pair apart passes; bringing it closer, or UAV-3 within 5 m, does not
    apart_b = close + np.array([[-1.0, 0, 0], [1.0, 0, 0], [0, 0, 0]])
    closer_b = close + np.array([[0.5, 0, 0], [0, 0, 0], [0, 0, 0]])
    third_b = close + np.array([[0, 0, 0], [0, 0, 0], [0, -1.5, 0]])
    a = np.stack([close] * 3)
    ok = edges_separated(a, np.stack([apart_b, closer_b, third_b]), need)
    assert ok.tolist() == [True, False, False]
    assert configs_separated(np.stack([close, closer_b]), need).tolist() == [True, False]
    assert not configs_separated(close[None], 5.0)[0]  # the plain rule would refuse it


@pytest.mark.parametrize("planner", ["prfi", "prfi_plus", "prm"])
@pytest.mark.parametrize(
    "config",
    [[[8.0, 30.0, 20.0], [12.5, 30.0, 20.0]], [[20.0, 5.0, 8.0], [20.0, 9.5, 8.0]]],
    ids=["side-by-side", "in-line"],
)
def test_relays_in_the_air_closer_than_the_separation_plan_and_never_come_closer(
    ring_city, planner, config
):
    """Relays flying 4.5 m apart (< 5 m) are planned from where they are: never closer
    than 4.5 m at any time, and 5 m apart where they arrive."""
    res = ring_city.plan(
        PlanRequest(
            bs=(5, 5, 0),
            ue=(95, 95, 0),
            rate_bps=100e6,
            seed=1,
            planner=planner,
            start_config=config,
        )
    )
    assert res.ok, res.message
    for tr, p in zip(res.trajectories, config, strict=True):
        assert np.array_equal(tr.positions[0], p)
    closest = closest_approach(res.trajectories)
    assert closest.distance_m >= 4.5 - 1e-6, closest
    assert res.min_relay_distance_m == pytest.approx(closest.distance_m)
    ends = np.stack([tr.positions[-1] for tr in res.trajectories])
    assert np.linalg.norm(ends[0] - ends[1]) >= 5.0 - 1e-6
    # the flight to the first points apart: every later waypoint pair is 5 m apart
    later = np.stack(
        [tr.position_at(np.asarray(res.trajectories[0].times[1:])) for tr in res.trajectories]
    )
    assert np.all(np.linalg.norm(later[0] - later[1], axis=-1) >= 5.0 - 1e-6)


def test_take_off_points_closer_than_the_separation_are_still_refused(ring_city):
    res = ring_city.plan(
        PlanRequest(
            bs=(5, 5, 0), ue=(95, 95, 0), rate_bps=100e6, takeoff_points=[[5, 5, 0], [9, 5, 0]]
        )
    )
    assert res.error_code == ErrorCode.INVALID_ARGUMENT and res.field == "takeoff_points"


def test_an_unconnected_start_in_the_air_is_refused_naming_it(ring_city):
    """UAV-1 behind building (40..50)² from a BS at the origin: no r_CC to it."""
    res = ring_city.plan(
        PlanRequest(
            bs=(0, 0, 0),
            ue=(95, 95, 0),
            rate_bps=100e6,
            start_config=[[60, 60, 20], [65, 65, 20]],
        )
    )
    assert res.error_code == ErrorCode.NO_VALID_TRAJECTORY
    assert res.field == "start_config" and "r_CC" in res.message


def test_take_off_points_that_cannot_see_each_other_are_refused_naming_them(ring_city):
    """Building (10..20)² stands between the two take-off points: no r_CC at take-off."""
    res = ring_city.plan(
        PlanRequest(
            bs=(5, 5, 0),
            ue=(95, 95, 0),
            rate_bps=100e6,
            takeoff_points=[[2.0, 30.0, 0.0], [30.0, 2.0, 0.0]],
        )
    )
    assert res.error_code == ErrorCode.NO_VALID_TRAJECTORY
    assert res.field == "takeoff_points" and "UAV-1→UAV-2" in res.message


def test_a_trajectory_breaking_the_separation_is_never_a_success_nor_flown():
    """Benchmark 3 from two relays in the air, UAV-1 20 m above UAV-2: UAV-1 climbs
    straight up to h and stays there, UAV-2 climbs through the same point, so no timing
    keeps 5 m: SEPARATION_VIOLATION, with no trajectory to fly."""
    planner = Planner(CITY, load_radio_profile("paper"), PlannerSettings(min_separation_m=5.0))
    res = planner.plan(
        PlanRequest(
            bs=(5, 5, 0),
            ue=(5, 95, 0),
            rate_bps=1e6,
            planner="benchmark3",
            start_config=[[5, 60, 30], [5, 60, 10]],
        )
    )
    assert res.status == "failure"
    assert res.error_code == ErrorCode.SEPARATION_VIOLATION
    assert res.field == "min_separation_m" and "apart" in res.message
    assert res.trajectories == []


def test_benchmark_3_side_steps_uav_1_on_its_way():
    """UAV-1 takes off right under UAV-2's straight way to above the UE: UAV-2 steps
    5 m across the line, passes, and ends above the UE; 5 m kept at every time."""
    from prfi_ros.planning.baselines import benchmark_trajectories

    starts = np.array([[5.0, 60.0, 0.0], [5.0, 30.0, 0.0]])
    bs, ue = np.array([5.0, 5.0, 0.0]), np.array([5.0, 95.0, 0.0])
    plain = benchmark_trajectories("benchmark3", CITY, bs, ue, 2, 2.5, starts=starts)
    assert closest_approach(plain).distance_m < 1e-9  # straight through UAV-1
    trajs = benchmark_trajectories(
        "benchmark3", CITY, bs, ue, 2, 2.5, starts=starts, min_separation_m=5.0
    )
    assert closest_approach(trajs).distance_m == pytest.approx(5.0)
    uav2 = trajs[1]
    assert np.allclose(uav2.positions[-1], plain[1].positions[-1])  # above the UE
    assert np.ptp(uav2.positions[:, 0]) == pytest.approx(5.0)  # the side step


def test_benchmark_points_too_close_are_moved_apart_by_the_least_amount():
    """Benchmark 2 with a UE 9 m from the BS: its points 1/3 and 2/3 of the way are 3 m
    apart, so they are spread along the BS–UE line about their centre to 5 m apart; with
    a UE far away they stay the paper's points."""
    from prfi_ros.planning.baselines import benchmark_height, benchmark_trajectories

    bs, h = np.array([30.0, 5.0, 0.0]), benchmark_height(CITY)
    ring = takeoff_ring(bs, np.array([39.0, 5.0, 0.0]), 2, 6.0, CITY)
    near = benchmark_trajectories(
        "benchmark2",
        CITY,
        bs,
        np.array([39.0, 5.0, 0.0]),
        2,
        2.5,
        starts=ring,
        min_separation_m=5.0,
    )
    ends = np.array([tr.positions[-1] for tr in near])
    assert ends[:, 2] == pytest.approx([h, h])
    assert ends[:, 1] == pytest.approx([5.0, 5.0])  # still on the BS–UE line
    assert ends[:, 0] == pytest.approx([34.5 - 2.5, 34.5 + 2.5])  # centred on 34.5, 5 m apart
    assert closest_approach(near).keeps(5.0)
    ue = np.array([95.0, 5.0, 0.0])
    ring = takeoff_ring(bs, ue, 2, 6.0, CITY)
    far = benchmark_trajectories(
        "benchmark2", CITY, bs, ue, 2, 2.5, starts=ring, min_separation_m=5.0
    )
    plain = benchmark_trajectories("benchmark2", CITY, bs, ue, 2, 2.5, starts=ring)
    for a, b in zip(far, plain, strict=True):
        assert np.array_equal(a.times, b.times) and np.array_equal(a.positions, b.positions)


@pytest.mark.parametrize(
    ("name", "relays"), [("benchmark2", 2), ("benchmark2", 3), ("benchmark3", 2)]
)
def test_benchmarks_with_a_near_ue_keep_the_separation_or_fly_nothing(ring_city, name, relays):
    """UEs 2–14 m from the BS (the benchmarks' points then fall within 5 m of each other):
    every trajectory a benchmark answers with, success or not, keeps 5 m at every time."""
    rng = np.random.default_rng(7)
    flown = 0
    for _ in range(16):
        bs = np.array([*rng.uniform(2, 98, 2), 0.0])
        if not free_takeoff(bs, CITY)[0]:
            continue
        angle, dist = rng.uniform(0, 2 * np.pi), rng.uniform(2, 14)
        ue = np.clip(bs + dist * np.array([np.cos(angle), np.sin(angle), 0.0]), 0, 100)
        if not free_takeoff(ue, CITY)[0]:
            continue
        res = ring_city.plan(
            PlanRequest(bs=tuple(bs), ue=tuple(ue), rate_bps=60e6, planner=name, relays=relays)
        )
        if res.error_code == ErrorCode.SEPARATION_VIOLATION:
            assert res.trajectories == []
            continue
        assert res.trajectories, res.message
        flown += 1
        assert closest_approach(res.trajectories).keeps(5.0), (bs, ue)
    assert flown >= 6


_BAD = [
    ({"takeoff_spacing_m": -1.0}, ErrorCode.INVALID_ARGUMENT, "takeoff_spacing_m"),
    ({"min_separation_m": -0.5}, ErrorCode.INVALID_ARGUMENT, "min_separation_m"),
    ({"min_separation_m": float("nan")}, ErrorCode.NON_FINITE_INPUT, "min_separation_m"),
    ({"takeoff_spacing_m": 3.0}, ErrorCode.INVALID_ARGUMENT, "takeoff_spacing_m"),
    (
        {"takeoff_points": [[5, 5, 0], [15, 15, 0]]},
        ErrorCode.INSIDE_OBSTACLE,
        "takeoff_points[1]",
    ),
    ({"takeoff_points": [[5, 5, 0]]}, ErrorCode.INVALID_ARGUMENT, "takeoff_points"),
    ({"takeoff_points": [[5, 5, 0], [7, 5, 0]]}, ErrorCode.INVALID_ARGUMENT, "takeoff_points"),
    ({"takeoff_points": [[5, 5], [30, 5, 0]]}, ErrorCode.INVALID_ARGUMENT, "takeoff_points[0]"),
    ({"takeoff_points": "5,5,0"}, ErrorCode.INVALID_ARGUMENT, "takeoff_points"),
    (
        {"start_config": [[-20, 5, 30], [5, 30, 30]]},
        ErrorCode.OUTSIDE_REGION,
        "start_config[0]",
    ),
    (
        {"start_config": [[5, 5, 30], [5, 30, float("inf")]]},
        ErrorCode.NON_FINITE_INPUT,
        "start_config[1][2]",
    ),
    ({"start_config": [[5, 5, 30]] * 3}, ErrorCode.INVALID_ARGUMENT, "start_config"),
    (
        {"start_config": [[5, 5, 30], [45, 45, 20]]},
        ErrorCode.INSIDE_OBSTACLE,
        "start_config[1]",
    ),
    (
        {"start_config": [[5, 5, 30], [5, 30, 30]], "takeoff_points": [[5, 5, 0], [30, 5, 0]]},
        ErrorCode.INVALID_ARGUMENT,
        "start_config",
    ),
]


@pytest.mark.parametrize(("fields", "code", "field"), _BAD)
def test_bad_take_off_and_separation_input_names_the_field(ring_city, fields, code, field):
    req = PlanRequest(bs=(5, 5, 0), ue=(95, 95, 0), rate_bps=100e6, seed=1, **fields)
    res = ring_city.plan(req)
    assert res.error_code == code, res.message
    assert res.field == field
    assert field.split("[")[0] in res.message


def test_paper_settings_keep_every_relay_at_the_launch_point():
    planner = Planner(CITY, load_radio_profile("paper"))
    res = planner.plan(PlanRequest(bs=(5, 5, 0), ue=(95, 95, 0), rate_bps=100e6, seed=1))
    assert res.ok
    assert res.starts == [[5.0, 5.0, 0.0]] * 2
    assert res.min_relay_distance_m == 0.0  # both on the BS at take-off, as in the paper


def test_experiment_rows_count_separation_violations(tmp_path):
    """A Fig. 4 run with the ring and 5 m: the rows record the closest approach and the
    violations (none: the benchmarks move their fixed points apart, and a flight that
    cannot keep it is refused with no trajectory), the summary reports the count."""
    from prfi_ros.experiments import ExperimentConfig, run_experiment, summary_markdown
    from prfi_ros.planning import paper_settings

    cfg = ExperimentConfig(
        figure="fig4",
        points=(60.0, 160.0),
        mc=2,
        seed=3,
        methods=("prfi", "prfi_k3", "benchmark2"),
        settings=paper_settings(**RING_TAKEOFF),
    )
    outcome = run_experiment(cfg, tmp_path, jobs=1)
    rows = outcome.rows
    assert {r["separation_violations"] for r in rows} == {"0"}
    for r in rows:
        if r["method"].startswith("prfi") and r["status"] == "success":
            assert r["separation_violations"] == "0"
            assert float(r["min_relay_distance_m"]) >= 5.0 - 1e-6
        if r["status"] == "success":
            assert r["separation_violations"] == "0"  # a violation is never a success
    refused = sum(r["error_name"] == "SEPARATION_VIOLATION" for r in rows)
    for r in rows:
        if r["error_name"] == "SEPARATION_VIOLATION":
            assert r["min_relay_distance_m"] == ""  # nothing flown
    text = summary_markdown(outcome)
    assert "0 violation(s)" in text and f"{refused} row(s) refused" in text


@pytest.mark.parametrize("relays", [3, 4, 5, 6])
def test_prfi_plus_with_k_relays_keeps_the_separation_and_is_never_later(ring_city, relays):
    """PRFI+ for K = 3 … 6 from the 6 m ring with 5 m: valid in continuous time (the
    evaluation's LOS, rates and speeds), every pair 5 m apart at every time, and it
    connects no later than PRFI on the same request (it starts from PRFI's path)."""
    req = dict(bs=(5, 5, 0), ue=(95, 80, 0), rate_bps=160e6, relays=relays, seed=4)
    base = ring_city.plan(PlanRequest(planner="prfi", **req))
    plus = ring_city.plan(PlanRequest(planner="prfi_plus", **req))
    assert base.ok and plus.ok, (base.message, plus.message)
    assert len(plus.trajectories) == relays
    assert plus.diagnostics["evaluation_valid"], plus.diagnostics["evaluation_problems"]
    _assert_separated(plus, 5.0)
    assert plus.connection_time_s <= base.connection_time_s + 1e-6


def test_separated_take_off_widens_its_candidates_before_failing():
    """A BS 6.5 m from the region's east edge, a 12 m ring and 12 m separation: on the
    8.3 m grid no assignment among the 48 points nearest each relay (12 choices for
    UAV-2) keeps 12 m on the straight way up with UAV-1 serving UAV-2, so the search
    widens twice to farther points (without it: NO_VALID_TRAJECTORY), and the plan keeps
    12 m at every time."""
    planner = Planner(
        CITY,
        load_radio_profile("paper"),
        PlannerSettings(takeoff_spacing_m=12.0, min_separation_m=12.0),
    )
    req = PlanRequest(bs=(93.51, 81.59, 0), ue=(0.27, 85.74, 0), rate_bps=140e6, seed=2)
    res = planner.plan(req)
    assert res.ok, res.message
    assert res.diagnostics["takeoff_widenings"] == 2
    _assert_separated(res, 12.0)
    for tr, s in zip(res.trajectories, res.starts, strict=True):
        assert np.array_equal(tr.positions[0], s)


@settings(max_examples=60, deadline=None)
@given(
    st.integers(2, 6),
    st.floats(5.0, 12.0),
    st.floats(-np.pi, np.pi),
    st.floats(-np.pi, np.pi),
    st.floats(0.0, 60.0),
)
def test_benchmark_lanes_keep_the_separation_for_any_ring(k, spacing, heading, line, length):
    """Benchmark 2's last resort: from any ring of tops ``spacing`` apart, across the
    BS–UE line to lanes 5 m apart, then along it: never closer than 5 m."""
    from prfi_ros.planning.baselines import _in_lanes, _spread_along

    top = np.array([50.0, 50.0, 41.0])
    tops = top + np.column_stack([ring_offsets(k, spacing, heading), np.zeros(k)])
    own = tops.copy()
    own[:, 2] = 0.0
    u = np.array([np.cos(line), np.sin(line), 0.0])
    fractions = np.arange(1, k + 1) / (k + 1)
    targets = _spread_along(top + np.outer(fractions * length, u), u, 5.0, CITY)
    trajs = _in_lanes(own, tops, targets, u, 5.0, 2.5)
    assert closest_approach(trajs).keeps(5.0)
    ends = np.array([tr.positions[-1] for tr in trajs])
    assert np.allclose((ends - targets) @ u, 0.0, atol=1e-9)  # at the targets' places on the line


def test_benchmark_2_with_four_relays_from_a_turned_ring_flies_in_lanes(ring_city):
    """A BS 2.8 m from the west edge turns the square ring; UAV-1 and UAV-2 then swap
    their order along the line with 1 m between them across it, so no straight or
    one-after-another flight keeps 5 m (it was refused in a kfig run); lanes do."""
    res = ring_city.plan(
        PlanRequest(
            bs=(2.76, 75.06, 0), ue=(81.8, 63.38, 0), rate_bps=60e6, relays=4, planner="benchmark2"
        )
    )
    assert res.error_code != ErrorCode.SEPARATION_VIOLATION, res.message
    assert len(res.trajectories) == 4
    assert closest_approach(res.trajectories).keeps(5.0)


def test_a_start_in_the_air_a_round_off_outside_the_region_is_taken_on_its_edge(ring_city):
    """Three relays whose UAV-1 hovers at the grid corner (0, 0, 17.5) m come back from the
    fleet's position conversions at x = -1e-10 m (seen in `prfi demo --live --relays 3`,
    whose replans were all refused): the start is taken on the edge; so is a relay that
    overshot the edge by 0.26 m in flight (replan_latency.py --walk); 1.5 m outside is
    still refused, naming the field."""
    req = dict(bs=(5, 5, 0), ue=(95, 95, 0), rate_bps=100e6, relays=3, seed=1)
    first = ring_city.plan(PlanRequest(**req))
    assert first.ok, first.message
    config = [tr.positions[-1].tolist() for tr in first.trajectories]
    assert config[0][:2] == [0.0, 0.0]
    config[0][0] = -1.02e-10
    again = ring_city.plan(PlanRequest(start_config=config, **req))
    assert again.ok, again.message
    assert again.trajectories[0].positions[0].tolist() == [0.0, config[0][1], config[0][2]]
    config[0][0] = -0.26
    over = ring_city.plan(PlanRequest(start_config=config, **req))
    assert over.ok, over.message
    assert over.trajectories[0].positions[0].tolist() == [0.0, config[0][1], config[0][2]]
    config[0][0] = -1.5
    far = ring_city.plan(PlanRequest(start_config=config, **req))
    assert far.error_code == ErrorCode.OUTSIDE_REGION and far.field == "start_config[0]"


def test_a_start_in_the_air_just_inside_a_building_corner_is_taken_outside_it(ring_city):
    """A relay cutting a mission corner 0.35 m into building (10..20)² (seen in
    replan_latency.py --from takeoff) is planned from just outside the nearer wall;
    1.5 m inside is still refused, naming the point."""
    req = dict(bs=(5, 5, 0), ue=(95, 95, 0), rate_bps=100e6, seed=1)
    config = [[5.0, 25.0, 12.0], [10.35, 10.5, 10.0]]
    res = ring_city.plan(PlanRequest(start_config=config, **req))
    assert res.ok, res.message
    start = res.trajectories[1].positions[0]
    assert start[0] == pytest.approx(10.0, abs=1e-5) and start[0] < 10.0
    assert start[1:].tolist() == [10.5, 10.0]
    deep = ring_city.plan(PlanRequest(start_config=[[5.0, 25.0, 12.0], [11.5, 12.0, 10.0]], **req))
    assert deep.error_code == ErrorCode.INSIDE_OBSTACLE and deep.field == "start_config[1]"
