"""Record the node set's latched topics on a client's node and write them as MCAP.

Subscriptions are raw (``raw=True``): the callback gets the CDR bytes as they came over DDS,
the same bytes ``rclpy.serialization.serialize_message`` makes, so nothing is re-encoded.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from rclpy.node import Node

from prfi_ros.nodes.qos import LATCHED_QOS
from prfi_ros.recording.mcap_ros2 import Recorded, write_mcap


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


class TopicRecorder:
    """Keeps every message of ``topics`` that reaches ``node`` (latched QoS) while it spins."""

    def __init__(self, node: Node, topics: list[tuple[str, Any]]) -> None:
        self.messages: list[Recorded] = []
        self._seen: dict[str, int] = {}
        self._subs = []
        for name, msg_type in topics:
            topic = "/" + name.lstrip("/")
            self._seen[topic] = 0
            self._subs.append(
                node.create_subscription(
                    msg_type,
                    name,
                    self._callback(topic, type_name(msg_type)),
                    LATCHED_QOS,
                    raw=True,
                )
            )

    def _callback(self, topic: str, type_str: str) -> Any:
        def on_message(cdr: bytes) -> None:
            self.messages.append(Recorded(topic, type_str, time.time_ns(), bytes(cdr)))
            self._seen[topic] += 1

        return on_message

    def missing(self) -> list[str]:
        """Topics that have not had a message yet."""
        return [topic for topic, n in self._seen.items() if n == 0]

    def write(self, path: Path | str) -> dict[str, int]:
        """Write what was recorded to the MCAP file ``path``; the message count per topic."""
        return write_mcap(path, self.messages)
