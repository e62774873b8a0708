"""One live relay mission from goal to result, talking to the node set through ports.

:class:`MissionRunner` drives the phases (:mod:`.phases`): plan, upload, wait for the start
(or start at once), fly, serve; in flight it replans when a trigger fires
(:mod:`.triggers`) and switches every relay to the new missions together. It knows no ROS:
the ROS node hands it a :class:`Ports` implementation (service calls and topic caches) and
publishes its :class:`LiveFeedback`. Times are ``time.monotonic()`` seconds, positions m in
the map frame, rates bit/s.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from prfi_ros.live.ahead import UeTrack, ring_points, stretch_points, walk_off_loss_s
from prfi_ros.live.phases import Phase, PhaseMachine
from prfi_ros.live.prediction import ConnectionClock, planned_positions
from prfi_ros.live.triggers import ReplanTriggers
from prfi_ros.planning.errors import ErrorCode
from prfi_ros.planning.trajectory import Trajectory


@dataclass
class PlanOutcome:
    """What the planner answered: a code, and on success the plan (its trajectories start at
    t = 0, the moment the relays are released or switch to it)."""

    code: int
    message: str
    plan_id: int = 0
    trajectories: list[Trajectory] = field(default_factory=list)
    bs: np.ndarray = field(default_factory=lambda: np.zeros(3))
    ue: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rate_bps: float = 0.0
    r_cc_bps: float = 0.0
    connection_time_s: float = math.inf
    map_revision: int = 0
    #: The plan as the ports know it (e.g. a RelayPlan message), handed back in the result.
    plan: Any = None
    #: The vehicle (1-based) flying each of the plan's UAVs, UAV-1 first.
    vehicles: list[int] = field(default_factory=list)
    #: The planner's own time for it (s; PlanRelays planning_time_s) ...
    planning_time_s: float = 0.0
    #: ... and which of the stretches tried planned (0-based).
    stretch_part: int = 0


@dataclass
class StepOutcome:
    """A bridge step (upload, start, switch, hold): ``ok`` and what the bridge said."""

    ok: bool
    message: str


@dataclass
class LiveFeedback:
    """One feedback message of a running mission (see RelayMission.action)."""

    phase: Phase
    message: str
    plan_id: int
    positions: np.ndarray
    positions_reported: bool
    mission_current: list[int]
    mission_count: list[int]
    ue_rate_bps: float
    connection_time_s: float
    elapsed_s: float
    replans: int


@dataclass
class MissionOutcome:
    """The result: a code (0 = success), a message, the achieved T_c (s) and the last plan."""

    code: int
    message: str
    connection_time_s: float
    plan: Any
    replans: int


class Ports(Protocol):
    """What a mission needs from the node set (implemented by relay_mission_node)."""

    def plan(
        self,
        ue: np.ndarray | None,
        start_config: np.ndarray | None,
        ue_stretch: np.ndarray | None = None,
        vehicles: list[int] | None = None,
        attempt: int = 0,
        ue_stretch_sizes: list[int] | None = None,
    ) -> PlanOutcome:
        """Plan the goal (UE at ``ue`` if given, relays starting at ``start_config``; the
        destination also serving the (N, 3) ``ue_stretch`` points if given; plan UAV j flown
        by vehicle ``vehicles[j]``, default vehicle j). ``attempt`` > 0 asks for another
        plan of the same request: the sampling planners' seed moved on by ``attempt``. With
        ``ue_stretch_sizes``, ``ue_stretch`` holds stretches of these sizes one after the
        other (0: the UE alone), tried in turn by the planner in this one call: the first
        that plans."""

    def upload(self, plan_id: int) -> StepOutcome:
        """Upload and verify plan ``plan_id``'s missions on every relay (not started)."""

    def start(self) -> StepOutcome:
        """Arm and start every relay together."""

    def switch(self, plan_id: int) -> StepOutcome:
        """Upload and verify plan ``plan_id``'s missions in flight, then switch every relay."""

    def stop_flight(self) -> StepOutcome:
        """After a cancel: the relays hold position (or return, as the node is set)."""

    def started(self) -> bool:
        """Whether every relay of the plan runs its mission (e.g. the operator started it)."""

    def positions(self, vehicles: list[int]) -> np.ndarray | None:
        """(K, 3) reported positions (m) of these vehicles (NaN rows: none reported), or
        ``None`` when none reports."""

    def progress(self, vehicles: list[int]) -> tuple[list[int], list[int]]:
        """Each vehicle's current mission item and mission item count."""

    def ue_position(self) -> np.ndarray | None:
        """The UE's latest reported position (m), or ``None``."""

    def map_revision(self) -> int:
        """The latest channel map revision (0: none)."""

    def lost_relays(self, vehicles: list[int]) -> list[int]:
        """Those of ``vehicles`` whose link is reported lost."""

    def ue_rate(self, plan: PlanOutcome, positions: np.ndarray, ue: np.ndarray) -> float:
        """UE rate (bit/s) with the relays at ``positions`` and the UE at ``ue``."""

    def free_points(self, points: np.ndarray) -> np.ndarray:
        """For (N, 3) UE positions (m): whether each may hold the UE (above the ground,
        outside every building), as the planner checks ``ue``."""

    def stop_reason(self) -> str | None:
        """``"cancel"``, ``"preempt"`` or ``"shutdown"`` once the goal must end, else None."""

    def publish(self, feedback: LiveFeedback) -> None:
        """Send one feedback message."""


#: How the mission decides to replan when the UE moves (RelayMission ``replan_on``).
REPLAN_ON = ("rate", "distance")
#: Spacing (m) of the predicted UE positions a destination is checked and planned at.
STRETCH_STEP_M = 3.0
#: Least time (s) between two replans the rate check asks for.
RATE_REPLAN_GAP_S = 2.0
#: How often (s) the rate check looks ahead.
RATE_CHECK_S = 0.25
#: Plans (the goal's seed, then the next seeds) tried for a first plan that serves a ring
#: until one keeps a UE walking off served (:func:`~prfi_ros.live.ahead.walk_off_loss_s`).
WALK_OFF_TRIES = 3
#: Walking off loses at most this long (s) and the plan counts as keeping the UE.
WALK_OFF_TOLERANCE_S = 0.2


@dataclass(frozen=True)
class RunnerOptions:
    """A goal's mission options and the node's timing (s, m).

    ``replan_on``: ``"rate"`` replans when the configuration the relays fly to (the plan's
    destination) is predicted not to serve the UE at its positions over the next
    ``lookahead_s`` (velocity from ``ue/position``), and keeps it while it serves;
    ``"distance"`` replans whenever the UE moved ``replan_distance_m`` from the position
    planned for. A replan of a walking UE asks for a destination that also serves its
    predicted positions over ``plan_ahead_s`` (PlanRelays ``ue_stretch``; shorter stretches,
    then the UE alone, if none is found); for a UE standing still, with
    ``serve_radius_m`` > 0, a ring of that radius around it (the first plan too). A plan
    for the ring that first serves the UE while the relays are still on their way (e.g.
    through a building's walls) can lose it again if it walks off at once: then the next
    seeds are tried (up to :data:`WALK_OFF_TRIES` plans) for one whose service, once it
    starts, holds for a UE walking off at ``walk_off_mps`` in any direction within the ring
    (0: take the first plan).
    """

    start: bool = False
    keep_serving: bool = False
    replan_distance_m: float = 5.0
    replan_on: str = "rate"
    lookahead_s: float = 10.0
    plan_ahead_s: float = 30.0
    serve_radius_m: float = 0.0
    walk_off_mps: float = 1.5
    #: (K, 3) m: the relays already fly and were last seen there (a preempting goal) ...
    airborne: np.ndarray | None = None
    #: ... flown by these vehicles (None: vehicle k is plan UAV k).
    airborne_vehicles: tuple[int, ...] | None = None
    tick_s: float = 0.05  # how often triggers and positions are checked
    feedback_period_s: float = 0.5


def _same_paths(a: PlanOutcome, b: PlanOutcome) -> bool:
    """Whether two plans fly the same trajectories (times s, positions m)."""
    return len(a.trajectories) == len(b.trajectories) and all(
        np.array_equal(x.times, y.times) and np.array_equal(x.positions, y.positions)
        for x, y in zip(a.trajectories, b.trajectories, strict=True)
    )


class MissionRunner:
    """Run one goal through its phases; :meth:`run` returns its :class:`MissionOutcome`."""

    def __init__(self, ports: Ports, options: RunnerOptions) -> None:
        self.ports = ports
        self.options = options
        self.machine = PhaseMachine(Phase.PLANNING, time.monotonic())
        self.plan: PlanOutcome | None = None
        self.replans = 0
        self.t_start: float | None = None  # when the relays were released
        self.t_plan = 0.0  # when the current plan's t = 0 began (s since t_start)
        self.clock: ConnectionClock | None = None
        self.message = "planning"
        self._last_feedback = -math.inf
        #: The relays' positions in the latest feedback (m).
        self.last_positions: np.ndarray | None = None
        self.track = UeTrack()
        self._last_rate_check = -math.inf
        self._last_rate_replan = -math.inf
        #: Seconds without service of a UE walking off the first plan (walk_off_loss_s)
        #: and how many plans were tried for it.
        self.walk_off_loss_s = 0.0
        self.walk_off_plans = 0
        #: plan_relays calls made so far (a replan's figures say how many it took)
        self.plan_calls = 0

    # ------------------------------------------------------------------ helpers
    def _enter(self, phase: Phase, message: str) -> None:
        self.machine.advance(phase, time.monotonic())
        self.message = message
        self._feedback(force=True)

    def _elapsed(self) -> float:
        return 0.0 if self.t_start is None else time.monotonic() - self.t_start

    def _where(self) -> tuple[np.ndarray, bool]:
        """The relays' positions now (reported, else the plan's) and whether reported."""
        assert self.plan is not None
        reported = self.ports.positions(self.plan.vehicles)
        t = self._elapsed() - self.t_plan if self.t_start is not None else 0.0
        planned = planned_positions(self.plan.trajectories, max(t, 0.0))
        if reported is None:
            return planned, False
        # A relay that reports nothing (lost) is where the plan has it.
        missing = ~np.all(np.isfinite(reported), axis=1)
        return np.where(missing[:, None], planned, reported), not bool(np.any(missing))

    def _ue(self) -> np.ndarray:
        assert self.plan is not None
        ue = self.ports.ue_position()
        return self.plan.ue if ue is None else ue

    # ------------------------------------------------------------------ looking ahead
    def _free_prefix(self, points: np.ndarray) -> np.ndarray:
        """The predicted points up to the first the UE cannot stand at (a building)."""
        if points.shape[0] == 0:
            return points
        free = np.asarray(self.ports.free_points(points), dtype=bool)
        blocked = np.nonzero(~free)[0]
        return points[: blocked[0]] if blocked.size else points

    def _stretches(self, ue: np.ndarray) -> list[np.ndarray | None]:
        """The ``ue_stretch`` to try for a plan of the UE at ``ue``, best first: its
        predicted walk over plan_ahead_s (then half, a quarter), or a ring of
        serve_radius_m (then half) when it stands still; finally none."""
        opts = self.options
        tries: list[np.ndarray | None] = []
        if self.track.moving:
            v = self.track.velocity()
            for f in (1.0, 0.5, 0.25):
                pts = self._free_prefix(
                    stretch_points(ue, v, f * opts.plan_ahead_s, STRETCH_STEP_M)
                )
                if pts.shape[0] and not any(np.array_equal(pts, t) for t in tries if t is not None):
                    tries.append(pts)
        elif opts.serve_radius_m > 0:
            for f in (1.0, 0.5):
                pts = ring_points(ue, f * opts.serve_radius_m)
                pts = pts[np.asarray(self.ports.free_points(pts), dtype=bool)]
                if pts.shape[0]:
                    tries.append(pts)
        tries.append(None)
        return tries

    def _plan_call(self, *args: Any, **kwargs: Any) -> PlanOutcome:
        """One ``plan_relays`` call through the ports (counted in :attr:`plan_calls`)."""
        self.plan_calls += 1
        return self.ports.plan(*args, **kwargs)

    def _plan_ahead(
        self, ue: np.ndarray | None, start: np.ndarray | None, vehicles: list[int] | None = None
    ) -> PlanOutcome:
        """Plan for the UE at ``ue`` (None: the goal's) and where it may be next: one
        ``plan_relays`` call with every stretch (:meth:`_stretches`), the first that plans
        wins (the planner tries them in turn)."""
        if ue is None:  # the goal's UE (maybe geographic): the plan says where it is
            alone = self._plan_call(None, start, None, vehicles)
            if alone.code != 0:
                return alone
            tries = self._stretches(alone.ue)[:-1]
            if not tries:
                return alone
            plan = self._plan_stretches(None, start, tries, vehicles)
            if plan.code == 0 and not self.track.moving:
                return self._keeping(plan, start, tries[plan.stretch_part], vehicles)
            return plan if plan.code == 0 else alone
        return self._plan_stretches(ue, start, self._stretches(ue), vehicles)

    def _plan_stretches(
        self,
        ue: np.ndarray | None,
        start: np.ndarray | None,
        tries: list[np.ndarray | None],
        vehicles: list[int] | None,
    ) -> PlanOutcome:
        """One ``plan_relays`` call trying ``tries`` in turn (PlanRelays
        ``ue_stretch_sizes``; None: the UE alone)."""
        if len(tries) == 1:
            return self._plan_call(ue, start, tries[0], vehicles)
        sizes = [0 if t is None else int(t.shape[0]) for t in tries]
        points = np.concatenate([t for t in tries if t is not None], axis=0)
        return self._plan_call(ue, start, points, vehicles, ue_stretch_sizes=sizes)

    def _walk_off_loss(self, plan: PlanOutcome, ring: np.ndarray) -> float:
        """:func:`~prfi_ros.live.ahead.walk_off_loss_s` of ``plan`` within ``ring``."""
        radius = float(np.max(np.linalg.norm(ring - plan.ue[None, :], axis=1)))
        return walk_off_loss_s(
            plan.trajectories,
            plan.ue,
            plan.connection_time_s,
            self.options.walk_off_mps,
            radius,
            lambda positions, p: self.ports.ue_rate(plan, positions, p),
            self.ports.free_points,
            plan.rate_bps,
        )

    def _keeping(
        self,
        plan: PlanOutcome,
        start: np.ndarray | None,
        ring: np.ndarray,
        vehicles: list[int] | None,
    ) -> PlanOutcome:
        """Of ``plan`` and the plans of the next seeds (for the same ``ring``), the first
        that keeps a UE walking off served, else the one losing it least (then the least
        T_c, then the latest); a seed giving the same plan as the one before ends the
        search. The bridge builds the latest plan's missions, so a better earlier one is
        asked for again (its seed gives the same plan)."""
        if self.options.walk_off_mps <= 0:
            return plan
        best = latest = plan
        best_key = (round(self._walk_off_loss(plan, ring), 1), plan.connection_time_s)
        best_attempt = attempt = 0
        while best_key[0] > WALK_OFF_TOLERANCE_S + 1e-9 and attempt + 1 < WALK_OFF_TRIES:
            attempt += 1
            other = self._plan_call(None, start, ring, vehicles, attempt)
            if other.code != 0:
                break
            same = _same_paths(other, latest)
            latest = other
            key = (round(self._walk_off_loss(other, ring), 1), other.connection_time_s)
            if key <= best_key:
                best, best_key, best_attempt = other, key, attempt
            if same:  # the seeds give this one plan (e.g. the feasible initialization's)
                break
        self.walk_off_loss_s, self.walk_off_plans = best_key[0], attempt + 1
        if best is not latest:
            again = self._plan_call(None, start, ring, vehicles, best_attempt)
            self.walk_off_plans += 1
            if again.code != 0:  # the planner is gone meanwhile: the latest plan it made
                return latest
            best = again
        return best

    def _walk_off_note(self) -> str:
        """What the walk-off check did for the first plan (empty if it took the first)."""
        if self.walk_off_plans <= 1:
            return ""
        return (
            f" ({self.walk_off_plans} plans asked for one whose service holds for a UE "
            f"walking off at {self.options.walk_off_mps:g} m/s: it loses "
            f"{self.walk_off_loss_s:.1f} s)"
        )

    def _serves_ahead(self) -> tuple[bool, float, np.ndarray]:
        """Whether the plan's destination serves the UE at its positions predicted over
        lookahead_s; the least rate (bit/s) and where."""
        assert self.plan is not None
        ue = self._ue()
        dest = planned_positions(self.plan.trajectories, math.inf)
        pts = np.concatenate(
            [
                ue[None, :],
                self._free_prefix(
                    stretch_points(
                        ue, self.track.velocity(), self.options.lookahead_s, STRETCH_STEP_M
                    )
                ),
            ]
        )
        worst, where = math.inf, ue
        for p in pts:
            rate = self.ports.ue_rate(self.plan, dest, p)
            if rate < worst:
                worst, where = rate, p
        return worst >= self.plan.rate_bps, worst, where

    def _feedback(self, force: bool = False) -> float:
        """Publish feedback (at most every feedback_period_s unless forced); the UE rate."""
        now = time.monotonic()
        if self.plan is None:
            positions, reported, rate = np.zeros((0, 3)), False, 0.0
            current, count = [], []
            predicted, plan_id = math.inf, 0
        else:
            positions, reported = self._where()
            self.last_positions = positions
            rate = self.ports.ue_rate(self.plan, positions, self._ue())
            current, count = self.ports.progress(self.plan.vehicles)
            predicted = self.t_plan + self.plan.connection_time_s
            plan_id = self.plan.plan_id
        if force or now - self._last_feedback >= self.options.feedback_period_s:
            self._last_feedback = now
            self.ports.publish(
                LiveFeedback(
                    phase=self.machine.phase,
                    message=self.message,
                    plan_id=plan_id,
                    positions=positions,
                    positions_reported=reported,
                    mission_current=current,
                    mission_count=count,
                    ue_rate_bps=rate,
                    connection_time_s=predicted,
                    elapsed_s=self._elapsed(),
                    replans=self.replans,
                )
            )
        return rate

    def _outcome(self, code: int, message: str) -> MissionOutcome:
        achieved = self.clock.connection_time_s if self.clock is not None else math.inf
        plan = self.plan.plan if self.plan is not None else None
        return MissionOutcome(int(code), message, achieved, plan, self.replans)

    def _stopped(self) -> MissionOutcome | None:
        """The outcome if the goal must end now (cancel, preempt, shutdown)."""
        reason = self.ports.stop_reason()
        if reason is None:
            return None
        if reason == "preempt":
            return self._outcome(
                ErrorCode.PREEMPTED, "preempted by a newer goal; the relays fly on until it replans"
            )
        if reason == "shutdown":
            return self._outcome(ErrorCode.CANCELED, "relay_mission_node is shutting down")
        if self.t_start is None:
            return self._outcome(ErrorCode.CANCELED, "cancelled before the start; nothing flies")
        step = self.ports.stop_flight()
        if not step.ok:
            return self._outcome(
                ErrorCode.COMMAND_REJECTED,
                f"cancelled, but stopping the relays failed: {step.message}",
            )
        return self._outcome(ErrorCode.CANCELED, f"cancelled: {step.message}")

    def _wait(self, seconds: float) -> MissionOutcome | None:
        """Sleep about ``seconds`` in ticks; the outcome if the goal must end meanwhile."""
        deadline = time.monotonic() + seconds
        while True:
            stopped = self._stopped()
            if stopped is not None:
                return stopped
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            time.sleep(min(self.options.tick_s, left))

    # ------------------------------------------------------------------ phases
    def run(self) -> MissionOutcome:
        """Plan, upload, start (or wait), fly and serve; the mission's outcome."""
        self._feedback(force=True)
        if self.options.airborne is not None:
            seen = self.options.airborne_vehicles
            vehicles = list(seen) if seen else list(range(1, len(self.options.airborne) + 1))
            return self._run_airborne(self.options.airborne, vehicles)
        self._observe_ue()
        plan = self._plan_ahead(None, None)
        if plan.code != 0:
            return self._outcome(plan.code, plan.message)
        self.plan = plan
        stopped = self._stopped()
        if stopped is not None:
            return stopped
        self._enter(Phase.UPLOADING, f"uploading plan {plan.plan_id}{self._walk_off_note()}")
        step = self.ports.upload(plan.plan_id)
        if not step.ok:
            return self._outcome(ErrorCode.UPLOAD_FAILED, f"upload failed: {step.message}")
        self._enter(Phase.WAITING_TO_START, f"uploaded: {step.message}")
        ended = self._until_started()
        if ended is not None:
            return ended
        return self._fly()

    def _run_airborne(self, last_seen: np.ndarray, vehicles: list[int]) -> MissionOutcome:
        """A preempting goal while the relays fly: plan from where they are and switch."""
        self.t_start = time.monotonic()
        reported = self.ports.positions(vehicles)
        if reported is not None:
            reported = np.where(np.isfinite(reported), reported, last_seen)
        self._observe_ue()
        plan = self._plan_ahead(None, last_seen if reported is None else reported, vehicles)
        if plan.code != 0:
            return self._outcome(plan.code, plan.message)
        self.plan = plan
        self._enter(Phase.UPLOADING, f"switching the relays to plan {plan.plan_id}")
        step = self.ports.switch(plan.plan_id)
        if not step.ok:
            return self._outcome(ErrorCode.UPLOAD_FAILED, f"switch failed: {step.message}")
        return self._fly(message=f"flying plan {plan.plan_id}: {step.message}")

    def _until_started(self) -> MissionOutcome | None:
        """Start now (goal option ``start``) or wait for the operator's start."""
        if self.options.start:
            step = self.ports.start()
            if not step.ok:
                return self._outcome(ErrorCode.START_FAILED, f"start failed: {step.message}")
            self.message = step.message
            return None
        self.message = "uploaded; waiting for the operator's start (start_missions)"
        self._feedback(force=True)
        while not self.ports.started():
            stopped = self._wait(self.options.tick_s)
            if stopped is not None:
                return stopped
            self._feedback()
        return None

    def _fly(self, message: str = "") -> MissionOutcome:
        """Fly and serve until served (or, with keep_serving, until cancelled)."""
        assert self.plan is not None
        if self.t_start is None:
            self.t_start = time.monotonic()
        self.clock = ConnectionClock(self.plan.rate_bps)
        self._enter(Phase.FLYING, message or f"flying plan {self.plan.plan_id}")
        triggers = ReplanTriggers(
            self.options.replan_distance_m, self.plan.ue, self.plan.map_revision
        )
        while True:
            stopped = self._wait(self.options.tick_s)
            if stopped is not None:
                return stopped
            self._observe_ue()
            rate = self._feedback()
            newly = self.clock.observe(self._elapsed(), rate)
            phase = self.machine.phase
            if self.clock.served and phase == Phase.FLYING:
                self._enter(
                    Phase.SERVING,
                    f"serving the UE at {rate / 1e6:.1f} Mbit/s"
                    + (f" (T_c {self.clock.connection_time_s:.1f} s)" if newly else ""),
                )
                if not self.options.keep_serving:
                    return self._outcome(ErrorCode.SUCCESS, self.message)
            elif not self.clock.served and phase == Phase.SERVING:
                self._enter(Phase.FLYING, f"UE rate {rate / 1e6:.1f} Mbit/s below the requirement")
            reason = self._trigger(triggers)
            if reason is not None:
                failed = self._replan(reason, triggers)
                if failed is not None:
                    return failed

    def _observe_ue(self) -> None:
        ue = self.ports.ue_position()
        if ue is not None:
            self.track.observe(time.monotonic(), ue)

    def _trigger(self, triggers: ReplanTriggers) -> str | None:
        """The first replanning trigger that fired, if any."""
        assert self.plan is not None
        for uav in self.ports.lost_relays(self.plan.vehicles):
            reason = triggers.relay_lost(uav)
            if reason is not None:
                return reason
        reason = triggers.map_changed(self.ports.map_revision())
        if reason is not None:
            return reason
        ue = self.ports.ue_position()
        if ue is None:
            return None
        if self.options.replan_on == "distance":
            return triggers.ue_moved(ue)
        now = time.monotonic()
        if now - self._last_rate_check < RATE_CHECK_S:
            return None
        if now - self._last_rate_replan < RATE_REPLAN_GAP_S:
            return None
        self._last_rate_check = now
        serves, worst, where = self._serves_ahead()
        if serves:
            return None
        self._last_rate_replan = now
        x, y, z = (float(v) for v in where)
        return (
            f"the relays' destination gives the UE {worst / 1e6:.1f} Mbit/s at "
            f"({x:.1f}, {y:.1f}, {z:.1f}) m within lookahead_s {self.options.lookahead_s:g} s"
        )

    def _replan(self, reason: str, triggers: ReplanTriggers) -> MissionOutcome | None:
        """Plan from the relays' positions, switch them to it; an outcome only on failure."""
        assert self.plan is not None
        self._enter(Phase.REPLANNING, f"replanning: {reason}")
        positions, _ = self._where()
        vehicles = list(self.plan.vehicles)
        lost = [uav for uav in vehicles if uav in triggers.lost]
        if lost:
            # The others go on, in chain order: plan UAV j is the j-th vehicle left.
            keep = [j for j, uav in enumerate(vehicles) if uav not in triggers.lost]
            if not keep:
                step = self.ports.stop_flight()
                return self._outcome(
                    ErrorCode.RELAY_LOST, f"{reason}: no relay left; {step.message}"
                )
            positions, vehicles = positions[keep], [vehicles[j] for j in keep]
        ue = self._ue()
        t_replan = self._elapsed()
        t0, calls = time.monotonic(), self.plan_calls
        plan = self._plan_ahead(ue, positions, vehicles)
        plan_s, calls = time.monotonic() - t0, self.plan_calls - calls
        if plan.code != 0 and lost:
            step = self.ports.stop_flight()
            return self._outcome(
                ErrorCode.RELAY_LOST,
                f"{reason}: relay(s) {', '.join(map(str, vehicles))} cannot serve the UE "
                f"without it ({plan.message}); stopping them: {step.message}",
            )
        if plan.code != 0:
            # The relays keep their missions; the next trigger tries again.
            triggers.planned(ue, self.ports.map_revision())
            self._enter(
                Phase.FLYING, f"replan failed, flying plan {self.plan.plan_id} on: {plan.message}"
            )
            return None
        self._enter(Phase.UPLOADING, f"switching the relays to plan {plan.plan_id} ({reason})")
        t0 = time.monotonic()
        step = self.ports.switch(plan.plan_id)
        switch_s = time.monotonic() - t0
        triggers.planned(plan.ue, plan.map_revision)
        if not step.ok:
            self._enter(
                Phase.FLYING,
                f"switch to plan {plan.plan_id} failed; the relays keep plan "
                f"{self.plan.plan_id}: {step.message}",
            )
            return None
        self.plan, self.t_plan = plan, t_replan
        self.replans += 1
        self._enter(
            Phase.FLYING,
            f"flying plan {plan.plan_id}: {step.message} (replan: planned in {plan_s:.3f} s, "
            f"{calls} plan_relays call(s), planner {plan.planning_time_s:.3f} s, stretch "
            f"{plan.stretch_part}; switched in {switch_s:.3f} s)",
        )
        return None
