"""waypoint_bridge_node: the latest relay plan as MAVLink missions, uploaded and started on request.

Subscribes to the planner's latched ``relay_plan`` and builds one mission per UAV with the
mission library (resampled, timed, per autopilot profile). Nothing flies by itself:

- ``upload_missions`` (std_srvs/Trigger) uploads every UAV's mission to its autopilot and
  verifies it by download; a failed upload leaves that vehicle's last good mission known
  (``uav<k>/mission_status.last_good_plan_id``) and the upload can simply be retried;
- ``start_missions`` (std_srvs/Trigger) arms and starts all relays together, only if every
  vehicle holds the current plan's mission; with ``timed`` it then flies them on the plan's
  clock (:mod:`prfi_ros.mission.timed`, missions kept as the fallback on link loss);
- ``export_missions`` (prfi_interfaces/ExportMissions) writes ``.waypoints``/``.plan`` files;
- in flight (relay_mission_node's replanning and cancel): ``switch_missions`` uploads and
  verifies the latest plan's missions on relays that fly and switches them all at one moment
  (a relay whose upload failed keeps its previous mission; a retry switches only the relays
  not yet on the new plan); ``hold_missions`` /
  ``return_missions`` make every connected relay hold position / return to launch.

``auto_upload`` (off by default) uploads each new plan's missions as soon as they are built;
it never starts them. ``uav<k>/mission_status`` (MissionStatus, latched) reports each UAV.
Each connected relay's telemetry is published as ``uav<k>/pose``, ``uav<k>/fix`` and
``uav<k>/relay_state`` (telemetry_publishers.py: one connection per relay, opened at
start-up, shared with the uploads and the start).
"""

from __future__ import annotations

import contextlib
import math
import sys
import threading
import time
import traceback
from dataclasses import dataclass, field, replace

from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.exceptions import InvalidHandle
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from std_srvs.srv import Trigger

from prfi_interfaces.msg import MissionStatus, RelayPlan
from prfi_interfaces.srv import ExportMissions
from prfi_ros.mission import (
    PROFILES,
    MavLink,
    Mission,
    MissionOptions,
    MissionUploader,
    Origin,
    SigningConfig,
    UploadStatus,
    build_missions,
    export_missions,
    parse_connection,
    parse_origin,
    read_signing_key,
    start_missions,
)
from prfi_ros.mission.inflight import hold_position, return_home, switch_missions
from prfi_ros.mission.timed import TimedFlight, TimedOptions, begin_timed
from prfi_ros.nodes.mission_messages import plan_trajectories
from prfi_ros.nodes.outcome_log import log_outcome
from prfi_ros.nodes.parameters import ParamSpec, current_values, declare, parameter_validator
from prfi_ros.nodes.qos import LATCHED_QOS
from prfi_ros.nodes.spin import run_node
from prfi_ros.nodes.telemetry_publishers import (
    TELEMETRY_PARAMETERS,
    BridgeTelemetry,
    plan_origin,
)
from prfi_ros.planning.errors import ConfigError, ErrorCode, PrfiError


def _origin_problem(text: str) -> str | None:
    try:
        parse_origin(text)
    except PrfiError as err:
        return f"origin must be 'LAT,LON,ALT' (degrees, degrees, metres AMSL): {err.message}"
    return None


PARAMETERS = (
    ParamSpec(
        "origin",
        "47.397742,8.545594,488.0",
        "WGS-84 position of the map frame's origin: 'LAT,LON,ALT' (deg, deg, m above MSL), "
        "for plans whose map has no geodetic origin (see origin_from_plan)",
        check=_origin_problem,
    ),
    ParamSpec(
        "origin_from_plan",
        True,
        "a plan whose map has a geodetic origin (RelayPlan.geo_origin) is placed there, not at "
        "the origin parameter",
    ),
    ParamSpec("autopilot", "px4", "autopilot profile of every relay", choices=tuple(PROFILES)),
    ParamSpec(
        "connections",
        ["", ""],
        "pymavlink connection string per UAV, UAV-1 first ('' = build and export only)",
        read_only=True,
    ),
    ParamSpec(
        "system_ids",
        [1, 2],
        "MAVLink system id of each UAV's autopilot, UAV-1 first",
        value_range=(1, 255),
        read_only=True,
    ),
    ParamSpec(
        "resample_interval_s",
        0.0,
        "uniform resampling interval of the trajectories, s (0 = corner waypoints only)",
        value_range=(0.0, 60.0),
    ),
    ParamSpec(
        "takeoff_alt_m",
        5.0,
        "safe take-off height above the take-off ground, m: each relay takes off to it and "
        "holds until all are released together",
        value_range=(1.0, 500.0),
    ),
    ParamSpec("auto_upload", False, "upload each new plan's missions at once (never starts)"),
    ParamSpec(
        "timed",
        False,
        "start_missions flies the plan in the timed mode: after the take-off and hold the "
        "relays are streamed the plan's velocities on its clock (GUIDED / OFFBOARD, 20 Hz), "
        "each put back on its mission if its position reports stop (link loss)",
    ),
    ParamSpec(
        "export_wait_s",
        5.0,
        "export_missions waits this long for a requested plan_id it has not received yet, s",
        value_range=(0.0, 60.0),
    ),
    ParamSpec("frame_id", "map", "frame the plans must be in", read_only=True),
    ParamSpec(
        "connect_timeout_s",
        10.0,
        "wait this long for a vehicle that is not up yet (a refused TCP connection is "
        "retried, the first heartbeat awaited), s",
        value_range=(0.0, 600.0),
    ),
    ParamSpec(
        "signing_key_file",
        "",
        "MAVLink 2 signing key file (32 bytes, 'hex:' + 64 hex digits, or 'passphrase:' + "
        "text); '' = unsigned. Every message sent is signed",
        read_only=True,
    ),
    ParamSpec(
        "require_signed",
        True,
        "with a signing key: drop unsigned messages from the vehicles (badly signed ones are "
        "always dropped)",
        read_only=True,
    ),
)
PARAMETERS += TELEMETRY_PARAMETERS  # uav<k>/pose, fix, relay_state: telemetry_publishers.py


#: Upload progress ("uploading 7/40") is published at most this often per UAV (s); a new
#: phase (connecting, uploading, verifying) and the end are always published.
PROGRESS_PERIOD_S = 0.5

#: Advice at the end of a failed upload's message (``prfi demo`` replaces it once its nodes
#: are stopped).
RETRY_ADVICE = "retry with upload_missions"


@dataclass
class UavLink:
    """One relay: its autopilot connection, the mission built for it and its upload state."""

    uav: int
    system_id: int
    connection: str
    uploader: MissionUploader | None = None
    mission: Mission | None = None
    state: int = MissionStatus.STATE_IDLE
    plan_id: int = 0
    last_good_plan_id: int = 0
    #: The plan whose mission the relay flies (started, or switched to in flight); 0: none
    #: (before the start, after a hold or return). A retried switch leaves it alone.
    flying_plan_id: int = 0
    message: str = "no plan yet"
    #: When (monotonic s) and in which state upload progress was last published.
    progress_at: float = -math.inf
    progress_state: str = ""
    lock: threading.Lock = field(default_factory=threading.Lock, repr=False)


class WaypointBridgeNode(Node):
    """Build MAVLink missions from relay plans; upload, export and start them on request."""

    def __init__(self) -> None:
        super().__init__("waypoint_bridge_node")
        self.values = declare(self, PARAMETERS)
        self.add_on_set_parameters_callback(
            parameter_validator(PARAMETERS, lambda: current_values(self, PARAMETERS))
        )
        connections = list(self.values["connections"])
        system_ids = list(self.values["system_ids"])
        if len(system_ids) < len(connections):
            raise ConfigError(
                "system_ids",
                f"{len(connections)} connections need as many system ids, got {system_ids}",
            )
        for k, conn in enumerate(connections, start=1):
            if conn:
                parse_connection(conn, field=f"connections[{k - 1}]")
        self._links = [
            UavLink(uav=k, system_id=int(system_ids[k - 1]), connection=str(conn))
            for k, conn in enumerate(connections, start=1)
        ]
        # The key is read once at start-up and kept in memory only; logs, status messages
        # and parameters show the file name and the key's fingerprint, never the key.
        self._signing: SigningConfig | None = None
        if self.values["signing_key_file"]:
            key = read_signing_key(self.values["signing_key_file"], "signing_key_file")
            self._signing = SigningConfig(key, require_signed=bool(self.values["require_signed"]))
        self._plan: RelayPlan | None = None
        self._telemetry = BridgeTelemetry(
            self,
            [(link.uav, link.system_id, link.connection) for link in self._links],
            self._open_mavlink,
            self._map_origin,
            str(self.values["frame_id"]),
        )
        #: plan_id of the latest relay_plan received (built or not) and why it built nothing.
        self._received_plan_id = 0
        self._received_error = ""
        self._closed = False
        #: The timed flight in progress (start_missions with timed:=true) and its thread.
        self._timed: TimedFlight | None = None
        self._timed_thread: threading.Thread | None = None
        # A condition, so export_missions can wait for a plan it was asked for.
        self._state_lock = threading.Condition()
        self._status_pubs: dict[int, object] = {}
        plan_group = MutuallyExclusiveCallbackGroup()
        command_group = MutuallyExclusiveCallbackGroup()
        self.create_subscription(
            RelayPlan, "relay_plan", self._on_plan, LATCHED_QOS, callback_group=plan_group
        )
        self.create_service(
            Trigger, "upload_missions", self._on_upload, callback_group=command_group
        )
        self.create_service(Trigger, "start_missions", self._on_start, callback_group=command_group)
        self.create_service(
            ExportMissions, "export_missions", self._on_export, callback_group=command_group
        )
        self.create_service(
            Trigger, "switch_missions", self._on_switch, callback_group=command_group
        )
        self.create_service(Trigger, "hold_missions", self._on_hold, callback_group=command_group)
        self.create_service(
            Trigger, "return_missions", self._on_return, callback_group=command_group
        )
        for link in self._links:
            self._publish_status(link)
        signing = (
            f"signing with key {self._signing.key.fingerprint}"
            + ("" if self._signing.require_signed else ", unsigned replies accepted")
            if self._signing is not None
            else "unsigned"
        )
        self.get_logger().info(
            f"waiting for relay_plan; {self._connected_summary()}; "
            f"autopilot {self.values['autopilot']}, origin {self.values['origin']}; {signing}"
        )

    # ------------------------------------------------------------------ state
    def _param(self, name: str) -> object:
        return self.get_parameter(name).value

    def _map_origin(self) -> Origin:
        """The map frame's geodetic origin now (the latest plan's, else the parameter)."""
        configured = parse_origin(str(self._param("origin")))
        with contextlib.suppress(PrfiError):
            return plan_origin(self._plan, configured, bool(self._param("origin_from_plan")))
        return configured

    def _open_mavlink(self, connection: str) -> MavLink:
        """Open one autopilot connection (shared by the telemetry, uploads and the start)."""
        uav = next(link.uav for link in self._links if link.connection == connection)
        return MavLink(
            connection,
            field=f"uav{uav}.connection",
            connect_timeout_s=float(self._param("connect_timeout_s")),
            signing=self._signing,
        )

    def _connected_summary(self) -> str:
        wired = [f"UAV {link.uav} -> {link.connection}" for link in self._links if link.connection]
        return ", ".join(wired) if wired else "no autopilot connections (export only)"

    def _link(self, uav: int) -> UavLink:
        while len(self._links) < uav:
            k = len(self._links) + 1
            self._links.append(UavLink(uav=k, system_id=k, connection=""))
        return self._links[uav - 1]

    def _publish_status(self, link: UavLink) -> None:
        # An upload thread may finish after the node was destroyed (shutdown).
        with contextlib.suppress(InvalidHandle):
            self._publish_status_now(link)

    def _publish_status_now(self, link: UavLink) -> None:
        pub = self._status_pubs.get(link.uav)
        if pub is None:
            pub = self.create_publisher(MissionStatus, f"uav{link.uav}/mission_status", LATCHED_QOS)
            self._status_pubs[link.uav] = pub
        msg = MissionStatus()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = str(self._param("frame_id"))
        msg.uav = link.uav
        msg.system_id = link.system_id
        msg.connection = link.connection
        msg.state = link.state
        msg.plan_id = link.plan_id
        msg.last_good_plan_id = link.last_good_plan_id
        msg.item_count = link.mission.count if link.mission else 0
        msg.message = link.message
        pub.publish(msg)

    def _set(self, link: UavLink, state: int, message: str) -> None:
        link.state, link.message = state, message
        self._publish_status(link)

    # ------------------------------------------------------------------ plans
    def _on_plan(self, plan: RelayPlan) -> None:
        try:
            missions = self._build(plan)
        except Exception as exc:  # a plan, however odd, must not end the node
            reason = str(exc) if isinstance(exc, PrfiError) else f"unexpected error: {exc!r}"
            with self._state_lock:
                self._plan = None
                self._received_plan_id, self._received_error = plan.plan_id, reason
                self._state_lock.notify_all()
                for link in self._links:
                    link.mission = None
                    link.plan_id = plan.plan_id
                    self._set(link, MissionStatus.STATE_FAILED, f"no mission built: {reason}")
            log = f"plan {plan.plan_id}: no missions built: {reason}"
            if not isinstance(exc, PrfiError):
                log += "\n" + traceback.format_exc()
            self.get_logger().error(log)
            return
        with self._state_lock:
            self._plan = plan
            self._received_plan_id, self._received_error = plan.plan_id, ""
            self._state_lock.notify_all()
            for mission in missions:
                link = self._link(mission.uav)  # the plan's vehicle (plan.vehicles)
                link.mission = mission
                link.plan_id = plan.plan_id
                self._set(
                    link,
                    MissionStatus.STATE_READY,
                    f"mission of {mission.count} items built from plan {plan.plan_id}",
                )
            # UAVs of an earlier, larger plan (or a lost one the plan leaves out) are not
            # part of this one: drop their missions, or export and start would use the old
            # plan's mission for them.
            flying = {mission.uav for mission in missions}
            for link in [link for link in self._links if link.uav not in flying]:
                link.mission = None
                link.plan_id = plan.plan_id
                self._set(
                    link,
                    MissionStatus.STATE_IDLE,
                    f"not part of plan {plan.plan_id} ({len(missions)} UAVs)",
                )
        self.get_logger().info(
            f"plan {plan.plan_id}: built {len(missions)} missions "
            f"({', '.join(str(m.count) for m in missions)} items)"
        )
        if bool(self._param("auto_upload")) and any(link.connection for link in self._links):
            threading.Thread(target=self._upload_all, name="auto_upload", daemon=True).start()

    def _build(self, plan: RelayPlan) -> list[Mission]:
        """The missions of ``plan``; PrfiError naming the field if it cannot be flown."""
        frame = str(self._param("frame_id"))
        frames = [("relay_plan.header.frame_id", plan.header.frame_id)]
        for k, path in enumerate(plan.paths):
            frames.append((f"relay_plan.paths[{k}].header.frame_id", path.header.frame_id))
            frames += [
                (f"relay_plan.paths[{k}].poses[{i}].header.frame_id", pose.header.frame_id)
                for i, pose in enumerate(path.poses)
            ]
        for name, value in frames:
            if value and value != frame:
                raise ConfigError(name, f"'{value}' is not the bridge's frame '{frame}'")
        vehicles = [int(v) for v in plan.vehicles]
        if vehicles and (
            len(vehicles) != len(plan.paths)
            or len(set(vehicles)) != len(vehicles)
            or min(vehicles) < 1
        ):
            raise ConfigError(
                "relay_plan.vehicles",
                f"{vehicles} does not give each of the {len(plan.paths)} paths its own vehicle",
            )
        missions = build_missions(
            plan_trajectories(plan),
            self._plan_origin(plan),
            str(self._param("autopilot")),
            options=MissionOptions(
                resample_s=float(self._param("resample_interval_s")),
                takeoff_alt_m=float(self._param("takeoff_alt_m")),
            ),
        )
        # Path k flies on vehicle vehicles[k] (a replan without a lost relay moves the
        # others up the chain); the mission carries the vehicle's number.
        if not vehicles:
            return missions
        return [replace(m, uav=v) for m, v in zip(missions, vehicles, strict=True)]

    def _plan_origin(self, plan: RelayPlan) -> Origin:
        """Where the plan's map frame lies: the map's own origin, else the origin parameter."""
        configured = parse_origin(str(self._param("origin")))
        if not (plan.has_geo_origin and bool(self._param("origin_from_plan"))):
            return configured
        g = plan.geo_origin
        try:
            origin = Origin(float(g.latitude), float(g.longitude), float(g.altitude))
        except PrfiError as err:
            raise ConfigError(f"relay_plan.geo_origin ({err.field})", err.message) from err
        if origin != configured:
            self.get_logger().info(
                f"plan {plan.plan_id}: placed at its map's origin {origin.lat_deg:.7f},"
                f"{origin.lon_deg:.7f},{origin.alt_m:.2f} (origin parameter not used; "
                "origin_from_plan:=false to use it)"
            )
        return origin

    # ------------------------------------------------------------------ upload
    def _uploader(self, link: UavLink) -> MissionUploader:
        if link.uploader is None:

            def on_status(event: UploadStatus, link: UavLink = link) -> None:
                if event.state in ("connecting", "uploading", "verifying"):
                    detail = f" ({event.sent}/{event.total})" if event.total else ""
                    link.message = f"{event.state}: {event.message}{detail}"
                    # Throttled: a latched message per item flooded every late joiner.
                    now = time.monotonic()
                    if (
                        event.state != link.progress_state
                        or now - link.progress_at >= PROGRESS_PERIOD_S
                    ):
                        link.progress_at, link.progress_state = now, event.state
                        self._publish_status(link)

            mav = self._telemetry.mavlink(link.connection)
            link.uploader = MissionUploader(mav, link.system_id, uav=link.uav, on_status=on_status)
        return link.uploader

    def _upload_one(self, link: UavLink, results: dict[int, str | None]) -> None:
        with link.lock:
            mission, plan_id = link.mission, link.plan_id
            if mission is None:
                results[link.uav] = "no mission built"
                return
            self._set(link, MissionStatus.STATE_UPLOADING, f"uploading {mission.count} items")
            try:
                report = self._uploader(link).upload(mission)
            except Exception as err:  # PrfiError, or anything else: never a silent success
                if not isinstance(err, PrfiError):
                    self.get_logger().error(
                        f"UAV {link.uav} upload: {err!r}\n{traceback.format_exc()}"
                    )
                    err = f"upload failed unexpectedly: {err!r}"  # type: ignore[assignment]
                kept = (
                    f"; the vehicle keeps plan {link.last_good_plan_id}'s mission"
                    if link.last_good_plan_id and getattr(err, "restored", None) is not False
                    else ""
                )  # restored False: an ArduPilot left with a mix, the error says so
                text = f"{err}{kept}; {RETRY_ADVICE}"
                self._set(link, MissionStatus.STATE_FAILED, text)
                results[link.uav] = text
                return
            link.last_good_plan_id = plan_id
            notes = f" ({'; '.join(report.notes)})" if report.notes else ""
            self._set(
                link,
                MissionStatus.STATE_UPLOADED,
                f"{report.items} items uploaded and verified in {report.duration_s:.1f} s{notes}",
            )
            results[link.uav] = None

    def _upload_all(self, only: set[int] | None = None) -> tuple[bool, str]:
        """Upload and verify the missions of every relay of the plan (or of the UAVs
        ``only``), in parallel; (all succeeded, what each said)."""
        if self._timed_thread is not None and self._timed_thread.is_alive():
            return False, "a timed flight is running: no upload until it ends"
        with self._state_lock:
            if self._plan is None:
                return False, "no plan to upload: no relay_plan received, or it built no mission"
            links = [
                link
                for link in self._links
                if link.mission is not None and (only is None or link.uav in only)
            ]
        wired = [link for link in links if link.connection]
        if not wired:
            return False, "no autopilot connections configured (parameter connections)"
        results: dict[int, str | None] = {}
        threads = [
            threading.Thread(target=self._upload_one, args=(link, results), daemon=True)
            for link in wired
        ]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
        for link in wired:  # a thread that ended without a result did not upload
            results.setdefault(link.uav, "the upload ended without a result")
        failed = {uav: why for uav, why in results.items() if why}
        unwired = [link.uav for link in links if not link.connection]
        parts = [f"UAV {uav}: {why}" for uav, why in sorted(failed.items())]
        if unwired:
            parts.append(f"not connected (export only): UAV {', '.join(map(str, unwired))}")
        ok_uavs = sorted(uav for uav, why in results.items() if why is None)
        if ok_uavs:
            parts.insert(0, f"uploaded and verified: UAV {', '.join(map(str, ok_uavs))}")
        message = "; ".join(parts)
        log_outcome(self.get_logger(), not failed, f"upload_missions: {message}")
        return not failed, message

    def _on_upload(self, _request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        try:
            response.success, response.message = self._upload_all()
        except Exception as exc:  # a node never dies on a request
            response.success, response.message = False, f"upload failed unexpectedly: {exc!r}"
            self.get_logger().error(response.message)
        return response

    # ------------------------------------------------------------------ start
    def _on_start(self, _request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        with self._state_lock:
            links = [link for link in self._links if link.mission is not None]
        if not links:
            response.success, response.message = False, "no missions: no plan received yet"
            return response
        missing = [link.uav for link in links if not link.connection]
        if missing:
            response.success = False
            response.message = (
                f"cannot start together: UAV {', '.join(map(str, missing))} has no autopilot "
                "connection (parameter connections); nothing was armed or started"
            )
            return response
        stale = [link.uav for link in links if link.last_good_plan_id != link.plan_id]
        if stale:
            response.success = False
            response.message = (
                f"UAV {', '.join(map(str, stale))} does not hold the current plan's mission; "
                "call upload_missions first; nothing was armed or started"
            )
            return response
        if bool(self._param("timed")):
            return self._start_timed(links, response)
        try:
            report = start_missions(
                [self._uploader(link) for link in links], [link.mission for link in links]
            )
        except Exception as exc:  # PrfiError, or anything else: a node never dies on a request
            return self._start_failed(links, exc, response, "start_missions")
        for link in links:
            link.flying_plan_id = link.plan_id
            self._set(link, MissionStatus.STATE_STARTED, f"mission of plan {link.plan_id} started")
        response.success = True
        response.message = (
            f"started UAV {', '.join(str(link.uav) for link in links)} "
            f"(start commands at most {report.lateness_s:.2f} s late)"
        )
        self.get_logger().info(response.message)
        return response

    # ------------------------------------------------------------------ timed start
    def _start_timed(self, links: list[UavLink], response: Trigger.Response) -> Trigger.Response:
        """start_missions in the timed mode: take off, hold, switch to GUIDED / OFFBOARD here,
        then stream the plan in a thread (the service answers once the relays are released)."""
        if self._timed_thread is not None and self._timed_thread.is_alive():
            response.success = False
            response.message = (
                f"a timed flight of UAV {', '.join(map(str, self._timed.uavs))} is running; "
                "nothing was armed or started"
            )
            return response
        with self._state_lock:
            plan = self._plan
        try:
            trajectories = plan_trajectories(plan)
            by_uav = {traj.uav: traj for traj in trajectories}
            flight = begin_timed(
                [self._uploader(link) for link in links],
                [link.mission for link in links],
                [by_uav[link.uav] for link in links],
                options=TimedOptions(speed_limit_mps=float(plan.max_speed_mps) or None),
                on_status=lambda uav, text: self._timed_status(uav, text),
            )
        except Exception as exc:  # PrfiError, or anything else: a node never dies on a request
            return self._start_failed(links, exc, response, "start_missions (timed)")
        self._timed = flight
        self._timed_thread = threading.Thread(
            target=self._fly_timed, args=(flight, links), name="timed_flight", daemon=True
        )
        self._timed_thread.start()
        for link in links:
            link.flying_plan_id = link.plan_id
            self._set(
                link,
                MissionStatus.STATE_STARTED,
                f"plan {link.plan_id} flying in the timed mode ({flight.followers[0].mode_name})",
            )
        response.success = True
        response.message = (
            f"started UAV {', '.join(str(link.uav) for link in links)} in the timed mode: "
            "released together, streaming the plan; each falls back to its mission on link loss"
        )
        self.get_logger().info(response.message)
        return response

    def _timed_status(self, uav: int, text: str) -> None:
        """A timed-flight event (mode switch, fallback) on that UAV's mission status."""
        link = self._link(uav)
        if link.state == MissionStatus.STATE_STARTED:
            self._set(link, MissionStatus.STATE_STARTED, f"timed flight: {text}")
        self.get_logger().info(f"UAV {uav}: {text}")

    def _fly_timed(self, flight: TimedFlight, links: list[UavLink]) -> None:
        """The timed flight's thread: stream until the plan ends, then report per UAV."""
        try:
            report = flight.run()
        except Exception as exc:  # the link failed: the vehicles' own failsafes act
            text = str(exc) if isinstance(exc, PrfiError) else repr(exc)
            self.get_logger().error(f"timed flight: {text}\n{traceback.format_exc()}")
            for link in links:
                self._set(
                    link,
                    MissionStatus.STATE_FAILED,
                    f"timed flight ended by an error ({text}); the vehicle's own failsafe "
                    "acts: take control",
                )
            return
        for link in links:
            fell = report.fallbacks.get(link.uav)
            if flight.stopped_at_s is not None:
                what = f"timed flight stopped at t = {flight.stopped_at_s:.1f} s: on its mission"
            elif fell:
                what = (
                    f"timed flight done; fell back to its mission at t = {fell[0]:.1f} s "
                    "(no position reports)"
                )
            else:
                what = "timed flight done; holding the final relay position (mission loiter)"
            self._set(link, MissionStatus.STATE_STARTED, what)
        self.get_logger().info(f"timed flight of UAV {', '.join(map(str, flight.uavs))} ended")

    def _stop_timed(self, wait_s: float = 3.0) -> None:
        """End a running timed flight: every relay back on its mission (it flies on)."""
        if self._timed is not None and self._timed_thread is not None:
            self._timed.stop.set()
            self._timed_thread.join(timeout=wait_s)

    def _start_failed(
        self, links: list[UavLink], exc: Exception, response: Trigger.Response, what: str
    ) -> Trigger.Response:
        """The answer to a failed start, logged; each UAV's status: STARTED for those
        flying, else FAILED."""
        text = str(exc) if isinstance(exc, PrfiError) else f"start failed unexpectedly: {exc!r}"
        response.success, response.message = False, text
        self.get_logger().error(f"{what}: {text}")
        started = set(getattr(exc, "started", ()))
        for link in links:
            if link.uav in started:
                link.flying_plan_id = link.plan_id
                self._set(
                    link,
                    MissionStatus.STATE_STARTED,
                    f"mission of plan {link.plan_id} started, but the start failed for "
                    f"others: take control if needed ({text})",
                )
            else:
                self._set(
                    link,
                    MissionStatus.STATE_FAILED,
                    f"start failed, not started; the vehicle holds plan "
                    f"{link.last_good_plan_id}'s mission: {text}",
                )
        return response

    # ------------------------------------------------------------------ in flight
    def _on_switch(self, _request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        """Upload the latest plan's missions to flying relays, verify, switch them together."""
        try:
            response.success, response.message = self._switch_all()
        except Exception as exc:  # a node never dies on a request
            response.success, response.message = False, f"switch failed unexpectedly: {exc!r}"
            self.get_logger().error(f"switch_missions: {response.message}")
        return response

    def _switch_all(self) -> tuple[bool, str]:
        """Upload, verify and switch the relays not yet on the latest plan (a retry after a
        failed one leaves those already switched alone: switching them again would send
        them back to the plan's first item)."""
        with self._state_lock:
            wired = [link for link in self._links if link.mission is not None and link.connection]
            todo = {link.uav for link in wired if link.flying_plan_id != link.plan_id}
            on_it = [link for link in wired if link.uav not in todo]
        already = (
            f"UAV {', '.join(str(link.uav) for link in on_it)} already on plan {on_it[0].plan_id}"
            if on_it
            else ""
        )
        if wired and not todo:
            return True, f"nothing to switch: {already}"
        uploaded, message = self._upload_all(only=todo)
        with self._state_lock:
            links = [
                link
                for link in wired
                if link.uav in todo
                and link.mission is not None
                and link.last_good_plan_id == link.plan_id
            ]
        if already:
            message = f"{message}; {already}" if message else already
        if not links:
            return False, f"nothing switched: {message}"
        try:
            report = switch_missions(
                [self._uploader(link) for link in links], [link.mission for link in links]
            )
        except PrfiError as err:
            switched = set(getattr(err, "started", ()))
            for link in links:
                if link.uav in switched:
                    link.flying_plan_id = link.plan_id
                    self._set(link, MissionStatus.STATE_STARTED, f"switched to plan {link.plan_id}")
            return False, f"{message}; switch failed: {err}"
        for link in links:
            link.flying_plan_id = link.plan_id
            self._set(
                link, MissionStatus.STATE_STARTED, f"switched to plan {link.plan_id} in flight"
            )
        text = (
            f"switched UAV {', '.join(str(link.uav) for link in links)} within "
            f"{report.spread_s * 1000:.0f} ms; {message}"
        )
        self.get_logger().info(f"switch_missions: {text}")
        return uploaded, text

    def _on_hold(self, _request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        response.success, response.message = self._command_all("hold", hold_position)
        return response

    def _on_return(self, _request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        response.success, response.message = self._command_all("return", return_home)
        return response

    def _command_all(self, what: str, command: object) -> tuple[bool, str]:
        """``command(uploader)`` on every connected relay; (all accepted, what each said)."""
        # The relays of the current plan (a relay dropped from it, e.g. lost, is left alone).
        wired = [
            link
            for link in self._links
            if link.connection and link.uploader is not None and link.mission is not None
        ]
        if not wired:
            return False, f"{what}: no relay of the plan was connected (nothing uploaded)"
        parts, ok = [], True
        for link in wired:
            try:
                why = command(self._uploader(link))  # type: ignore[operator]
            except Exception as exc:  # PrfiError or a link failure: report, never die
                why = str(exc) if isinstance(exc, PrfiError) else f"unexpected error: {exc!r}"
            ok = ok and why is None
            if why is None:
                link.flying_plan_id = 0  # holds or returns: no longer on the plan's mission
            parts.append(f"UAV {link.uav}: {why or what + ' accepted'}")
        text = "; ".join(parts)
        log_outcome(self.get_logger(), ok, f"{what}_missions: {text}")
        return ok, text

    # ------------------------------------------------------------------ export
    def _on_export(
        self, request: ExportMissions.Request, response: ExportMissions.Response
    ) -> ExportMissions.Response:
        wanted = int(request.plan_id)
        wait_s = float(self._param("export_wait_s"))
        with self._state_lock:
            # Right after plan_relays the latched plan may still be on its way: wait for it.
            self._state_lock.wait_for(
                lambda: self._closed or wanted in (0, self._received_plan_id), timeout=wait_s
            )
            plan = self._plan
            received, why = self._received_plan_id, self._received_error
            missions = [link.mission for link in self._links if link.mission is not None]
        response.plan_id = received if plan is None else plan.plan_id
        if wanted and received != wanted:
            response.error_code = ExportMissions.Response.NO_PLAN
            held = f"holds plan {received}" if received else "has received no plan"
            response.error_msg = (
                f"plan_id: plan {wanted} did not reach the bridge within export_wait_s "
                f"({wait_s:g} s); it {held}; nothing was written"
            )
            return response
        if plan is None or not missions:
            response.error_code = ExportMissions.Response.NO_PLAN
            response.error_msg = (
                f"no missions to export: plan {received} built none: {why}"
                if received
                else "no missions to export: no relay_plan received yet"
            )
            return response
        if not request.directory:
            response.error_code = ExportMissions.Response.INVALID_ARGUMENT
            response.error_msg = "directory: give the folder to write the mission files to"
            return response
        try:
            exported = export_missions(missions, request.directory)
        except PrfiError as err:
            response.error_code = int(ErrorCode.INVALID_ARGUMENT)
            response.error_msg = f"directory: {err.message}"
            return response
        except Exception as exc:  # a node never dies on a request
            response.error_code = int(ErrorCode.INVALID_ARGUMENT)
            response.error_msg = f"directory: cannot write the mission files: {exc!r}"
            self.get_logger().error(f"export_missions: {response.error_msg}")
            return response
        response.error_code = ExportMissions.Response.SUCCESS
        response.plan_id = plan.plan_id
        response.files = [str(path) for path in exported.written]
        response.removed = [str(path) for path in exported.removed]
        removed = f"; removed {len(exported.removed)} stale file(s)" if exported.removed else ""
        self.get_logger().info(f"exported plan {plan.plan_id} to {request.directory}{removed}")
        return response

    def close(self) -> None:
        """Release export waits; close every autopilot connection."""
        with self._state_lock:
            self._closed = True
            self._state_lock.notify_all()
        self._stop_timed()
        self._telemetry.close()
        for link in self._links:
            if link.uploader is not None:
                link.uploader.close()


def main(args: list[str] | None = None) -> int:
    """Run waypoint_bridge_node until shut down; 2 if the start-up parameters are invalid."""
    return run_node(
        "waypoint_bridge_node", WaypointBridgeNode, lambda _: MultiThreadedExecutor(4), args
    )


if __name__ == "__main__":
    sys.exit(main())
