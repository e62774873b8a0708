"""waypoint_bridge_node with MAVLink 2 signing (``signing_key_file``), as a process.

The autopilots are scripted stand-in peers (``ScriptedPeer``, pymavlink) keyed with
pymavlink's signing: they sign what they send and drop unsigned or badly signed messages.
MAVSDK's peer (used by test_nodes_bridge.py) has no signing switch in its Python API.
"""

from __future__ import annotations

import hashlib

from test_nodes_bridge import ORIGIN, BridgeHarness, _relay_plan

from prfi_interfaces.msg import MissionStatus
from prfi_ros.mission import SigningKey
from prfi_ros.mission.testing import PeerScript, ScriptedPeer
from prfi_ros.nodes.processes import NodeProcess, node_command

PHRASE = "relay fleet 7 secret"
SECRET = hashlib.sha256(PHRASE.encode()).digest()


def _params(peers, **extra):
    connections = ", ".join(f"'{p.connection}'" for p in peers)
    return {"origin": ORIGIN, "connections": f"[{connections}]", "system_ids": "[1, 2]", **extra}


def test_signed_uploads_through_the_bridge_and_the_key_is_never_shown(ros_env, tmp_path):
    key_file = tmp_path / "fleet.key"
    key_file.write_text(f"passphrase:{PHRASE}\n")
    with (
        ScriptedPeer(PeerScript(), system_id=1, signing_key=SECRET) as p1,
        ScriptedPeer(PeerScript(), system_id=2, signing_key=SECRET) as p2,
    ):
        bridge = BridgeHarness(ros_env, tmp_path, _params([p1, p2], signing_key_file=str(key_file)))
        try:
            bridge.publish_plan(_relay_plan(plan_id=4))
            result = bridge.trigger("upload_missions")
            assert result.success, result.message + bridge.node.output()
            bridge.client.wait_for(
                lambda: all(bridge.status[k].state == MissionStatus.STATE_UPLOADED for k in (1, 2)),
                timeout_s=10.0,
                what="UPLOADED for both UAVs",
            )
            statuses = " ".join(bridge.status[k].message for k in (1, 2))
        finally:
            bridge.close()
        assert p1.stored and p2.stored
        assert p1.rejected == 0 and p2.rejected == 0
    log = bridge.node.output()
    assert f"signing with key {SigningKey(SECRET).fingerprint}" in log
    for text in (log, result.message, statuses):
        assert PHRASE not in text and SECRET.hex()[:12] not in text


def test_a_bridge_without_the_key_is_told_the_vehicle_may_require_signing(ros_env, tmp_path):
    with (
        ScriptedPeer(PeerScript(), system_id=1, signing_key=SECRET) as p1,
        ScriptedPeer(PeerScript(), system_id=2, signing_key=SECRET) as p2,
    ):
        bridge = BridgeHarness(ros_env, tmp_path, _params([p1, p2]))
        try:
            bridge.publish_plan(_relay_plan(plan_id=5))
            result = bridge.trigger("upload_missions", timeout_s=60.0)
        finally:
            bridge.close()
        assert p1.stored == () and p1.rejected > 0
    assert not result.success
    assert "no answer: does the vehicle require signing?" in result.message
    assert "signing_key_file" in result.message


def test_a_bad_key_file_ends_the_bridge_at_start_naming_the_parameter(ros_env, tmp_path):
    bad = tmp_path / "bad.key"
    bad.write_bytes(b"hex:" + SECRET.hex()[:40].encode())
    node = NodeProcess(
        "waypoint_bridge_node",
        node_command(
            "prfi_ros.nodes.waypoint_bridge_node",
            {"connections": "['udpin:127.0.0.1:0', '']", "signing_key_file": str(bad)},
        ),
        env=ros_env,
        log_path=tmp_path / "bridge.log",
    ).start()
    try:
        code = node.process.wait(timeout=30)
    finally:
        node.stop()
    out = node.output()
    assert code == 2, out
    assert "invalid parameter 'signing_key_file'" in out and "64 hexadecimal digits" in out
    assert SECRET.hex()[:20] not in out
