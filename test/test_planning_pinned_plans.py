"""The same plans as before the lazy preparation: same seeds, same trajectories, same T_c.

``test/data/paper_city_plans.<level>.json`` was written by ``tools/pin_paper_city_plans.py``
with the planner of main at 9c97b5f, whose preparation still built the all-pairs grid
capacity matrix, once per numpy SIMD level (x86-64-v4 with AVX-512, x86-64-v3 with AVX2: their
float64 log/exp loops differ in the last place, and a capacity on the r_CC threshold flips an
edge); the test compares with the fixture of the level this machine runs. Each case is
planned again here and every pinned field must be equal: status, code, message, T_c, costs,
the UE rate, the deterministic diagnostics, and every trajectory's times and positions
bit for bit (the random draws must happen in the same order over the same candidate sets),
with the capacities computed in full, lazily with the row cache, or lazily without one (and
the sampling CDFs in small chunks).
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

from prfi_ros.planning import sampling

ROOT = Path(__file__).resolve().parents[1]


def _pin_module():
    spec = importlib.util.spec_from_file_location(
        "pin_plans", ROOT / "tools/pin_paper_city_plans.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


PIN = _pin_module()
LEVEL = PIN.numpy_simd_level()
FIXTURES = {
    p.name.split(".")[1]: p for p in sorted((ROOT / "test/data").glob("paper_city_plans.*.json"))
}
if LEVEL not in FIXTURES:
    raise RuntimeError(
        f"no pinned plans for numpy SIMD level {LEVEL!r} (have {sorted(FIXTURES)}): check out "
        "9c97b5f, run tools/pin_paper_city_plans.py there on this machine and add the file"
    )
FIXTURE = json.loads(FIXTURES[LEVEL].read_text())


def test_fixtures_pin_the_same_requests_at_every_simd_level():
    """Each level's fixture plans the same requests with the same planner commit."""
    fixtures = [json.loads(p.read_text()) for p in FIXTURES.values()]
    assert {f["numpy_simd"] for f in fixtures} == set(FIXTURES)
    assert {f["planner_commit"] for f in fixtures} == {"9c97b5f"}

    def requests(f):
        return [{k: v for k, v in c.items() if k != "expected"} for c in f["cases"]]

    assert all(requests(f) == requests(FIXTURE) for f in fixtures)


def test_fixture_covers_successes_failures_lifts_and_every_planner():
    cases = FIXTURE["cases"]
    assert len(cases) >= 20
    statuses = {c["expected"]["error_name"] for c in cases}
    assert {"SUCCESS", "UNREACHABLE_RATE", "NO_VALID_TRAJECTORY"} <= statuses
    assert {c["planner"] for c in cases} == {"prfi", "prm"}
    assert {c["relays"] for c in cases} == {1, 2, 3}
    assert any(c["expected"]["diagnostics"].get("lifts", 0) > 0 for c in cases)


#: Capacity modes: the default (small grids computed in full at preparation), lazy with the
#: row cache, and lazy with no cache at all (every pair computed when used).
MODES = {
    "default": {},
    "lazy": {"dense_capacity_max_points": 0},
    "lazy_no_cache": {"dense_capacity_max_points": 0, "capacity_cache_mb": 0.0},
}


@pytest.mark.parametrize("mode", list(MODES))
@pytest.mark.parametrize("case", FIXTURE["cases"], ids=[c["name"] for c in FIXTURE["cases"]])
def test_plan_is_the_pinned_one(case, mode, monkeypatch):
    if mode == "lazy_no_cache":
        # the sampling CDFs in chunks of a few rows, none kept (as on a large grid)
        monkeypatch.setattr(sampling, "CDF_CHUNK_ENTRIES", 2000)
    got = PIN.plan_case({**case, "settings": {**case["settings"], **MODES[mode]}})
    want = case["expected"]
    for key in ("status", "error_name", "message", "diagnostics"):
        assert got[key] == want[key], key
    for key in ("connection_time_s", "planned_cost_s", "initial_cost_s", "ue_rate_bps"):
        assert got[key] == want[key], key
    assert len(got["trajectories"]) == len(want["trajectories"])
    for g, w in zip(got["trajectories"], want["trajectories"], strict=True):
        assert g["times"] == w["times"]
        assert g["positions"] == w["positions"]
