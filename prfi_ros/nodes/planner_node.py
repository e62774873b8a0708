"""planner_node: serves ``plan_relays`` (prfi_interfaces/srv/PlanRelays) on the latest map.

It subscribes to the latched ``channel_map`` and answers each request with an error code and
message, never by dying. Until a map has arrived a request waits at most ``map_wait_s`` and
then gets NO_MAP.
"""

from __future__ import annotations

import threading
import time

import rclpy
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from prfi_interfaces.msg import ChannelMap
from prfi_interfaces.srv import PlanRelays

#: Latched topics: the last message reaches subscribers that join later.
LATCHED_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)


class PlannerNode(Node):
    """Plan relay trajectories on request, on the latest channel map."""

    def __init__(self) -> None:
        super().__init__("planner_node")
        self.declare_parameter("map_wait_s", 2.0)
        self._map: ChannelMap | None = None
        self._map_arrived = threading.Condition()
        self._map_group = MutuallyExclusiveCallbackGroup()
        self._plan_group = ReentrantCallbackGroup()
        self.create_subscription(
            ChannelMap, "channel_map", self._on_map, LATCHED_QOS, callback_group=self._map_group
        )
        self.create_service(
            PlanRelays, "plan_relays", self._on_plan, callback_group=self._plan_group
        )
        self.get_logger().info("serving plan_relays; waiting for channel_map")

    def _on_map(self, msg: ChannelMap) -> None:
        with self._map_arrived:
            self._map = msg
            self._map_arrived.notify_all()
        self.get_logger().info(f"channel map revision {msg.revision} ({msg.scene_name})")

    def _wait_for_map(self) -> ChannelMap | None:
        deadline = time.monotonic() + float(self.get_parameter("map_wait_s").value)
        with self._map_arrived:
            while self._map is None:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return None
                self._map_arrived.wait(remaining)
            return self._map

    def _on_plan(
        self, request: PlanRelays.Request, response: PlanRelays.Response
    ) -> PlanRelays.Response:
        channel_map = self._wait_for_map()
        if channel_map is None:
            response.error_code = PlanRelays.Response.NO_MAP
            response.error_msg = (
                "no channel_map received within map_wait_s "
                f"({self.get_parameter('map_wait_s').value} s); is channel_map_node running?"
            )
            self.get_logger().warning(response.error_msg)
            return response
        response.error_code = PlanRelays.Response.INVALID_MAP
        response.error_msg = "planning on channel maps is not available in this build"
        return response


def main(args: list[str] | None = None) -> None:
    """Run planner_node until shut down (Ctrl-C or SIGINT)."""
    rclpy.init(args=args)
    node = PlannerNode()
    executor = MultiThreadedExecutor(num_threads=4)
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
