"""PRFI+ (``prfi_plus``): valid in continuous time, never later than PRFI; the lower bound.

Cases are the experiments' own Fig. 4 draws (``Worker.draw``) on the paper city at several
rates; every plan is judged by dense sampling (every 0.02 s) on the LOS planning channel,
which is stricter than the tomographic one, and on the tomographic evaluation channel.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from prfi_ros.experiments import ExperimentConfig, draw_request, run_experiment
from prfi_ros.experiments.runner import Worker
from prfi_ros.planning import ConfigError, PlannerSettings, evaluate
from prfi_ros.planning.bound import ReachabilityBound
from prfi_ros.planning.validation import launch_point

RATES_MBPS = (10.0, 50.0, 100.0, 150.0, 170.0)
PER_RATE = 3
DENSE_DT_S = 0.02


@pytest.fixture(scope="module")
def worker() -> Worker:
    return Worker(ExperimentConfig(figure="fig4", points=RATES_MBPS, mc=PER_RATE, seed=11))


@pytest.fixture(scope="module")
def cases(worker: Worker) -> list[dict]:
    """Each case: the draw, and the prfi / prfi_plus / benchmark results on it."""
    out = []
    for rate in RATES_MBPS:
        for i in range(PER_RATE):
            seed, d = worker.draw(rate, i)
            plans = {}
            for method, k in (
                ("prfi", 2),
                ("prfi_plus", 2),
                ("benchmark1", 1),
                ("benchmark3", 2),
            ):
                plans[method] = worker.planner.plan(draw_request(d, seed, rate * 1e6, k, method))
            out.append({"rate": rate * 1e6, "draw": d, "plans": plans})
    return out


def test_prfi_plus_is_valid_in_continuous_time(worker: Worker, cases: list[dict]) -> None:
    planner = worker.planner
    scene = planner.scene
    for case in cases:
        d, rate = case["draw"], case["rate"]
        prfi, plus = case["plans"]["prfi"], case["plans"]["prfi_plus"]
        if prfi.status != "success":
            continue
        assert plus.status == "success", plus.message
        for channel in (planner.planning_channel, planner.evaluation_channel):
            ev = evaluate(plus.trajectories, channel, d.bs, d.ue, rate, 1e3, 2.5, DENSE_DT_S, scene)
            assert ev.feasible_rates, ev.problems  # r_k(t) >= r_CC, densely
            assert ev.speed_ok and ev.max_speed_mps <= 2.5 * (1 + 1e-9), ev.problems
            assert ev.positions_ok, ev.problems  # in F̄, legs clear of buildings
        # the UAVs end (and hover) in F̄, serving the UE on the evaluation channel
        ends = np.array([tr.positions[-1] for tr in plus.trajectories])
        assert np.all(scene.in_flight_region(ends))
        ev = evaluate(plus.trajectories, planner.evaluation_channel, d.bs, d.ue, rate, 1e3, 2.5)
        assert ev.final_ue_rate_bps >= rate * (1 - 1e-9)


def test_prfi_plus_never_connects_later_than_prfi(cases: list[dict]) -> None:
    ratios = []
    for case in cases:
        prfi, plus = case["plans"]["prfi"], case["plans"]["prfi_plus"]
        if prfi.status != "success":
            continue
        assert plus.connection_time_s <= prfi.connection_time_s + 1e-9
        if prfi.connection_time_s > 0:
            ratios.append(plus.connection_time_s / prfi.connection_time_s)
    assert ratios and float(np.mean(ratios)) < 1.0  # it does improve, not only tie


def test_prfi_plus_judged_on_the_planning_channel_is_valid_too(worker: Worker) -> None:
    from prfi_ros.planning import Planner

    base = worker.planner
    planner = Planner(base.scene, base.radio, PlannerSettings(refine_channel="planning"))
    seed, d = worker.draw(100.0, 0)
    prfi = planner.plan(draw_request(d, seed, 100e6))
    plus = planner.plan(draw_request(d, seed, 100e6, planner="prfi_plus"))
    assert plus.status == "success" and plus.diagnostics["evaluation_valid"]
    # on its own (LOS) model it ends no later than PRFI's destination
    assert plus.planned_cost_s <= prfi.planned_cost_s + 1e-9


def test_bad_refine_setting_names_the_field() -> None:
    with pytest.raises(ConfigError) as err:
        PlannerSettings(refine_channel="oracle")
    assert err.value.field == "refine_channel"
    with pytest.raises(ConfigError) as err:
        PlannerSettings(refine_rounds=-1)
    assert err.value.field == "refine_rounds"


def test_lower_bound_is_below_every_method(worker: Worker, cases: list[dict]) -> None:
    bound = ReachabilityBound(worker.planner.scene, worker.channel, lattice_m=2.0)
    seen = 0
    for case in cases:
        d, rate = case["draw"], case["rate"]
        launch = launch_point(d.bs, worker.planner.scene)
        for method, result in case["plans"].items():
            k = result.relays
            lb = bound.bound_s(d.bs, d.ue, launch, k, rate, 1e3, 2.5)
            assert lb >= 0.0
            if result.status == "success":
                assert lb <= result.connection_time_s + 1e-9, (method, lb, result)
                seen += 1
    assert seen >= len(cases)


def test_lower_bound_direct_link_and_unreachable(worker: Worker) -> None:
    bound = ReachabilityBound(worker.planner.scene, worker.channel, lattice_m=5.0)
    bs, ue = np.array([5.0, 5.0, 0.0]), np.array([5.0, 30.0, 0.0])
    assert bound.bound_s(bs, ue, bs, 2, 50e6, 1e3, 2.5) == 0.0  # the BS serves the UE
    far = np.array([95.0, 95.0, 0.0])
    assert math.isinf(bound.bound_s(bs, far, bs, 2, 5e9, 1e3, 2.5))
    # more relays never need more time; a higher rate never less
    t1 = bound.bound_s(bs, far, bs, 1, 100e6, 1e3, 2.5)
    t2 = bound.bound_s(bs, far, bs, 2, 100e6, 1e3, 2.5)
    t2_hi = bound.bound_s(bs, far, bs, 2, 150e6, 1e3, 2.5)
    assert 0 < t2 <= t1 + 1e-9 and t2 <= t2_hi
    with pytest.raises(ValueError):
        ReachabilityBound(worker.planner.scene, worker.channel, lattice_m=0.0)


def test_experiment_csv_has_the_bound_column(tmp_path) -> None:
    config = ExperimentConfig(
        figure="fig4", points=(90.0,), mc=2, seed=3, methods=("prfi", "prfi_plus")
    )
    outcome = run_experiment(config, tmp_path, jobs=1)
    rows = outcome.rows
    assert rows and all("lower_bound_s" in r for r in rows)
    for r in rows:
        lb = float(r["lower_bound_s"])
        assert lb >= 0
        if r["status"] == "success":
            assert lb <= float(r["connection_time_s"]) + 1e-9
    header = (tmp_path / "fig4.csv").read_text().splitlines()[0].split(",")
    assert "lower_bound_s" in header
    from prfi_ros.experiments.report import summary_markdown, write_gap_figure

    png = write_gap_figure(outcome)
    assert png is not None and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "T_c / T_lb" in summary_markdown(outcome)
