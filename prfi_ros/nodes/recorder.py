"""Record the node set's topics on a node and write them as MCAP, as ``ros2 bag`` does.

Subscriptions are raw (``raw=True``): the callback gets the CDR bytes as they came over DDS,
the same bytes ``rclpy.serialization.serialize_message`` makes, so nothing is re-encoded.
Each topic's channel carries the QoS its publishers offered and its type hash, read from the
ROS graph when its first message arrives (``ros2 bag play`` then replays latched topics as
latched). Telemetry topics (``/uav<k>/...`` beyond the planned ones, e.g. the bridge's pose
and fix) are recorded once they appear in the graph, with a QoS matching their publishers.
"""

from __future__ import annotations

import importlib
import re
import time
from pathlib import Path
from typing import Any

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from prfi_ros.nodes.qos import LATCHED_QOS
from prfi_ros.recording.bag_metadata import LATCHED, QosProfile
from prfi_ros.recording.mcap_ros2 import BagWriter, Recorded, write_mcap

#: Topics recorded when they appear: every ``/uav<k>/<name>`` topic (telemetry).
TELEMETRY_TOPIC = re.compile(r"^/uav\d+/[A-Za-z0-9_/]+$")
#: How often the graph is looked at for new telemetry topics, s.
DISCOVERY_PERIOD_S = 0.5


def node_set_topics(relays: int) -> list[tuple[str, Any]]:
    """The topics of the relay-mission node set with ``relays`` UAVs and their types."""
    from nav_msgs.msg import Path as PathMsg
    from sensor_msgs.msg import PointCloud2
    from visualization_msgs.msg import MarkerArray

    from prfi_interfaces.msg import ChannelMap, MissionStatus, RelayPlan

    topics: list[tuple[str, Any]] = [
        ("channel_map", ChannelMap),
        ("scene_markers", MarkerArray),
        ("capacity_map", PointCloud2),
        ("relay_plan", RelayPlan),
    ]
    for k in range(1, relays + 1):
        topics += [(f"uav{k}/planned_path", PathMsg), (f"uav{k}/mission_status", MissionStatus)]
    return topics


def type_name(msg_type: Any) -> str:
    """``pkg/msg/Name`` of a generated rclpy message class."""
    return f"{msg_type.__module__.split('.')[0]}/msg/{msg_type.__name__}"


def message_class(name: str) -> Any | None:
    """The rclpy class of ``pkg/msg/Name``, or ``None`` if it is not installed."""
    parts = name.split("/")
    if len(parts) != 3 or parts[1] != "msg":
        return None
    try:
        return getattr(importlib.import_module(f"{parts[0]}.msg"), parts[2])
    except (ImportError, AttributeError):
        return None


def qos_record(profile: QoSProfile) -> QosProfile:
    """An rclpy QoS profile in the recording's terms (policy names, durations in ns)."""
    return QosProfile(
        history=profile.history.short_key,
        depth=int(profile.depth),
        reliability=profile.reliability.short_key,
        durability=profile.durability.short_key,
        deadline_ns=profile.deadline.nanoseconds,
        lifespan_ns=profile.lifespan.nanoseconds,
        liveliness=profile.liveliness.short_key,
        liveliness_lease_duration_ns=profile.liveliness_lease_duration.nanoseconds,
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


def matching_qos(offered: list[QosProfile]) -> QoSProfile:
    """A subscription QoS every publisher in ``offered`` serves (rosbag2's adaptation):
    reliable and transient local only where all of them offer it."""
    reliable = bool(offered) and all(p.reliability == "reliable" for p in offered)
    latched = bool(offered) and all(p.durability == "transient_local" for p in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=10,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


class TopicRecorder:
    """Records ``topics`` (latched QoS) that reach ``node`` while it spins, and telemetry
    topics once they appear (``discover_telemetry``). Messages go to ``writer`` as they come
    (a long recording) or are kept for :meth:`write`."""

    def __init__(
        self,
        node: Node,
        topics: list[tuple[str, Any]],
        writer: BagWriter | None = None,
        discover_telemetry: bool = True,
    ) -> None:
        self.node = node
        self.writer = writer
        self.messages: list[Recorded] = []
        self.offered: dict[str, tuple[QosProfile, ...]] = {}
        self.type_hashes: dict[str, str] = {}
        self._seen: dict[str, int] = {}
        self._required: list[str] = []
        self._subs: list[Any] = []
        for name, msg_type in topics:
            topic = "/" + name.lstrip("/")
            self._required.append(topic)
            self._subscribe(topic, msg_type, LATCHED_QOS)
        self._timer = None
        if discover_telemetry:
            self._timer = node.create_timer(DISCOVERY_PERIOD_S, self.discover)

    def _subscribe(self, topic: str, msg_type: Any, qos: QoSProfile) -> None:
        self._seen[topic] = 0
        self._subs.append(
            self.node.create_subscription(
                msg_type, topic, self._callback(topic, type_name(msg_type)), qos, raw=True
            )
        )

    def _callback(self, topic: str, type_str: str) -> Any:
        def on_message(cdr: bytes) -> None:
            if topic not in self.offered:
                self._learn(topic)
            msg = Recorded(topic, type_str, time.time_ns(), bytes(cdr))
            if self.writer is not None:
                self.writer.add_topic(topic, type_str, self.offered[topic], self.type_hashes[topic])
                self.writer.write(msg)
            else:
                self.messages.append(msg)
            self._seen[topic] += 1

        return on_message

    def _learn(self, topic: str) -> None:
        """What the topic's publishers offer, and its type hash, from the graph."""
        infos = self.node.get_publishers_info_by_topic(topic)
        offered = tuple(qos_record(info.qos_profile) for info in infos)
        self.offered[topic] = offered or (LATCHED,)
        hashes = [str(info.topic_type_hash) for info in infos]
        self.type_hashes[topic] = hashes[0] if hashes and hashes[0].startswith("RIHS") else ""

    def discover(self) -> list[str]:
        """Subscribe to telemetry topics that appeared in the graph; return the new ones."""
        new = []
        for topic, types in self.node.get_topic_names_and_types():
            if topic in self._seen or not TELEMETRY_TOPIC.match(topic) or len(types) != 1:
                continue
            msg_type = message_class(types[0])
            infos = self.node.get_publishers_info_by_topic(topic)
            if msg_type is None or not infos:
                continue
            self._subscribe(
                topic, msg_type, matching_qos([qos_record(i.qos_profile) for i in infos])
            )
            new.append(topic)
        return new

    def missing(self) -> list[str]:
        """Topics of the node set that have not had a message yet."""
        return [topic for topic in self._required if self._seen[topic] == 0]

    def telemetry(self) -> list[str]:
        """Telemetry topics being recorded (found in the graph)."""
        return [topic for topic in self._seen if topic not in self._required]

    def write(self, path: Path | str) -> dict[str, int]:
        """Write what was kept to the MCAP file ``path``; the message count per topic."""
        return write_mcap(
            path, self.messages, offered_qos=self.offered, type_hashes=self.type_hashes
        )
