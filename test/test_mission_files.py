"""Exported mission files: QGC WPL 110 read back by pymavlink's MAVWPLoader, and .plan JSON."""

from __future__ import annotations

import json
import math

import pytest

from prfi_ros.mission import (
    Origin,
    build_missions,
    export_missions,
    load_waypoints,
    parse_plan,
    qgc_plan,
)
from prfi_ros.mission.items import POSITION_COMMANDS, same_frame
from prfi_ros.mission.testing import demo_plan

ORIGIN = Origin(47.397742, 8.545594, 488.0)


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_waypoints_files_load_with_mavwploader_with_the_same_items(tmp_path, autopilot):
    missions = build_missions(parse_plan(demo_plan()), ORIGIN, autopilot)
    paths = export_missions(missions, tmp_path)
    assert {p.name for p in paths} == {
        "uav1.waypoints",
        "uav1.plan",
        "uav2.waypoints",
        "uav2.plan",
        "missions.json",
    }
    for mission in missions:
        text = (tmp_path / f"uav{mission.uav}.waypoints").read_text()
        assert text.startswith("QGC WPL 110\n")
        assert all(len(row.split("\t")) == 12 for row in text.splitlines()[1:])
        loaded = load_waypoints(tmp_path / f"uav{mission.uav}.waypoints")
        assert len(loaded) == mission.count
        for sent, back in zip(mission.items, loaded, strict=True):
            assert (back.seq, back.command, back.autocontinue) == (
                sent.seq,
                sent.command,
                sent.autocontinue,
            )
            assert same_frame(sent.frame, back.frame)
            for a, b in zip(sent.params, back.params, strict=True):
                assert (math.isnan(a) and math.isnan(b)) or a == pytest.approx(b, abs=1e-6)
            if sent.command in POSITION_COMMANDS:
                assert (back.x, back.y) == (sent.x, sent.y)  # 8 decimals: exact at 1e-7 deg
                assert back.z == pytest.approx(sent.z, abs=1e-6)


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
