"""The memory guard: a preparation or a plan that would not fit is refused with
INVALID_CONFIG naming the parameter and the estimate, never a MemoryError."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from prfi_ros.planning import (
    ConfigError,
    ErrorCode,
    Planner,
    PlannerSettings,
    PlanRequest,
    load_radio_profile,
    load_scene,
)
from prfi_ros.planning.grid import FlightGrid, check_grid_memory

ROOT = Path(__file__).resolve().parents[1]
REQUEST = PlanRequest(bs=(5, 5, 0), ue=(95, 95, 0), rate_bps=100e6, seed=1)
ESTIMATE = re.compile(r"need about [\d.]+ [GM]B; the limit is [\d.]+ [GM]B \(memory_limit_mb\)")


def huge_scene_yaml() -> str:
    """The paper city with a 4000 × 4000 × 100 flight grid (over 10^9 points)."""
    text = (ROOT / "config/scenes/paper_city.yaml").read_text()
    return text.replace(
        "flight_grid: {counts: [12, 12, 8]}", "flight_grid: {counts: [4000, 4000, 100]}"
    )


@pytest.fixture(scope="module")
def radio():
    return load_radio_profile("paper")


def test_a_grid_that_cannot_fit_is_a_failure_naming_the_parameter_and_the_estimate(radio):
    city = load_scene("paper_city")
    planner = Planner(city, radio, PlannerSettings(grid_counts=(4000, 4000, 100)))
    result = planner.plan(REQUEST)
    assert result.error_code == ErrorCode.INVALID_CONFIG
    assert result.field == "grid_counts"
    assert "1,360,000,000 flight-grid points" in result.message, result.message
    assert ESTIMATE.search(result.message), result.message
    with pytest.raises(ConfigError) as err:
        planner.prepare()
    assert err.value.field == "grid_counts"
    # the same planner object is not broken, and a normal one plans
    assert Planner(city, radio).plan(REQUEST).ok


def test_the_limit_is_a_setting_and_the_scene_grid_is_named_flight_grid(radio, tmp_path):
    fine = load_scene("paper_city")
    small = PlannerSettings(grid_counts=(48, 48, 32), memory_limit_mb=300.0)
    result = Planner(fine, radio, small).plan(REQUEST)
    assert result.error_code == ErrorCode.INVALID_CONFIG and "limit is 300 MB" in result.message
    assert Planner(fine, radio, PlannerSettings(grid_counts=(48, 48, 32))).prepare() > 0
    path = tmp_path / "huge.yaml"
    path.write_text(huge_scene_yaml())
    huge = load_scene(path)
    result = Planner(huge, radio).plan(REQUEST)
    assert result.error_code == ErrorCode.INVALID_CONFIG and result.field == "flight_grid"
    with pytest.raises(ConfigError, match="flight_grid"):
        FlightGrid(huge)
    with pytest.raises(ConfigError, match="flight_grid"):
        check_grid_memory(huge)
    assert check_grid_memory(fine) == 12 * 12 * 6  # levels 17.5 … 61.25 m


def test_an_extended_graph_that_cannot_fit_is_refused(radio):
    planner = Planner(load_scene("paper_city"), radio)
    planner.prepare()
    planner.prepared.memory_limit_bytes = 1e5  # far below UAV-1's graph for this request
    result = planner.plan(REQUEST)
    assert result.error_code == ErrorCode.INVALID_CONFIG and result.field == "flight_grid"
    assert "UAV-1's extended graph" in result.message and ESTIMATE.search(result.message)
    planner.prepared.memory_limit_bytes = 1e12
    assert planner.plan(REQUEST).ok


def test_prfi_plan_exits_2_with_the_estimate(tmp_path):
    path = tmp_path / "huge.yaml"
    path.write_text(huge_scene_yaml())
    run = subprocess.run(
        [sys.executable, "-m", "prfi_ros.cli", "plan", "--scene", str(path), "--bs", "5,5,0",
         "--ue", "95,95,0", "--rate", "100e6", "--json"],
        capture_output=True, text=True, timeout=120, cwd=ROOT,
    )  # fmt: skip
    assert run.returncode == 2, (run.stdout, run.stderr)
    assert "Traceback" not in run.stderr and "MemoryError" not in run.stderr
    out = json.loads(run.stdout)
    assert out["error_name"] == "INVALID_CONFIG" and out["field"] == "flight_grid"
    assert ESTIMATE.search(out["message"]), out["message"]
