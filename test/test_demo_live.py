"""``prfi demo --live`` end to end: the node set and a simulated fleet (a stand-in for SITL,
in the demo's own process), the UE walking, the mission replanning in flight."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path


def _live(tmp_path: Path, *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [
            sys.executable,
            "-m",
            "prfi_ros.cli",
            "demo",
            "--live",
            "--out",
            str(tmp_path / "out"),
            *extra,
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_the_live_demo_flies_serves_replans_and_draws(tmp_path):
    # Replanning every 5 m (as the paper's plan is for the UE's point alone).
    done = _live(
        tmp_path,
        "--ue",
        "95,60,0",
        "--walk",
        "95,60,0;95,50,0",
        "--replan-on",
        "distance",
        "--serve-radius",
        "0",
    )
    assert done.returncode == 0, done.stdout + done.stderr
    out = tmp_path / "out"
    flown = json.loads((out / "flown.json").read_text())
    assert math.isfinite(flown["achieved_connection_time_s"])
    assert flown["replans"] >= 1  # the UE walked 10 m, replan_distance 5 m
    samples = flown["samples"]
    assert len(samples) > 50 and all(len(s["relays"]) == 2 for s in samples)
    # The relays flew: they left the BS and climbed.
    assert max(s["relays"][1][2] for s in samples) > 10.0
    assert samples[-1]["ue"][1] == 50.0  # the walk's end
    for name in ("flown_top_view.png", "rate_live.png"):
        assert (out / name).stat().st_size > 10_000
    assert "replans" in done.stdout and "served after T_c" in done.stdout


def test_a_bad_walk_is_refused_before_anything_starts(tmp_path):
    done = _live(tmp_path, "--walk", "95,60;1,2,3")
    assert done.returncode == 2
    assert "--walk" in done.stderr
    done = _live(tmp_path, "--lookahead", "-1")
    assert done.returncode == 2
    assert "--lookahead" in done.stderr
    assert not (tmp_path / "out" / "logs").exists()
