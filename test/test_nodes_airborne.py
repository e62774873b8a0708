"""plan_relays from the relays' positions in the air (PlanRelays start_config), over DDS."""

from __future__ import annotations

import pytest
from geometry_msgs.msg import Point
from ros_client import RosClient

from prfi_interfaces.srv import PlanRelays
from prfi_ros.nodes.node_set import NodeSet

Code = PlanRelays.Response


@pytest.fixture(scope="module")
def node_set(ros_env, tmp_path_factory):
    nodes = NodeSet(env=ros_env, log_dir=tmp_path_factory.mktemp("nodes")).start()
    yield nodes
    died = nodes.dead()
    nodes.stop()
    assert not died, f"nodes died during the tests: {died}"


@pytest.fixture
def client():
    c = RosClient("prfi_airborne_test")
    yield c
    c.close()


def request(start: list[tuple[float, float, float]]) -> PlanRelays.Request:
    req = PlanRelays.Request()
    req.bs.x, req.bs.y = 5.0, 5.0
    req.ue.x, req.ue.y = 95.0, 60.0
    req.min_ue_rate_bps = 100e6
    req.start_config = [Point(x=x, y=y, z=z) for x, y, z in start]
    return req


def test_a_plan_from_the_air_starts_where_the_relays_are(node_set, client):
    start = [(8.0, 20.0, 26.25), (30.0, 30.0, 26.25)]
    response = client.call(PlanRelays, "plan_relays", request(start), timeout_s=30.0)
    assert response.error_code == Code.SUCCESS, response.error_msg
    for path, (x, y, z) in zip(response.paths, start, strict=True):
        first = path.poses[0].pose.position
        assert (first.x, first.y, first.z) == pytest.approx((x, y, z))
        assert path.poses[0].header.stamp == path.header.stamp  # t = 0 there
    # From the ground (no start_config) the same request starts at the BS.
    ground = client.call(PlanRelays, "plan_relays", request([]), timeout_s=30.0)
    assert ground.error_code == Code.SUCCESS, ground.error_msg
    assert ground.paths[0].poses[0].pose.position.z == 0.0


@pytest.mark.parametrize(
    ("start", "named"),
    [
        ([(15.0, 15.0, 20.0), (30.0, 30.0, 26.25)], "start_config[0]"),  # inside a building
        ([(30.0, 30.0, 26.25)], "start_config"),  # one position for two relays
    ],
)
def test_a_bad_start_config_is_refused_naming_it(node_set, client, start, named):
    response = client.call(PlanRelays, "plan_relays", request(start), timeout_s=30.0)
    assert response.error_code != Code.SUCCESS
    assert named in response.error_msg, response.error_msg
    node_set.check_alive()
