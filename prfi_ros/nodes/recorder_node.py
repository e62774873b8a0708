"""recorder_node: record the node set's topics to an MCAP file until it is shut down.

The ``recorder`` option of the node set (``NodeSet(recorder=FILE)``, ``record:=FILE`` in
``launch/relay_mission.launch.py``). Writes as messages arrive (:class:`BagWriter`); on
shutdown (Ctrl-C, SIGINT, the launcher stopping) it adds rosbag2's metadata record and the
MCAP summary and logs the message count per topic. Parameters:

- ``output_file`` (required): the MCAP file to write (its directory is created);
- ``relays`` (1..6, default 2): UAVs whose ``uav<k>/planned_path`` and ``uav<k>/mission_status``
  are subscribed from the start;
- ``record_telemetry`` (default true): also record ``/uav<k>/...`` topics that appear later
  (the bridge's telemetry), with a QoS their publishers serve.
"""

from __future__ import annotations

import sys
from pathlib import Path

from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from prfi_ros.nodes.parameters import ParamSpec, declare
from prfi_ros.nodes.recorder import TopicRecorder, node_set_topics
from prfi_ros.nodes.spin import run_node
from prfi_ros.planning.errors import ConfigError
from prfi_ros.recording.mcap_ros2 import BagWriter

#: Printed once the file is open and the subscriptions exist (NodeSet's ready line).
READY = "recording to"


def _mcap_path(value: str) -> str | None:
    if not value.strip():
        return "output_file is required: the MCAP file to write (e.g. /tmp/run.mcap)"
    if not value.endswith(".mcap"):
        return f"output_file must end with .mcap, got {value!r}"
    return None


PARAMETERS = (
    ParamSpec("output_file", "", "MCAP file to write", read_only=True, check=_mcap_path),
    ParamSpec("relays", 2, "UAVs whose planned paths are recorded", value_range=(1, 6)),
    ParamSpec("record_telemetry", True, "also record /uav<k>/... topics that appear later"),
)


class RecorderNode(Node):
    """Subscribes to the node set's topics and streams them into an MCAP file."""

    def __init__(self) -> None:
        super().__init__("recorder_node")
        values = declare(self, PARAMETERS)
        path = Path(values["output_file"]).expanduser()
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            self.writer = BagWriter(path)
        except OSError as exc:
            raise ConfigError("output_file", f"cannot write {str(path)!r}: {exc}") from None
        self.recorder = TopicRecorder(
            self,
            node_set_topics(values["relays"]),
            writer=self.writer,
            discover_telemetry=values["record_telemetry"],
        )
        self.get_logger().info(f"{READY} {path}")

    def close(self) -> None:
        """Finish the file (rosbag2 record, summary); log what it holds."""
        counts = self.writer.close()
        missing = self.recorder.missing()
        self.get_logger().info(
            f"wrote {sum(counts.values())} messages on {len(counts)} topics to "
            f"{self.writer.path}" + (f"; none on {', '.join(missing)}" if missing else "")
        )


def main(args: list[str] | None = None) -> int:
    """Run recorder_node until shut down; 2 if the start-up parameters are invalid."""
    return run_node("recorder_node", RecorderNode, lambda _: SingleThreadedExecutor(), args)


if __name__ == "__main__":
    sys.exit(main())
