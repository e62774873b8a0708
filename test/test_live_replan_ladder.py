"""A walking UE's replan is one plan_relays call: the runner sends its whole fallback ladder
(the walk over plan_ahead_s, half, a quarter, the UE alone) as PlanRelays ue_stretch_sizes
and the planner tries them in turn.

The planning half of the runner's ports is the planner library in-process (paper city, the
ring and 5 m separation), each call logged; the relays start in the air where a first plan
put them. No ROS: the runner's choice of requests is what is tested.
"""

from __future__ import annotations

import numpy as np
import pytest

from prfi_ros.live import RatePredictor
from prfi_ros.live.runner import MissionRunner, PlanOutcome, RunnerOptions
from prfi_ros.planning.plan_types import RING_TAKEOFF, PlannerSettings, PlanRequest
from prfi_ros.planning.planner import Planner
from prfi_ros.planning.radio import load_radio_profile
from prfi_ros.planning.scene_loader import load_scene

BS = (5.0, 5.0, 0.0)


class _LibraryPorts:
    """plan() through the planner library (rate ``rate_bps``), every call's sizes logged."""

    def __init__(self, rate_bps: float) -> None:
        self.scene, radio = load_scene("paper_city"), load_radio_profile("paper")
        self.planner = Planner(self.scene, radio, PlannerSettings(**RING_TAKEOFF))
        self.predictor = RatePredictor(self.scene, radio)
        self.rate = rate_bps
        self.calls: list[list[int] | None] = []

    def plan(
        self, ue, start_config, ue_stretch=None, vehicles=None, attempt=0, ue_stretch_sizes=None
    ):
        self.calls.append(None if ue_stretch_sizes is None else list(ue_stretch_sizes))
        result = self.planner.plan(
            PlanRequest(
                bs=BS,
                ue=tuple(float(v) for v in ue),
                rate_bps=self.rate,
                seed=1,
                start_config=None if start_config is None else np.asarray(start_config).tolist(),
                ue_stretch=None if ue_stretch is None else np.asarray(ue_stretch).tolist(),
                ue_stretch_sizes=ue_stretch_sizes,
            )
        )
        if not result.ok:
            return PlanOutcome(int(result.error_code), result.message)
        return PlanOutcome(
            0,
            result.message,
            plan_id=len(self.calls),
            trajectories=result.trajectories,
            ue=np.asarray(result.ue),
            rate_bps=self.rate,
            connection_time_s=result.connection_time_s,
            stretch_part=int(result.diagnostics.get("ue_stretch_part", 0)),
        )

    def free_points(self, points):
        return self.predictor.free_points(points)


def _walking_runner(ports: _LibraryPorts) -> MissionRunner:
    runner = MissionRunner(ports, RunnerOptions(plan_ahead_s=30.0))
    for t in range(4):  # walking south at 2 m/s
        runner.track.observe(float(t) * 0.5, (95.0, 95.0 - 1.0 * t, 0.0))
    return runner


@pytest.fixture(scope="module")
def start() -> np.ndarray:
    """Where a first plan for the UE at (95, 95) leaves the relays (m)."""
    ports = _LibraryPorts(100e6)
    first = ports.plan((95.0, 95.0, 0.0), None)
    assert first.code == 0, first.message
    return np.stack([tr.positions[-1] for tr in first.trajectories])


@pytest.mark.parametrize("rate", [100e6, 160e6])
def test_a_walking_ues_replan_is_one_call_with_every_stretch(start, rate):
    ports = _LibraryPorts(rate)
    runner = _walking_runner(ports)
    ue = np.array([95.0, 92.0, 0.0])
    tries = runner._stretches(ue)
    assert len(tries) == 4 and tries[-1] is None  # the walk, half, a quarter, the UE alone
    plan = runner._plan_ahead(ue, start)
    assert plan.code == 0, plan.message
    assert runner.plan_calls == 1 and len(ports.calls) == 1
    sizes = ports.calls[0]
    assert sizes == [t.shape[0] for t in tries[:-1]] + [0]
    assert sizes[0] > sizes[1] > sizes[2] > 0
    # the plan is the one of the stretch that planned, asked for alone
    part = tries[plan.stretch_part]
    alone = _LibraryPorts(rate).plan(ue, start, part)
    for a, b in zip(alone.trajectories, plan.trajectories, strict=True):
        assert np.array_equal(a.positions, b.positions) and np.array_equal(a.times, b.times)


def test_a_ue_standing_still_asks_for_its_point_alone(start):
    ports = _LibraryPorts(100e6)
    runner = MissionRunner(ports, RunnerOptions())
    plan = runner._plan_ahead(np.array([95.0, 92.0, 0.0]), start)
    assert plan.code == 0 and ports.calls == [None]
