"""A first plan for a ring keeps a UE that walks off the moment it is first served.

``walk_off_loss_s`` on a made-up rate field (its arithmetic), then the mission runner's
first plan on the paper city (BS (5, 5, 0), UE (95, 95, 0), 100 Mbit/s, a 20 m ring, seed
1): the planner library answers in-process in place of planner_node (the DDS tests
test_nodes_relay_mission*.py fly the node set); rates are the tomographic channel's.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from prfi_ros.live import RatePredictor
from prfi_ros.live.ahead import walk_off_loss_s
from prfi_ros.live.runner import WALK_OFF_TRIES, MissionRunner, PlanOutcome, RunnerOptions
from prfi_ros.planning.plan_types import RING_TAKEOFF, PlannerSettings, PlanRequest
from prfi_ros.planning.planner import Planner
from prfi_ros.planning.radio import load_radio_profile
from prfi_ros.planning.scene_loader import load_scene
from prfi_ros.planning.trajectory import Trajectory

BS, UE, RATE = (5.0, 5.0, 0.0), (95.0, 95.0, 0.0), 100e6


def _towards_ue(duration_s: float) -> list[Trajectory]:
    """One relay flying from x = -20 m to the UE at the origin in ``duration_s``."""
    return [Trajectory(np.array([0.0, duration_s]), np.array([[-20.0, 0, 10], [0.0, 0, 10]]))]


def _disc_rate(positions: np.ndarray, ue: np.ndarray) -> float:
    """Served (1) within 10 m of the relay's ground point, else 0."""
    return float(np.linalg.norm(positions[0, :2] - ue[:2]) <= 10.0)


def _everywhere(points: np.ndarray) -> np.ndarray:
    return np.ones(len(points), dtype=bool)


def test_walking_off_ahead_of_the_relays_is_lost_and_behind_them_kept():
    # Served first at t = 5 s (relay 10 m away); walking at 3 m/s away from the relay
    # (east, +x) outruns its 2 m/s: lost from t = 15 s, when the relay is still 10 m off and
    # the UE 30 m out of reach.
    trajs = _towards_ue(10.0)
    loss = walk_off_loss_s(trajs, (0, 0, 0), 5.0, 3.0, 20.0, _disc_rate, _everywhere, 0.5)
    # East: the relay at x = -10 + 2 (t - 5), the UE at 3 (t - 5): apart 10 + (t - 5) m,
    # served only at t = 5 s; the walk spans min(10 - 5, 20 / 3) = 5 s: 25 samples lost.
    assert loss == pytest.approx(25 * 0.2)
    # A relay already there (T_c at its arrival) keeps every direction within 10 m.
    assert walk_off_loss_s(trajs, (0, 0, 0), 10.0, 3.0, 20.0, _disc_rate, _everywhere, 0.5) == 0
    # Standing still (no speed), no ring or no T_c: nothing to lose.
    for speed, radius, t_c in ((0.0, 20.0, 5.0), (3.0, 0.0, 5.0), (3.0, 20.0, math.inf)):
        loss = walk_off_loss_s(trajs, (0, 0, 0), t_c, speed, radius, _disc_rate, _everywhere, 0.5)
        assert loss == 0


def test_a_walk_stops_at_the_first_point_the_ue_cannot_stand_at():
    trajs = _towards_ue(10.0)

    def west_only(points: np.ndarray) -> np.ndarray:
        """Every direction but -x is a wall at once; -x has a wall from x = -9 to -12 m."""
        x = points[:, 0]
        return (x < -1e-9) & (np.abs(points[:, 1]) < 1e-9) & ~((x <= -9.0) & (x >= -12.0))

    # Walking west, the UE meets the relay (t = 7 s) and walks past it: served until it is
    # 10 m past (t = 9 s, x = -12 m). The wall stops it at x = -9 m, before it is lost; the
    # street beyond the wall (x < -12 m, lost) is not part of the walk.
    assert walk_off_loss_s(trajs, (0, 0, 0), 5.0, 3.0, 20.0, _disc_rate, west_only, 0.5) == 0
    open_west = lambda p: (p[:, 0] < -1e-9) & (np.abs(p[:, 1]) < 1e-9)  # noqa: E731
    assert walk_off_loss_s(
        trajs, (0, 0, 0), 5.0, 3.0, 20.0, _disc_rate, open_west, 0.5
    ) == pytest.approx(1.0)


class _LibraryPorts:
    """The planning half of the runner's ports: the planner library in-process (seed =
    goal seed + attempt), rates on the tomographic channel. ``plans`` logs each call."""

    def __init__(self) -> None:
        self.scene, radio = load_scene("paper_city"), load_radio_profile("paper")
        self.planner = Planner(self.scene, radio, PlannerSettings(**RING_TAKEOFF))
        self.predictor = RatePredictor(self.scene, radio)
        self.plans: list[tuple[int, bool]] = []
        self.ue = UE

    def plan(
        self,
        ue,
        start_config,
        ue_stretch=None,
        vehicles=None,
        attempt: int = 0,
        ue_stretch_sizes=None,
    ):
        seed = 1 + attempt
        stretch = None if ue_stretch is None else np.asarray(ue_stretch).tolist()
        result = self.planner.plan(
            PlanRequest(
                bs=BS,
                ue=self.ue,
                rate_bps=RATE,
                seed=seed,
                ue_stretch=stretch,
                ue_stretch_sizes=ue_stretch_sizes,
            )
        )
        self.plans.append((seed, stretch is not None))
        assert result.ok, result.message
        return PlanOutcome(
            0,
            result.message,
            plan_id=len(self.plans),
            trajectories=result.trajectories,
            bs=np.asarray(result.bs),
            ue=np.asarray(result.ue),
            rate_bps=RATE,
            r_cc_bps=result.r_cc_bps,
            connection_time_s=result.connection_time_s,
            vehicles=[1, 2],
            stretch_part=int(result.diagnostics.get("ue_stretch_part", 0)),
        )

    def ue_rate(self, plan, positions, ue):
        return self.predictor.ue_rate(plan.bs, positions, ue, plan.r_cc_bps)

    def free_points(self, points):
        return self.predictor.free_points(points)

    def ue_position(self):
        return None


@pytest.fixture(scope="module")
def ports():
    return _LibraryPorts()


def test_the_first_ring_plan_keeps_a_ue_walking_off(ports):
    runner = MissionRunner(ports, RunnerOptions(serve_radius_m=20.0))
    plan = runner._plan_ahead(None, None)
    assert plan.code == 0
    # Seed 1's ring plan serves the UE through a building's walls 7 s before the relays
    # arrive, and a UE walking south at once loses it for about 2 s: the runner asked for
    # the next seed, whose plan keeps it (later first T_c).
    first = ports.plans[1]
    assert first == (1, True)
    assert ports.plans[-1] == (2, True)
    assert len(ports.plans) <= 1 + WALK_OFF_TRIES
    assert runner.walk_off_loss_s <= 0.2
    ring = np.asarray(runner._stretches(plan.ue)[0])
    assert runner._walk_off_loss(plan, ring) <= 0.2
    # Without the walk-off check (the old first plan): seed 1's plan, losing the walk-off.
    ports.plans.clear()
    old = MissionRunner(ports, RunnerOptions(serve_radius_m=20.0, walk_off_mps=0.0))
    seed1 = old._plan_ahead(None, None)
    assert ports.plans == [(1, False), (1, True)]
    assert runner._walk_off_loss(seed1, ring) >= 1.0
    assert seed1.connection_time_s < plan.connection_time_s


def test_seeds_giving_one_plan_end_the_search(ports):
    """(60, 95): every seed plans the same flight, which loses a UE walking north or west
    at once (the relays are still 17 s away): after the second plan the search stops
    and flies it (no third plan, no plan asked again)."""
    ports.plans.clear()
    ports.ue = (60.0, 95.0, 0.0)
    try:
        runner = MissionRunner(ports, RunnerOptions(serve_radius_m=20.0))
        plan = runner._plan_ahead(None, None)
    finally:
        ports.ue = UE
    assert plan.code == 0
    assert ports.plans == [(1, False), (1, True), (2, True)]
    assert runner.walk_off_plans == 2 and runner.walk_off_loss_s > 1.0
    assert plan.plan_id == len(ports.plans)  # the latest: what the bridge builds
