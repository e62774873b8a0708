"""Vertical prisms with polygon footprints, and their union into disjoint solids.

A :class:`Prism` is a polygon footprint (outer ring and optional holes, local x–y metres)
extruded from ``z_lo`` to ``z_hi`` (m). It is the general building, absorber or no-fly zone
of a scene; an axis-aligned :class:`~prfi_ros.planning.geometry.Box` is the special case
that keeps its own fast path.

Overlapping and touching solids: OpenStreetMap footprints share walls and overlap. Before
any query, :func:`disjoint_prisms` rewrites a set of prisms into disjoint ones with the same
union: footprints that touch or overlap are overlaid (the faces of their planar
arrangement), each face takes the z-profile of the prisms above it (absorption: the maximum
of the covering prisms, the same rule as for overlapping boxes; obstacle: any), and faces
with equal profiles are merged back into one polygon. So absorption is never counted twice,
and a shared wall between two buildings of the same height is inside the merged solid (a
link along it is blocked). Where two touching solids differ (say heights 20 and 40 m), the
wall between them stays a face of both, as between touching boxes.

>>> p = Prism(((0, 0), (10, 0), (10, 10), (0, 10)), 0.0, 20.0, name="b0")
>>> p.lo, p.hi, round(footprint_width_m(p.polygon), 1)
((0.0, 0.0, 0.0), (10.0, 10.0, 20.0), 10.0)
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import shapely
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from prfi_ros.planning.config_paths import shown
from prfi_ros.planning.errors import ConfigError
from prfi_ros.planning.geometry import Box

Ring = tuple[tuple[float, float], ...]


def _ring(points: Sequence[Sequence[float]], key: str) -> Ring:
    """A ring of finite (x, y) pairs; a repeated closing vertex and repeats are dropped."""
    out: list[tuple[float, float]] = []
    for i, pt in enumerate(points):
        if len(pt) != 2:
            raise ConfigError(f"{key}[{i}]", f"expected [x, y] in metres, got {shown(pt)}")
        xy = (float(pt[0]), float(pt[1]))
        if not all(np.isfinite(xy)):
            raise ConfigError(f"{key}[{i}]", f"coordinates must be finite, got {shown(pt)}")
        if not out or xy != out[-1]:
            out.append(xy)
    if len(out) > 1 and out[0] == out[-1]:
        out.pop()
    if len(out) < 3:
        raise ConfigError(key, f"a ring needs at least 3 distinct vertices, got {len(out)}")
    return tuple(out)


def footprint_polygon(
    footprint: Sequence[Sequence[float]], holes: Sequence[Sequence[Sequence[float]]], key: str
) -> tuple[Ring, tuple[Ring, ...], shapely.Polygon]:
    """Check a footprint and its holes; :class:`ConfigError` names the bad ring's key.

    ``key`` is the dotted key of the solid (e.g. ``buildings[3]``). Returns the cleaned
    outer ring, holes and the shapely polygon.
    """
    shell = _ring(footprint, f"{key}.footprint")
    inner = tuple(_ring(h, f"{key}.holes[{i}]") for i, h in enumerate(holes))
    outer = shapely.Polygon(shell)
    if not outer.is_valid or outer.area <= 0:
        raise ConfigError(
            f"{key}.footprint",
            f"not a simple polygon ({shapely.is_valid_reason(outer)}, area {outer.area:g} m²)",
        )
    for i, h in enumerate(inner):
        alone = shapely.Polygon(h)
        with_shell = shapely.Polygon(shell, [h])
        if not alone.is_valid or alone.area <= 0 or not with_shell.is_valid:
            why = shapely.is_valid_reason(alone if not alone.is_valid else with_shell)
            raise ConfigError(f"{key}.holes[{i}]", f"not a hole inside the footprint ({why})")
    poly = shapely.Polygon(shell, inner)
    if not poly.is_valid:
        raise ConfigError(f"{key}.holes", f"holes overlap ({shapely.is_valid_reason(poly)})")
    return shell, inner, shapely.normalize(poly)


@dataclass(frozen=True)
class Prism:
    """A vertical prism: polygon ``footprint`` (x–y m) with ``holes``, from ``z_lo`` to ``z_hi``.

    ``absorption_db_per_m`` as for :class:`~prfi_ros.planning.geometry.Box`. Rings are lists
    of (x, y) vertices in either winding, not repeated at the end.
    """

    footprint: Ring
    z_lo: float
    z_hi: float
    holes: tuple[Ring, ...] = ()
    name: str = ""
    absorption_db_per_m: float = 0.0

    def __post_init__(self) -> None:
        field = self.name or "prism"
        shell, inner, _ = footprint_polygon(self.footprint, self.holes, field)
        object.__setattr__(self, "footprint", shell)
        object.__setattr__(self, "holes", inner)
        z_lo, z_hi = float(self.z_lo), float(self.z_hi)
        if not (np.isfinite(z_lo) and np.isfinite(z_hi)) or not z_lo < z_hi:
            raise ConfigError(
                field, f"prism z range must be finite with bottom < top, got {z_lo}..{z_hi}"
            )
        object.__setattr__(self, "z_lo", z_lo)
        object.__setattr__(self, "z_hi", z_hi)
        if not np.isfinite(self.absorption_db_per_m) or self.absorption_db_per_m < 0:
            raise ConfigError(
                field, f"absorption must be finite and >= 0 dB/m, got {self.absorption_db_per_m}"
            )

    @cached_property
    def polygon(self) -> shapely.Polygon:
        """The footprint as a shapely polygon (x–y metres)."""
        return shapely.normalize(shapely.Polygon(self.footprint, self.holes))

    @property
    def lo(self) -> tuple[float, float, float]:
        """Minimum corner (m) of the bounding box."""
        x0, y0, _, _ = self.polygon.bounds
        return (float(x0), float(y0), self.z_lo)

    @property
    def hi(self) -> tuple[float, float, float]:
        """Maximum corner (m) of the bounding box."""
        _, _, x1, y1 = self.polygon.bounds
        return (float(x1), float(y1), self.z_hi)

    @property
    def size(self) -> tuple[float, float, float]:
        """Edge lengths (m) of the bounding box along x, y and z."""
        return tuple(b - a for a, b in zip(self.lo, self.hi, strict=True))  # type: ignore[return-value]

    def contains(self, points: np.ndarray, closed: bool = False) -> np.ndarray:
        """Whether each of the (N,3) ``points`` lies inside the prism (open unless ``closed``)."""
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        x, y, z = pts[:, 0], pts[:, 1], pts[:, 2]
        if closed:
            flat = shapely.intersects_xy(self.polygon, x, y)
            return flat & (z >= self.z_lo) & (z <= self.z_hi)
        flat = shapely.contains_xy(self.polygon, x, y)
        return flat & (z > self.z_lo) & (z < self.z_hi)


#: A solid of a scene: an axis-aligned box (fast path) or a polygon prism.
Solid = Box | Prism


def box_polygon(box: Box) -> shapely.Polygon:
    """The footprint of a box as a polygon."""
    (x0, y0, _), (x1, y1, _) = box.lo, box.hi
    return shapely.box(x0, y0, x1, y1)


def solid_polygon(solid: Solid) -> shapely.Polygon:
    """The footprint polygon of a box or a prism."""
    return solid.polygon if isinstance(solid, Prism) else box_polygon(solid)


def footprint_width_m(polygon: shapely.Polygon) -> float:
    """Width (m) of a footprint: the diameter of its largest inscribed circle.

    For a rectangle this is its shorter side; for an L it is about the width of an arm.
    Unlike the shortest edge, it is not fooled by the many short edges of a noisy OSM ring.
    Computed to 1 % of the footprint's size (shapely's ``maximum_inscribed_circle``).
    """
    x0, y0, x1, y1 = polygon.bounds
    tol = 0.01 * max(x1 - x0, y1 - y0)
    return 2.0 * float(shapely.maximum_inscribed_circle(polygon, tol).length)


@dataclass(frozen=True)
class DisjointPrism:
    """A piece of the union of some prisms: footprint × (z0, z1), absorption, obstacle.

    ``top_closed``: another piece of the same footprint stands right on top (the roof is
    inside the union); ``owned``: walls shared with a neighbouring piece that this one owns
    (edges as ``frozenset({(x0, y0), (x1, y1)})``), see
    :func:`~prfi_ros.planning.convex_pieces.convex_parts`.
    """

    polygon: shapely.Polygon
    z0: float
    z1: float
    alpha: float
    obstacle: bool
    top_closed: bool = False
    owned: frozenset = frozenset()


def _explode(geom: shapely.Geometry) -> list[shapely.Polygon]:
    return [g for g in shapely.get_parts(geom) if isinstance(g, shapely.Polygon) and g.area > 0]


def _label(members: Sequence[DisjointPrism], a: float, b: float) -> tuple[float, bool] | None:
    """(max absorption, any obstacle) of the members covering the slab (a, b), or None."""
    cover = [m for m in members if m.z0 <= a and m.z1 >= b]
    if not cover:
        return None
    return max(m.alpha for m in cover), any(m.obstacle for m in cover)


def _profile(members: Sequence[DisjointPrism]) -> tuple[tuple[float, float, float, bool], ...]:
    """The canonical z-profile over a face covered by ``members``: (z0, z1, alpha, obstacle)."""
    zs = np.unique([v for m in members for v in (m.z0, m.z1)])
    out: list[list] = []
    for a, b in itertools.pairwise(zs):
        label = _label(members, a, b)
        if label is None:
            continue
        if out and out[-1][1] == a and (out[-1][2], out[-1][3]) == label:
            out[-1][1] = float(b)
        else:
            out.append([float(a), float(b), *label])
    return tuple(tuple(x) for x in out)  # type: ignore[misc]


def _stack(polygon: shapely.Polygon, profile) -> list[DisjointPrism]:
    out = []
    for i, (z0, z1, alpha, obst) in enumerate(profile):
        on_top = i + 1 < len(profile) and profile[i + 1][0] == z1
        out.append(DisjointPrism(polygon, z0, z1, alpha, obst, on_top))
    return out


def _ring_edges(poly: shapely.Polygon) -> list[frozenset]:
    out = []
    for ring in [poly.exterior, *poly.interiors]:
        xy = [tuple(map(float, c)) for c in ring.coords]
        out.extend(frozenset((a, b)) for a, b in itertools.pairwise(xy) if a != b)
    return out


def _overlay(group: Sequence[DisjointPrism]) -> list[DisjointPrism]:
    """Disjoint pieces of a group of touching prisms whose z-profiles differ.

    The atoms are the faces of the footprints' planar arrangement cut at every bottom and
    top of the group (slabs). A wall shared by two faces that are both solid in a slab is
    inside the union: it is owned (closed) by the face of lower index. Slabs of a face with
    the same label and the same solid neighbours are merged back into one piece.
    """
    lines = shapely.union_all([shapely.boundary(m.polygon) for m in group])
    faces, covers = [], []
    for face in _explode(shapely.polygonize(shapely.get_parts(lines))):
        pt = shapely.point_on_surface(face)
        cover = [m for m in group if shapely.contains(m.polygon, pt)]
        if cover:
            faces.append(face)
            covers.append(cover)
    zs = np.unique([v for m in group for v in (m.z0, m.z1)])
    slabs = list(itertools.pairwise(zs.tolist()))
    labels = [[_label(c, a, b) for a, b in slabs] for c in covers]
    edge_faces: dict[frozenset, list[int]] = {}
    for f, face in enumerate(faces):
        for e in _ring_edges(face):
            edge_faces.setdefault(e, []).append(f)
    neighbours: list[dict[frozenset, int]] = [{} for _ in faces]
    for e, fs in edge_faces.items():
        if len(fs) == 2:
            neighbours[fs[0]][e] = fs[1]
            neighbours[fs[1]][e] = fs[0]
    out: list[DisjointPrism] = []
    for f, face in enumerate(faces):
        nbrs = neighbours[f]
        keys = [
            None
            if labels[f][s] is None
            else (labels[f][s], tuple(labels[g][s] is not None for g in nbrs.values()))
            for s in range(len(slabs))
        ]
        s = 0
        while s < len(slabs):
            if keys[s] is None:
                s += 1
                continue
            e = s
            while e + 1 < len(slabs) and keys[e + 1] == keys[s]:
                e += 1
            out.append(_run(face, f, nbrs, labels, slabs, s, e + 1))
            s = e + 1
    return out


def _run(face, f, nbrs, labels, slabs, s0: int, s1: int) -> DisjointPrism:
    """The piece of face ``f`` over slabs ``s0 .. s1 - 1`` (one label, same neighbours)."""
    alpha, obst = labels[f][s0]
    owned = frozenset(e for e, g in nbrs.items() if f < g and labels[g][s0] is not None)
    top_closed = s1 < len(slabs) and labels[f][s1] is not None
    return DisjointPrism(face, slabs[s0][0], slabs[s1 - 1][1], alpha, obst, top_closed, owned)


def disjoint_prisms(items: Sequence[DisjointPrism]) -> list[DisjointPrism]:
    """Rewrite prisms into disjoint ones with the same union (see the module docstring)."""
    items = list(items)
    if len(items) < 2:
        return items
    polys = np.array([m.polygon for m in items], dtype=object)
    tree = shapely.STRtree(polys)
    a, b = tree.query(polys, predicate="intersects")
    n = len(items)
    graph = coo_matrix((np.ones(a.size), (a, b)), shape=(n, n))
    n_comp, label = connected_components(graph, directed=False)
    out: list[DisjointPrism] = []
    for c in range(n_comp):
        idx = np.nonzero(label == c)[0]
        group = [items[i] for i in idx]
        if len(group) == 1:
            out.append(group[0])
            continue
        profiles = {_profile([m]) for m in group}
        if len(profiles) == 1:
            (profile,) = profiles
            union = shapely.union_all([m.polygon for m in group])
            for poly in _explode(union):
                out.extend(_stack(poly, profile))
            continue
        out.extend(_overlay(group))
    return out
