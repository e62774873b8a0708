"""``prfi mission export | upload | start`` end to end (the upload peers are scripted
stand-ins, see test_mission_upload_standins.py; the library is tested against MAVSDK)."""

from __future__ import annotations

import json

import pytest

from prfi_ros.cli import main
from prfi_ros.mission import load_waypoints
from prfi_ros.mission.testing import PeerScript, ScriptedPeer, demo_plan

ORIGIN = "47.397742,8.545594,488"


@pytest.fixture
def plan_file(tmp_path):
    path = tmp_path / "PLAN.json"
    path.write_text(json.dumps(demo_plan()))
    return path


def test_export_writes_files_per_uav(plan_file, tmp_path, capsys):
    out = tmp_path / "missions"
    code = main(
        [
            "mission",
            "export",
            str(plan_file),
            "--origin",
            ORIGIN,
            "--autopilot",
            "ardupilot",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    assert len(load_waypoints(out / "uav2.waypoints")) > 10
    text = capsys.readouterr().out
    assert "UAV 1:" in text and "start +3.00 s" in text


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--origin", "47,8"], "origin"),
        (["--origin", ORIGIN, "--resample=-1"], "resample_s"),
        (["--origin", ORIGIN, "--resample", "1e-9"], "resample_s"),  # was a MemoryError
    ],
)
def test_export_bad_input_exits_2_naming_the_field(plan_file, tmp_path, capsys, args, words):
    code = main(
        ["mission", "export", str(plan_file), "--autopilot", "px4", "--out", str(tmp_path), *args]
    )
    assert code == 2
    assert words in capsys.readouterr().err


def test_a_failed_plan_exits_2(tmp_path, capsys):
    path = tmp_path / "PLAN.json"
    path.write_text(
        json.dumps(
            {"status": "failure", "error_code": 20, "message": "no path", "trajectories": []}
        )
    )
    code = main(
        [
            "mission",
            "export",
            str(path),
            "--origin",
            ORIGIN,
            "--autopilot",
            "px4",
            "--out",
            str(tmp_path),
        ]
    )
    assert code == 2 and "no path" in capsys.readouterr().err


def test_upload_then_start(plan_file, capsys):
    with (
        ScriptedPeer(PeerScript(), system_id=4) as p1,
        ScriptedPeer(PeerScript(), system_id=5) as p2,
    ):
        links = [
            "--uav",
            f"1={p1.connection}",
            "--uav",
            f"2={p2.connection}",
            "--sysid",
            "1=4",
            "--sysid",
            "2=5",
            "--timeout",
            "0.3",
        ]
        common = [str(plan_file), "--origin", ORIGIN, "--autopilot", "px4"]
        assert main(["mission", "upload", *common, *links]) == 0
        out = capsys.readouterr().out
        assert "UAV 1 (system 4)" in out and "verified" in out and "all missions in place" in out
        assert p1.stored and p2.stored
        # Without --confirm nothing is armed or started.
        assert main(["mission", "start", *common, *links]) == 0  # a dry run that worked
        assert "Add --confirm" in capsys.readouterr().out
        assert p1.commands == [] and p2.commands == []
        assert main(["mission", "start", *common, *links, "--confirm"]) == 0
        out = capsys.readouterr().out
        assert "all missions started" in out
        assert [c for _, c, _ in p1.commands if c != 511] == [400, 300]  # 511: streams
        assert [seq for _, seq in p1.set_current] == [2]  # released from its hold


def test_upload_failure_exits_1_and_says_not_to_start(plan_file, capsys):
    with ScriptedPeer(PeerScript(nack=(1, 3))) as bad, ScriptedPeer(PeerScript()) as good:
        code = main(
            [
                "mission",
                "upload",
                str(plan_file),
                "--origin",
                ORIGIN,
                "--autopilot",
                "px4",
                "--uav",
                f"1={good.connection}",
                "--uav",
                f"2={bad.connection}",
                "--timeout",
                "0.3",
            ]
        )
        err = capsys.readouterr().err
    assert code == 1
    assert "UAV 2: FAILED" in err and "MAV_MISSION_UNSUPPORTED" in err
    assert "NOT all in place (UAV 2): do not start" in err
    assert good.stored  # UAV 1 holds its new mission; the summary said UAV 2 does not


def test_upload_bad_connection_and_unknown_uav(plan_file, capsys):
    common = ["mission", "upload", str(plan_file), "--origin", ORIGIN, "--autopilot", "px4"]
    assert main([*common, "--uav", "1=udp:nowhere"]) == 2
    assert "uav1.connection" in capsys.readouterr().err
    # A serial port that does not exist (or pyserial missing): a clear LINK_FAILED, no traceback.
    assert main([*common, "--uav", "1=serial:/dev/prfi-no-such-tty:57600"]) == 1
    err = capsys.readouterr().err
    assert "LINK_FAILED (uav1.connection): cannot open" in err, err
    assert main([*common, "--uav", "3=udpout:127.0.0.1:9"]) == 2
    assert "no UAV 3" in capsys.readouterr().err


def test_start_needs_every_uav(plan_file, capsys):
    code = main(
        [
            "mission",
            "start",
            str(plan_file),
            "--origin",
            ORIGIN,
            "--autopilot",
            "px4",
            "--uav",
            "1=udpout:127.0.0.1:9",
            "--confirm",
        ]
    )
    assert code == 2 and "missing: 2" in capsys.readouterr().err


def test_a_shared_link_needs_a_system_id_per_uav(plan_file, capsys):
    code = main(
        [
            "mission",
            "upload",
            str(plan_file),
            "--origin",
            ORIGIN,
            "--autopilot",
            "px4",
            "--uav",
            "1=udpin:127.0.0.1:0",
            "--uav",
            "2=udpin:127.0.0.1:0",
        ]
    )
    assert code == 2 and "share udpin:127.0.0.1:0: give --sysid" in capsys.readouterr().err
