"""waypoint_bridge_node's in-flight switch when a relay's upload fails mid-transfer (DDS).

The bridge runs as its own process; the relays are simulated vehicles
(prfi_ros.mission.sim_vehicle, the stand-in for ArduCopter SITL, at 2x speed) on loopback
UDP, flying the demo plan's missions uploaded and started through the bridge's services.
A new plan comes in flight, and UAV 2's replacement upload is made to fail on purpose
(the vehicle's test fault: an error MISSION_ACK after item 5, the items that came written
over the old mission as ArduCopter does). ``switch_missions`` must answer the failure with
its MAV_MISSION_RESULT, report UAV 2 FAILED with plan 3 still its last good mission (put
back on the vehicle by the uploader), switch UAV 1 alone, and UAV 2 must fly on with plan
3's mission (MISSION_CURRENT moving on through its items, the same items held). Once the
fault is gone, the retry uploads to and switches UAV 2 alone: UAV 1, already flying plan 4,
gets no upload and no switch (which would send it back to the plan's first item). A third
call has nothing to switch.
"""

from __future__ import annotations

import time

import pytest
from test_mission_inflight_failed_upload import _record_stores, shifted_plan
from test_nodes_bridge import ORIGIN, _relay_plan
from test_nodes_bridge_telemetry import Watcher, start_bridge

from prfi_interfaces.msg import MissionStatus, RelayState
from prfi_ros.mission import parse_origin, parse_plan
from prfi_ros.mission.sim_fleet import start_fleet
from prfi_ros.mission.sim_protocol import UploadFault
from prfi_ros.mission.sim_vehicle import SimConfig
from prfi_ros.mission.sitl import home_of
from prfi_ros.mission.testing import demo_plan
from prfi_ros.nodes.qos import LATCHED_QOS


@pytest.fixture
def airborne(ros_env, tmp_path):
    """Two simulated relays flying plan 3 (the demo plan) through the bridge."""
    plan = parse_plan(demo_plan())
    origin = parse_origin(ORIGIN)
    with start_fleet(2, homes=home_of(plan, origin), config=SimConfig(speedup=2.0)) as fleet:
        bridge = start_bridge(fleet, ros_env, tmp_path, state_rate_hz=10.0)
        watcher = Watcher()
        c = watcher.client
        publisher = c.node.create_publisher(type(_relay_plan()), "relay_plan", LATCHED_QOS)
        try:
            publisher.publish(_relay_plan(plan_id=3))
            c.wait_for(
                lambda: all(k in watcher.status and watcher.status[k].plan_id == 3 for k in (1, 2)),
                30.0,
                "plan 3's missions built",
            )
            upload = watcher.trigger("upload_missions")
            assert upload.success, upload.message
            start = watcher.trigger("start_missions")
            assert start.success, start.message
            c.wait_for(
                lambda: watcher.state[2].mission_current >= 4, 30.0, "UAV 2 past its first waypoint"
            )
            yield fleet, bridge, watcher, publisher
        finally:
            c.close()
            bridge.stop()


def test_a_failed_upload_in_flight_keeps_the_relay_on_its_old_mission(airborne):
    fleet, bridge, watcher, publisher = airborne
    c = watcher.client
    vehicle = fleet.vehicles[1]
    held = vehicle.mission
    publisher.publish(_relay_plan(plan_id=4, plan=shifted_plan()))
    c.wait_for(
        lambda: all(watcher.status[k].plan_id == 4 for k in (1, 2)), 20.0, "plan 4's missions built"
    )
    stored = _record_stores(vehicle)
    # As ArduCopter: the items that came are written over the old mission; once.
    vehicle.fail_uploads(UploadFault(after_item=5, mode="nack", partial=True, transfers=1))
    at_failure = watcher.state[2].mission_current

    switched = watcher.trigger("switch_missions")
    assert not switched.success
    assert "UAV 2" in switched.message and "MAV_MISSION_ERROR" in switched.message
    assert "keeps plan 3's mission" in switched.message
    assert "uploaded again and verified" in switched.message  # the old mission put back
    assert stored[0] != held and stored[-1] == held
    assert "switched UAV 1 within" in switched.message  # the other relay is on plan 4
    c.wait_for(lambda: watcher.status[2].state == MissionStatus.STATE_FAILED, 5.0, "UAV 2 failed")
    failed = watcher.status[2]
    assert (failed.plan_id, failed.last_good_plan_id) == (4, 3)
    assert "MAV_MISSION_ERROR" in failed.message and "retry" in failed.message
    one = watcher.status[1]
    assert one.state == MissionStatus.STATE_STARTED and one.last_good_plan_id == 4

    # UAV 2 flies on with plan 3's mission: the same items, MISSION_CURRENT moving on.
    assert vehicle.mission == held and vehicle.armed and vehicle.mode == "AUTO"
    c.wait_for(
        lambda: watcher.state[2].mission_current > max(at_failure, 5), 20.0, "UAV 2 moving on"
    )
    state = watcher.state[2]
    assert state.link_state == RelayState.LINK_OK
    assert state.mission_total == len(held) - 1  # ArduPilot: without home
    assert vehicle.mission == held

    # The fault gone, the retry uploads, verifies and switches UAV 2 alone.
    first = fleet.vehicles[0]
    first_uploads = first.server.uploads
    c.wait_for(lambda: watcher.state[1].mission_current >= 3, 20.0, "UAV 1 on its way")
    first_current = watcher.state[1].mission_current
    vehicle.fail_uploads(None)
    again = watcher.trigger("switch_missions")
    assert again.success, again.message
    assert "switched UAV 2 within" in again.message, again.message
    assert "UAV 1 already on plan 4" in again.message
    assert first.server.uploads == first_uploads  # nothing sent to UAV 1 again
    # UAV 1 flies on from where it was: no switch back to the item after its hold
    pause = time.monotonic() + 1.0
    c.wait_for(lambda: time.monotonic() > pause, 2.0, "a second of telemetry")
    assert watcher.state[1].mission_current >= first_current
    assert watcher.status[1].state == MissionStatus.STATE_STARTED
    c.wait_for(
        lambda: (
            watcher.status[2].last_good_plan_id == 4
            and watcher.status[2].state == MissionStatus.STATE_STARTED
        ),
        5.0,
        "UAV 2 on plan 4",
    )
    assert vehicle.mission != held and vehicle.server.uploads >= 2
    c.wait_for(lambda: watcher.state[2].mission_total == len(vehicle.mission) - 1, 5.0, "new total")
    third = watcher.trigger("switch_missions")
    assert third.success and "nothing to switch" in third.message, third.message
    assert "UAV 1, 2 already on plan 4" in third.message
    assert bridge.alive()
