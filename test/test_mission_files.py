"""Exported mission files: QGC WPL 110 read back by pymavlink's MAVWPLoader, and .plan JSON."""

from __future__ import annotations

import json
import math

import pytest

from prfi_ros.mission import (
    MissionConfigError,
    Origin,
    build_missions,
    export_missions,
    load_waypoints,
    parse_plan,
    qgc_plan,
    read_qgc_waypoints,
)
from prfi_ros.mission.items import (
    MAV_CMD_NAV_TAKEOFF,
    MAV_CMD_NAV_WAYPOINT,
    MAV_FRAME_GLOBAL,
    POSITION_COMMANDS,
    same_frame,
)
from prfi_ros.mission.testing import demo_plan

ORIGIN = Origin(47.397742, 8.545594, 488.0)


def _assert_same_items(sent_items, loaded) -> None:
    assert len(loaded) == len(sent_items)
    for sent, back in zip(sent_items, loaded, strict=True):
        assert (back.seq, back.command, back.autocontinue) == (
            sent.seq,
            sent.command,
            sent.autocontinue,
        )
        assert same_frame(sent.frame, back.frame)
        for a, b in zip(sent.params, back.params, strict=True):
            assert (math.isnan(a) and math.isnan(b)) or a == b  # the float32 sent, exactly
        if sent.command in POSITION_COMMANDS:
            assert (back.x, back.y) == (sent.x, sent.y)  # 7 decimals: exact at 1e-7 deg
            assert back.z == pytest.approx(sent.z, abs=5e-4)  # to the millimetre


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_waypoints_read_as_qgroundcontrol_does_give_the_mission(tmp_path, autopilot):
    """QGroundControl and Mission Planner keep row 0 of a QGC WPL 110 file as the planned
    home and load the mission from row 1: for PX4 too, row 0 must be the home (it was the
    take-off, so the imported mission began with a speed change)."""
    missions = build_missions(parse_plan(demo_plan()), ORIGIN, autopilot)
    exported = export_missions(missions, tmp_path)
    assert {p.name for p in exported.written} == {
        "uav1.waypoints",
        "uav1.plan",
        "uav2.waypoints",
        "uav2.plan",
        "missions.json",
    }
    assert exported.removed == ()
    for mission in missions:
        path = tmp_path / f"uav{mission.uav}.waypoints"
        text = path.read_text()
        assert text.startswith("QGC WPL 110\n")
        rows = text.splitlines()[1:]
        assert all(len(row.split("\t")) == 12 for row in rows)
        assert [int(row.split("\t")[0]) for row in rows] == list(range(len(rows)))
        home, items = read_qgc_waypoints(path)
        takeoff = next(it for it in mission.items if it.command == MAV_CMD_NAV_TAKEOFF)
        assert (home.command, home.frame) == (MAV_CMD_NAV_WAYPOINT, MAV_FRAME_GLOBAL)
        assert (home.x, home.y) == (takeoff.x, takeoff.y)
        assert home.z == pytest.approx(ORIGIN.alt_m)
        assert items[0].command == MAV_CMD_NAV_TAKEOFF  # the mission starts with the take-off
        first = 1 if autopilot == "ardupilot" else 0  # ArduPilot's own home is row 0
        _assert_same_items([it.with_seq(i) for i, it in enumerate(mission.items[first:])], items)
        # MAVProxy's loader reads every row: the home, then the flown items.
        assert len(load_waypoints(path)) == len(mission.items) + 1 - first


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_mission_files_carry_the_plans_numbers_not_float32_noise(tmp_path, autopilot):
    """Altitudes to the millimetre, degrees to 1e-7, params as the shortest decimal of the
    float32 sent: '1.8079279661178589' was a float32 altitude written as a double."""
    missions = build_missions(parse_plan(demo_plan()), ORIGIN, autopilot)
    export_missions(missions, tmp_path)
    for mission in missions:
        rows = (tmp_path / f"uav{mission.uav}.waypoints").read_text().splitlines()[1:]
        for row in rows:
            fields = row.split("\t")
            for value in fields[4:8]:  # params
                assert value == "nan" or len(value.replace("-", "").replace(".", "")) <= 9, row
            lat, lon, alt = fields[8:11]
            assert len(lat.partition(".")[2]) <= 7 and len(lon.partition(".")[2]) <= 7, row
            assert len(alt.partition(".")[2]) <= 3, row
        doc = json.loads((tmp_path / f"uav{mission.uav}.plan").read_text())
        for item in doc["mission"]["items"]:
            *params, lat, lon, alt = item["params"]
            assert alt == round(alt, 3)
            assert lat == round(lat, 7) and lon == round(lon, 7)
            for p in params:
                assert p is None or len(repr(p)) <= 11, item
        summary = json.loads((tmp_path / "missions.json").read_text())["missions"]
        for entry in summary:
            for key in ("start_delay_s", "takeoff_climb_speed_mps", "end_time_s"):
                assert entry[key] == round(entry[key], 3)
    # The demo mission's 4.2 s hold is written as 4.2, not 4.199999809265137.
    text = (tmp_path / "uav1.waypoints").read_text()
    assert "\t4.2\t" in text or autopilot == "ardupilot"
    assert "4.19999" not in text


def test_export_removes_the_mission_files_of_an_earlier_larger_plan(tmp_path):
    """A 3-relay export then a 2-relay export into one folder left uav3.* behind: an
    operator loading every file would fly the old plan's UAV 3."""
    missions = build_missions(parse_plan(demo_plan()), ORIGIN, "px4")
    for name in ("uav3.waypoints", "uav3.plan", "uav12.plan"):
        (tmp_path / name).write_text("an earlier plan's mission\n")
    keep = ["uav03.plan", "uav3.plan.bak", "notes.txt", "uav.plan"]  # not names we write
    for name in keep:
        (tmp_path / name).write_text("the operator's\n")
    exported = export_missions(missions, tmp_path)
    assert sorted(p.name for p in exported.removed) == ["uav12.plan", "uav3.plan", "uav3.waypoints"]
    names = {p.name for p in tmp_path.iterdir()}
    assert names == {p.name for p in exported.written} | set(keep)


def test_export_refuses_a_folder_named_like_a_stale_mission_file_and_writes_nothing(tmp_path):
    missions = build_missions(parse_plan(demo_plan()), ORIGIN, "px4")
    (tmp_path / "uav3.plan").mkdir()
    (tmp_path / "uav4.plan").write_text("old\n")
    with pytest.raises(MissionConfigError) as info:
        export_missions(missions, tmp_path)
    assert "uav3.plan" in info.value.message and info.value.field == "out"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["uav3.plan", "uav4.plan"]


def test_plan_json_is_what_qgroundcontrol_expects(tmp_path):
    plan = parse_plan(demo_plan())
    for autopilot, firmware in (("px4", 12), ("ardupilot", 3)):
        mission = build_missions(plan, ORIGIN, autopilot)[1]
        doc = qgc_plan(mission)
        json.dumps(doc, allow_nan=False)  # strict JSON: NaN params are null
        body = doc["mission"]
        assert doc["fileType"] == "Plan" and body["version"] == 2
        assert body["firmwareType"] == firmware
        # ArduPilot's home placeholder is the planned home, not an item.
        offset = 1 if autopilot == "ardupilot" else 0
        assert len(body["items"]) == mission.count - offset
        assert [it["doJumpId"] for it in body["items"]] == list(range(1, len(body["items"]) + 1))
        first = body["items"][0]
        assert first["command"] == 22 and first["frame"] == 3 and first["AltitudeMode"] == 1
        assert body["plannedHomePosition"][2] == pytest.approx(ORIGIN.alt_m)
        lat, lon = first["params"][4:6]
        assert body["plannedHomePosition"][:2] == pytest.approx([lat, lon], abs=1e-7)


def test_summary_lists_start_delays(tmp_path):
    missions = build_missions(parse_plan(demo_plan()), ORIGIN, "px4")
    export_missions(missions, tmp_path / "out")
    summary = json.loads((tmp_path / "out" / "missions.json").read_text())["missions"]
    assert [s["start_delay_s"] for s in summary] == [pytest.approx(3.0), 0.0]
    assert [s["fingerprint"] for s in summary] == [m.fingerprint for m in missions]
