"""Signed vs unsigned: upload + verify of two 40-item missions over loopback UDP.

The autopilots are the scripted stand-in peers (prfi_ros.mission.testing.ScriptedPeer,
pymavlink), keyed for the signed runs (they sign and require signatures); MAVSDK's peer
cannot sign. Each repeat opens fresh links and peers and uploads both missions one after
the other, verified by download. Prints the median and quartiles of each mode and the
ratio signed / unsigned (issue 13's target: within 10 %), and the same for the CPU time the
process spent (uploaders and peers), which other load disturbs less. On a loaded machine
the spread between runs is larger than the difference: use many repeats.

    .venv/bin/python benchmarks/mission_signing.py [--repeats 9]
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import statistics
import time

from prfi_ros.mission import (
    MavLink,
    MissionUploader,
    Origin,
    SigningConfig,
    SigningKey,
    build_missions,
    parse_plan,
)
from prfi_ros.mission.testing import PeerScript, ScriptedPeer, demo_plan

ITEMS = 40
SECRET = hashlib.sha256(b"benchmark key").digest()


def missions() -> list:
    """Two missions of exactly ITEMS items (the demo plan resampled finely, cut to size)."""
    plan = parse_plan(demo_plan())
    built = build_missions(plan, Origin(47.397742, 8.545594, 488.0), "px4", resample_s=0.3)
    assert all(m.count >= ITEMS for m in built), [m.count for m in built]
    return [dataclasses.replace(m, items=m.items[:ITEMS]) for m in built]


def run_once(todo: list, signed: bool) -> tuple[float, float]:
    key = SECRET if signed else None
    config = SigningConfig(SigningKey(SECRET, "benchmark")) if signed else None
    peers = [ScriptedPeer(PeerScript(), system_id=k + 1, signing_key=key) for k in range(2)]
    try:
        uploaders = [
            MissionUploader(MavLink(p.connection, signing=config), p.system_id, uav=k + 1)
            for k, p in enumerate(peers)
        ]
        for up in uploaders:
            up.connect()
        t0, c0 = time.perf_counter(), time.process_time()
        for up, mission in zip(uploaders, todo, strict=True):
            assert up.upload(mission).verified
        took, cpu = time.perf_counter() - t0, time.process_time() - c0
        for up in uploaders:
            up.close()
        return took, cpu
    finally:
        for p in peers:
            p.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=21)
    args = parser.parse_args()
    todo = missions()
    times: dict[str, list[float]] = {"unsigned": [], "signed": []}
    cpus: dict[str, list[float]] = {"unsigned": [], "signed": []}
    for _ in range(args.repeats):  # interleaved, so load changes hit both modes alike
        for mode in times:
            took, cpu = run_once(todo, mode == "signed")
            times[mode].append(took)
            cpus[mode].append(cpu)
    for mode, values in times.items():
        q1, median, q3 = statistics.quantiles(values, n=4)
        print(
            f"{mode:9s} 2 x {ITEMS} items upload+verify: median {median * 1000:.0f} ms "
            f"(quartiles {q1 * 1000:.0f}-{q3 * 1000:.0f} ms, fastest {min(values) * 1000:.0f} ms, "
            f"{len(values)} runs)"
        )
    ratio = statistics.median(times["signed"]) / statistics.median(times["unsigned"])
    fastest = min(times["signed"]) / min(times["unsigned"])
    print(f"signed / unsigned: {ratio:.3f} (medians), {fastest:.3f} (fastest runs)")
    # CPU of this process (uploaders and stand-in peers): less hit by other load than wall time
    cpu = statistics.median(cpus["signed"]) / statistics.median(cpus["unsigned"])
    print(
        f"CPU: unsigned median {statistics.median(cpus['unsigned']) * 1000:.1f} ms, signed "
        f"{statistics.median(cpus['signed']) * 1000:.1f} ms, signed / unsigned {cpu:.3f}"
    )


if __name__ == "__main__":
    main()
