"""relay_mission_node: the RelayMission action, from a goal to a served UE.

A thin adapter: :class:`~prfi_ros.live.runner.MissionRunner` drives the phases; this node
gives it the node set as ports: ``plan_relays`` (planner_node), ``upload_missions`` /
``start_missions`` (waypoint_bridge_node), the latched ``relay_plan``,
``uav<k>/mission_status`` and ``channel_map``, the relays' ``uav<k>/pose`` and the UE's
``ue/position``. One goal runs at a time: a new goal preempts the running one (which ends
PREEMPTED) and, if the relays fly, replans from where they are. A cancelled goal in
flight makes the relays hold position (``on_cancel: hold``) or return (``return``).
"""

from __future__ import annotations

import math
import sys
import threading
import time
import traceback
from typing import Any

import numpy as np
from geometry_msgs.msg import Point, PointStamped, PoseStamped
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from std_srvs.srv import Trigger

from prfi_interfaces.action import RelayMission
from prfi_interfaces.msg import ChannelMap, MissionStatus, RelayPlan, RelayState
from prfi_interfaces.srv import PlanRelays
from prfi_ros.live.prediction import RatePredictor
from prfi_ros.live.runner import (
    REPLAN_ON,
    LiveFeedback,
    MissionOutcome,
    MissionRunner,
    PlanOutcome,
    RunnerOptions,
    StepOutcome,
)
from prfi_ros.nodes.map_codec import map_from_message, point_array
from prfi_ros.nodes.mission_messages import plan_trajectories
from prfi_ros.nodes.outcome_log import log_outcome
from prfi_ros.nodes.parameters import ParamSpec, current_values, declare, parameter_validator
from prfi_ros.nodes.qos import LATCHED_QOS
from prfi_ros.nodes.spin import run_node
from prfi_ros.planning.errors import ErrorCode
from prfi_ros.planning.plan_types import MAX_RELAYS
from prfi_ros.planning.trajectory import Trajectory

PARAMETERS = (
    ParamSpec(
        "replan_on",
        "rate",
        "rate: replan when the relays' destination is predicted not to serve the UE within "
        "lookahead_s (keep it while it serves); distance: whenever the UE moved "
        "replan_distance_m (a goal's replan_on overrides it)",
        choices=REPLAN_ON,
    ),
    ParamSpec(
        "replan_distance_m",
        5.0,
        "with replan_on distance: replan when the UE moved this far from the position "
        "planned for, m (a goal's replan_distance_m overrides it)",
        value_range=(0.1, 100_000.0),
    ),
    ParamSpec(
        "lookahead_s",
        10.0,
        "with replan_on rate: the UE's walk is checked this far ahead, s (velocity from "
        "ue/position; a goal's lookahead_s overrides it)",
        value_range=(0.0, 3600.0),
    ),
    ParamSpec(
        "plan_ahead_s",
        30.0,
        "a replan of a walking UE asks for a destination serving its predicted walk over "
        "this long, s (PlanRelays ue_stretch; a goal's plan_ahead_s overrides it)",
        value_range=(0.0, 3600.0),
    ),
    ParamSpec(
        "serve_radius_m",
        0.0,
        "a UE standing still: the destination also serves a ring of this radius around it, "
        "m (0: its point only; a goal's serve_radius_m overrides it)",
        value_range=(0.0, 10_000.0),
    ),
    ParamSpec(
        "on_cancel",
        "hold",
        "what the relays do when a goal in flight is cancelled",
        choices=("hold", "return"),
    ),
    ParamSpec("feedback_period_s", 0.5, "feedback at most this often, s", value_range=(0.02, 60.0)),
    ParamSpec(
        "service_wait_s",
        10.0,
        "how long to wait for planner_node's or waypoint_bridge_node's services, s",
        value_range=(0.1, 600.0),
    ),
    ParamSpec(
        "upload_timeout_s",
        120.0,
        "longest upload (or start) the mission waits for, s",
        value_range=(1.0, 3600.0),
    ),
    ParamSpec(
        "pose_timeout_s",
        2.0,
        "a relay position older than this is not used (the plan's is), s",
        value_range=(0.1, 600.0),
    ),
)

#: Goal fields that are PlanRelays request fields, copied one for one.
PLAN_FIELDS = (
    "header",
    "bs",
    "ue",
    "min_ue_rate_bps",
    "cc_rate_bps",
    "num_relays",
    "max_speed_mps",
    "planner",
    "time_budget_s",
    "seed",
    "geographic",
    "bs_geo",
    "ue_geo",
)


def plan_request(goal: Any) -> PlanRelays.Request:
    """The PlanRelays request of a RelayMission goal (the same fields)."""
    request = PlanRelays.Request()
    for name in PLAN_FIELDS:
        setattr(request, name, getattr(goal, name))
    return request


#: The goal's own options (not PlanRelays fields) and their bounds (0: node parameter).
GOAL_OPTIONS = ("replan_distance_m", "lookahead_s", "plan_ahead_s", "serve_radius_m")


def goal_option_problem(goal: Any) -> str | None:
    """Why a goal's mission options are bad (``<field>: <reason>``), or None."""
    if goal.replan_on and goal.replan_on not in REPLAN_ON:
        return (
            f"replan_on: must be {' or '.join(REPLAN_ON)} (or empty: the node's parameter), "
            f"got {goal.replan_on!r}"
        )
    for name in GOAL_OPTIONS:
        value = float(getattr(goal, name))
        if not math.isfinite(value) or value < 0:
            return f"{name}: must be a finite value >= 0 (0: the node's parameter), got {value}"
    return None


def plan_vehicles(plan: RelayPlan) -> list[int]:
    """The vehicle flying each of the plan's paths (RelayPlan.vehicles; empty: path k on
    vehicle k)."""
    return [int(v) for v in plan.vehicles] or list(range(1, len(plan.paths) + 1))


def planning_trajectories(plan: RelayPlan) -> list[Trajectory]:
    """The plan's trajectories as the planning library's (times s, positions m)."""
    return [Trajectory(tr.t, tr.xyz) for tr in plan_trajectories(plan)]


class _Pending:
    """A service response awaited from another executor thread (never spun here)."""

    def __init__(self) -> None:
        self.done = threading.Event()
        self.response: Any = None

    def finished(self, future: Any) -> None:
        self.response = future.result()
        self.done.set()


class RelayMissionNode(Node):
    """Serve the RelayMission action on top of planner_node and waypoint_bridge_node."""

    def __init__(self) -> None:
        super().__init__("relay_mission_node")
        self.values = declare(self, PARAMETERS)
        self.add_on_set_parameters_callback(
            parameter_validator(PARAMETERS, lambda: current_values(self, PARAMETERS))
        )
        self._lock = threading.Condition()
        self._closing = False
        self._status: dict[int, MissionStatus] = {}
        self._states: dict[int, RelayState] = {}
        self._poses: dict[int, tuple[float, np.ndarray]] = {}
        self._plans: dict[int, RelayPlan] = {}
        self._ue: np.ndarray | None = None
        self._map_revision = 0
        self._predictor: tuple[int, RatePredictor | None] = (0, None)
        self._map_msg: ChannelMap | None = None
        #: The goal that runs (or is about to), and the goals told to stop.
        self._current: Any = None
        self._preempted: set[bytes] = set()
        self._running: threading.Event = threading.Event()
        self._running.set()  # no run in progress
        #: Where the relays were last seen once a goal flew them (None: on the ground).
        self._airborne: np.ndarray | None = None
        self._airborne_vehicles: tuple[int, ...] | None = None

        topics = MutuallyExclusiveCallbackGroup()
        self._calls = ReentrantCallbackGroup()
        self.create_subscription(
            ChannelMap, "channel_map", self._on_map, LATCHED_QOS, callback_group=topics
        )
        self.create_subscription(
            RelayPlan, "relay_plan", self._on_plan, LATCHED_QOS, callback_group=topics
        )
        self.create_subscription(
            PointStamped, "ue/position", self._on_ue, 10, callback_group=topics
        )
        for k in range(1, MAX_RELAYS + 1):
            self.create_subscription(
                MissionStatus,
                f"uav{k}/mission_status",
                self._on_status,
                LATCHED_QOS,
                callback_group=topics,
            )
            self.create_subscription(
                RelayState,
                f"uav{k}/relay_state",
                self._on_state,
                LATCHED_QOS,
                callback_group=topics,
            )
            self.create_subscription(
                PoseStamped,
                f"uav{k}/pose",
                lambda msg, k=k: self._on_pose(k, msg),
                qos_profile_sensor_data,
                callback_group=topics,
            )
        self._plan_client = self.create_client(
            PlanRelays, "plan_relays", callback_group=self._calls
        )
        self._triggers = {
            name: self.create_client(Trigger, name, callback_group=self._calls)
            for name in (
                "upload_missions",
                "start_missions",
                "switch_missions",
                "hold_missions",
                "return_missions",
            )
        }
        self._server = ActionServer(
            self,
            RelayMission,
            "relay_mission",
            self._execute,
            callback_group=ReentrantCallbackGroup(),
            goal_callback=lambda _goal: GoalResponse.ACCEPT,
            handle_accepted_callback=self._on_accepted,
            cancel_callback=lambda _handle: CancelResponse.ACCEPT,
        )
        self.get_logger().info("serving relay_mission")

    # ------------------------------------------------------------------ topics
    def _on_map(self, msg: ChannelMap) -> None:
        with self._lock:
            self._map_revision = int(msg.revision)
            self._map_msg = msg

    def _on_plan(self, msg: RelayPlan) -> None:
        with self._lock:
            self._plans[int(msg.plan_id)] = msg
            for old in [p for p in self._plans if p < int(msg.plan_id) - 16]:
                del self._plans[old]
            self._lock.notify_all()

    def _on_status(self, msg: MissionStatus) -> None:
        with self._lock:
            self._status[int(msg.uav)] = msg
            self._lock.notify_all()

    def _on_state(self, msg: RelayState) -> None:
        with self._lock:
            self._states[int(msg.uav)] = msg

    def _on_pose(self, uav: int, msg: PoseStamped) -> None:
        p = msg.pose.position
        with self._lock:
            self._poses[uav] = (time.monotonic(), np.array([p.x, p.y, p.z], dtype=float))

    def _on_ue(self, msg: PointStamped) -> None:
        with self._lock:
            self._ue = point_array(msg.point)

    # ------------------------------------------------------------------ calls
    def _param(self, name: str) -> Any:
        return self.get_parameter(name).value

    def _call(self, client: Any, request: Any, timeout_s: float) -> Any:
        """The response of ``client`` to ``request``; None if no answer within the bounds."""
        wait_s = float(self._param("service_wait_s"))
        if not client.wait_for_service(timeout_sec=wait_s):
            return None
        pending = _Pending()
        client.call_async(request).add_done_callback(pending.finished)
        deadline = time.monotonic() + timeout_s
        while not pending.done.wait(0.1):
            if self._closing or time.monotonic() > deadline:
                return None
        return pending.response

    def _wait_until(self, predicate: Any, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        with self._lock:
            while not predicate():
                left = deadline - time.monotonic()
                if left <= 0 or self._closing:
                    return False
                self._lock.wait(min(left, 0.1))
            return True

    # ------------------------------------------------------------------ goals
    def _on_accepted(self, handle: Any) -> None:
        with self._lock:
            previous = self._current
            self._current = handle
            if previous is not None and previous.is_active:
                self._preempted.add(bytes(previous.goal_id.uuid))
        handle.execute()

    def _execute(self, handle: Any) -> RelayMission.Result:
        # The preempted goal ends at its next tick; this one starts where it left off.
        self._running.wait()
        self._running.clear()
        try:
            return self._run(handle)
        except Exception as exc:  # a goal, however odd, must not end the node
            self.get_logger().error(f"relay_mission failed: {exc!r}\n{traceback.format_exc()}")
            result = RelayMission.Result(
                error_code=int(ErrorCode.UNKNOWN),
                error_msg=f"UNKNOWN: internal error: {exc!r}",
                connection_time_s=math.inf,
            )
            handle.abort()
            return result
        finally:
            self._running.set()

    def _run(self, handle: Any) -> RelayMission.Result:
        goal = handle.request
        bad = goal_option_problem(goal)
        if bad is not None:
            outcome = MissionOutcome(int(ErrorCode.INVALID_ARGUMENT), bad, math.inf, None, 0)
            return self._finish(handle, outcome)

        def chosen(name: str) -> float:
            value = float(getattr(goal, name))
            return value if value > 0 else float(self._param(name))

        options = RunnerOptions(
            start=bool(goal.start),
            keep_serving=bool(goal.keep_serving),
            replan_distance_m=chosen("replan_distance_m"),
            replan_on=str(goal.replan_on) or str(self._param("replan_on")),
            lookahead_s=chosen("lookahead_s"),
            plan_ahead_s=chosen("plan_ahead_s"),
            serve_radius_m=chosen("serve_radius_m"),
            airborne=self._airborne,
            airborne_vehicles=self._airborne_vehicles,
            feedback_period_s=float(self._param("feedback_period_s")),
        )
        ports = _NodePorts(self, handle)
        runner = MissionRunner(ports, options)
        outcome = runner.run()
        with self._lock:
            if ports.flew:
                self._airborne = runner.last_positions
                self._airborne_vehicles = (
                    tuple(runner.plan.vehicles) if runner.plan is not None else None
                )
        return self._finish(handle, outcome)

    def _finish(self, handle: Any, outcome: MissionOutcome) -> RelayMission.Result:
        result = RelayMission.Result()
        result.error_code = int(outcome.code)
        name = ErrorCode(outcome.code).name if outcome.code in ErrorCode._value2member_map_ else ""
        text = outcome.message
        result.error_msg = (
            text if outcome.code == 0 or text.startswith(f"{name}:") else f"{name}: {text}"
        )
        result.connection_time_s = float(outcome.connection_time_s)
        if outcome.plan is not None:
            result.plan = outcome.plan
        result.replans = int(outcome.replans)
        log_outcome(self.get_logger(), outcome.code == 0, f"relay_mission: {result.error_msg}")
        if outcome.code == ErrorCode.SUCCESS:
            handle.succeed()
        elif outcome.code == ErrorCode.CANCELED and handle.is_cancel_requested:
            handle.canceled()
        else:
            handle.abort()
        return result

    def close(self) -> None:
        """At shutdown: every running goal ends at its next tick."""
        with self._lock:
            self._closing = True
            self._lock.notify_all()

    # ------------------------------------------------------------------ predictions
    def predictor(self) -> RatePredictor | None:
        """A rate predictor on the latest map (rebuilt when the map changes)."""
        with self._lock:
            msg, cached = self._map_msg, self._predictor
        if msg is None:
            return None
        if cached[0] != int(msg.revision) or cached[1] is None:
            try:
                scene, radio = map_from_message(msg)
                cached = (int(msg.revision), RatePredictor(scene, radio))
            except Exception as exc:  # an unusable map predicts nothing
                self.get_logger().warning(f"no rate prediction on map {msg.revision}: {exc!r}")
                cached = (int(msg.revision), None)
            with self._lock:
                self._predictor = cached
        return cached[1]


class _NodePorts:
    """The node set seen from one goal (see :class:`~prfi_ros.live.runner.Ports`)."""

    def __init__(self, node: RelayMissionNode, handle: Any) -> None:
        self.node = node
        self.handle = handle
        self.goal = handle.request
        self.flew = False
        self.plan_id = 0

    # -- planning
    def plan(
        self,
        ue: np.ndarray | None,
        start_config: np.ndarray | None,
        ue_stretch: np.ndarray | None = None,
        vehicles: list[int] | None = None,
        attempt: int = 0,
        ue_stretch_sizes: list[int] | None = None,
    ) -> PlanOutcome:
        node = self.node
        request = plan_request(self.goal)
        if attempt > 0:  # another plan: the goal's seed (0: the node's, 1) moved on
            request.seed = (int(self.goal.seed or 1) + attempt - 1) % (2**31 - 1) + 1
        if vehicles is not None:
            request.vehicles = [int(v) for v in vehicles]
        if ue_stretch is not None and len(ue_stretch):
            request.ue_stretch = [
                Point(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in ue_stretch
            ]
        if ue_stretch_sizes:
            request.ue_stretch_sizes = [int(n) for n in ue_stretch_sizes]
        if ue is not None:
            request.geographic = False
            request.ue = Point(x=float(ue[0]), y=float(ue[1]), z=float(ue[2]))
        if start_config is not None:
            if not hasattr(request, "start_config"):
                return PlanOutcome(
                    int(ErrorCode.INVALID_CONFIG),
                    "planning from the relays' positions in the air needs PlanRelays "
                    "start_config, which these interfaces do not have",
                )
            request.num_relays = len(start_config)
            request.start_config = [
                Point(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in start_config
            ]
        budget = float(self.goal.time_budget_s)
        timeout = (budget if math.isfinite(budget) and budget > 0 else 60.0) + 30.0
        response = node._call(node._plan_client, request, timeout)
        if response is None:
            return PlanOutcome(
                int(ErrorCode.NODE_UNAVAILABLE),
                "plan_relays: planner_node did not answer (is it running?)",
            )
        if int(response.error_code) != 0:
            return PlanOutcome(int(response.error_code), str(response.error_msg))
        plan_id = int(response.plan_id)
        if not node._wait_until(lambda: plan_id in node._plans, 5.0):
            return PlanOutcome(
                int(ErrorCode.NODE_UNAVAILABLE), f"relay_plan {plan_id} was not received"
            )
        with node._lock:
            msg = node._plans[plan_id]
        self.plan_id = plan_id
        return PlanOutcome(
            code=0,
            message=str(response.error_msg),
            plan_id=plan_id,
            trajectories=planning_trajectories(msg),
            bs=point_array(msg.bs),
            ue=point_array(msg.ue),
            rate_bps=float(msg.min_ue_rate_bps),
            r_cc_bps=float(msg.cc_rate_bps),
            connection_time_s=float(msg.connection_time_s),
            map_revision=int(msg.map_revision),
            plan=msg,
            vehicles=plan_vehicles(msg),
            planning_time_s=float(response.planning_time_s),
            stretch_part=int(getattr(response, "ue_stretch_part", 0)),
        )

    # -- the bridge
    def _vehicles(self) -> list[int]:
        with self.node._lock:
            msg = self.node._plans.get(self.plan_id)
        return plan_vehicles(msg) if msg is not None else []

    def _statuses(self, vehicles: list[int] | None = None) -> list[MissionStatus | None]:
        vehicles = self._vehicles() if vehicles is None else vehicles
        with self.node._lock:
            return [self.node._status.get(k) for k in vehicles]

    def _trigger(self, name: str) -> StepOutcome:
        node = self.node
        response = node._call(
            node._triggers[name], Trigger.Request(), float(node._param("upload_timeout_s"))
        )
        if response is None:
            return StepOutcome(False, f"{name}: waypoint_bridge_node did not answer")
        return StepOutcome(bool(response.success), str(response.message))

    def _built(self, plan_id: int) -> StepOutcome | None:
        """None once the bridge built plan ``plan_id``'s missions (the latched plan reaches
        it on its own), else why not."""

        def built() -> bool:
            return all(s is not None and s.plan_id == plan_id for s in self._statuses())

        if self.node._wait_until(built, float(self.node._param("service_wait_s"))):
            return None
        return StepOutcome(False, f"waypoint_bridge_node built no missions from plan {plan_id}")

    def upload(self, plan_id: int) -> StepOutcome:
        not_built = self._built(plan_id)
        if not_built is not None:
            return not_built
        step = self._trigger("upload_missions")
        if step.ok and not all(
            s is not None and s.last_good_plan_id == plan_id for s in self._statuses()
        ):
            return StepOutcome(False, f"a newer plan reached the bridge: {step.message}")
        return step

    def start(self) -> StepOutcome:
        step = self._trigger("start_missions")
        self.flew = self.flew or step.ok
        return step

    def switch(self, plan_id: int) -> StepOutcome:
        not_built = self._built(plan_id)
        if not_built is not None:
            return not_built
        step = self._trigger("switch_missions")
        self.flew = True
        return step

    def stop_flight(self) -> StepOutcome:
        what = "hold" if self.node._param("on_cancel") == "hold" else "return"
        return self._trigger(f"{what}_missions")

    def started(self) -> bool:
        statuses = self._statuses()
        ok = bool(statuses) and all(
            s is not None and s.state == MissionStatus.STATE_STARTED for s in statuses
        )
        self.flew = self.flew or ok
        return ok

    # -- what the relays report
    def positions(self, vehicles: list[int]) -> np.ndarray | None:
        if not vehicles:
            return None
        fresh = time.monotonic() - float(self.node._param("pose_timeout_s"))
        with self.node._lock:
            poses = [self.node._poses.get(k) for k in vehicles]
        if all(p is None or p[0] < fresh for p in poses):
            return None
        nan = np.full(3, np.nan)
        return np.stack([p[1] if p is not None and p[0] >= fresh else nan for p in poses])

    def progress(self, vehicles: list[int]) -> tuple[list[int], list[int]]:
        statuses = self._statuses(vehicles)
        with self.node._lock:
            states = [self.node._states.get(k) for k in vehicles]
        current, counts = [], []
        for status, state in zip(statuses, states, strict=True):
            heard = state is not None and state.mission_current >= 0
            current.append(max(0, int(state.mission_current)) if heard else 0)  # type: ignore[union-attr]
            if heard and state.mission_total >= 0:  # type: ignore[union-attr]
                counts.append(int(state.mission_total))  # type: ignore[union-attr]
            else:
                counts.append(int(status.item_count) if status is not None else 0)
        return current, counts

    def ue_position(self) -> np.ndarray | None:
        with self.node._lock:
            return None if self.node._ue is None else self.node._ue.copy()

    def map_revision(self) -> int:
        with self.node._lock:
            return self.node._map_revision

    def lost_relays(self, vehicles: list[int]) -> list[int]:
        with self.node._lock:
            states = [self.node._states.get(uav) for uav in vehicles]
        return [
            uav
            for uav, state in zip(vehicles, states, strict=True)
            if state is not None and state.link_state == RelayState.LINK_LOST
        ]

    def ue_rate(self, plan: PlanOutcome, positions: np.ndarray, ue: np.ndarray) -> float:
        predictor = self.node.predictor()
        if predictor is None or positions.shape[0] == 0:
            return 0.0
        return predictor.ue_rate(plan.bs, positions, ue, plan.r_cc_bps)

    def free_points(self, points: np.ndarray) -> np.ndarray:
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        predictor = self.node.predictor()
        if predictor is None:
            return np.zeros(pts.shape[0], dtype=bool)
        return predictor.free_points(pts)

    def stop_reason(self) -> str | None:
        node = self.node
        with node._lock:
            if node._closing:
                return "shutdown"
            if bytes(self.handle.goal_id.uuid) in node._preempted:
                return "preempt"
        return "cancel" if self.handle.is_cancel_requested else None

    def publish(self, feedback: LiveFeedback) -> None:
        msg = RelayMission.Feedback()
        msg.phase = int(feedback.phase)
        msg.phase_name = feedback.phase.label
        msg.message = feedback.message
        msg.plan_id = int(feedback.plan_id)
        msg.relay_positions = [
            Point(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in feedback.positions
        ]
        msg.positions_reported = bool(feedback.positions_reported)
        msg.mission_current = [int(v) for v in feedback.mission_current]
        msg.mission_count = [int(v) for v in feedback.mission_count]
        msg.ue_rate_bps = float(feedback.ue_rate_bps)
        msg.connection_time_s = float(feedback.connection_time_s)
        msg.elapsed_s = float(feedback.elapsed_s)
        msg.replans = int(feedback.replans)
        if self.handle.is_active:
            self.handle.publish_feedback(msg)


def main(args: list[str] | None = None) -> int:
    """Run relay_mission_node until shut down; 2 if the start-up parameters are invalid."""
    return run_node(
        "relay_mission_node", RelayMissionNode, lambda _: MultiThreadedExecutor(6), args
    )


if __name__ == "__main__":
    sys.exit(main())
