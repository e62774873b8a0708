"""Pin a handful of paper-city (and downtown) plans as a JSON fixture for the same-plans test.

Usage: ``python tools/pin_paper_city_plans.py [--out test/data/paper_city_plans.LEVEL.json]``

Run it on a commit whose plans are the reference: the fixture records each case's request
(BS/UE drawn here once, with the experiments' own Fig. 4 / Fig. 5 draws, and stored, so the
test does not depend on the draw code), the planner settings, and the planner's output
(status, code, message, T_c, costs, UE rate, the rate-independent diagnostics and every
trajectory's waypoints at full float precision). ``test/test_planning_pinned_plans.py``
plans the same cases again and compares. The fixtures in the repository were written with
the planner of main at 9c97b5f, before the lazy preparation replaced the N × N capacity
matrix.

Bit-for-bit results depend on the CPU as well as on the code: numpy picks its float64
``log``/``exp``/``power`` loops by the SIMD level it finds at import (AVX-512 loops on an
x86-64-v4 CPU, libm on an x86-64-v3 one), and a capacity one unit in the last place apart can
flip an edge that sits on the r_CC threshold (16,125 roadmap edges instead of 16,126). So one
fixture is kept per SIMD level, ``test/data/paper_city_plans.<level>.json``, each written at
9c97b5f on a machine of that level, and the test compares with the one of the machine it
runs on.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from prfi_ros.experiments.draws import draw_at_distance, draw_below_rate
from prfi_ros.planning import (
    Planner,
    PlannerSettings,
    PlanRequest,
    TomographicChannel,
    load_radio_profile,
    load_scene,
    paper_settings,
)

FIXTURE_DIR = Path(__file__).resolve().parents[1] / "test/data"


def numpy_simd_level() -> str:
    """The x86-64 micro-architecture level whose numpy loops run here ("x86_v4", "x86_v3", …).

    Other CPUs give their machine name (``platform.machine()``), e.g. "aarch64".
    """
    import platform

    from numpy._core._multiarray_umath import __cpu_features__

    for level in ("X86_V4", "X86_V3", "X86_V2"):
        if __cpu_features__.get(level):
            return level.lower()
    return platform.machine().lower() or "unknown"


def fixture_path(level: str | None = None) -> Path:
    """The pinned-plans fixture for a SIMD level (default: this machine's)."""
    return FIXTURE_DIR / f"paper_city_plans.{level or numpy_simd_level()}.json"


#: Diagnostics that are deterministic (no wall-clock times).
PINNED_DIAGNOSTICS = (
    "lifts",
    "initial_cps",
    "samples",
    "sample_draws",
    "single_element_uavs",
    "sampling_set_sizes",
    "roadmap_nodes",
    "roadmap_edges",
    "edges_checked",
    "direct_link",
    "evaluation_valid",
)

#: (case name, settings overrides, draw kind, draw value, rate bit/s, relays, planner, seed);
#: the scene is the paper city unless the name starts with "downtown".
#: A "fixed" draw gives (BS, UE) itself (the downtown pair that makes PRFI lift UAV-2's path).
CASES = [
    ("fig4_10M", {}, "rate", 10e6, 10e6, 2, "prfi", 1),
    ("fig4_50M", {}, "rate", 50e6, 50e6, 2, "prfi", 2),
    ("fig4_100M_a", {}, "rate", 100e6, 100e6, 2, "prfi", 3),
    ("fig4_100M_b", {}, "rate", 100e6, 100e6, 2, "prfi", 4),
    ("fig4_130M", {}, "rate", 130e6, 130e6, 2, "prfi", 5),
    ("fig4_160M_a", {}, "rate", 160e6, 160e6, 2, "prfi", 6),
    ("fig4_160M_b", {}, "rate", 160e6, 160e6, 2, "prfi", 7),
    ("fig4_170M", {}, "rate", 170e6, 170e6, 2, "prfi", 8),
    ("fig4_190M", {}, "rate", 190e6, 190e6, 2, "prfi", 9),
    ("fig4_210M", {}, "rate", 210e6, 210e6, 2, "prfi", 10),
    ("fig5_30m", {}, "distance", 30.0, 160e6, 2, "prfi", 11),
    ("fig5_50m", {}, "distance", 50.0, 160e6, 2, "prfi", 12),
    ("one_relay_60M", {}, "rate", 60e6, 60e6, 1, "prfi", 13),
    ("prm_100M", {}, "rate", 100e6, 100e6, 2, "prm", 14),
    ("prm_3_relays_150M", {}, "rate", 150e6, 150e6, 3, "prm", 15),
    ("tomographic_planning_100M", {"planning_channel": "tomographic"}, "rate", 100e6, 100e6, 2,
     "prfi", 16),
    ("time_weights_160M", {"extended_graph_weights": "time"}, "rate", 160e6, 160e6, 2, "prfi", 17),
    ("grid_24x24x8_100M", {"grid_counts": [24, 24, 8]}, "rate", 100e6, 100e6, 2, "prfi", 18),
    ("grid_24x24x8_200M", {"grid_counts": [24, 24, 8]}, "rate", 200e6, 200e6, 2, "prfi", 19),
    ("prm_200M", {}, "rate", 200e6, 200e6, 2, "prm", 20),
    ("one_relay_200M", {}, "rate", 200e6, 200e6, 1, "prfi", 21),
    ("downtown_60M", {}, "rate", 60e6, 60e6, 2, "prfi", 22),
    ("downtown_150M", {}, "rate", 150e6, 150e6, 2, "prfi", 23),
    ("downtown_lift_100M", {}, "fixed",
     ([8.127134049, 313.36499992, 0.0], [287.01791058, 153.79897598, 0.0]), 100e6, 2, "prfi", 40),
]  # fmt: skip


def _settings(overrides: dict) -> PlannerSettings:
    kw = dict(overrides)
    if "grid_counts" in kw:
        kw["grid_counts"] = tuple(kw["grid_counts"])
    return paper_settings(**kw)


def plan_case(case: dict) -> dict:
    """Plan one stored case on its scene; the fields the fixture pins."""
    scene = load_scene(case["scene"])
    radio = load_radio_profile("paper")
    planner = Planner(scene, radio, _settings(case["settings"]))
    res = planner.plan(
        PlanRequest(
            bs=case["bs"],
            ue=case["ue"],
            rate_bps=case["rate_bps"],
            relays=case["relays"],
            planner=case["planner"],
            seed=case["seed"],
        )
    )
    out = res.to_json_dict()
    diag = out["diagnostics"]
    return {
        "status": out["status"],
        "error_name": out["error_name"],
        "message": out["message"],
        "connection_time_s": out["connection_time_s"],
        "planned_cost_s": out["planned_cost_s"],
        "initial_cost_s": out["initial_cost_s"],
        "ue_rate_bps": out["ue_rate_bps"],
        "diagnostics": {k: diag[k] for k in PINNED_DIAGNOSTICS if k in diag},
        "trajectories": [
            {"times": tr.times.tolist(), "positions": tr.positions.tolist()}
            for tr in res.trajectories
        ],
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(fixture_path()), help="default: %(default)s")
    parser.add_argument(
        "--commit", default="9c97b5f", help="the planner commit this runs on (recorded)"
    )
    args = parser.parse_args()
    radio = load_radio_profile("paper")
    channels = {
        name: TomographicChannel(load_scene(name), radio) for name in ("paper_city", "downtown")
    }
    rng = np.random.default_rng(20261215)
    cases = []
    for name, settings, kind, value, rate, relays, planner, seed in CASES:
        scene = "downtown" if name.startswith("downtown") else "paper_city"
        if kind == "rate":
            d = draw_below_rate(rng, channels[scene], value)
            bs, ue = d.bs.tolist(), d.ue.tolist()
        elif kind == "distance":
            d = draw_at_distance(rng, channels[scene], value)
            bs, ue = d.bs.tolist(), d.ue.tolist()
        else:
            bs, ue = value
        case = {
            "name": name,
            "scene": scene,
            "settings": settings,
            "bs": bs,
            "ue": ue,
            "rate_bps": rate,
            "relays": relays,
            "planner": planner,
            "seed": seed,
        }
        case["expected"] = plan_case(case)
        cases.append(case)
        e = case["expected"]
        print(f"{name:28s} {e['status']:8s} {e['error_name']:18s} T_c={e['connection_time_s']}")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fixture = {"numpy_simd": numpy_simd_level(), "planner_commit": args.commit, "cases": cases}
    Path(args.out).write_text(json.dumps(fixture, indent=1) + "\n")
    print(f"wrote {len(cases)} cases to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
