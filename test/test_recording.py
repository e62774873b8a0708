"""MCAP recordings: ros2msg schemas from the installed .msg files, CDR from rclpy, and
``prfi demo --record`` read back with mcap's reader and mcap_ros2's decoder."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from test_demo import _run_demo

from prfi_ros.nodes.domains import pick_free_domain
from prfi_ros.recording.mcap_ros2 import (
    SEPARATOR,
    Recorded,
    RecordingError,
    message_definition,
    write_mcap,
)


def _read(path: Path) -> dict[str, list]:
    """Every message of the MCAP file ``path``, decoded, per topic; schema per topic too."""
    found: dict[str, list] = {}
    with open(path, "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for schema, channel, _message, decoded in reader.iter_decoded_messages():
            assert schema.encoding == "ros2msg"
            assert channel.message_encoding == "cdr"
            found.setdefault(channel.topic, []).append((schema.name, decoded))
    return found


def test_path_definition_appends_every_dependency_once_as_ros2_bag_does():
    text = message_definition("nav_msgs/msg/Path")
    headers = [line for line in text.splitlines() if line.startswith("MSG: ")]
    assert headers == [
        "MSG: std_msgs/msg/Header",
        "MSG: geometry_msgs/msg/PoseStamped",
        "MSG: builtin_interfaces/msg/Time",
        "MSG: geometry_msgs/msg/Pose",
        "MSG: geometry_msgs/msg/Point",
        "MSG: geometry_msgs/msg/Quaternion",
    ]
    assert text.count(SEPARATOR) == len(headers)
    assert "PoseStamped[] poses" in text.split(SEPARATOR)[0]


def test_unknown_type_is_refused_naming_the_field_and_the_file():
    with pytest.raises(RecordingError) as err:
        message_definition("nav_msgs/msg/NoSuchMessage")
    assert err.value.field == "type_name"
    assert "nav_msgs/msg/NoSuchMessage.msg" in err.value.message


def test_rclpy_cdr_written_then_decoded_by_mcap_ros2(tmp_path):
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Path as PathMsg
    from rclpy.serialization import serialize_message

    path = PathMsg()
    path.header.frame_id = "map"
    for i in range(3):
        pose = PoseStamped()
        pose.header.stamp.sec = i
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = 1.5 * i, -2.0, 30.0
        path.poses.append(pose)
    cdr = serialize_message(path)
    counts = write_mcap(
        tmp_path / "p.mcap",
        [Recorded("/uav1/planned_path", "nav_msgs/msg/Path", 10**9, cdr)] * 2,
    )
    assert counts == {"/uav1/planned_path": 2}
    read = _read(tmp_path / "p.mcap")
    (name, decoded), _ = read["/uav1/planned_path"]
    assert name == "nav_msgs/msg/Path"
    assert decoded.header.frame_id == "map"
    assert [(p.pose.position.x, p.header.stamp.sec) for p in decoded.poses] == [
        (0.0, 0),
        (1.5, 1),
        (3.0, 2),
    ]


def test_demo_record_holds_every_topic_and_the_planned_poses(tmp_path):
    record = tmp_path / "rec" / "demo.mcap"
    lease = pick_free_domain()  # a domain no other run is on, as the demo itself leases
    try:
        result = _run_demo(tmp_path, "--record", str(record), domain=lease.domain_id)
    finally:
        lease.release()
    assert result.returncode == 0, result.stdout + result.stderr
    assert f"to {record}" in result.stdout
    read = _read(record)
    expected = {
        "/channel_map": "prfi_interfaces/msg/ChannelMap",
        "/scene_markers": "visualization_msgs/msg/MarkerArray",
        "/capacity_map": "sensor_msgs/msg/PointCloud2",
        "/relay_plan": "prfi_interfaces/msg/RelayPlan",
    }
    for k in (1, 2):
        expected[f"/uav{k}/planned_path"] = "nav_msgs/msg/Path"
        expected[f"/uav{k}/mission_status"] = "prfi_interfaces/msg/MissionStatus"
    assert set(read) == set(expected)
    for topic, type_name in expected.items():
        assert read[topic], topic
        assert {name for name, _ in read[topic]} == {type_name}, topic
    assert len(read["/scene_markers"][-1][1].markers) > 0
    assert read["/capacity_map"][-1][1].width > 0
    plan = json.loads((tmp_path / "out" / "plan.json").read_text())
    for k, trajectory in enumerate(plan["trajectories"], start=1):
        path = read[f"/uav{k}/planned_path"][-1][1]
        assert path.header.frame_id == "map"
        poses = [
            c for p in path.poses for c in (p.pose.position.x, p.pose.position.y, p.pose.position.z)
        ]
        assert len(path.poses) == len(trajectory) >= 2
        assert poses == pytest.approx([c for w in trajectory for c in (w["x"], w["y"], w["z"])])
    assert read["/relay_plan"][-1][1].plan_id == plan["plan_id"]
