"""Quality-of-service profiles shared by the nodes and their clients."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

#: Latched topics: the last message reaches subscribers that join later. Publisher and
#: subscriber must both use it (KeepLast(1), RELIABLE, TRANSIENT_LOCAL).
LATCHED_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

#: Services that may see bursts of requests: a deeper request queue than ROS' default 10,
#: so requests that wait for a free planning slot are not dropped.
SERVICE_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
