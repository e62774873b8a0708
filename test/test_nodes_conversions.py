"""The node adapters without DDS: channel-map codec, map model, plan messages, parameters."""

from __future__ import annotations

import math

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from std_msgs.msg import Header

from prfi_interfaces.msg import ChannelMap
from prfi_interfaces.srv import PlanRelays
from prfi_ros.nodes.map_codec import channel_map_message, map_from_message
from prfi_ros.nodes.map_model import ChannelMapModel, aligned_voxel_size, resolve_voxel_size
from prfi_ros.nodes.parameters import ParamSpec, check_value, parameter_validator
from prfi_ros.nodes.plan_messages import (
    RequestDefaults,
    fill_response,
    plan_request,
    request_field,
    trajectory_path,
)
from prfi_ros.nodes.planner_node import PARAMETERS as PLANNER_PARAMETERS
from prfi_ros.nodes.planner_node import _relays_check
from prfi_ros.nodes.visualization import capacity_cloud, cloud_arrays, scene_markers
from prfi_ros.planning.channels import TomographicChannel
from prfi_ros.planning.errors import ConfigError, ErrorCode, InvalidArgumentError, InvalidMapError
from prfi_ros.planning.plan_types import PlanRequest
from prfi_ros.planning.planner import Planner
from prfi_ros.planning.scene import Scene
from prfi_ros.planning.trajectory import Trajectory


@pytest.fixture(scope="module")
def paper_model() -> ChannelMapModel:
    return ChannelMapModel.load("paper_city", "paper")


def test_paper_city_map_is_exact_and_plans_like_the_library(paper_model):
    msg = channel_map_message(paper_model, revision=3, frame_id="map")
    assert msg.revision == 3 and tuple(msg.dims) == (20, 20, 7)
    assert tuple(msg.flight_grid_counts) == (12, 12, 8)
    scene, radio = map_from_message(msg)
    base = paper_model.base_scene
    assert sorted((b.lo, b.hi) for b in scene.obstacles) == sorted(
        (b.lo, b.hi) for b in base.obstacles
    )
    assert radio == paper_model.radio
    request = PlanRequest(bs=(5, 5, 0), ue=(95, 95, 0), rate_bps=160e6, seed=3)
    direct = Planner(base, paper_model.radio).plan(request)
    via_map = Planner(scene, radio).plan(request)
    assert direct.ok and via_map.ok
    assert via_map.connection_time_s == direct.connection_time_s
    for a, b in zip(direct.trajectories, via_map.trajectories, strict=True):
        np.testing.assert_array_equal(a.positions, b.positions)
        np.testing.assert_array_equal(a.times, b.times)


def _scene(buildings: list[dict]) -> Scene:
    return Scene.from_dict(
        {
            "region": {"min": [0, 0, 0], "max": [60, 40, 30]},
            "fly_heights": {"min": 5, "max": 30},
            "buildings": buildings,
        }
    )


def test_aligned_voxel_size_is_the_gcd_of_box_faces():
    scene = _scene([{"min": [7.5, 10, 0], "max": [15, 20, 12]}])
    assert aligned_voxel_size(scene) == (7.5, 10.0, 6.0)


def test_explicit_voxel_size_must_divide_the_region_and_respect_max_voxels():
    scene = _scene([])
    with pytest.raises(ConfigError) as err:
        resolve_voxel_size(scene, 7.0)
    assert err.value.field == "voxel_size_m" and "divide" in err.value.message
    with pytest.raises(ConfigError) as err:
        resolve_voxel_size(scene, 1.0, max_voxels=1000)
    assert err.value.field == "voxel_size_m" and "max_voxels" in err.value.message
    assert resolve_voxel_size(scene, 10.0) == (10.0, 10.0, 10.0)


def test_model_load_errors_name_the_parameter(tmp_path):
    with pytest.raises(ConfigError) as err:
        ChannelMapModel.load("", "paper")
    assert err.value.field == "scene_file"
    bad = tmp_path / "bad.yaml"
    bad.write_text("region: {min: [0, 0, 0], max: [10, 10]}\nfly_heights: {min: 1, max: 5}\n")
    with pytest.raises(ConfigError) as err:
        ChannelMapModel.load(str(bad), "paper")
    assert err.value.field == "scene_file" and "region.max" in err.value.message
    with pytest.raises(ConfigError) as err:
        ChannelMapModel.load("paper_city", "no_such_radio")
    assert err.value.field == "radio_profile"
    binary = tmp_path / "binary.yaml"
    binary.write_bytes(b"\x00\xff\xfe not text")
    for scene_file, radio, key in (
        (binary, "paper", "scene_file"),
        ("paper_city", binary, "radio_profile"),
    ):
        with pytest.raises(ConfigError) as err:  # was a UnicodeDecodeError
            ChannelMapModel.load(str(scene_file), str(radio))
        assert err.value.field == key and "not a text (UTF-8) file" in err.value.message


def test_set_absorption_changes_voxels_and_the_planning_scene():
    model = ChannelMapModel.load("paper_city", "paper")
    revision_scene = model.scene
    changed = model.set_absorption((40, 40, 0), (50, 50, 40), 0.0, obstacle=False)
    assert changed == 16
    assert len(model.scene.obstacles) == 8 and model.scene is not revision_scene
    assert model.set_absorption((40, 40, 0), (50, 50, 40), 0.0, obstacle=False) == 0
    scene, _ = map_from_message(channel_map_message(model, 2, "map"))
    assert int(scene.obstacle_index([[45.0, 45.0, 0.0]])[0]) == -1
    assert int(scene.obstacle_index([[15.0, 15.0, 0.0]])[0]) >= 0


@pytest.mark.parametrize(
    ("lo", "hi", "alpha", "field"),
    [
        ((10, 10, 0), (10, 20, 40), 1.0, "region"),
        ((200, 200, 0), (300, 300, 10), 1.0, "region"),
        ((10, 10, 0), (20, 20, 40), -1.0, "absorption_db_per_m"),
        ((10, 10, 0), (20, 20, 40), math.nan, "absorption_db_per_m"),
        ((math.nan, 10, 0), (20, 20, 40), 1.0, "region"),
    ],
)
def test_set_absorption_rejects_bad_boxes(paper_model, lo, hi, alpha, field):
    with pytest.raises(InvalidArgumentError) as err:
        paper_model.set_absorption(lo, hi, alpha, obstacle=True)
    assert err.value.field == field


def _corrupt(msg: ChannelMap, what: str) -> None:
    if what == "absorption_db_per_m":
        msg.absorption_db_per_m = msg.absorption_db_per_m[:-1]
    elif what == "cell_flags":
        msg.cell_flags = msg.cell_flags[:10]
    elif what == "dims":
        msg.voxel_size_m = np.array([5.0, 5.0, 9.0])  # 7 voxels end at 63 m, not 70 m
    elif what == "origin":
        msg.origin.x = 1.0
    elif what == "voxel_size_m":
        msg.voxel_size_m = np.array([0.0, 5.0, 10.0])
    elif what == "flight_grid_counts":
        msg.flight_grid_counts = np.zeros(3, dtype=np.uint32)
    elif what == "radio.bandwidth_hz":
        msg.radio.bandwidth_hz = -1.0
    elif what == "min_fly_height_m":
        msg.min_fly_height_m = 90.0


@pytest.mark.parametrize(
    "what",
    [
        "absorption_db_per_m",
        "cell_flags",
        "dims",
        "origin",
        "voxel_size_m",
        "flight_grid_counts",
        "radio.bandwidth_hz",
        "min_fly_height_m",
    ],
)
def test_malformed_channel_maps_name_the_field(paper_model, what):
    msg = channel_map_message(paper_model, 1, "map")
    _corrupt(msg, what)
    with pytest.raises(InvalidMapError) as err:
        map_from_message(msg)
    assert err.value.field == what
    assert err.value.code == ErrorCode.INVALID_MAP


def test_paths_are_stamped_with_epoch_plus_arrival_time():
    epoch = Time(sec=100, nanosec=900_000_000)
    traj = Trajectory(
        np.array([0.0, 0.0, 4.0, 10.25]), np.array([[0, 0, 0]] * 2 + [[0, 0, 10]] * 2)
    )
    path = trajectory_path(traj, epoch, "map")
    assert path.header.stamp == epoch and path.header.frame_id == "map"
    stamps = [p.header.stamp.sec + p.header.stamp.nanosec * 1e-9 for p in path.poses]
    assert stamps == pytest.approx([100.9, 104.9, 111.15])
    assert [p.pose.position.z for p in path.poses] == [0.0, 10.0, 10.0]


def test_request_defaults_and_field_names():
    defaults = RequestDefaults(100e6, 1000.0, 2, 2.5, "prfi", 30.0, 7)
    req = PlanRelays.Request()
    req.bs.x, req.ue.x = 5.0, 95.0
    lib = plan_request(req, defaults)
    assert (lib.rate_bps, lib.relays, lib.planner, lib.seed) == (100e6, 2, "prfi", 7)
    assert (lib.r_cc_bps, lib.v_max, lib.time_budget_s) == (1000.0, 2.5, 30.0)
    req.min_ue_rate_bps, req.num_relays, req.planner = -5.0, 7, "prm"
    lib = plan_request(req, defaults)
    assert (lib.rate_bps, lib.relays, lib.planner) == (-5.0, 7, "prm")
    assert request_field("v_max") == "max_speed_mps"
    assert request_field("bs[0]") == "bs.x"


def test_take_off_fields_and_their_defaults():
    """Zero spacing and separation take the node's (6 m, 5 m); Point lists become points."""
    defaults = RequestDefaults(100e6, 1000.0, 2, 2.5, "prfi", 30.0, 7, 6.0, 5.0)
    req = PlanRelays.Request()
    lib = plan_request(req, defaults)
    assert (lib.takeoff_spacing_m, lib.min_separation_m) == (6.0, 5.0)
    assert lib.takeoff_points is None and lib.start_config is None
    req.min_separation_m, req.takeoff_spacing_m = 8.0, 9.0
    req.start_config = [PlanRelays.Request().bs, PlanRelays.Request().ue]
    req.start_config[1].x = 20.0
    lib = plan_request(req, defaults)
    assert (lib.takeoff_spacing_m, lib.min_separation_m) == (9.0, 8.0)
    assert lib.start_config == [[0.0, 0.0, 0.0], [20.0, 0.0, 0.0]]
    assert request_field("start_config[1][2]") == "start_config[1].z"
    assert request_field("takeoff_points") == "takeoff_points"


def test_failed_result_message_names_the_request_field(paper_model):
    planner = Planner(paper_model.base_scene, paper_model.radio)
    result = planner.plan(PlanRequest(bs=(5, 5, 0), ue=(95, 95, 0), rate_bps=-1.0))
    response = fill_response(PlanRelays.Response(), result, [])
    assert response.error_code == PlanRelays.Response.INVALID_ARGUMENT
    assert response.error_msg.startswith("INVALID_ARGUMENT: min_ue_rate_bps:")


def test_capacity_cloud_round_trip(paper_model):
    channel = TomographicChannel(paper_model.scene, paper_model.radio)
    points = np.array([[10.0, 30.0, 20.0], [90.0, 90.0, 50.0]])
    capacity = channel.capacity(np.array([5.0, 5.0, 0.0]), points)
    msg = capacity_cloud(points, capacity, Header(frame_id="map"))
    arrays = cloud_arrays(msg)
    assert [f.name for f in msg.fields] == ["x", "y", "z", "capacity"]
    np.testing.assert_allclose(arrays["capacity"], capacity, rtol=1e-6)
    np.testing.assert_allclose(arrays["y"], points[:, 1])


def test_scene_markers_clear_then_draw_every_box(paper_model):
    markers = scene_markers(paper_model.scene, Header(frame_id="map")).markers
    assert markers[0].action == markers[0].DELETEALL
    cubes = [m for m in markers[1:] if m.ns == "obstacles"]
    assert len(cubes) == 9
    assert {(m.scale.x, m.scale.z) for m in cubes} >= {(10.0, 40.0), (15.0, 40.0)}


def test_planner_parameter_checks_give_reasons():
    specs = {s.name: s for s in PLANNER_PARAMETERS}
    assert "relays" in check_value(specs["relays"], 0)
    assert "planner" in check_value(specs["planner"], "rrt")
    assert "grid_spacing_m" in check_value(specs["grid_spacing_m"], [5.0, 0.0, 5.0])
    assert "grid_spacing_m" in check_value(specs["grid_spacing_m"], [5.0, -1.0, 5.0])
    assert check_value(specs["grid_spacing_m"], [5.0, 5.0, 5.0]) is None
    assert "benchmark1" in _relays_check({"planner": "benchmark1", "relays": 3})
    assert _relays_check({"planner": "prm", "relays": 3}) is None
    assert _relays_check({"planner": "prfi", "relays": 6}) is None
    assert "prfi" in _relays_check({"planner": "prfi", "relays": 7})
    assert check_value(ParamSpec("x", 1.0, "x", value_range=(0, 1)), math.inf) is not None


def test_a_parameter_check_that_raises_rejects_the_update_instead_of_ending_the_node():
    from rclpy.parameter import Parameter

    def cross_check(values):
        raise UnicodeDecodeError("utf-8", b"\xff", 0, 1, "invalid start byte")

    specs = (ParamSpec("scene_file", "", "scene"),)
    validate = parameter_validator(specs, lambda: {"scene_file": ""}, cross_check)
    result = validate([Parameter("scene_file", value="x.yaml")])
    assert not result.successful
    assert "scene_file" in result.reason and "UnicodeDecodeError" in result.reason
