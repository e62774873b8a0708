"""waypoint_bridge_node's timed mode as a process: start_missions with ``timed:=true``.

The autopilots are scripted stand-ins over loopback UDP (prfi_ros.mission.testing
ScriptedPeer): they take the missions, arm, "take off" to the hold, accept GUIDED, report
positions and, for UAV 2, fall silent after a second, as over a lost link. No real part
does that on demand; the timed mode against real autopilots is in test_mission_sitl.py.
"""

from __future__ import annotations

import time

from test_nodes_bridge import ORIGIN, BridgeHarness, _relay_plan

from prfi_interfaces.msg import MissionStatus
from prfi_ros.mission.testing import PeerScript, ScriptedPeer

GUIDED, AUTO = 4.0, 3.0


def test_timed_start_streams_falls_back_on_link_loss_and_hands_back_on_shutdown(ros_env, tmp_path):
    peers = [
        ScriptedPeer(PeerScript(position_for_s=120.0), system_id=1),
        ScriptedPeer(PeerScript(position_for_s=1.0), system_id=2),  # then silent
    ]
    bridge = BridgeHarness(
        ros_env,
        tmp_path,
        {
            "origin": ORIGIN,
            "autopilot": "ardupilot",
            "connections": f"['{peers[0].connection}', '{peers[1].connection}']",
            "system_ids": "[1, 2]",
            "timed": "true",
        },
    )
    try:
        bridge.publish_plan(_relay_plan(plan_id=21))
        uploaded = bridge.trigger("upload_missions")
        assert uploaded.success, uploaded.message
        started = bridge.trigger("start_missions")
        assert started.success, started.message + bridge.node.output()
        assert "timed mode" in started.message
        # Both relays were switched to GUIDED and are streamed velocities about 20 times a
        # second.
        assert peers[0].modes[0][1] == GUIDED and peers[1].modes[0][1] == GUIDED
        before = len(peers[0].velocity_targets)
        time.sleep(2.0)
        assert len(peers[0].velocity_targets) - before >= 10  # 40 on an idle machine
        # UAV 2's reports stop: it is put back on its mission, and its status says so.
        bridge.client.wait_for(
            lambda: "back on its mission" in bridge.status[2].message,
            timeout_s=20.0,
            what="UAV 2's fallback on its status",
        )
        assert bridge.status[2].state == MissionStatus.STATE_STARTED
        bridge.client.wait_for(
            lambda: AUTO in [m[1] for m in peers[1].modes],
            timeout_s=5.0,
            what="UAV 2's stand-in in AUTO",
        )
        assert peers[1].set_current, "UAV 2 was not sent to its next corner"
        assert "back on its mission" not in bridge.status[1].message
        # While it flies, no second start and no upload.
        again = bridge.trigger("start_missions")
        assert not again.success and "is running" in again.message
        upload = bridge.trigger("upload_missions")
        assert not upload.success and "timed flight is running" in upload.message
        assert bridge.node.alive()
        # Shutting the bridge down mid-flight hands UAV 1 back to its mission (AUTO).
        switched = len(peers[0].modes)
        bridge.close()
        assert AUTO in [m[1] for m in peers[0].modes[switched:]]
        assert peers[0].set_current
    finally:
        bridge.close()
        for peer in peers:
            peer.close()
