"""MCAP recordings of ROS 2 messages, as ``ros2 bag record -s mcap`` writes them.

Each channel's schema is the ROS 2 message definition (``ros2msg`` encoding) read from the
installed interface files (``share/<pkg>/msg/<Name>.msg`` under an ament prefix), with every
message type it depends on appended after a line of 80 ``=`` and ``MSG: pkg/msg/Name``, as
rosbag2 does (its docs/message_definition_encoding.md); messages are CDR bytes (``cdr``
encoding), times in nanoseconds. Foxglove, ``ros2 bag`` (MCAP storage plugin) and
``mcap_ros2``'s decoder read the result. No ROS import: the caller hands in the serialized
bytes.
"""

from __future__ import annotations

import os
import re
import sys
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from mcap.writer import Writer

from prfi_ros.recording.bag_metadata import (
    LATCHED,
    ROS_DISTRO,
    QosProfile,
    TopicRecord,
    bag_metadata_yaml,
    qos_profiles_yaml,
)
from prfi_ros.recording.errors import RecordingError

__all__ = ["BagWriter", "Recorded", "RecordingError", "message_definition", "write_mcap"]


#: The field types of the ROS 2 interface language that are not messages.
PRIMITIVES = frozenset(
    [
        "bool",
        "byte",
        "char",
        "float32",
        "float64",
        "int8",
        "uint8",
        "int16",
        "uint16",
        "int32",
        "uint32",
        "int64",
        "uint64",
        "string",
        "wstring",
    ]
)

#: Between a definition and each of its dependencies (rosbag2's and Foxglove's form).
SEPARATOR = "=" * 80

_FIELD_TYPE = re.compile(r"^([A-Za-z0-9_/]+)")


@dataclass(frozen=True)
class Recorded:
    """One message: ``topic`` (``/name``), ROS type ``pkg/msg/Name``, receive time (ns), CDR."""

    topic: str
    type_name: str
    log_time_ns: int
    cdr: bytes


def ament_prefixes() -> list[Path]:
    """The ament prefixes to search: ``AMENT_PREFIX_PATH``, then this interpreter's prefix."""
    paths = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    return [*paths, Path(sys.prefix)]


def _msg_file(type_name: str, prefixes: Sequence[Path]) -> Path:
    pkg, _, name = _split(type_name)
    for prefix in prefixes:
        path = prefix / "share" / pkg / "msg" / f"{name}.msg"
        if path.is_file():
            return path
    raise RecordingError(
        "type_name",
        f"no definition of {type_name} (share/{pkg}/msg/{name}.msg) under "
        f"{', '.join(map(str, prefixes))}",
    )


def _split(type_name: str) -> tuple[str, str, str]:
    """``pkg/msg/Name`` or ``pkg/Name`` -> (pkg, 'msg', Name)."""
    parts = type_name.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], "msg", parts[2]
    if len(parts) == 2:
        return parts[0], "msg", parts[1]
    raise RecordingError("type_name", f"{type_name!r} is not pkg/msg/Name or pkg/Name")


def field_dependencies(definition: str, package: str) -> list[str]:
    """The message types (``pkg/Name``) the fields of ``definition`` use, in order, once each."""
    found: list[str] = []
    for raw in definition.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        words = line.split()
        if len(words) < 2 or "=" in words[1]:  # constants are primitives
            continue
        match = _FIELD_TYPE.match(words[0])
        base = match.group(1) if match else words[0]
        if base in PRIMITIVES:
            continue
        full = base if "/" in base else f"{package}/{base}"
        if full not in found:
            found.append(full)
    return found


def message_definition(type_name: str, prefixes: Sequence[Path] | None = None) -> str:
    """The ``ros2msg`` schema text of ``type_name``: its .msg file, then each dependency's.

    Raises RecordingError (INVALID_ARGUMENT) naming the type and the file looked for when a
    definition is not installed.
    """
    prefixes = list(prefixes) if prefixes is not None else ament_prefixes()
    pkg, _, name = _split(type_name)
    text = _msg_file(type_name, prefixes).read_text()
    seen = {f"{pkg}/{name}"}
    order: list[tuple[str, str]] = []
    pending = field_dependencies(text, pkg)
    while pending:
        dep = pending.pop(0)
        if dep in seen:
            continue
        seen.add(dep)
        dep_text = _msg_file(dep, prefixes).read_text()
        order.append((dep, dep_text))
        pending.extend(field_dependencies(dep_text, dep.split("/")[0]))
    parts = [text.rstrip("\n")]
    for dep, dep_text in order:
        dep_pkg, _, dep_name = _split(dep)
        parts.append(f"{SEPARATOR}\nMSG: {dep_pkg}/msg/{dep_name}\n{dep_text.rstrip(chr(10))}")
    return "\n".join(parts) + "\n"


class BagWriter:
    """Streams messages into an MCAP file as ``ros2 bag record -s mcap`` writes them.

    One schema per type, one channel per topic (``ros2`` profile) with the topic's
    ``offered_qos_profiles`` and ``topic_type_hash``; :meth:`close` adds the ``rosbag2``
    metadata record (:mod:`prfi_ros.recording.bag_metadata`) and the summary. A topic not
    announced with :meth:`add_topic` gets the latched profile of the node set's topics.
    """

    def __init__(
        self,
        path: Path | str,
        prefixes: Sequence[Path] | None = None,
        custom_data: Mapping[str, str] | None = None,
    ) -> None:
        self.path = Path(path)
        self._prefixes = list(prefixes) if prefixes is not None else ament_prefixes()
        self._custom = dict(custom_data or {})
        self._stream = self.path.open("wb")
        self._writer = Writer(self._stream)
        self._writer.start(profile="ros2", library="prfi_ros")
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._topics: dict[str, tuple[str, tuple[QosProfile, ...], str]] = {}
        self.counts: dict[str, int] = {}
        self._first_ns: int | None = None
        self._last_ns = 0
        self.closed = False

    def add_topic(
        self,
        topic: str,
        type_name: str,
        offered_qos: Sequence[QosProfile] = (LATCHED,),
        type_hash: str = "",
    ) -> None:
        """Register ``topic`` (``/name``) of ``type_name`` and what its publishers offer."""
        if topic in self._channels:
            return
        if type_name not in self._schemas:
            self._schemas[type_name] = self._writer.register_schema(
                name=type_name,
                encoding="ros2msg",
                data=message_definition(type_name, self._prefixes).encode(),
            )
        profiles = tuple(offered_qos) or (LATCHED,)
        self._channels[topic] = self._writer.register_channel(
            topic=topic,
            message_encoding="cdr",
            schema_id=self._schemas[type_name],
            metadata={
                "offered_qos_profiles": qos_profiles_yaml(profiles),
                "topic_type_hash": type_hash,
            },
        )
        self._topics[topic] = (type_name, profiles, type_hash)
        self.counts[topic] = 0

    def write(self, msg: Recorded) -> None:
        """Append one message (its topic registered on first use)."""
        if msg.topic not in self._channels:
            self.add_topic(msg.topic, msg.type_name)
        self._writer.add_message(
            channel_id=self._channels[msg.topic],
            log_time=msg.log_time_ns,
            data=msg.cdr,
            publish_time=msg.log_time_ns,
        )
        self.counts[msg.topic] += 1
        if self._first_ns is None or msg.log_time_ns < self._first_ns:
            self._first_ns = msg.log_time_ns
        self._last_ns = max(self._last_ns, msg.log_time_ns)

    def close(self) -> dict[str, int]:
        """Write the ``rosbag2`` record and the summary, close the file (idempotent); return
        the message count per topic."""
        if self.closed:
            return dict(self.counts)
        topics = [
            TopicRecord(name, type_name, profiles, type_hash, self.counts[name])
            for name, (type_name, profiles, type_hash) in self._topics.items()
        ]
        start = self._first_ns if self._first_ns is not None else 0
        self._writer.add_metadata(
            name="rosbag2",
            data={
                "ROS_DISTRO": ROS_DISTRO,
                "serialized_metadata": bag_metadata_yaml(
                    self.path.name, topics, start, max(self._last_ns, start), self._custom
                ),
            },
        )
        self._writer.finish()
        self._stream.close()
        self.closed = True
        return dict(self.counts)


def write_mcap(
    path: Path | str,
    messages: Iterable[Recorded],
    prefixes: Sequence[Path] | None = None,
    offered_qos: Mapping[str, Sequence[QosProfile]] | None = None,
    type_hashes: Mapping[str, str] | None = None,
) -> dict[str, int]:
    """Write ``messages`` (in time order) to the MCAP file ``path``; ``offered_qos`` and
    ``type_hashes`` per topic (default: latched, no hash). Returns the count per topic."""
    writer = BagWriter(path, prefixes)
    try:
        for msg in sorted(messages, key=lambda m: m.log_time_ns):
            if offered_qos is not None or type_hashes is not None:
                writer.add_topic(
                    msg.topic,
                    msg.type_name,
                    tuple((offered_qos or {}).get(msg.topic, (LATCHED,))),
                    (type_hashes or {}).get(msg.topic, ""),
                )
            writer.write(msg)
    finally:
        counts = writer.close()
    return counts
