"""``prfi plan``: the JSON contract, the human summary and JSON-lines batches."""

import itertools
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCENE = str(ROOT / "config" / "scenes" / "paper_city.yaml")


def _prfi(*args, timeout=120):
    return subprocess.run(
        [sys.executable, "-m", "prfi_ros.cli", "plan", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=ROOT,
    )


def test_plan_json_matches_the_plan_contract():
    out = _prfi(
        "--scene",
        SCENE,
        "--bs",
        "5,5,0",
        "--ue",
        "95,95,0",
        "--rate",
        "1e8",
        "--seed",
        "3",
        "--json",
    )
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    for key in (
        "status",
        "error_code",
        "message",
        "planning_time_s",
        "preparation_time_s",
        "connection_time_s",
        "ue_rate_bps",
        "trajectories",
        "scene",
        "frame",
        "rate_bps",
        "r_cc_bps",
        "v_max_mps",
        "bs",
        "ue",
        "starts",
        "airborne",
        "min_separation_m",
        "min_relay_distance_m",
    ):
        assert key in d
    assert d["status"] == "success" and d["error_code"] == 0 and d["frame"] == "map"
    assert d["scene"]["name"] == "paper_city"
    assert d["planning_time_s"] < d["connection_time_s"]
    assert len(d["trajectories"]) == 2
    # the default take-off: a ring around the BS, 6 m apart, kept 5 m apart throughout
    (x1, y1, _), (x2, y2, _) = d["starts"]
    assert math.hypot(x1 - x2, y1 - y2) == pytest.approx(6.0)
    assert [(x1 + x2) / 2, (y1 + y2) / 2] == pytest.approx([5.0, 5.0])
    assert d["min_separation_m"] == 5.0 and d["min_relay_distance_m"] >= 5.0 - 1e-6
    assert d["airborne"] is False
    for traj, start in zip(d["trajectories"], d["starts"], strict=True):
        assert set(traj[0]) == {"t", "x", "y", "z"}
        assert traj[0]["t"] == 0.0 and [traj[0]["x"], traj[0]["y"], traj[0]["z"]] == start
        times = [w["t"] for w in traj]
        assert times == sorted(times)
    assert d["ue_rate_bps"] >= 1e8


def test_plan_with_k_relays_and_a_relay_count_out_of_range():
    base = ["--scene", SCENE, "--bs", "5,5,0", "--ue", "95,95,0", "--rate", "1.6e8", "--json"]
    out = _prfi(*base, "--relays", "4", "--seed", "2")
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    assert d["status"] == "success" and d["relays"] == 4 and len(d["trajectories"]) == 4
    out = _prfi(*base, "--relays", "7")
    assert out.returncode == 2
    d = json.loads(out.stdout)
    assert d["error_name"] == "UNSUPPORTED_RELAY_COUNT" and d["field"] == "relays"
    assert "not 7" in d["message"]


def test_plan_human_summary_and_failure_exit_code():
    out = _prfi("--scene", "paper_city", "--bs", "5,5,0", "--ue", "95,95,0", "--rate", "1e8")
    assert out.returncode == 0 and "T_c" in out.stdout
    bad = _prfi(
        "--scene", "paper_city", "--bs", "15,15,0", "--ue", "95,95,0", "--rate", "1e8", "--json"
    )
    assert bad.returncode == 2  # a BS the scene cannot take is bad input
    d = json.loads(bad.stdout)
    assert d["error_name"] == "INSIDE_OBSTACLE" and d["field"] == "bs"


def test_bad_scene_is_a_config_error(tmp_path):
    bad = tmp_path / "s.yaml"
    bad.write_text("region: {min: [0, 0, 0]}\nfly_heights: {min: 1, max: 2}\n")
    out = _prfi("--scene", str(bad), "--bs", "1,1,0", "--ue", "2,2,0", "--rate", "1", "--json")
    assert out.returncode == 2
    d = json.loads(out.stdout)
    assert d["error_name"] == "INVALID_CONFIG" and d["field"] == "region.max"


def test_bad_algorithm_parameters_are_config_errors_naming_the_setting():
    """--samples -5 or --neighbours 0 used to plan silently with a degenerate roadmap."""
    base = ["--scene", "paper_city", "--bs", "5,5,0", "--ue", "95,95,0", "--rate", "1e8"]
    for flag, value, key in (("--samples", "-5", "n_samples"), ("--neighbours", "0", "neighbours")):
        out = _prfi(*base, flag, value, "--json")
        assert out.returncode == 2, out.stdout
        d = json.loads(out.stdout)
        assert d["error_name"] == "INVALID_CONFIG" and d["field"] == key, d
        assert value in d["message"]


def test_batch_plans_every_line_in_order_and_survives_bad_lines(tmp_path):
    lines = [
        {"bs": [5, 5, 0], "ue": [95, 95, 0], "rate": 1e8, "seed": 1},
        "this is not json",
        {"bs": [15, 15, 0], "ue": [95, 95, 0], "rate": 1e8},
        {"bs": [5, 5, 0], "ue": [95, 60, 0], "rate": 1e8, "planner": "benchmark3"},
        {"bs": [5, 5, 0], "ue": [95, 60, 0], "rate": 1e8, "relays": 7},
        {"bs": [5, 5, 0], "rate": 1e8},
        {"bs": "5,30,0", "ue": [95, 62, 0], "rate": 1.2e8, "seed": 2, "planner": "prm"},
    ]
    batch = tmp_path / "batch.jsonl"
    batch.write_text("\n".join(x if isinstance(x, str) else json.dumps(x) for x in lines))
    out = _prfi("--scene", SCENE, "--batch", str(batch), "--json")
    assert out.returncode == 2  # some lines were bad input
    results = [json.loads(x) for x in out.stdout.splitlines()]
    assert [r["line"] for r in results] == list(range(1, 8))
    names = [r["error_name"] for r in results]
    assert names == [
        "SUCCESS",
        "INVALID_ARGUMENT",
        "INSIDE_OBSTACLE",
        "SUCCESS",
        "UNSUPPORTED_RELAY_COUNT",
        "INVALID_ARGUMENT",
        "SUCCESS",
    ]
    prep = {r["preparation_time_s"] for r in results if r["error_name"] == "SUCCESS"}
    assert len(prep) <= 2  # one preparation reused (benchmarks report none)


def _fastest(trajectory: list[dict]) -> float:
    pts = [(w["t"], w["x"], w["y"], w["z"]) for w in trajectory]
    return max(
        math.dist(a[1:], b[1:]) / (b[0] - a[0]) for a, b in itertools.pairwise(pts) if b[0] > a[0]
    )


def test_a_speed_reserve_plans_below_v_max_and_a_bad_one_names_the_field():
    common = ("--scene", SCENE, "--bs", "5,5,0", "--ue", "95,95,0", "--rate", "1e8", "--json")
    out = _prfi(*common, "--seed", "1", "--speed-reserve", "0.5")
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    assert (d["v_max_mps"], d["speed_reserve_mps"]) == (2.5, 0.5)
    assert max(_fastest(t) for t in d["trajectories"]) == pytest.approx(2.0, abs=1e-3)
    bad = _prfi(*common, "--speed-reserve", "2.5")
    assert bad.returncode == 2
    d = json.loads(bad.stdout)
    assert d["field"] == "speed_reserve_mps" and "below v_max" in d["message"]
