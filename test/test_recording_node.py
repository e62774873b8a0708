"""recorder_node in the node set: the file holds every topic, with rosbag2's QoS metadata.

Real processes over DDS: channel_map_node, planner_node and recorder_node started by
``NodeSet(recorder=...)``; a plan request makes the planner publish the plan and the paths.
The telemetry topic ``/uav1/pose`` is published by this test's own rclpy node (standing in for
the bridge's telemetry: the recorder picks up any ``/uav<k>/...`` topic that appears).
"""

from __future__ import annotations

import time

import yaml
from geometry_msgs.msg import PoseStamped
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.qos import QoSProfile
from ros_client import RosClient

from prfi_interfaces.srv import PlanRelays
from prfi_ros.nodes.node_set import NodeSet, default_nodes
from prfi_ros.recording.bag_metadata import METADATA_VERSION


def test_node_set_recorder_writes_topics_qos_and_telemetry(ros_env, tmp_path):
    record = tmp_path / "run" / "set.mcap"
    nodes = NodeSet(default_nodes(), env=ros_env, log_dir=tmp_path / "nodes", recorder=record)
    client = RosClient("prfi_recorder_test")
    try:
        nodes.start()
        pose_pub = client.node.create_publisher(PoseStamped, "uav1/pose", QoSProfile(depth=10))
        req = PlanRelays.Request()
        req.bs.x, req.bs.y = 5.0, 5.0
        req.ue.x, req.ue.y = 95.0, 95.0
        req.min_ue_rate_bps = 100e6
        response = client.call(PlanRelays, "plan_relays", req, timeout_s=60.0)
        assert response.error_code == 0, response.error_msg
        # telemetry: a pose every 0.1 s for 3 s (the recorder looks every 0.5 s)
        for i in range(30):
            msg = PoseStamped()
            msg.header.frame_id = "map"
            msg.pose.position.x = float(i)
            pose_pub.publish(msg)
            time.sleep(0.1)
        assert not nodes.dead()
    finally:
        client.close()
        codes = nodes.stop()
    assert codes["recorder_node"] == 0, nodes.log("recorder_node")
    assert "wrote " in nodes.log("recorder_node")

    with open(record, "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        channels = {c.topic: c for c in summary.channels.values()}
        decoded: dict[str, list] = {}
        for _schema, channel, _message, msg in reader.iter_decoded_messages():
            decoded.setdefault(channel.topic, []).append(msg)
        records = {m.name: m.metadata for m in reader.iter_metadata()}
    for topic in ("/channel_map", "/scene_markers", "/capacity_map", "/relay_plan"):
        assert decoded.get(topic), topic
    assert decoded["/uav1/planned_path"][-1].poses
    poses = [m.pose.position.x for m in decoded["/uav1/pose"]]
    assert poses and poses == sorted(poses) and poses[-1] == 29.0
    # the QoS the publishers offered, as rosbag2 writes it
    latched = yaml.safe_load(channels["/channel_map"].metadata["offered_qos_profiles"])
    # (history and depth are not propagated by DDS: the graph, and so ros2 bag, give
    # unknown/0 for them; playback uses its own history)
    assert [(p["reliability"], p["durability"]) for p in latched] == [
        ("reliable", "transient_local")
    ]
    assert set(latched[0]["deadline"]) == {"sec", "nsec"}
    pose_qos = yaml.safe_load(channels["/uav1/pose"].metadata["offered_qos_profiles"])
    assert [(p["reliability"], p["durability"]) for p in pose_qos] == [("reliable", "volatile")]
    assert channels["/channel_map"].metadata["topic_type_hash"].startswith("RIHS01_")
    # rosbag2's record: distro and the bag metadata whose counts are the file's
    bag = yaml.safe_load(records["rosbag2"]["serialized_metadata"])
    assert records["rosbag2"]["ROS_DISTRO"] == "jazzy"
    assert bag["version"] == METADATA_VERSION and bag["storage_identifier"] == "mcap"
    counts = {
        t["topic_metadata"]["name"]: t["message_count"] for t in bag["topics_with_message_count"]
    }
    assert counts == {topic: len(msgs) for topic, msgs in decoded.items()}
    assert bag["message_count"] == sum(counts.values()) == summary.statistics.message_count


def test_recorder_node_without_output_file_fails_at_start_naming_the_key(ros_env):
    import subprocess
    import sys

    from prfi_ros.nodes.parameters import check_value
    from prfi_ros.nodes.recorder_node import PARAMETERS

    result = subprocess.run(
        [sys.executable, "-m", "prfi_ros.nodes.recorder_node"],
        env=ros_env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2, result.stdout + result.stderr
    assert "invalid parameter 'output_file'" in result.stdout + result.stderr
    assert "must end with .mcap" in check_value(PARAMETERS[0], "/tmp/run.bag")
    assert check_value(PARAMETERS[0], "/tmp/run.mcap") is None
