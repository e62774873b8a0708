"""The waypoint bridge's live telemetry: each relay's pose, fix and state in ROS.

:class:`BridgeTelemetry` keeps one MAVLink connection per configured connection string
(:class:`~prfi_ros.mission.link_reader.LinkPool`; several UAVs on one radio share it),
opened at start-up in the background and retried until it opens; the uploads and the start
use the same connection (:meth:`BridgeTelemetry.mavlink`). From each relay's stream it
publishes:

- ``uav<k>/pose`` (geometry_msgs/PoseStamped, the bridge's ``frame_id``): ENU metres from
  the map's geodetic origin (the latest plan's, else the ``origin`` parameter), height =
  height above the take-off ground, yaw from the heading; one per GLOBAL_POSITION_INT;
- ``uav<k>/fix`` (sensor_msgs/NavSatFix): latitude, longitude (deg), altitude (m AMSL);
- ``uav<k>/relay_state`` (prfi_interfaces/RelayState, latched): link state (lost after
  ``link_timeout_s`` without a heartbeat), armed, mode, mission progress, battery, the last
  STATUSTEXT; at ``state_rate_hz`` and at once when the link state changes.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections.abc import Callable
from typing import Any

from geometry_msgs.msg import PoseStamped
from rclpy.exceptions import InvalidHandle
from rclpy.node import Node
from sensor_msgs.msg import NavSatFix, NavSatStatus

from prfi_interfaces.msg import RelayState
from prfi_ros.mission import MavLink, Origin
from prfi_ros.mission.errors import MissionError
from prfi_ros.mission.link_reader import LinkPool, TelemetryLink
from prfi_ros.mission.vehicle_state import LINK_LOST, LINK_NONE, LINK_OK, VehicleState
from prfi_ros.nodes.parameters import ParamSpec
from prfi_ros.nodes.qos import LATCHED_QOS

TELEMETRY_PARAMETERS = (
    ParamSpec(
        "telemetry",
        True,
        "read each connected relay's MAVLink telemetry and publish uav<k>/pose, uav<k>/fix "
        "and uav<k>/relay_state (the connection is opened at start-up and kept)",
        read_only=True,
    ),
    ParamSpec(
        "link_timeout_s",
        3.0,
        "a relay whose heartbeat stops for this long is reported lost (RelayState.LINK_LOST), s",
        value_range=(0.5, 600.0),
    ),
    ParamSpec(
        "telemetry_rate_hz",
        5.0,
        "GLOBAL_POSITION_INT rate asked of each autopilot (uav<k>/pose and fix), Hz",
        value_range=(0.2, 50.0),
        read_only=True,
    ),
    ParamSpec(
        "state_rate_hz",
        2.0,
        "uav<k>/relay_state publication rate, Hz (a link-state change is published at once)",
        value_range=(0.1, 50.0),
    ),
)

#: How often link states are checked (s): a lost relay is reported within this of the timeout.
CHECK_PERIOD_S = 0.1
#: Pause between attempts to open a connection that failed, s.
REOPEN_S = 2.0
LINK_NAMES = {LINK_NONE: "not heard yet", LINK_OK: "ok", LINK_LOST: "lost"}


def plan_origin(plan: Any, configured: Origin, from_plan: bool) -> Origin:
    """Where a RelayPlan's map frame lies: its map's origin when it has one and
    ``from_plan``, else ``configured``."""
    if not (plan is not None and plan.has_geo_origin and from_plan):
        return configured
    g = plan.geo_origin
    return Origin(float(g.latitude), float(g.longitude), float(g.altitude))


def _yaw_quaternion(heading_deg: float | None) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a yaw in ENU from a compass heading (0 = north, clockwise)."""
    if heading_deg is None:
        return 0.0, 0.0, 0.0, 1.0
    yaw = math.radians(90.0 - heading_deg)
    return 0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)


class _Relay:
    """One relay's publishers and what was last published."""

    def __init__(self, node: Node, uav: int, system_id: int, connection: str) -> None:
        self.uav, self.system_id, self.connection = uav, system_id, connection
        self.pose = node.create_publisher(PoseStamped, f"uav{uav}/pose", 10)
        self.fix = node.create_publisher(NavSatFix, f"uav{uav}/fix", 10)
        self.state = node.create_publisher(RelayState, f"uav{uav}/relay_state", LATCHED_QOS)
        self.link_state = -1
        self.published_at = -math.inf


class BridgeTelemetry:
    """The bridge's telemetry links and publishers (see the module doc).

    ``relays`` are ``(uav, system_id, connection)`` of the connected UAVs; ``open_link``
    opens one connection (the bridge's MavLink settings: timeouts, signing); ``origin()``
    is the map origin now; ``frame_id`` the map frame.
    """

    def __init__(
        self,
        node: Node,
        relays: list[tuple[int, int, str]],
        open_link: Callable[[str], MavLink],
        origin: Callable[[], Origin],
        frame_id: str,
    ) -> None:
        self.node = node
        self.origin = origin
        self.frame_id = frame_id
        self.enabled = bool(node.get_parameter("telemetry").value)
        self._relays = {
            (conn, sysid): _Relay(node, uav, sysid, conn)
            for uav, sysid, conn in relays
            if conn and self.enabled
        }
        systems: dict[str, list[int]] = {}
        for conn, sysid in self._relays:
            systems.setdefault(conn, []).append(sysid)
        self._errors: dict[str, str] = {}
        self._stop = threading.Event()
        self.pool = LinkPool(
            open_link,
            systems,
            rate_hz=float(node.get_parameter("telemetry_rate_hz").value),
            on_message=self._on_message,
        )
        self._plain: dict[str, MavLink] = {}
        self._plain_lock = threading.Lock()
        self._openers = []
        if self.enabled and self._relays:
            for conn in systems:
                thread = threading.Thread(
                    target=self._keep_open, args=(conn,), name=f"open {conn}", daemon=True
                )
                thread.start()
                self._openers.append(thread)
            self._timer = node.create_timer(CHECK_PERIOD_S, self._check)

    # -- links --------------------------------------------------------------------------

    def mavlink(self, connection: str) -> MavLink:
        """The connection's MavLink (opened now if not yet: blocks, LinkError on failure);
        with ``telemetry`` off, a plain one nobody else reads."""
        if self.enabled:
            return self.pool.get(connection).link
        with self._plain_lock:
            if connection not in self._plain:
                self._plain[connection] = self.pool.open_link(connection)
            return self._plain[connection]

    def _keep_open(self, connection: str) -> None:
        while not self._stop.is_set():
            try:
                self.pool.get(connection)
                self._errors.pop(connection, None)
                return
            except MissionError as exc:
                self._errors[connection] = exc.message
                if not self._stop.is_set():
                    self.node.get_logger().warning(
                        f"telemetry: cannot open {connection!r} yet ({exc.message}); "
                        f"retrying every {REOPEN_S:g} s"
                    )
            self._stop.wait(REOPEN_S)

    def _on_message(self, connection: str, system: int, kind: str, state: VehicleState) -> None:
        """Called on the link's reading thread; publishes pose and fix per position."""
        relay = self._relays.get((connection, system))
        if kind == "GLOBAL_POSITION_INT" and relay is not None:
            with contextlib.suppress(InvalidHandle):
                self._publish_position(relay, state)

    # -- messages -----------------------------------------------------------------------

    def _publish_position(self, relay: _Relay, state: VehicleState) -> None:
        xyz = state.position_enu(self.origin())
        if xyz is None:
            return
        stamp = self.node.get_clock().now().to_msg()
        pose = PoseStamped()
        pose.header.stamp, pose.header.frame_id = stamp, self.frame_id
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = map(float, xyz)
        q = pose.pose.orientation
        q.x, q.y, q.z, q.w = _yaw_quaternion(state.heading_deg)
        relay.pose.publish(pose)
        fix = NavSatFix()
        fix.header.stamp, fix.header.frame_id = stamp, f"uav{relay.uav}"
        no_fix = 0 <= state.gps_fix < 2
        fix.status.status = NavSatStatus.STATUS_NO_FIX if no_fix else NavSatStatus.STATUS_FIX
        fix.status.service = NavSatStatus.SERVICE_GPS
        fix.latitude, fix.longitude = state.lat_e7 / 1e7, state.lon_e7 / 1e7
        fix.altitude = float(state.alt_m)
        fix.position_covariance_type = NavSatFix.COVARIANCE_TYPE_UNKNOWN
        relay.fix.publish(fix)

    def _state_message(self, relay: _Relay, state: VehicleState, link: int) -> RelayState:
        now = time.monotonic()
        msg = RelayState()
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.header.frame_id = self.frame_id
        msg.uav, msg.system_id, msg.link_state = relay.uav, relay.system_id, link
        msg.heartbeat_age_s = float(state.heartbeat_age(now))
        opened = self.pool.opened(relay.connection)
        if opened is None:
            why = self._errors.get(relay.connection, "opening the connection")
            msg.link_message = f"{relay.connection}: {why}"
        elif link == LINK_LOST:
            msg.link_message = f"no heartbeat for {msg.heartbeat_age_s:.1f} s"
        elif link == LINK_NONE:
            msg.link_message = f"{relay.connection}: waiting for a heartbeat"
        if opened is not None and opened.link.reader_error:
            msg.link_message = f"{msg.link_message}; {opened.link.reader_error}".lstrip("; ")
        msg.autopilot, msg.armed, msg.mode = state.autopilot, state.armed, state.mode
        msg.system_status = state.system_status
        msg.mission_current, msg.mission_total = state.mission_current, state.mission_total
        msg.last_reached = state.last_reached
        xyz = state.position_enu(self.origin())
        msg.position_valid = xyz is not None
        if xyz is not None:
            msg.position.x, msg.position.y, msg.position.z = map(float, xyz)
            v = state.velocity_enu()
            msg.velocity.x, msg.velocity.y, msg.velocity.z = map(float, v)
            msg.position_age_s = float(now - state.position_at)
        else:
            msg.position_age_s = -1.0
        msg.gps_fix_type = max(-1, min(state.gps_fix, 127))
        msg.battery_remaining = float(state.battery_remaining)
        msg.battery_voltage_v = float(state.battery_voltage_v)
        msg.last_statustext = state.statustext
        msg.last_statustext_severity = state.statustext_severity
        return msg

    def _check(self) -> None:
        """Publish each relay's state at state_rate_hz, and at once on a link change."""
        timeout = float(self.node.get_parameter("link_timeout_s").value)
        period = 1.0 / float(self.node.get_parameter("state_rate_hz").value)
        now = time.monotonic()
        for relay in self._relays.values():
            opened: TelemetryLink | None = self.pool.opened(relay.connection)
            state = (
                opened.state(relay.system_id)
                if opened is not None
                else VehicleState(relay.system_id)
            )
            link = state.link_state(timeout, now)
            changed = link != relay.link_state
            if not changed and now - relay.published_at < period:
                continue
            if changed and (relay.link_state != -1 or link != LINK_NONE):
                self._log_change(relay, link, state.heartbeat_age(now))
            relay.link_state, relay.published_at = link, now
            with contextlib.suppress(InvalidHandle):
                relay.state.publish(self._state_message(relay, state, link))

    def _log_change(self, relay: _Relay, link: int, age_s: float) -> None:
        text = f"UAV {relay.uav} (system {relay.system_id}): link {LINK_NAMES[link]}"
        if link == LINK_LOST:
            self.node.get_logger().warning(f"{text}: no heartbeat for {age_s:.1f} s")
        else:
            self.node.get_logger().info(text)

    def close(self) -> None:
        """Stop opening and reading; close the connections."""
        self._stop.set()
        self.pool.close()
        for link in self._plain.values():
            link.close()
