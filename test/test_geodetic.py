"""Geodetic origins of scenes and geographic plan requests (library and ``prfi`` CLI).

The scene key ``origin: {lat, lon, alt}`` ties the local ENU frame to WGS-84; requests may
give the BS and the UE in latitude and longitude on such a scene; the plan JSON carries the
origin and ``prfi mission`` uses it when ``--origin`` is omitted.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pymap3d
import pytest
import yaml

from prfi_ros.cli import main
from prfi_ros.geodetic import GeoPoint, enu_to_geodetic, geodetic_to_enu
from prfi_ros.mission import load_waypoints, parse_plan
from prfi_ros.mission.errors import PlanFileError
from prfi_ros.planning import (
    ConfigError,
    ErrorCode,
    Planner,
    PlanRequest,
    load_radio_profile,
    load_scene,
)
from prfi_ros.planning.config_paths import bundled_names
from prfi_ros.planning.scene_loader import scene_from_mapping

ROOT = Path(__file__).resolve().parents[1]
#: Canberra: a southern and eastern origin (negative latitude on the command line).
ORIGIN = {"lat": -35.363261, "lon": 149.165230, "alt": 584.0}


def city_with_origin(origin: dict | None = ORIGIN) -> dict:
    data = yaml.safe_load((ROOT / "config" / "scenes" / "paper_city.yaml").read_text())
    if origin is not None:
        data["origin"] = origin
    return data


@pytest.fixture(scope="module")
def geo_city() -> Planner:
    return Planner(scene_from_mapping(city_with_origin()), load_radio_profile("paper"))


@pytest.fixture
def scene_file(tmp_path) -> Path:
    path = tmp_path / "canberra_city.yaml"
    path.write_text(yaml.safe_dump(city_with_origin()))
    return path


# ------------------------------------------------------------------ scene origin
def test_scene_origin_is_parsed_into_a_typed_value():
    scene = scene_from_mapping(city_with_origin())
    assert scene.origin == GeoPoint(-35.363261, 149.16523, 584.0)
    assert scene.origin.to_json_dict() == ORIGIN


def test_bundled_scenes_have_no_made_up_origin():
    for name in bundled_names("scenes"):
        if name in ("paper_city", "downtown", "open_field"):
            assert load_scene(name).origin is None, name


@pytest.mark.parametrize(
    ("origin", "field"),
    [
        ({"lat": 91.0, "lon": 0.0, "alt": 0.0}, "origin.lat"),
        ({"lat": -90.0, "lon": 0.0, "alt": 0.0}, "origin.lat"),
        ({"lat": 10.0, "lon": 180.5, "alt": 0.0}, "origin.lon"),
        ({"lat": 10.0, "lon": 20.0, "alt": 20000.0}, "origin.alt"),
        ({"lat": float("nan"), "lon": 20.0, "alt": 0.0}, "origin.lat"),
        ({"lat": 10.0, "lon": float("inf"), "alt": 0.0}, "origin.lon"),
        ({"lat": 10.0, "lon": "east", "alt": 0.0}, "origin.lon"),
        ({"lat": 10.0, "lon": 20.0}, "origin.alt"),
        ({"lat": 10.0, "lon": 20.0, "alt": 0.0, "datum": "wgs84"}, "origin.datum"),
        ([10.0, 20.0, 0.0], "origin"),
    ],
)
def test_bad_origins_are_config_errors_naming_the_key(origin, field):
    with pytest.raises(ConfigError) as err:
        scene_from_mapping(city_with_origin(origin))
    assert err.value.field == field, err.value


def test_a_yaml_nan_origin_fails_at_load(tmp_path):
    path = tmp_path / "bad.yaml"
    text = (ROOT / "config" / "scenes" / "paper_city.yaml").read_text()
    path.write_text(text + "origin: {lat: .nan, lon: 24.9, alt: 0}\n")
    with pytest.raises(ConfigError) as err:
        load_scene(path)
    assert err.value.field == "origin.lat" and "finite" in err.value.message


def test_enu_geodetic_round_trip_and_agreement_with_pymap3d():
    origin = GeoPoint(60.1699, 24.9384, 12.0)
    rng = np.random.default_rng(0)
    x, y = rng.uniform(-1500, 1500, (2, 200))
    z = rng.uniform(0, 100, 200)
    lat, lon, h = enu_to_geodetic(x, y, z, origin)
    ref_lat, ref_lon, _ = pymap3d.enu2geodetic(x, y, z, 60.1699, 24.9384, 12.0)
    np.testing.assert_allclose(lat, ref_lat, rtol=0, atol=1e-12)
    np.testing.assert_allclose(lon, ref_lon, rtol=0, atol=1e-12)
    bx, by, bz = geodetic_to_enu(lat, lon, h, origin)
    assert np.max(np.hypot(bx - x, by - y)) < 1e-6 and np.array_equal(bz, z)


# ------------------------------------------------------------------ geographic requests
def _geo(x: float, y: float, z: float | None = None) -> tuple[float, ...]:
    origin = GeoPoint(ORIGIN["lat"], ORIGIN["lon"], ORIGIN["alt"])
    lat, lon, h = enu_to_geodetic(x, y, 0.0 if z is None else z, origin)
    return (float(lat), float(lon)) if z is None else (float(lat), float(lon), float(h))


def test_geographic_request_plans_the_same_as_the_metric_one(geo_city):
    metric = geo_city.plan(PlanRequest(bs=(5, 5, 0), ue=(95, 95, 0), rate_bps=1e8, seed=1))
    geo = geo_city.plan(
        PlanRequest(
            bs=None, ue=None, bs_geo=_geo(5, 5), ue_geo=_geo(95, 95, 0.0), rate_bps=1e8, seed=1
        )
    )
    assert metric.ok and geo.ok, geo.message
    np.testing.assert_allclose(geo.bs, (5, 5, 0), atol=1e-6)
    np.testing.assert_allclose(geo.ue, (95, 95, 0), atol=1e-6)
    assert geo.connection_time_s == pytest.approx(metric.connection_time_s, abs=1e-6)
    assert geo.to_json_dict()["origin"] == ORIGIN


def test_plan_json_has_an_origin_exactly_when_the_scene_has_one(geo_city):
    plain = Planner(load_scene("paper_city"), load_radio_profile("paper"))
    request = PlanRequest(bs=(5, 5, 0), ue=(95, 95, 0), rate_bps=1e8, seed=1)
    assert "origin" not in plain.plan(request).to_json_dict()
    assert geo_city.plan(request).to_json_dict()["origin"] == ORIGIN
    failed = geo_city.plan(PlanRequest(bs=(5, 5, 0), ue=(15, 15, 0), rate_bps=1e8))
    assert not failed.ok and failed.to_json_dict()["origin"] == ORIGIN


@pytest.mark.parametrize(
    ("change", "code", "field"),
    [
        ({"bs_geo": (95.0, 149.0)}, ErrorCode.INVALID_ARGUMENT, "bs_geo.lat"),
        ({"bs_geo": (-35.36, 200.0, 0)}, ErrorCode.INVALID_ARGUMENT, "bs_geo.lon"),
        ({"bs_geo": (math.nan, 149.0)}, ErrorCode.NON_FINITE_INPUT, "bs_geo.lat"),
        ({"ue_geo": (-35.36, 149.16, math.inf)}, ErrorCode.NON_FINITE_INPUT, "ue_geo.alt"),
        ({"bs_geo": (-35.36,)}, ErrorCode.INVALID_ARGUMENT, "bs_geo"),
        ({"bs_geo": "here"}, ErrorCode.INVALID_ARGUMENT, "bs_geo"),
        ({"bs": (5, 5, 0)}, ErrorCode.INVALID_ARGUMENT, "bs_geo"),  # both given
        ({"ue_geo": _geo(15, 15)}, ErrorCode.INSIDE_OBSTACLE, "ue"),
        ({"ue_geo": _geo(95, 95, -3.0)}, ErrorCode.OUTSIDE_REGION, "ue"),  # underground
    ],
)
def test_bad_geographic_requests_name_the_field(geo_city, change, code, field):
    request = {
        "bs": None,
        "ue": None,
        "bs_geo": _geo(5, 5),
        "ue_geo": _geo(95, 95),
        "rate_bps": 1e8,
    }
    res = geo_city.plan(PlanRequest(**{**request, **change}))
    assert (res.error_code, res.field) == (code, field), res.message


def test_geographic_request_on_a_scene_without_origin_says_so():
    plain = Planner(load_scene("paper_city"), load_radio_profile("paper"))
    res = plain.plan(PlanRequest(bs=None, ue=(95, 95, 0), bs_geo=_geo(5, 5), rate_bps=1e8))
    assert (res.error_code, res.field) == (ErrorCode.INVALID_ARGUMENT, "bs_geo")
    assert "geodetic origin" in res.message and "paper_city" in res.message


# ------------------------------------------------------------------ prfi plan / mission
def _plan_json(capsys, *args: str) -> tuple[int, list[dict]]:
    code = main(["plan", *args, "--json"])
    out = capsys.readouterr().out
    return code, [json.loads(line) for line in out.splitlines() if line.strip()]


def test_cli_geographic_round_trip_with_negative_latitudes(capsys, scene_file):
    bs, ue = _geo(5, 5), _geo(95, 95, 0.0)
    code, (doc,) = _plan_json(
        capsys,
        "--scene",
        str(scene_file),
        "--bs-geo",
        ",".join(map(repr, bs)),  # starts with a minus: joined to its option
        "--ue-geo",
        ",".join(map(repr, ue)),
        "--rate",
        "1e8",
        "--seed",
        "1",
    )
    assert code == 0, doc["message"]
    np.testing.assert_allclose(doc["bs"], (5, 5, 0), atol=1e-6)
    np.testing.assert_allclose(doc["ue"], (95, 95, 0), atol=1e-6)
    assert doc["origin"] == ORIGIN


def test_cli_geographic_option_on_a_scene_without_origin_names_the_option(capsys):
    code, (doc,) = _plan_json(
        capsys,
        "--scene",
        "paper_city",
        "--bs-geo",
        "-35.36,149.16",
        "--ue",
        "95,95,0",
        "--rate",
        "1e8",
    )
    assert code == 2 and doc["field"] == "bs_geo"  # bad input (prfi_ros/cli/exit_codes.py)
    assert "--bs-geo" in doc["message"] and "origin" in doc["message"]


def test_cli_batch_takes_geographic_keys(capsys, scene_file, tmp_path):
    batch = tmp_path / "requests.jsonl"
    lines = [
        {"bs_geo": list(_geo(5, 5)), "ue_geo": list(_geo(95, 95)), "rate": 1e8, "seed": 1},
        {"bs": [5, 5, 0], "ue_geo": list(_geo(95, 95)), "rate": 1e8, "seed": 1},
        {"bs": [5, 5, 0], "bs_geo": list(_geo(5, 5)), "ue": [95, 95, 0], "rate": 1e8},
        {"ue_geo": list(_geo(95, 95)), "rate": 1e8},
    ]
    batch.write_text("\n".join(json.dumps(line) for line in lines) + "\n")
    code, docs = _plan_json(capsys, "--scene", str(scene_file), "--batch", str(batch))
    assert code == 2  # two lines are bad input, which outranks success
    assert [d["status"] for d in docs] == ["success", "success", "failure", "failure"]
    assert docs[0]["connection_time_s"] == pytest.approx(docs[1]["connection_time_s"])
    assert docs[2]["field"] == "bs_geo" and "not both" in docs[2]["message"]
    assert docs[3]["field"] == "bs" and "'bs_geo'" in docs[3]["message"]
    # the same file on a scene without origin: each geographic line says why
    code, docs = _plan_json(capsys, "--scene", "paper_city", "--batch", str(batch))
    assert code == 2
    assert docs[0]["field"] == "bs_geo" and "geodetic origin" in docs[0]["message"]


def test_mission_export_without_origin_uses_the_plans(capsys, scene_file, tmp_path):
    code, (doc,) = _plan_json(
        capsys, "--scene", str(scene_file), "--bs", "5,5,0", "--ue", "95,95,0", "--rate", "1e8"
    )
    assert code == 0
    plan = tmp_path / "PLAN.json"
    plan.write_text(json.dumps(doc))
    assert parse_plan(doc).origin.to_json_dict() == ORIGIN
    base = ["mission", "export", str(plan), "--autopilot", "px4", "--out"]
    assert main([*base, str(tmp_path / "own")]) == 0
    assert "origin from the plan" in capsys.readouterr().out
    origin = ",".join(str(ORIGIN[k]) for k in ("lat", "lon", "alt"))
    assert main([*base, str(tmp_path / "given"), "--origin", origin]) == 0  # negative lat
    for k in (1, 2):
        own = (tmp_path / "own" / f"uav{k}.waypoints").read_text()
        assert own == (tmp_path / "given" / f"uav{k}.waypoints").read_text()
    # the first position item is where UAV-1 starts, in Canberra
    items = load_waypoints(tmp_path / "own" / "uav1.waypoints")
    start = doc["trajectories"][0][0]
    lat, lon, _ = _geo(start["x"], start["y"], 0.0)
    located = [it for it in items if it.x != 0]
    assert abs(located[0].x / 1e7 - lat) < 2e-7 and abs(located[0].y / 1e7 - lon) < 2e-7


def test_mission_export_of_a_plan_without_origin_needs_the_option(capsys, tmp_path):
    code, (doc,) = _plan_json(
        capsys, "--scene", "paper_city", "--bs", "5,5,0", "--ue", "95,95,0", "--rate", "1e8"
    )
    plan = tmp_path / "PLAN.json"
    plan.write_text(json.dumps(doc))
    code = main(
        ["mission", "export", str(plan), "--autopilot", "px4", "--out", str(tmp_path / "m")]
    )
    assert code == 2
    assert "give --origin" in capsys.readouterr().err


def test_a_bad_origin_in_plan_json_names_its_part():
    doc = {
        "status": "success",
        "error_code": 0,
        "trajectories": [[{"t": 0, "x": 0, "y": 0, "z": 0}]],
        "origin": {"lat": 120.0, "lon": 0.0, "alt": 0.0},
    }
    with pytest.raises(PlanFileError) as err:
        parse_plan(doc)
    assert err.value.field == "origin.lat"
    del doc["origin"]["alt"]
    with pytest.raises(PlanFileError) as err:
        parse_plan(doc)
    assert err.value.field == "origin.alt"
