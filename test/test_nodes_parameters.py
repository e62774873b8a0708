"""Run-time parameter updates follow the start-up rules on every node (real processes, DDS).

``ros2 param set /planner_node max_speed_mps 3`` sends an integer; start-up took ``3`` for a
double but a run-time update was refused ("Wrong parameter type").
"""

from __future__ import annotations

import pytest
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.parameter import Parameter
from ros_client import RosClient

from prfi_ros.nodes.node_set import NodeSet, relay_mission_nodes


@pytest.fixture(scope="module")
def nodes(ros_env, tmp_path_factory):
    node_set = NodeSet(
        relay_mission_nodes(), env=ros_env, log_dir=tmp_path_factory.mktemp("nodes")
    ).start()
    yield node_set
    died = node_set.dead()
    node_set.stop()
    assert not died, f"nodes died during the test: {died}"


@pytest.fixture
def client():
    c = RosClient("prfi_parameters_test")
    yield c
    c.close()


@pytest.mark.parametrize(
    ("node", "name", "given", "stored"),
    [
        ("planner_node", "max_speed_mps", 3, 3.0),
        ("waypoint_bridge_node", "resample_interval_s", 2, 2.0),
        ("channel_map_node", "capacity_source", [6, 6, 0], [6.0, 6.0, 0.0]),
    ],
)
def test_an_integer_for_a_double_parameter_is_taken_at_run_time(
    nodes, client, node, name, given, stored
):
    request = SetParameters.Request(parameters=[Parameter(name, value=given).to_parameter_msg()])
    (result,) = client.call(SetParameters, f"/{node}/set_parameters", request).results
    assert result.successful, result.reason
    got = client.call(GetParameters, f"/{node}/get_parameters", GetParameters.Request(names=[name]))
    (value,) = got.values
    if isinstance(stored, list):
        assert value.type == ParameterType.PARAMETER_DOUBLE_ARRAY
        assert list(value.double_array_value) == stored
    else:
        assert value.type == ParameterType.PARAMETER_DOUBLE
        assert value.double_value == stored
    # The checks still apply to the converted value, and other types are still refused.
    for bad in (-1 if not isinstance(stored, list) else [1, 2], "fast"):
        request = SetParameters.Request(parameters=[Parameter(name, value=bad).to_parameter_msg()])
        (refused,) = client.call(SetParameters, f"/{node}/set_parameters", request).results
        assert not refused.successful, bad
        assert name in refused.reason or "type" in refused.reason, refused.reason
    nodes.check_alive()
