"""What rosbag2 writes beside the messages of an MCAP file, so ``ros2 bag`` replays it as recorded.

``ros2 bag record -s mcap`` (Jazzy) puts two things there that a plain MCAP writer does not:

- on every channel, ``offered_qos_profiles``: the QoS the topic's publishers offered, a YAML
  sequence of profiles with the policies by name (``keep_last``, ``reliable``,
  ``transient_local``, ``automatic``) and durations as ``sec``/``nsec`` (rosbag2_storage's
  ``qos.cpp``, metadata version 9). ``ros2 bag play`` publishes each topic with that QoS, so
  a latched (``transient_local``) topic reaches subscribers that join after it was played;
  without it the player falls back to volatile, and a late RViz sees nothing;
- a metadata record named ``rosbag2`` with ``ROS_DISTRO`` and ``serialized_metadata``: the
  bag's metadata (what ``metadata.yaml`` holds) as YAML, whose ``version`` tells the reader how
  to parse the QoS strings of a bare ``.mcap`` file.

No ROS import: the node adapter turns rclpy QoS profiles into :class:`QosProfile`.

>>> print(qos_profiles_yaml([QosProfile(depth=1, durability="transient_local")]), end="")
- history: keep_last
  depth: 1
  reliability: reliable
  durability: transient_local
  deadline:
    sec: 9223372036
    nsec: 854775807
  lifespan:
    sec: 9223372036
    nsec: 854775807
  liveliness: automatic
  liveliness_lease_duration:
    sec: 9223372036
    nsec: 854775807
  avoid_ros_namespace_conventions: false
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import yaml

from prfi_ros.recording.errors import RecordingError

#: rosbag2's metadata version whose QoS policies are names (Jazzy writes 9).
METADATA_VERSION = 9
#: ``RMW_DURATION_INFINITE`` in ns: what DDS reports for "no deadline / lifespan / lease".
INFINITE_NS = 9_223_372_036_854_775_807
#: The distribution the recordings are made for (``ROS_DISTRO`` of the record).
ROS_DISTRO = "jazzy"

#: Policy names rosbag2 writes and reads (rmw's ``qos_string_conversions``).
HISTORY = ("system_default", "keep_last", "keep_all", "unknown")
RELIABILITY = ("system_default", "reliable", "best_effort", "unknown", "best_available")
DURABILITY = ("system_default", "transient_local", "volatile", "unknown", "best_available")
LIVELINESS = ("system_default", "automatic", "manual_by_topic", "unknown", "best_available")


@dataclass(frozen=True)
class QosProfile:
    """One offered QoS profile; policies by rosbag2's names, durations in ns."""

    history: str = "keep_last"
    depth: int = 1
    reliability: str = "reliable"
    durability: str = "volatile"
    deadline_ns: int = INFINITE_NS
    lifespan_ns: int = INFINITE_NS
    liveliness: str = "automatic"
    liveliness_lease_duration_ns: int = INFINITE_NS
    avoid_ros_namespace_conventions: bool = False

    def __post_init__(self) -> None:
        for name, allowed in (
            ("history", HISTORY),
            ("reliability", RELIABILITY),
            ("durability", DURABILITY),
            ("liveliness", LIVELINESS),
        ):
            if getattr(self, name) not in allowed:
                raise RecordingError(
                    f"qos.{name}", f"{getattr(self, name)!r} is not one of {', '.join(allowed)}"
                )
        if self.depth < 0:
            raise RecordingError("qos.depth", f"depth {self.depth} must be >= 0")

    def to_node(self) -> dict[str, Any]:
        """The profile as rosbag2 serializes it (keys in its order)."""
        return {
            "history": self.history,
            "depth": int(self.depth),
            "reliability": self.reliability,
            "durability": self.durability,
            "deadline": _duration(self.deadline_ns),
            "lifespan": _duration(self.lifespan_ns),
            "liveliness": self.liveliness,
            "liveliness_lease_duration": _duration(self.liveliness_lease_duration_ns),
            "avoid_ros_namespace_conventions": bool(self.avoid_ros_namespace_conventions),
        }


#: What the node set's latched topics offer: KeepLast(1), reliable, transient local.
LATCHED = QosProfile(depth=1, durability="transient_local")


def _duration(ns: int) -> dict[str, int]:
    sec, nsec = divmod(int(ns), 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def qos_profiles_yaml(profiles: Sequence[QosProfile]) -> str:
    """The ``offered_qos_profiles`` string of a channel (a YAML sequence, one per publisher)."""
    return yaml.safe_dump(
        [p.to_node() for p in profiles], sort_keys=False, default_flow_style=False
    )


@dataclass(frozen=True)
class TopicRecord:
    """A recorded topic: name (``/x``), type (``pkg/msg/Name``), its publishers' QoS, type hash
    (``RIHS01_...`` or ``''``) and message count."""

    name: str
    type_name: str
    offered_qos: tuple[QosProfile, ...]
    type_hash: str
    message_count: int


def bag_metadata_yaml(
    file_name: str,
    topics: Sequence[TopicRecord],
    start_ns: int,
    end_ns: int,
    custom_data: Mapping[str, str] | None = None,
) -> str:
    """The ``serialized_metadata`` of the ``rosbag2`` record: the bag's metadata as YAML (the
    fields of ``metadata.yaml``, version :data:`METADATA_VERSION`)."""
    count = sum(t.message_count for t in topics)
    duration = {"nanoseconds": max(0, int(end_ns) - int(start_ns))}
    start = {"nanoseconds_since_epoch": int(start_ns)}
    node = {
        "version": METADATA_VERSION,
        "storage_identifier": "mcap",
        "duration": duration,
        "starting_time": start,
        "message_count": count,
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": t.name,
                    "type": t.type_name,
                    "serialization_format": "cdr",
                    "offered_qos_profiles": qos_profiles_yaml(t.offered_qos),
                    "type_description_hash": t.type_hash,
                },
                "message_count": t.message_count,
            }
            for t in topics
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [file_name],
        "files": [
            {
                "path": file_name,
                "starting_time": start,
                "duration": duration,
                "message_count": count,
            }
        ],
        "custom_data": dict(custom_data) if custom_data else None,
        "ros_distro": ROS_DISTRO,
    }
    return yaml.safe_dump(node, sort_keys=False, default_flow_style=False)
