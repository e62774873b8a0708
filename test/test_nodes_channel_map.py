"""channel_map_node as a real process: latched topics, live updates, start-up validation.

Also: planner_node keeps serving map updates while plan requests wait, and a new map
changes the next plan.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np
import pytest
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from ros_client import RosClient
from sensor_msgs.msg import PointCloud2
from visualization_msgs.msg import MarkerArray

from prfi_interfaces.msg import ChannelMap
from prfi_interfaces.srv import LoadScene, PlanRelays, SetAbsorption
from prfi_ros.nodes.map_codec import channel_map_message
from prfi_ros.nodes.map_model import ChannelMapModel
from prfi_ros.nodes.node_set import NodeSet, default_nodes
from prfi_ros.nodes.processes import NodeProcess, node_command
from prfi_ros.nodes.qos import LATCHED_QOS
from prfi_ros.nodes.visualization import cloud_arrays
from prfi_ros.planning.channels import TomographicChannel
from prfi_ros.planning.grid import FlightGrid
from prfi_ros.planning.radio import load_radio_profile
from prfi_ros.planning.scene_loader import load_scene

OPEN_FIELD = """\
name: open_field
region: {min: [0, 0, 0], max: [100, 100, 70]}
fly_heights: {min: 10, max: 70}
flight_grid: {counts: [12, 12, 8]}
buildings: []
"""


@pytest.fixture
def node_set(ros_env, tmp_path):
    """A fresh channel_map_node (paper city) and planner_node for each test."""
    nodes = NodeSet(env=ros_env, log_dir=tmp_path / "nodes").start()
    yield nodes
    died = nodes.dead()
    nodes.stop()
    assert not died, f"nodes died during the test: {died}"


@pytest.fixture
def client():
    c = RosClient("prfi_channel_map_test")
    yield c
    c.close()


def plan(client: RosClient, ue: tuple[float, float] = (95.0, 95.0)) -> PlanRelays.Response:
    req = PlanRelays.Request()
    req.bs.x, req.bs.y = 5.0, 5.0
    req.ue.x, req.ue.y = ue
    req.min_ue_rate_bps = 100e6
    return client.call(PlanRelays, "plan_relays", req, timeout_s=30.0)


def plan_on_revision(client: RosClient, revision: int, ue=(95.0, 95.0)) -> PlanRelays.Response:
    """Plan until the planner has received map ``revision`` (bounded)."""
    deadline = time.monotonic() + 15.0
    while True:
        response = plan(client, ue)
        if response.map_revision >= revision or time.monotonic() > deadline:
            assert response.map_revision == revision, response.error_msg
            return response
        time.sleep(0.1)


class Latest:
    """The last message seen on a latched topic."""

    def __init__(self, client: RosClient, msg_type, topic: str) -> None:
        self.msg = None
        client.node.create_subscription(msg_type, topic, self._on_msg, LATCHED_QOS)

    def _on_msg(self, msg) -> None:
        self.msg = msg


def test_latched_topics_reach_a_late_subscriber(node_set, client):
    time.sleep(0.5)  # join well after publication
    channel_map = Latest(client, ChannelMap, "channel_map")
    cloud = Latest(client, PointCloud2, "capacity_map")
    markers = Latest(client, MarkerArray, "scene_markers")
    client.wait_for(
        lambda: channel_map.msg and cloud.msg and markers.msg, 15.0, "the three latched topics"
    )
    m = channel_map.msg
    assert m.revision == 1 and m.scene_name == "paper_city" and m.header.frame_id == "map"
    assert tuple(m.dims) == (20, 20, 7) and m.radio.noise_power_dbm == -67.0
    assert int(np.count_nonzero(np.frombuffer(m.cell_flags, np.uint8) & m.FLAG_OBSTACLE)) == (
        # 4 voxels high; footprints of 5 x 5 m voxels: four 10x10 m, four 10x15 m, one 15x15 m
        4 * (4 * 4 + 4 * 6 + 1 * 9)
    )
    # The capacity cloud: every flight-grid point, capacity from (5, 5, 0) on the tomographic
    # channel, as the library computes it.
    arrays = cloud_arrays(cloud.msg)
    scene, radio = load_scene("paper_city"), load_radio_profile("paper")
    grid = FlightGrid(scene)
    assert cloud.msg.width == grid.n_points == 789
    want = TomographicChannel(scene, radio).capacity(np.array([5.0, 5.0, 0.0]), grid.points)
    np.testing.assert_allclose(arrays["capacity"], want, rtol=1e-6)
    np.testing.assert_allclose(arrays["z"], grid.points[:, 2], rtol=1e-6)
    cubes = [mk for mk in markers.msg.markers if mk.ns == "obstacles"]
    assert len(cubes) == 9 and markers.msg.markers[0].action == 3  # DELETEALL first


def test_loading_another_scene_changes_the_next_plan(node_set, client, tmp_path):
    before = plan(client)
    assert before.error_code == 0 and before.map_revision == 1, before.error_msg
    assert before.connection_time_s > 10.0  # the relays must fly around the buildings
    scene_file = tmp_path / "open_field.yaml"
    scene_file.write_text(OPEN_FIELD)
    loaded = client.call(LoadScene, "load_scene", LoadScene.Request(scene_file=str(scene_file)))
    assert loaded.error_code == LoadScene.Response.SUCCESS, loaded.error_msg
    assert loaded.revision == 2
    after = plan_on_revision(client, 2)
    # Without buildings the BS reaches the UE directly at 100 Mbit/s: connected at once.
    assert after.error_code == 0, after.error_msg
    assert after.connection_time_s == 0.0
    assert after.plan_id > before.plan_id


def test_bad_scene_load_is_rejected_naming_the_key_and_keeps_the_map(node_set, client, tmp_path):
    broken = tmp_path / "broken.yaml"
    broken.write_text("region: {min: [0, 0, 0], max: [100, 100, 70]}\nfly_heights: {min: 10}\n")
    binary = tmp_path / "binary.yaml"
    binary.write_bytes(b"\x00\xff\xfe not text")
    cases = [
        (LoadScene.Request(scene_file="no_such_scene"), "scene_file"),
        (LoadScene.Request(scene_file=str(broken)), "fly_heights.max"),
        (LoadScene.Request(scene_file=str(binary)), "scene_file"),
        (LoadScene.Request(radio_profile="no_such_radio"), "radio_profile"),
        (LoadScene.Request(radio_profile=str(binary)), "radio_profile"),
        (LoadScene.Request(), "scene_file"),
    ]
    for request, key in cases:
        response = client.call(LoadScene, "load_scene", request)
        assert response.error_code == LoadScene.Response.INVALID_CONFIG, key
        assert key in response.error_msg, response.error_msg
        assert response.error_msg.count("INVALID_CONFIG") == 1, response.error_msg
        assert response.revision == 1
    assert plan(client).map_revision == 1
    node_set.check_alive()


def test_load_scene_names_a_non_scene_file_and_never_echoes_its_content(node_set, client, tmp_path):
    """load_scene("/etc/passwd") answered "expected a mapping, got 'root:x:0:0:root:...'":
    any peer on the graph could read any file the node can read."""
    secret = "CANARY-7f3a9c"
    passwd = tmp_path / "passwd"
    passwd.write_text(f"root:x:0:0:{secret}:/root:/bin/bash\nuser:x:1000:{secret}\n")
    listed = tmp_path / "list.yaml"
    listed.write_text(f"- {secret}\n- {secret}\n")
    keyed = tmp_path / "keys.yaml"
    keyed.write_text(f"region: {secret}\n")
    unknown = tmp_path / "unknown.yaml"
    unknown.write_text(f"{secret}_TOKEN: 1\n")
    broken = tmp_path / "broken.yaml"
    broken.write_text(f"a: b: {secret}\n  - [{secret}\n")
    short = tmp_path / "hostname"
    short.write_text("myhost\n")
    for path in (passwd, listed, keyed, unknown, broken, short):
        for request in (
            LoadScene.Request(scene_file=str(path)),
            LoadScene.Request(radio_profile=str(path)),
        ):
            response = client.call(LoadScene, "load_scene", request)
            text = response.error_msg
            assert response.error_code == LoadScene.Response.INVALID_CONFIG, text
            assert secret not in text and secret[:8] not in text, text
            assert "myhost" not in text and "root:x" not in text, text
            assert str(path) in text or path.name in text, text  # names the file ...
    response = client.call(LoadScene, "load_scene", LoadScene.Request(scene_file=str(passwd)))
    assert "not a scene file" in response.error_msg  # ... and the reason
    response = client.call(LoadScene, "load_scene", LoadScene.Request(scene_file=str(broken)))
    assert "not valid YAML at line 1" in response.error_msg, response.error_msg
    assert plan(client).map_revision == 1
    node_set.check_alive()


def test_a_scene_whose_grid_cannot_fit_is_rejected_then_a_normal_one_plans(
    node_set, client, tmp_path
):
    paper = (Path(__file__).resolve().parents[1] / "config/scenes/paper_city.yaml").read_text()
    huge = tmp_path / "huge_grid.yaml"
    huge.write_text(paper.replace("counts: [12, 12, 8]", "counts: [4000, 4000, 100]"))
    response = client.call(LoadScene, "load_scene", LoadScene.Request(scene_file=str(huge)))
    assert response.error_code == LoadScene.Response.INVALID_CONFIG, response.error_msg
    assert "flight_grid" in response.error_msg and "need about" in response.error_msg
    assert response.revision == 1
    assert plan(client).map_revision == 1
    open_field = tmp_path / "open_field.yaml"
    open_field.write_text(OPEN_FIELD)
    loaded = client.call(LoadScene, "load_scene", LoadScene.Request(scene_file=str(open_field)))
    assert loaded.error_code == LoadScene.Response.SUCCESS, loaded.error_msg
    after = plan_on_revision(client, 2)
    assert after.error_code == 0, after.error_msg
    node_set.check_alive()


def test_collapsed_building_reaches_the_planner(node_set, client):
    inside_b11 = (45.0, 45.0)
    blocked = plan(client, inside_b11)
    assert blocked.error_code == PlanRelays.Response.INSIDE_OBSTACLE, blocked.error_msg
    request = SetAbsorption.Request(absorption_db_per_m=0.0, obstacle=False)
    request.region.min.x, request.region.min.y = 40.0, 40.0
    request.region.max.x, request.region.max.y, request.region.max.z = 50.0, 50.0, 40.0
    response = client.call(SetAbsorption, "set_absorption", request)
    assert response.error_code == SetAbsorption.Response.SUCCESS, response.error_msg
    assert response.voxels_changed == 16 and response.revision == 2
    after = plan_on_revision(client, 2, inside_b11)
    assert after.error_code == PlanRelays.Response.SUCCESS, after.error_msg
    markers = Latest(client, MarkerArray, "scene_markers")
    client.wait_for(
        lambda: markers.msg and sum(m.ns == "obstacles" for m in markers.msg.markers) == 8,
        15.0,
        "scene_markers without the collapsed building",
    )


def test_bad_absorption_updates_are_rejected(node_set, client):
    empty = SetAbsorption.Request(absorption_db_per_m=1.0)
    empty.region.max.x = 10.0  # zero extent along y and z
    negative = SetAbsorption.Request(absorption_db_per_m=-2.0)
    negative.region.max.x, negative.region.max.y, negative.region.max.z = 10.0, 10.0, 10.0
    python_int = SetAbsorption.Request(absorption_db_per_m=1.0)
    python_int.region.max.x, python_int.region.max.y = 10.0, 10.0
    python_int.region.max.z = 10  # an int in a float64 field: rclpy sends 5e-324
    cases = ((empty, "region"), (negative, "absorption_db_per_m"), (python_int, "region.max.z"))
    for request, field in cases:
        response = client.call(SetAbsorption, "set_absorption", request)
        assert response.error_code == SetAbsorption.Response.INVALID_ARGUMENT
        assert field in response.error_msg and response.revision == 1


def test_channel_map_parameters_update_live_or_are_rejected(node_set, client, tmp_path):
    def set_param(param: Parameter):
        req = SetParameters.Request(parameters=[param.to_parameter_msg()])
        return client.call(SetParameters, "/channel_map_node/set_parameters", req).results[0]

    bad = set_param(Parameter("scene_file", value="no_such_scene"))
    assert not bad.successful and "scene_file" in bad.reason
    binary = tmp_path / "binary.yaml"  # not text: this once ended the node
    binary.write_bytes(b"\x00\xff\xfe not text")
    bad = set_param(Parameter("scene_file", value=str(binary)))
    assert not bad.successful and "scene_file" in bad.reason, bad.reason
    node_set.check_alive()
    bad = set_param(Parameter("capacity_source", value=[1.0, 2.0]))
    assert not bad.successful and "capacity_source" in bad.reason
    cloud = Latest(client, PointCloud2, "capacity_map")
    ok = set_param(Parameter("capacity_source", value=[95.0, 95.0, 0.0]))
    assert ok.successful, ok.reason
    scene, radio = load_scene("paper_city"), load_radio_profile("paper")
    grid = FlightGrid(scene)
    want = TomographicChannel(scene, radio).capacity(np.array([95.0, 95.0, 0.0]), grid.points)

    def moved() -> bool:
        if cloud.msg is None:
            return False
        return np.allclose(cloud_arrays(cloud.msg)["capacity"], want, rtol=1e-6)

    client.wait_for(moved, 15.0, "capacity_map from the new source")


def test_map_updates_flow_while_plan_requests_wait(ros_env, tmp_path):
    """Requests waiting for a first map hold plan slots; the map subscription still runs."""
    channel_spec, planner_spec = default_nodes(planner_parameters={"map_wait_s": 20.0})
    planner_spec.ready_marker = "serving plan_relays"  # it has no map to prepare yet
    planner = NodeSet([planner_spec], env=ros_env, log_dir=tmp_path / "p").start()
    responses: list[PlanRelays.Response | BaseException | None] = [None] * 6

    def one_client(i: int) -> None:
        c = RosClient(f"prfi_waiting_{i}")
        try:
            responses[i] = plan(c, (95.0, 95.0 - 5 * i))
        except BaseException as exc:
            responses[i] = exc
        finally:
            c.close()

    threads = [threading.Thread(target=one_client, args=(i,)) for i in range(6)]
    channel_map = None
    try:
        for t in threads:
            t.start()
        # Six requests (more than the executor's threads) are now waiting for a map.
        time.sleep(1.5)  # discovery takes well under a second with the quick profile
        started = time.monotonic()
        channel_map = NodeSet([channel_spec], env=ros_env, log_dir=tmp_path / "c").start()
        for t in threads:
            t.join(timeout=60.0)
        assert not any(t.is_alive() for t in threads)
        assert time.monotonic() - started < 60.0
        for i, response in enumerate(responses):
            assert isinstance(response, PlanRelays.Response), (i, response)
            assert response.error_code == PlanRelays.Response.SUCCESS, (i, response.error_msg)
            assert response.map_revision == 1
        planner.check_alive()
    finally:
        if channel_map is not None:
            channel_map.stop()
        planner.stop()


@pytest.mark.parametrize(
    ("module", "parameters", "key"),
    [
        ("prfi_ros.nodes.channel_map_node", {"scene_file": "''"}, "scene_file"),
        ("prfi_ros.nodes.channel_map_node", {"scene_file": "nowhere/city.yaml"}, "scene_file"),
        (
            "prfi_ros.nodes.channel_map_node",
            {"scene_file": "paper_city", "radio_profile": "no_radio"},
            "radio_profile",
        ),
        (
            "prfi_ros.nodes.channel_map_node",
            {"scene_file": "paper_city", "voxel_size_m": -1.0},
            "voxel_size_m",
        ),
        ("prfi_ros.nodes.planner_node", {"relays": 9}, "relays"),
        ("prfi_ros.nodes.planner_node", {"planner": "benchmark1", "relays": 3}, "relays"),
        ("prfi_ros.nodes.planner_node", {"planner": "astar"}, "planner"),
        ("prfi_ros.nodes.planner_node", {"max_speed_mps": "fast"}, "max_speed_mps"),
        (
            "prfi_ros.nodes.planner_node",
            {"max_speed_mps": 2.0, "speed_reserve_mps": 2.0},
            "speed_reserve_mps",
        ),
    ],
)
def test_invalid_start_up_parameters_exit_non_zero_naming_the_key(
    ros_env, tmp_path, module, parameters, key
):
    node = NodeProcess(
        module.rsplit(".", 1)[1],
        node_command(module, parameters),
        env=ros_env,
        log_path=tmp_path / "node.log",
    ).start()
    try:
        code = node.process.wait(timeout=30.0)
    finally:
        node.stop()
    assert code == 2, node.output()
    assert f"invalid parameter '{key}'" in node.output()


def test_a_malformed_map_gives_invalid_map_and_a_good_one_recovers(ros_env, tmp_path):
    _, planner_spec = default_nodes()
    planner_spec.ready_marker = "serving plan_relays"
    planner = NodeSet([planner_spec], env=ros_env, log_dir=tmp_path / "p").start()
    client = RosClient("prfi_map_publisher")
    try:
        publisher = client.node.create_publisher(ChannelMap, "channel_map", LATCHED_QOS)
        good = channel_map_message(ChannelMapModel.load("paper_city", "paper"), 7, "map")
        bad = channel_map_message(ChannelMapModel.load("paper_city", "paper"), 6, "map")
        bad.cell_flags = bad.cell_flags[:-3]
        publisher.publish(bad)
        response = plan_on_revision(client, 6)
        assert response.error_code == PlanRelays.Response.INVALID_MAP, response.error_msg
        assert "cell_flags" in response.error_msg
        publisher.publish(good)
        response = plan_on_revision(client, 7)
        assert response.error_code == PlanRelays.Response.SUCCESS, response.error_msg
        planner.check_alive()
    finally:
        client.close()
        planner.stop()
