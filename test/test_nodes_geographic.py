"""Geographic PlanRelays requests through real channel_map_node and planner_node processes.

The map's geodetic origin travels in ChannelMap (``has_geo_origin``, ``geo_origin``); a
request with ``geographic`` set gives the BS and the UE as GeoPoints (lat, lon, altitude m
above the origin's altitude; NaN: the ground).
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml
from ros_client import RosClient
from test_nodes_planner import assert_good_plan, call_plan, plan_request

from prfi_interfaces.msg import GeoPoint
from prfi_interfaces.srv import PlanRelays
from prfi_ros.geodetic import GeoPoint as GeoOrigin
from prfi_ros.geodetic import enu_to_geodetic
from prfi_ros.nodes.map_codec import channel_map_message, map_from_message
from prfi_ros.nodes.map_model import ChannelMapModel
from prfi_ros.nodes.node_set import NodeSet, default_nodes
from prfi_ros.planning.errors import InvalidMapError
from prfi_ros.planning.scene_loader import load_scene

Code = PlanRelays.Response


@pytest.fixture
def client():
    c = RosClient("prfi_geo_test")
    yield c
    c.close()


GEO_ORIGIN = {"lat": -35.363261, "lon": 149.16523, "alt": 584.0}


def _geo_point(x: float, y: float, altitude: float = math.nan) -> GeoPoint:
    lat, lon, _ = enu_to_geodetic(x, y, 0.0, GeoOrigin(*GEO_ORIGIN.values()))
    return GeoPoint(latitude=float(lat), longitude=float(lon), altitude=altitude)


@pytest.fixture(scope="module")
def geo_node_set(ros_env, tmp_path_factory):
    """The node set on the paper city with a geodetic origin (Canberra)."""
    tmp = tmp_path_factory.mktemp("geo")
    scene = yaml.safe_load(Path(load_scene("paper_city").source).read_text())
    scene["origin"] = GEO_ORIGIN
    (tmp / "canberra_city.yaml").write_text(yaml.safe_dump(scene))
    specs = default_nodes(channel_map_parameters={"scene_file": str(tmp / "canberra_city.yaml")})
    nodes = NodeSet(specs, env=ros_env, log_dir=tmp / "nodes").start()
    yield nodes
    died = nodes.dead()
    nodes.stop()
    assert not died, f"nodes died during the tests: {died}"


def test_channel_map_carries_the_geodetic_origin():
    model = ChannelMapModel.load("paper_city", "paper")
    assert not channel_map_message(model, 1, "map").has_geo_origin
    scene = replace(model.base_scene, origin=GeoOrigin(*GEO_ORIGIN.values()))
    model.base_scene, model._scene = scene, None
    msg = channel_map_message(model, 1, "map")
    assert msg.has_geo_origin and msg.geo_origin.latitude == GEO_ORIGIN["lat"]
    assert map_from_message(msg)[0].origin == scene.origin
    msg.geo_origin.longitude = 190.0
    with pytest.raises(InvalidMapError) as err:
        map_from_message(msg)
    assert err.value.field == "geo_origin.longitude"


def test_geographic_requests_plan_like_metric_ones(geo_node_set, client):
    metric = call_plan(client, plan_request(seed=3), geo_node_set)
    assert_good_plan(metric, geo_node_set)  # old clients (geographic false) work unchanged
    request = plan_request(seed=3, geographic=True)
    request.bs, request.ue = type(request.bs)(), type(request.ue)()  # ignored, zeroed
    request.bs_geo, request.ue_geo = _geo_point(5.0, 5.0), _geo_point(95.0, 95.0, 0.0)
    geo = call_plan(client, request, geo_node_set)
    assert geo.error_code == Code.SUCCESS, geo.error_msg
    first = geo.paths[0].poses[0].pose.position
    want = metric.paths[0].poses[0].pose.position  # the same take-off ring around the BS
    assert np.allclose((first.x, first.y, first.z), (want.x, want.y, want.z), atol=1e-6)
    assert geo.connection_time_s == pytest.approx(metric.connection_time_s, abs=1e-6)
    request.bs_geo.latitude = 95.0
    bad = call_plan(client, request, geo_node_set)
    assert bad.error_code == Code.INVALID_ARGUMENT and ": bs_geo.latitude:" in bad.error_msg
    request.bs_geo = _geo_point(15.0, 45.0)  # inside building b01
    bad = call_plan(client, request, geo_node_set)
    assert bad.error_code == Code.INSIDE_OBSTACLE and ": bs:" in bad.error_msg
    request.bs_geo = _geo_point(-30.0, 30.0)  # 30 m west of the city: planned for
    outside = call_plan(client, request, geo_node_set)
    assert outside.error_code == Code.SUCCESS, outside.error_msg
    # the take-off ring around the region's ground point (0, 30, 0) nearest the BS
    firsts = np.array(
        [[p.poses[0].pose.position.x, p.poses[0].pose.position.y] for p in outside.paths]
    )
    assert np.all(np.linalg.norm(firsts - [0.0, 30.0], axis=1) < 10.0)
    assert np.all(firsts[:, 0] >= 0.0)
