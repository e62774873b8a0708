"""planner_node: serves ``plan_relays`` (prfi_interfaces/srv/PlanRelays) on the latest map.

It subscribes to the latched ``channel_map`` and answers every request with an error code
and a message naming the request field at fault, never by dying. Until a map has arrived a
request waits at most ``map_wait_s`` and then gets NO_MAP. A new map (or a change of a
planning parameter) drops the per-scene preparation; it is rebuilt at once in the
background, and the next plan uses it.

On success the node publishes, latched, each UAV's trajectory on ``uav<k>/planned_path``
(nav_msgs/Path; k = 1 is next to the BS) and the whole plan on ``relay_plan``
(prfi_interfaces/RelayPlan). Path stamps: header.stamp is the plan epoch (t = 0, all UAVs at
the BS), each pose is stamped epoch + its planned arrival time.

Threading: the map subscription has its own callback group; plan requests run in a
bounded group (at most ``max_parallel_plans`` at once) on a MultiThreadedExecutor with
spare threads, so a slow plan or a burst of requests never starves map updates or the
parameter services. Each plan honours its time budget: the library stops with TIMEOUT when
its budget is spent between stages, and the node answers TIMEOUT at the latest after
time_budget_s + timeout_grace_s, abandoning a plan that is still running (it finishes on a
daemon thread, holding its planning slot, and its result is dropped).
"""

from __future__ import annotations

import math
import sys
import threading
import time
import traceback
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

from nav_msgs.msg import Path
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node

from prfi_interfaces.msg import ChannelMap, RelayPlan
from prfi_interfaces.srv import PlanRelays
from prfi_ros.nodes.callback_groups import BoundedCallbackGroup
from prfi_ros.nodes.map_codec import map_from_message
from prfi_ros.nodes.parameters import ParamSpec, current_values, declare, parameter_validator
from prfi_ros.nodes.plan_messages import (
    RequestDefaults,
    fill_response,
    plan_request,
    relay_plan_message,
    result_paths,
    subnormal_field,
    vehicles_problem,
)
from prfi_ros.nodes.plan_runner import PlanAbandoned, PlanRunner, RunnerClosed
from prfi_ros.nodes.qos import LATCHED_QOS, SERVICE_QOS
from prfi_ros.nodes.spin import run_node
from prfi_ros.planning.channels import CHANNEL_NAMES
from prfi_ros.planning.errors import ConfigError, ErrorCode, PrfiError
from prfi_ros.planning.plan_types import (
    MAX_RELAYS,
    PLANNER_NAMES,
    SUPPORTED_RELAYS,
    PlannerSettings,
    PlanResult,
)
from prfi_ros.planning.planner import Planner
from prfi_ros.planning.radio import RadioProfile
from prfi_ros.planning.scene import Scene

# Re-exported for clients that imported it from here.
__all__ = ["LATCHED_QOS", "PARAMETERS", "PlannerNode", "main"]

_MAX_RATE_BPS = 1e12


def _grid_spacing_check(value: Any) -> str | None:
    v = list(value)
    if any(x == 0 for x in v) and any(x != 0 for x in v):
        return f"grid_spacing_m must be all 0 (the map's flight grid) or all > 0 m, got {v}"
    return None


PARAMETERS = (
    ParamSpec(
        "map_wait_s",
        2.0,
        "how long a request waits for a first channel_map before NO_MAP, s",
        value_range=(0.0, 60.0),
    ),
    ParamSpec("frame_id", "", "frame of requests and paths; empty: the map's frame"),
    ParamSpec("planner", "prfi", "default planner", choices=PLANNER_NAMES),
    ParamSpec("relays", 2, "default number of relay UAVs K", value_range=(1, MAX_RELAYS)),
    ParamSpec(
        "min_ue_rate_bps",
        100e6,
        "default minimum UE rate r_UE^min, bit/s",
        value_range=(1.0, _MAX_RATE_BPS),
    ),
    ParamSpec(
        "cc_rate_bps",
        1000.0,
        "command-and-control rate r_CC consumed by each UAV, bit/s",
        value_range=(0.0, _MAX_RATE_BPS),
    ),
    ParamSpec("max_speed_mps", 2.5, "maximum UAV speed v_max, m/s", value_range=(0.01, 100.0)),
    ParamSpec(
        "speed_reserve_mps",
        0.0,
        "default speed kept back for catching up, m/s: trajectories fly at most "
        "max_speed_mps minus it (0: at max_speed_mps, the paper's setting)",
        value_range=(0.0, 100.0),
    ),
    ParamSpec(
        "time_budget_s", 30.0, "default planning time budget, s", value_range=(0.001, 3600.0)
    ),
    ParamSpec(
        "seed", 1, "default random seed; 0: a fresh seed for every plan", value_range=(0, 2**31 - 1)
    ),
    ParamSpec(
        "takeoff_spacing_m",
        6.0,
        "default take-off ring around the launch point: neighbours this far apart, m "
        "(0 with min_separation_m 0: all at the BS, the paper's setting)",
        value_range=(0.0, 1000.0),
    ),
    ParamSpec(
        "min_separation_m",
        5.0,
        "default minimum distance between any two relays at every time, m (0: none)",
        value_range=(0.0, 1000.0),
    ),
    ParamSpec(
        "n_samples", 500, "C, configuration points sampled by PRFI/PRM", value_range=(1, 100_000)
    ),
    ParamSpec("neighbours", 50, "nearest neighbours per roadmap node", value_range=(1, 10_000)),
    ParamSpec(
        "grid_spacing_m",
        [0.0, 0.0, 0.0],
        "flight-grid step along x, y, z, m; all 0: the map's flight grid",
        value_range=(0.0, 1000.0),
        length=3,
        check=_grid_spacing_check,
    ),
    ParamSpec("planning_channel", "los", "channel model PRFI/PRM plan on", choices=CHANNEL_NAMES),
    ParamSpec(
        "timeout_grace_s",
        1.0,
        "extra wait beyond the time budget before a plan is abandoned with TIMEOUT, s",
        value_range=(0.0, 60.0),
    ),
    ParamSpec(
        "max_parallel_plans",
        2,
        "plan requests served at once (more wait in the service queue)",
        value_range=(1, 16),
        read_only=True,
    ),
)

#: Parameters that change the planner's settings (and so its preparation).
SETTINGS_KEYS = ("n_samples", "neighbours", "grid_spacing_m", "planning_channel")


def _relays_check(values: Mapping[str, Any]) -> str | None:
    planner, relays = values["planner"], values["relays"]
    if relays not in SUPPORTED_RELAYS.get(planner, ()):
        supported = ", ".join(map(str, SUPPORTED_RELAYS.get(planner, ())))
        return f"relays {relays} is not supported by planner {planner} (supports {supported})"
    return None


def _speed_check(values: Mapping[str, Any]) -> str | None:
    reserve, limit = values["speed_reserve_mps"], values["max_speed_mps"]
    if reserve >= limit:
        return f"speed_reserve_mps {reserve:g} must be below max_speed_mps {limit:g} m/s"
    return None


#: Checks across parameters, by the key each one names.
CROSS_CHECKS = (("relays", _relays_check), ("speed_reserve_mps", _speed_check))


def _cross_problem(values: Mapping[str, Any]) -> tuple[str, str] | None:
    """The first cross-parameter problem of ``values``: (key, reason), or None."""
    for key, check in CROSS_CHECKS:
        reason = check(values)
        if reason:
            return key, reason
    return None


def _cross_check(values: Mapping[str, Any]) -> str | None:
    """The reason of :func:`_cross_problem` (a parameter update's check)."""
    problem = _cross_problem(values)
    return problem[1] if problem else None


def planner_settings(values: Mapping[str, Any]) -> PlannerSettings:
    """Library planner settings from the node's parameter values.

    r_CC and v_max are not among them: every request passes its own (or the default).
    """
    spacing = [float(v) for v in values["grid_spacing_m"]]
    return replace(
        PlannerSettings(),
        n_samples=int(values["n_samples"]),
        neighbours=int(values["neighbours"]),
        planning_channel=str(values["planning_channel"]),
        grid_spacing=tuple(spacing) if all(v > 0 for v in spacing) else None,  # type: ignore[arg-type]
    )


def request_defaults(values: Mapping[str, Any]) -> RequestDefaults:
    """What zero or empty request fields mean, from the node's parameter values."""
    return RequestDefaults(
        min_ue_rate_bps=float(values["min_ue_rate_bps"]),
        cc_rate_bps=float(values["cc_rate_bps"]),
        relays=int(values["relays"]),
        max_speed_mps=float(values["max_speed_mps"]),
        planner=str(values["planner"]),
        time_budget_s=float(values["time_budget_s"]),
        seed=int(values["seed"]),
        takeoff_spacing_m=float(values["takeoff_spacing_m"]),
        min_separation_m=float(values["min_separation_m"]),
        speed_reserve_mps=float(values["speed_reserve_mps"]),
    )


@dataclass
class MapEntry:
    """The latest channel map as the planner sees it (or why it cannot be planned on)."""

    revision: int
    frame_id: str
    scene: Scene | None
    radio: RadioProfile | None
    error: str = ""


class PlannerNode(Node):
    """Plan relay trajectories on request, on the latest channel map."""

    def __init__(self) -> None:
        super().__init__("planner_node")
        values = declare(self, PARAMETERS)
        problem = _cross_problem(values)
        if problem:
            raise ConfigError(*problem)
        self._map: MapEntry | None = None
        self._map_arrived = threading.Condition()
        self._closing = False
        self._planner: tuple[tuple[Any, ...], Planner] | None = None
        self._planner_lock = threading.Lock()
        self._publish_lock = threading.Lock()
        self._plan_id = 0
        self._published_uavs = 0
        self._path_pubs: dict[int, Any] = {}
        self.plan_group = BoundedCallbackGroup(int(values["max_parallel_plans"]))
        self.runner = PlanRunner(int(values["max_parallel_plans"]))
        self.create_subscription(
            ChannelMap,
            "channel_map",
            self._on_map,
            LATCHED_QOS,
            callback_group=MutuallyExclusiveCallbackGroup(),
        )
        self.plan_pub = self.create_publisher(RelayPlan, "relay_plan", LATCHED_QOS)
        self.add_on_set_parameters_callback(
            parameter_validator(PARAMETERS, lambda: current_values(self, PARAMETERS), _cross_check)
        )
        self.add_post_set_parameters_callback(self._on_parameters_set)
        self.create_service(
            PlanRelays,
            "plan_relays",
            self._on_plan,
            qos_profile=SERVICE_QOS,
            callback_group=self.plan_group,
        )
        self.get_logger().info("serving plan_relays; waiting for channel_map")

    # ------------------------------------------------------------------ map
    def _on_map(self, msg: ChannelMap) -> None:
        try:
            scene, radio = map_from_message(msg)
            entry = MapEntry(int(msg.revision), msg.header.frame_id, scene, radio)
        except PrfiError as err:
            entry = MapEntry(int(msg.revision), msg.header.frame_id, None, None, str(err))
        except Exception as exc:  # a bad map must not end the node
            entry = MapEntry(int(msg.revision), msg.header.frame_id, None, None, repr(exc))
        with self._map_arrived:
            self._map = entry
            self._map_arrived.notify_all()
        if entry.error:
            self.get_logger().error(
                f"channel map revision {entry.revision} unusable: {entry.error}"
            )
            return
        self.get_logger().info(
            f"channel map revision {msg.revision} ({msg.scene_name}, frame {entry.frame_id})"
        )
        self._prepare_in_background()

    def _wait_for_map(self, wait_s: float) -> MapEntry | None:
        deadline = time.monotonic() + wait_s
        with self._map_arrived:
            while self._map is None:
                remaining = deadline - time.monotonic()
                if remaining <= 0 or self._closing:
                    return None
                self._map_arrived.wait(remaining)
            return self._map

    def close(self) -> None:
        """At shutdown: release every request waiting for a map or a plan at once."""
        with self._map_arrived:
            self._closing = True
            self._map_arrived.notify_all()
        self.runner.close()

    # ------------------------------------------------------------------ planner cache
    def _planner_for(self, entry: MapEntry, values: Mapping[str, Any]) -> Planner:
        """The planner of this map revision and these settings (built once, then cached)."""
        settings = planner_settings(values)
        key = (entry.revision, id(entry), settings)
        with self._planner_lock:
            if self._planner is None or self._planner[0] != key:
                assert entry.scene is not None and entry.radio is not None
                self._planner = (key, Planner(entry.scene, entry.radio, settings))
            return self._planner[1]

    def _prepare_in_background(self) -> None:
        """Build the per-scene preparation of the current map now, off the executor."""
        with self._map_arrived:
            entry = self._map
        if entry is None or entry.error:
            return
        values = current_values(self, PARAMETERS)
        planner = self._planner_for(entry, values)

        def prepare() -> None:
            try:
                seconds = planner.prepare([str(values["planner"])])  # its one-off work too
                self.get_logger().info(f"prepared map revision {entry.revision} in {seconds:.3f} s")
            except Exception as exc:  # reported again by the next plan
                self.get_logger().error(f"preparation of revision {entry.revision} failed: {exc!r}")

        threading.Thread(target=prepare, name="prepare", daemon=True).start()

    def _on_parameters_set(self, params: list[Any]) -> None:
        if {p.name for p in params} & {*SETTINGS_KEYS, "planner"}:  # the planner's own too
            self._prepare_in_background()

    # ------------------------------------------------------------------ planning
    def _on_plan(
        self, request: PlanRelays.Request, response: PlanRelays.Response
    ) -> PlanRelays.Response:
        try:
            return self._serve(request, response)
        except Exception as exc:  # the node must survive any request
            self.get_logger().error(f"plan_relays failed: {exc!r}\n{traceback.format_exc()}")
            response.error_code = PlanRelays.Response.UNKNOWN
            response.error_msg = f"UNKNOWN: internal error: {exc!r}"
            response.paths = []
            return response

    def _fail(
        self, response: PlanRelays.Response, code: ErrorCode, field: str, message: str
    ) -> PlanRelays.Response:
        response.error_code = int(code)
        response.error_msg = (
            f"{code.name}: {field}: {message}" if field else f"{code.name}: {message}"
        )
        response.paths = []
        self.get_logger().warning(f"plan_relays: {response.error_msg}")
        return response

    def _serve(
        self, request: PlanRelays.Request, response: PlanRelays.Response
    ) -> PlanRelays.Response:
        values = current_values(self, PARAMETERS)
        response.connection_time_s = float("inf")
        entry = self._wait_for_map(float(values["map_wait_s"]))
        if entry is None:
            return self._fail(
                response,
                ErrorCode.NO_MAP,
                "",
                f"no channel_map received within map_wait_s ({values['map_wait_s']} s); "
                "is channel_map_node running?",
            )
        response.map_revision = entry.revision
        if entry.error:
            return self._fail(
                response,
                ErrorCode.INVALID_MAP,
                "",
                f"channel_map revision {entry.revision} cannot be planned on: {entry.error}",
            )
        frame = str(values["frame_id"]) or entry.frame_id
        if values["frame_id"] and entry.frame_id and entry.frame_id != values["frame_id"]:
            return self._fail(
                response,
                ErrorCode.INVALID_MAP,
                "",
                f"the map is in frame '{entry.frame_id}', the node's frame_id is "
                f"'{values['frame_id']}'",
            )
        if request.header.frame_id not in ("", frame):
            return self._fail(
                response,
                ErrorCode.INVALID_ARGUMENT,
                "header.frame_id",
                f"positions must be in the map frame '{frame}' (or ''), got "
                f"'{request.header.frame_id}'",
            )
        bad = subnormal_field(request)
        if bad is not None:
            return self._fail(
                response,
                ErrorCode.INVALID_ARGUMENT,
                bad[0],
                f"{bad[1]!r} is not a usable number: was a Python int put in this float64 "
                "field? rclpy serialises ints there wrongly; send a float (e.g. 100e6)",
            )
        lib_request = plan_request(request, request_defaults(values))
        vehicles = [int(v) for v in getattr(request, "vehicles", [])]
        bad_vehicles = vehicles_problem(vehicles, int(lib_request.relays), MAX_RELAYS)
        if bad_vehicles is not None:
            return self._fail(response, ErrorCode.INVALID_ARGUMENT, "vehicles", bad_vehicles)
        planner = self._planner_for(entry, values)
        try:
            planner.prepare()
        except PrfiError as err:
            return self._fail(
                response,
                ErrorCode.INVALID_CONFIG,
                "",
                f"the planner cannot be prepared on map revision {entry.revision} with the "
                f"node's parameters (grid_spacing_m?): {err}",
            )
        budget = lib_request.time_budget_s
        if budget is None or not math.isfinite(budget) or budget <= 0:
            budget = float(values["time_budget_s"])  # the library rejects the request itself
        grace = float(values["timeout_grace_s"])
        started = time.perf_counter()
        try:
            result = self.runner.run(lambda: _timed_plan(planner, lib_request), budget + grace)
        except RunnerClosed:
            response.planning_time_s = time.perf_counter() - started
            return self._fail(
                response, ErrorCode.UNKNOWN, "", "planner_node is shutting down; plan abandoned"
            )
        except PlanAbandoned as exc:
            response.planning_time_s = time.perf_counter() - started
            return self._fail(
                response,
                ErrorCode.TIMEOUT,
                "time_budget_s",
                f"no plan within time_budget_s {budget:g} s + timeout_grace_s {grace:g} s "
                f"({'abandoned while running' if exc.started else 'every planning slot busy'})",
            )
        if not result.ok:
            fill_response(response, result, [])
            self.get_logger().warning(f"plan_relays: {response.error_msg}")
            return response
        self._publish(result, entry, frame, response, vehicles)
        self.get_logger().info(
            f"plan {response.plan_id}: {result.planner}, {result.relays} relay(s), "
            f"T_c {result.connection_time_s:.2f} s, planned in {result.planning_time_s:.3f} s "
            f"({result.diagnostics.get('cpu_s', 0.0):.3f} s CPU, "
            f"{result.diagnostics.get('edges_checked', 0)} edges checked)"
        )
        return response

    def _publish(
        self,
        result: PlanResult,
        entry: MapEntry,
        frame: str,
        response: PlanRelays.Response,
        vehicles: list[int] | None = None,
    ) -> None:
        """Fill the response and publish paths and plan, latched (one plan at a time)."""
        with self._publish_lock:
            epoch = self.get_clock().now().to_msg()
            paths = result_paths(result, epoch, frame)
            fill_response(response, result, paths)
            self._plan_id += 1
            response.plan_id = self._plan_id
            for k, path in enumerate(paths, start=1):
                self._path_pub(k).publish(path)
            # A plan with fewer UAVs than the last one: clear the stale latched paths.
            for k in range(len(paths) + 1, self._published_uavs + 1):
                empty = Path()
                empty.header.frame_id = frame
                empty.header.stamp = epoch
                self._path_pub(k).publish(empty)
            self._published_uavs = len(paths)
            self.plan_pub.publish(
                relay_plan_message(
                    result, paths, epoch, frame, self._plan_id, entry.revision, vehicles
                )
            )

    def _path_pub(self, k: int) -> Any:
        if k not in self._path_pubs:
            self._path_pubs[k] = self.create_publisher(Path, f"uav{k}/planned_path", LATCHED_QOS)
        return self._path_pubs[k]


def _timed_plan(planner: Planner, request: Any) -> PlanResult:
    """``planner.plan(request)`` with the CPU time of its thread in ``diagnostics["cpu_s"]``."""
    cpu = time.thread_time()
    result = planner.plan(request)
    result.diagnostics["cpu_s"] = time.thread_time() - cpu
    return result


def main(args: list[str] | None = None) -> int:
    """Run planner_node until shut down; 2 if the start-up parameters are invalid."""
    return run_node(
        "planner_node",
        PlannerNode,
        lambda node: MultiThreadedExecutor(num_threads=node.plan_group.limit + 2),
        args,
    )


if __name__ == "__main__":
    sys.exit(main())
