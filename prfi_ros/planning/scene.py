"""The scene: region S, obstacles, absorbers, no-fly zones and fly heights (paper Sec. II).

Conventions (all lengths in metres, in the scene's local ENU frame, z up from the ground at
``region_lo[2]``):

* ``obstacles`` (buildings) are solids that block line of sight and flight and absorb
  ``absorption_db_per_m`` inside (the tomographic model); ``absorbers`` are solids that only
  absorb (e.g. foliage); ``no_fly_zones`` block flight only. A solid is an axis-aligned
  :class:`Box` or a vertical :class:`~prfi_ros.planning.prisms.Prism` with a polygon
  footprint. A scene made of boxes only keeps the box routines (same numbers as ever); as
  soon as a kind of question involves a prism, every solid it involves is cut into convex
  pieces (:mod:`prfi_ros.planning.convex_pieces`), after overlapping and touching solids
  have been made disjoint (:func:`~prfi_ros.planning.prisms.disjoint_prisms`).
* Ask the scene, not its arrays: :meth:`Scene.absorption_db`, :meth:`Scene.line_of_sight`,
  :meth:`Scene.segments_blocked_flight`, :meth:`Scene.swept_line_of_sight` and the point
  queries below answer for boxes and prisms alike.
* F is the region minus the obstacles' interiors; F̄ (where UAVs may fly) is F between
  ``min_fly_height`` and ``max_fly_height`` minus the no-fly zones. Grid points on an
  obstacle's or no-fly zone's boundary are disabled (closed boxes); trajectories are checked
  against the open interiors (flying along a wall face is allowed).
* An obstacle that stands on the ground is taken to extend below it, so that a link
  between two ground points passes through the buildings between them.

>>> scene = Scene.from_dict({"region": {"min": [0, 0, 0], "max": [50, 50, 30]},
...     "fly_heights": {"min": 5, "max": 30},
...     "buildings": [{"min": [10, 10, 0], "max": [20, 20, 20]}]})
>>> scene.obstacle_index([[15.0, 15.0, 0.0], [30.0, 30.0, 0.0]]).tolist()
[0, -1]
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
import shapely

from prfi_ros.geodetic import GeoPoint
from prfi_ros.planning.convex_pieces import ConvexPieces
from prfi_ros.planning.errors import ConfigError, InvalidMapError
from prfi_ros.planning.geometry import Box, boxes_to_arrays, points_in_boxes
from prfi_ros.planning.prisms import (
    DisjointPrism,
    Prism,
    Solid,
    disjoint_prisms,
    footprint_width_m,
    solid_polygon,
)
from prfi_ros.planning.solid_set import SolidSet, box_set
from prfi_ros.planning.swept import swept_clear
from prfi_ros.planning.voxels import VoxelField, label_values, merge_cells

#: How far below the ground an obstacle standing on the ground is extended (m).
_BELOW_GROUND_M = 1.0

#: Scenes with more solids (boxes included) use the convex pieces' spatial index for all
#: of them; the bundled box scenes (paper city 9, downtown) stay on the box path.
BOX_INDEX_MIN_SOLIDS = 64


@dataclass(frozen=True)
class GridSpec:
    """How the flight grid F̄_G is laid out: ``counts`` points per axis, or a ``spacing`` (m).

    Points sit at ``region_lo + i * spacing`` for ``i = 0 .. count - 1`` (the far edge of the
    region is excluded, as in the paper's 12 × 12 × 8 grid over [0, 100]² × [0, 70]).
    """

    counts: tuple[int, int, int] | None = None
    spacing: tuple[float, float, float] | None = None


@dataclass(frozen=True)
class Scene:
    """A planning scene; see the module docstring for the conventions."""

    region_lo: tuple[float, float, float]
    region_hi: tuple[float, float, float]
    min_fly_height: float
    max_fly_height: float
    obstacles: tuple[Solid, ...] = ()
    absorbers: tuple[Solid, ...] = ()
    no_fly_zones: tuple[Solid, ...] = ()
    grid: GridSpec = field(default_factory=lambda: GridSpec(counts=(12, 12, 8)))
    name: str = "scene"
    frame: str = "map"
    source: str | None = None
    description: str = ""
    #: WGS-84 position of the local ENU point (0, 0, 0), or None (a scene in metres only).
    origin: GeoPoint | None = None

    def __post_init__(self) -> None:
        lo = tuple(float(v) for v in self.region_lo)
        hi = tuple(float(v) for v in self.region_hi)
        object.__setattr__(self, "region_lo", lo)
        object.__setattr__(self, "region_hi", hi)
        object.__setattr__(self, "obstacles", tuple(self.obstacles))
        object.__setattr__(self, "absorbers", tuple(self.absorbers))
        object.__setattr__(self, "no_fly_zones", tuple(self.no_fly_zones))
        if len(lo) != 3 or len(hi) != 3 or not np.all(np.isfinite(lo + hi)):
            raise ConfigError("region", "region 'min' and 'max' must be 3 finite metres each")
        if not all(a < b for a, b in zip(lo, hi, strict=True)):
            raise ConfigError("region", f"region min {lo} must be below max {hi} on every axis")
        zmin, zmax = float(self.min_fly_height), float(self.max_fly_height)
        if not (np.isfinite(zmin) and np.isfinite(zmax)):
            raise ConfigError("fly_heights", "fly heights must be finite")
        if not lo[2] <= zmin < zmax <= hi[2]:
            raise ConfigError(
                "fly_heights",
                f"need region z {lo[2]} <= min {zmin} < max {zmax} <= region top {hi[2]} (m)",
            )
        object.__setattr__(self, "min_fly_height", zmin)
        object.__setattr__(self, "max_fly_height", zmax)
        for kind in ("obstacles", "absorbers", "no_fly_zones"):
            for i, box in enumerate(getattr(self, kind)):
                inside = all(
                    a >= r0 - 1e-9 and b <= r1 + 1e-9
                    for a, b, r0, r1 in zip(box.lo, box.hi, lo, hi, strict=True)
                )
                if not inside:
                    raise ConfigError(
                        f"{_yaml_key(kind)}[{i}]",
                        f"box {box.name or i} {box.lo}..{box.hi} leaves the region {lo}..{hi}",
                    )
        if self.grid.counts is None and self.grid.spacing is None:
            raise ConfigError("flight_grid", "give 'counts' or 'spacing'")

    # ----------------------------------------------------------------- construction
    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str | None = None) -> Scene:
        """Build a scene from a parsed YAML mapping; :class:`ConfigError` names the bad key."""
        from prfi_ros.planning.scene_loader import scene_from_mapping

        return scene_from_mapping(data, source=source)

    @classmethod
    def from_voxels(
        cls,
        voxels: VoxelField,
        min_fly_height: float,
        max_fly_height: float,
        grid: GridSpec | None = None,
        name: str = "voxel_scene",
        frame: str = "map",
        region_lo: Sequence[float] | None = None,
        region_hi: Sequence[float] | None = None,
        origin: GeoPoint | None = None,
    ) -> Scene:
        """Rebuild a scene from a voxel field by merging equal voxels into disjoint boxes.

        The region defaults to the field's extent. Obstacle voxels become obstacle boxes
        (with their absorption), absorbing free voxels become absorbers, and no-fly voxels
        become no-fly boxes.
        """
        ex, ey, ez = voxels.edges()
        r_lo = np.asarray(voxels.origin if region_lo is None else region_lo, dtype=float)
        r_hi = np.asarray(voxels.upper if region_hi is None else region_hi, dtype=float)

        def clipped(cells: list) -> list:
            """Merged boxes cut to the region (a field may overhang it); empty ones dropped."""
            out = []
            for lo, hi, label in cells:
                lo_c, hi_c = np.maximum(lo, r_lo), np.minimum(hi, r_hi)
                if np.all(lo_c < hi_c):
                    out.append((tuple(lo_c.tolist()), tuple(hi_c.tolist()), label))
            return out

        labels, table = label_values(voxels.absorption_db_per_m, voxels.obstacle)
        obstacles: list[Box] = []
        absorbers: list[Box] = []
        for lo, hi, label in clipped(merge_cells(labels, ex, ey, ez)):
            alpha, is_obstacle = table[label - 1]
            if is_obstacle:
                obstacles.append(Box(lo, hi, f"obstacle{len(obstacles)}", float(alpha)))
            else:
                absorbers.append(Box(lo, hi, f"absorber{len(absorbers)}", float(alpha)))
        no_fly = [
            Box(lo, hi, f"no_fly{i}")
            for i, (lo, hi, _) in enumerate(
                clipped(merge_cells(voxels.no_fly.astype(int), ex, ey, ez))
            )
        ]
        return cls(
            region_lo=tuple(r_lo.tolist()),
            region_hi=tuple(r_hi.tolist()),
            min_fly_height=min_fly_height,
            max_fly_height=max_fly_height,
            obstacles=tuple(obstacles),
            absorbers=tuple(absorbers),
            no_fly_zones=tuple(no_fly),
            grid=grid or GridSpec(counts=(12, 12, 8)),
            name=name,
            frame=frame,
            origin=origin,
        )

    def to_voxels(
        self,
        voxel_size: float | Sequence[float],
        origin: Sequence[float] | None = None,
        dims: Sequence[int] | None = None,
    ) -> VoxelField:
        """Rasterise the scene: a voxel takes the value of the solid containing its centre.

        Exact (the round trip through :meth:`from_voxels` gives the same geometry) when
        every box edge lies on a voxel boundary; a polygon prism is approximated by the
        voxels whose centres lie in its open interior. Defaults: origin at the region's
        minimum corner, dims covering the region.
        """
        size = np.broadcast_to(np.asarray(voxel_size, dtype=float), (3,)).copy()
        if not np.all(np.isfinite(size)) or np.any(size <= 0):
            raise InvalidMapError("voxel_size", f"voxel size must be positive, got {voxel_size}")
        o = np.asarray(self.region_lo if origin is None else origin, dtype=float)
        if dims is None:
            extent = np.asarray(self.region_hi) - o
            n = np.ceil(extent / size - 1e-9).astype(int)
        else:
            n = np.asarray(dims, dtype=int)
        absorption = np.zeros(tuple(n))
        obstacle = np.zeros(tuple(n), dtype=bool)
        no_fly = np.zeros(tuple(n), dtype=bool)

        def cell_range(box: Box) -> tuple[slice, ...]:
            lo_i = np.ceil((np.asarray(box.lo) - o) / size - 0.5 + 1e-9).astype(int)
            hi_i = np.floor((np.asarray(box.hi) - o) / size - 0.5 - 1e-9).astype(int) + 1
            lo_i = np.clip(lo_i, 0, n)
            hi_i = np.clip(hi_i, 0, n)
            return tuple(slice(a, b) for a, b in zip(lo_i, hi_i, strict=True))

        lo_s, hi_s, alpha_s, obst_s = self.solid_boxes
        for lo, hi, alpha, obst in zip(lo_s, hi_s, alpha_s, obst_s, strict=True):
            lo = lo.copy()
            lo[2] = max(lo[2], self.region_lo[2])
            sl = cell_range(Box(tuple(lo), tuple(hi)))
            absorption[sl] = alpha
            obstacle[sl] = bool(obst)
        for box in self.no_fly_zones:
            if isinstance(box, Box):
                no_fly[cell_range(box)] = True
        radio, nfz = self._radio_pieces, self._no_fly_pieces
        if (radio is not None and radio.n_pieces) or (nfz is not None and nfz.n_pieces):
            axes = [o[a] + size[a] * (np.arange(n[a]) + 0.5) for a in range(3)]
            centres = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
            if radio is not None and radio.n_pieces:
                idx = radio.containing(centres).reshape(tuple(n))
                inside = idx >= 0
                absorption[inside] = radio.alpha[idx[inside]]
                obstacle[inside] = radio.obstacle[idx[inside]]
            if nfz is not None and nfz.n_pieces:
                no_fly |= (nfz.containing(centres) >= 0).reshape(tuple(n))
        return VoxelField(tuple(o), tuple(size), absorption, obstacle, no_fly)

    # ----------------------------------------------------------------- derived geometry
    def _as_pieces(self, solids: Sequence[Solid]) -> bool:
        """Whether ``solids`` go through convex pieces (spatially indexed): when one is a
        prism, or the scene has more than :data:`BOX_INDEX_MIN_SOLIDS` solids (boxes then
        too; the slab routines of :mod:`.geometry` test every segment against every box)."""
        if any(isinstance(s, Prism) for s in solids):
            return True
        total = len(self.obstacles) + len(self.absorbers) + len(self.no_fly_zones)
        return bool(solids) and total > BOX_INDEX_MIN_SOLIDS

    @cached_property
    def _radio_pieces(self) -> ConvexPieces | None:
        """Obstacles and absorbers as disjoint convex pieces, if any of them is a prism."""
        solids = list(self.obstacles) + list(self.absorbers)
        if not self._as_pieces(solids):
            return None
        flags = [True] * len(self.obstacles) + [False] * len(self.absorbers)
        return self._pieces(solids, flags, ground_extended=flags)

    @cached_property
    def _flight_pieces(self) -> ConvexPieces | None:
        """Obstacles (ground-extended) and no-fly zones as convex pieces, if any is a prism."""
        solids = list(self.obstacles) + list(self.no_fly_zones)
        if not self._as_pieces(solids):
            return None
        if not self.absorbers and not self.no_fly_zones:
            return self._radio_pieces  # the same solids, all obstacles, ground-extended
        ext = [True] * len(self.obstacles) + [False] * len(self.no_fly_zones)
        return self._pieces(solids, [True] * len(solids), ground_extended=ext)

    @cached_property
    def _no_fly_pieces(self) -> ConvexPieces | None:
        """No-fly zones as convex pieces, if any of them is a prism (for voxels)."""
        if not self._as_pieces(self.no_fly_zones):
            return None
        flags = [True] * len(self.no_fly_zones)
        return self._pieces(list(self.no_fly_zones), flags, [False] * len(flags))

    @cached_property
    def _obstacle_tree(self) -> shapely.STRtree | None:
        """An STRtree over the obstacles' footprints, if any obstacle is a prism."""
        if not self._as_pieces(self.obstacles):
            return None
        return shapely.STRtree([solid_polygon(s) for s in self.obstacles])

    def _z_range(self, solids: Sequence[Solid], ground_extended: Sequence[bool]):
        ground = self.region_lo[2]
        z0 = [s.lo[2] for s in solids]
        z0 = [
            ground - _BELOW_GROUND_M if ext and z <= ground + 1e-9 else z
            for z, ext in zip(z0, ground_extended, strict=True)
        ]
        return z0, [s.hi[2] for s in solids]

    def _pieces(
        self, solids: Sequence[Solid], obstacle: Sequence[bool], ground_extended: Sequence[bool]
    ) -> ConvexPieces:
        z0, z1 = self._z_range(solids, ground_extended)
        items = [
            DisjointPrism(solid_polygon(s), a, b, s.absorption_db_per_m, bool(ob))
            for s, a, b, ob in zip(solids, z0, z1, obstacle, strict=True)
        ]
        parts = disjoint_prisms(items)
        return ConvexPieces.from_prisms(
            [d.polygon for d in parts],
            [d.z0 for d in parts],
            [d.z1 for d in parts],
            [d.alpha for d in parts],
            [d.obstacle for d in parts],
            [d.top_closed for d in parts],
            [d.owned for d in parts],
        )

    @cached_property
    def solid_boxes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Disjoint radio boxes ``(lo, hi, absorption dB/m, is_obstacle)`` as arrays.

        Overlapping obstacles and absorbers are decomposed (absorption: the maximum of the
        covering boxes; obstacle: any). Obstacles standing on the ground extend below it.
        Empty when an obstacle or absorber is a prism: the boxes are then convex pieces too.
        """
        if self._radio_pieces is not None:
            return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros(0, dtype=bool)
        boxes = list(self.obstacles) + list(self.absorbers)
        n_obst = len(self.obstacles)
        lo, hi = boxes_to_arrays(boxes)
        alpha = np.array([b.absorption_db_per_m for b in boxes], dtype=float)
        is_obst = np.arange(len(boxes)) < n_obst
        if len(boxes) > 1 and _any_overlap(lo, hi):
            lo, hi, alpha, is_obst = _decompose(lo, hi, alpha, is_obst)
        lo = lo.copy()
        on_ground = lo[:, 2] <= self.region_lo[2] + 1e-9
        lo[on_ground, 2] = self.region_lo[2] - _BELOW_GROUND_M
        return lo, hi, alpha, is_obst

    def _boxes_only(self, pieces: ConvexPieces | None, what: str, use: str) -> None:
        if pieces is not None:
            raise TypeError(
                f"scene {self.name!r} has polygon prisms: {what} holds its boxes "
                f"only; use Scene.{use}"
            )

    @cached_property
    def obstacle_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """Obstacle boxes ``(lo, hi)`` (ground-extended); box-only scenes."""
        self._boxes_only(self._radio_pieces, "obstacle_arrays", "line_of_sight")
        lo, hi, _, obst = self.solid_boxes
        return lo[obst], hi[obst]

    @cached_property
    def los_block_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """Boxes that break line of sight: obstacles and every absorbing region (box scenes)."""
        self._boxes_only(self._radio_pieces, "los_block_arrays", "line_of_sight")
        lo, hi, alpha, obst = self.solid_boxes
        keep = obst | (alpha > 0)
        return lo[keep], hi[keep]

    @cached_property
    def flight_block_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """Boxes a UAV may not enter: obstacles (ground-extended) and no-fly zones (box scenes)."""
        self._boxes_only(self._flight_pieces, "flight_block_arrays", "segments_blocked_flight")
        lo_o, hi_o = self.obstacle_arrays
        lo_n, hi_n = boxes_to_arrays(self.no_fly_zones)
        return np.vstack([lo_o, lo_n]), np.vstack([hi_o, hi_n])

    @cached_property
    def radio_solids(self) -> SolidSet:
        """Absorbing solids (dB/m > 0) for the tomographic line integral."""
        pieces = self._radio_pieces
        if pieces is not None:
            return SolidSet(
                np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), pieces.subset(pieces.alpha > 0)
            )
        lo, hi, alpha, _ = self.solid_boxes
        keep = alpha > 0
        return box_set(lo[keep], hi[keep], alpha[keep])

    @cached_property
    def los_solids(self) -> SolidSet:
        """Solids that break line of sight: obstacles and every absorbing region."""
        pieces = self._radio_pieces
        if pieces is not None:
            keep = pieces.obstacle | (pieces.alpha > 0)
            return SolidSet(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), pieces.subset(keep))
        return box_set(*self.los_block_arrays)

    @cached_property
    def flight_solids(self) -> SolidSet:
        """Solids a UAV may not enter: obstacles (ground-extended) and no-fly zones."""
        if self._flight_pieces is not None:
            return SolidSet(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), self._flight_pieces)
        return box_set(*self.flight_block_arrays)

    def build_solid_sets(self) -> None:
        """Build the scene's solid sets and footprint index now (line of sight, absorption,
        flight, the obstacles' STRtree), as the first query would: preparation calls this
        so that no plan pays it (Helsinki, 446 polygon prisms: 0.08 s CPU, 0.1-0.3 s wall)."""
        _ = self.radio_solids, self.los_solids, self.flight_solids, self._obstacle_tree

    @property
    def tallest_obstacle_m(self) -> float:
        """Height (m, z coordinate) of the highest obstacle top; the ground if none."""
        if not self.obstacles:
            return self.region_lo[2]
        return max(b.hi[2] for b in self.obstacles)

    @cached_property
    def smallest_feature_m(self) -> float:
        """Smallest size (m) of any obstacle or no-fly zone (inf if there are none).

        A box's shortest edge; a prism's height or footprint width (the diameter of the
        largest circle inside the footprint, :func:`~prfi_ros.planning.prisms.footprint_width_m`),
        whichever is smaller.
        """
        sizes = [
            min(footprint_width_m(b.polygon), b.z_hi - b.z_lo)
            if isinstance(b, Prism)
            else min(b.size)
            for b in self.obstacles + self.no_fly_zones
        ]
        return min(sizes) if sizes else float("inf")

    # ----------------------------------------------------------------- segment queries
    def absorption_db(self, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Total absorption (dB) along each segment p[i]–q[i]: Σ dB/m × chord length (m)."""
        return self.radio_solids.line_integral(p, q)

    def line_of_sight(self, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Whether each segment p[i]–q[i] avoids every obstacle and absorber interior."""
        return ~self.los_solids.blocked(p, q)

    def segments_blocked_flight(self, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Whether each flight segment p[i]–q[i] enters an obstacle or no-fly interior."""
        return self.flight_solids.blocked(p, q)

    def swept_line_of_sight(
        self, p0: np.ndarray, p1: np.ndarray, q0: np.ndarray, q1: np.ndarray, max_depth: int = 10
    ) -> np.ndarray:
        """Whether the link p(s)–q(s) keeps line of sight for all s ∈ [0, 1] (sound).

        p moves straight from ``p0`` to ``p1``, q from ``q0`` to ``q1`` (each (E,3)); see
        :func:`prfi_ros.planning.swept.swept_clear`.
        """
        return swept_clear(p0, p1, q0, q1, self.los_solids, max_depth)

    # ----------------------------------------------------------------- point queries
    def in_region(self, points: np.ndarray) -> np.ndarray:
        """Whether each (N,3) point lies in the closed region S."""
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        return np.all((pts >= self.region_lo) & (pts <= self.region_hi), axis=1)

    def obstacle_index(self, points: np.ndarray) -> np.ndarray:
        """Index into ``obstacles`` of the obstacle whose interior holds each point, or -1.

        Obstacles standing on the ground also hold ground-level points of their footprint.
        A point on the shared wall of two touching prisms (inside their union) gets one of
        the two.
        """
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        if not self.obstacles:
            return np.full(pts.shape[0], -1)
        tree = self._obstacle_tree
        if tree is not None:
            return self._prism_obstacle_index(tree, pts)
        lo, hi = boxes_to_arrays(self.obstacles)
        lo = lo.copy()
        lo[lo[:, 2] <= self.region_lo[2] + 1e-9, 2] = self.region_lo[2] - _BELOW_GROUND_M
        inside = points_in_boxes(pts, lo, hi, closed=False)
        return np.where(inside.any(axis=1), inside.argmax(axis=1), -1)

    def _prism_obstacle_index(self, tree: shapely.STRtree, pts: np.ndarray) -> np.ndarray:
        n_obst = len(self.obstacles)
        out = np.full(pts.shape[0], n_obst)
        z0, z1 = self._z_range(self.obstacles, [True] * n_obst)
        z0, z1 = np.asarray(z0), np.asarray(z1)
        k, j = tree.query(shapely.points(pts[:, :2]), predicate="intersects")
        open_z = (pts[k, 2] > z0[j]) & (pts[k, 2] < z1[j])
        polys = np.asarray(tree.geometries)
        inside = open_z & shapely.contains_xy(polys[j], pts[k, 0], pts[k, 1])
        np.minimum.at(out, k[inside], j[inside])  # the first obstacle holding the point
        out[out == n_obst] = -1
        # a point on the shared wall of touching obstacles lies inside their union
        miss = np.nonzero(out < 0)[0]
        radio = self._radio_pieces
        if miss.size and radio is not None:
            union = radio.containing(pts[miss])
            held = miss[(union >= 0) & radio.obstacle[np.maximum(union, 0)]]
            for i in held:
                cand = j[(k == i) & (pts[i, 2] >= z0[j]) & (pts[i, 2] <= z1[j])]
                out[i] = int(cand.min()) if cand.size else -1
        return out

    def no_fly_index(self, points: np.ndarray) -> np.ndarray:
        """Index into ``no_fly_zones`` of a zone whose interior holds each point, or -1.

        A zone standing on the ground also holds every point below its footprint (the
        relays take off from there straight into it).
        """
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        out = np.full(pts.shape[0], -1)
        for i in reversed(range(len(self.no_fly_zones))):
            zone = self.no_fly_zones[i]
            z_lo = -np.inf if zone.lo[2] <= self.region_lo[2] + 1e-9 else zone.lo[2]
            z_ok = (pts[:, 2] > z_lo) & (pts[:, 2] < zone.hi[2])
            if isinstance(zone, Prism):
                flat = shapely.contains_xy(zone.polygon, pts[:, 0], pts[:, 1])
            else:
                flat = np.all((pts[:, :2] > zone.lo[:2]) & (pts[:, :2] < zone.hi[:2]), axis=1)
            out[z_ok & flat] = i
        return out

    def in_flight_region(self, points: np.ndarray, closed_obstacles: bool = False) -> np.ndarray:
        """Whether each (N,3) point is in F̄: region, fly heights, outside obstacles/no-fly.

        Obstacles and no-fly zones are open sets unless ``closed_obstacles`` (used to
        disable grid points on their boundaries).
        """
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        ok = self.in_region(pts)
        ok &= (pts[:, 2] >= self.min_fly_height - 1e-9) & (pts[:, 2] <= self.max_fly_height + 1e-9)
        solids = self.flight_solids
        if not solids.empty:
            ok &= ~solids.contains(pts, closed=closed_obstacles)
        return ok

    def in_free_space(self, points: np.ndarray) -> np.ndarray:
        """Whether each point is in the region and outside obstacle and no-fly interiors.

        This is what a UAV must satisfy during take-off, before it first reaches F̄.
        """
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        ok = self.in_region(pts)
        solids = self.flight_solids
        if not solids.empty:
            ok &= ~solids.contains(pts, closed=False)
        return ok


def _yaml_key(kind: str) -> str:
    return {"obstacles": "buildings", "absorbers": "absorbers", "no_fly_zones": "no_fly_zones"}[
        kind
    ]


def _any_overlap(lo: np.ndarray, hi: np.ndarray) -> bool:
    overlap = np.all((lo[:, None, :] < hi[None, :, :]) & (lo[None, :, :] < hi[:, None, :]), axis=2)
    np.fill_diagonal(overlap, False)
    return bool(overlap.any())


def _decompose(
    lo: np.ndarray, hi: np.ndarray, alpha: np.ndarray, is_obst: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Split overlapping boxes into disjoint ones on the grid of all their coordinates."""
    edges = [np.unique(np.concatenate([lo[:, a], hi[:, a]])) for a in range(3)]
    shape = tuple(e.size - 1 for e in edges)
    a_field = np.zeros(shape)
    o_field = np.zeros(shape, dtype=bool)
    covered = np.zeros(shape, dtype=bool)
    for b in range(lo.shape[0]):
        sl = tuple(
            slice(np.searchsorted(edges[a], lo[b, a]), np.searchsorted(edges[a], hi[b, a]))
            for a in range(3)
        )
        a_field[sl] = np.maximum(a_field[sl], alpha[b])
        o_field[sl] |= bool(is_obst[b])
        covered[sl] = True
    # label 0 is background: shift values so that covered cells are never background
    labels, table = label_values(a_field + 1.0, o_field.astype(float))
    labels[~covered] = 0
    out = merge_cells(labels, *edges)
    new_lo = np.array([b[0] for b in out], dtype=float).reshape(-1, 3)
    new_hi = np.array([b[1] for b in out], dtype=float).reshape(-1, 3)
    new_alpha = np.array([table[b[2] - 1][0] - 1.0 for b in out], dtype=float)
    new_obst = np.array([bool(table[b[2] - 1][1]) for b in out], dtype=bool)
    return new_lo, new_hi, new_alpha, new_obst
