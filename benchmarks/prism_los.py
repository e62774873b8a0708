"""Line-of-sight and absorption throughput on polygon cities against box cities (prints figures).

Usage: ``python benchmarks/prism_los.py [--segments 100000] [--seed 7]``

Scenes: the bundled Helsinki scene (446 OSM footprints, polygon prisms), the same buildings
as their axis-aligned bounding boxes (box path), a synthetic polygon city of rotated and
L-shaped footprints over 1 × 1.7 km, and the paper city (9 boxes). For each: the time to cut
the scene into convex pieces (first query), then segments per second for line of sight,
the tomographic absorption integral and the flight-segment check, on random links between
points at fly heights (10–70 m, the planner's links) and ground-to-air links (BS/UE rows),
and swept-link checks per second (two UAVs each moving 10 m). Rates are per CPU second of
this process (``time.process_time``), so that a busy shared machine disturbs them less.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from prfi_ros.planning import load_scene
from prfi_ros.planning.geometry import Box
from prfi_ros.planning.prisms import Prism
from prfi_ros.planning.scene import Scene


def synthetic_city(n: int = 400, seed: int = 1) -> Scene:
    """``n`` rotated rectangles and L-shapes (noisy rings, 10–40 m) over 1 × 1.7 km."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        cx, cy = rng.uniform(30, 970), rng.uniform(30, 1670)
        w, h = rng.uniform(10, 40, 2)
        if i % 2:
            base = [(0, 0), (w, 0), (w, 0.4 * h), (0.4 * w, 0.4 * h), (0.4 * w, h), (0, h)]
        else:
            base = [(0, 0), (w, 0), (w, h), (0, h)]
        pts = []
        for k in range(len(base)):
            p0, p1 = np.array(base[k]), np.array(base[(k + 1) % len(base)])
            for s in (0.0, 0.35, 0.7):
                pts.append(p0 + (p1 - p0) * s + rng.normal(0, 0.03, 2))
        a = rng.uniform(0, np.pi)
        rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        ring = (np.array(pts) - [w / 2, h / 2]) @ rot.T + [cx, cy]
        out.append(
            Prism(
                tuple(map(tuple, ring)),
                0.0,
                float(rng.uniform(8, 40)),
                name=f"s{i}",
                absorption_db_per_m=1.0,
            )
        )
    return Scene((0, 0, 0), (1000, 1700, 80), 10, 80, obstacles=tuple(out), name="synthetic")


def as_boxes(scene: Scene) -> Scene:
    """The scene with every obstacle replaced by its bounding box (the box path)."""
    boxes = tuple(Box(b.lo, b.hi, b.name, b.absorption_db_per_m) for b in scene.obstacles)
    return Scene(
        scene.region_lo,
        scene.region_hi,
        scene.min_fly_height,
        scene.max_fly_height,
        obstacles=boxes,
        name=f"{scene.name} (bounding boxes)",
    )


def links(scene: Scene, n: int, rng: np.random.Generator, max_len: float):
    """Air-to-air links (fly heights, length <= max_len) and ground-to-air links."""
    lo, hi = np.array(scene.region_lo), np.array(scene.region_hi)
    zlo, zhi = scene.min_fly_height, scene.max_fly_height
    p = rng.uniform([lo[0], lo[1], zlo], [hi[0], hi[1], zhi], (n, 3))
    d = rng.normal(size=(n, 3))
    d[:, 2] *= 0.2
    d *= (rng.uniform(0, max_len, n) / np.linalg.norm(d, axis=1))[:, None]
    q = np.clip(p + d, [lo[0], lo[1], zlo], [hi[0], hi[1], zhi])
    g = p.copy()
    g[:, 2] = lo[2]
    g[:, :2] = rng.uniform(lo[:2], hi[:2], (n, 2))
    return (p, q), (g, p)


def rate(fn, n: int) -> float:
    """``n`` divided by the CPU time (s) of ``fn()``: best of 3."""
    best = float("inf")
    for _ in range(3):
        t0 = time.process_time()
        fn()
        best = min(best, time.process_time() - t0)
    return n / max(best, 1e-9)


def run(scene: Scene, n: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    size = max(np.subtract(scene.region_hi, scene.region_lo)[:2])
    (pa, qa), (pg, qg) = links(scene, n, rng, max_len=min(300.0, size))
    t0 = time.process_time()
    scene.line_of_sight(pa[:1], qa[:1])
    scene.absorption_db(pa[:1], qa[:1])
    scene.segments_blocked_flight(pa[:1], qa[:1])
    build = time.process_time() - t0
    pieces = scene._radio_pieces
    print(
        f"{scene.name}: {len(scene.obstacles)} obstacles, "
        f"{'boxes' if pieces is None else f'{pieces.n_pieces} convex pieces'}, "
        f"first query (cutting into pieces) {build:.2f} CPU s"
    )
    for label, (p, q) in (("air-to-air <= 300 m", (pa, qa)), ("ground-to-air", (pg, qg))):
        los = rate(lambda p=p, q=q: scene.line_of_sight(p, q), n)
        ab = rate(lambda p=p, q=q: scene.absorption_db(p, q), n)
        fl = rate(lambda p=p, q=q: scene.segments_blocked_flight(p, q), n)
        blocked = 1 - scene.line_of_sight(p, q).mean()
        print(
            f"  {label:20s} LOS {los:10,.0f}/s  absorption {ab:10,.0f}/s  "
            f"flight {fl:10,.0f}/s  ({100 * blocked:.0f} % blocked)"
        )
    m = max(1, n // 50)
    p0, q0 = pa[:m], qa[:m]
    step = rng.normal(size=(m, 3))
    step *= (10.0 / np.linalg.norm(step, axis=1))[:, None]
    sw = rate(lambda: scene.swept_line_of_sight(p0, p0 + step, q0, q0 - step), m)
    print(f"  swept links (both ends move 10 m)   {sw:10,.0f}/s")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--segments", type=int, default=100_000)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument(
        "--skip-box-city",
        action="store_true",
        help="skip Helsinki as bounding boxes (the box path's overlap decomposition of 446 "
        "overlapping boxes takes about a minute)",
    )
    args = ap.parse_args()
    helsinki = load_scene("helsinki")
    for scene in (helsinki, as_boxes(helsinki), synthetic_city(), load_scene("paper_city")):
        if args.skip_box_city and "bounding boxes" in scene.name:
            continue
        run(scene, args.segments, args.seed)
    return 0


if __name__ == "__main__":
    sys.exit(main())
