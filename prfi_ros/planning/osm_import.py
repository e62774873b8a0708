"""Import building footprints from OpenStreetMap (PBF/XML) or GeoJSON into a prism scene.

The result is a scene mapping in the prism YAML (docs/PLANNING.md, "Polygon prisms"): a
geodetic ``origin`` and buildings as polygon footprints in local ENU metres, each with a
``height`` (top above the ground) and, for OSM ``min_height``, a ``base``.

Decisions (all overridable through :class:`ImportOptions`):

* **Which features.** OSM: every closed way or multipolygon relation with a ``building`` tag
  other than ``no`` (``building:part`` outlines are not read: the building's own outline
  covers them). GeoJSON: every Polygon/MultiPolygon feature, unless its ``building``
  property is ``no``.
* **Height** (m): ``height`` (units parsed: ``12``, ``12.5``, ``12 m``, ``40 ft``; a list
  ``12;15`` takes its largest value), else ``building:levels`` × ``level_height_m`` (3 m),
  else ``default_height_m`` (10 m). ``min_height`` (else ``building:min_level`` × level
  height) is the base. An unreadable tag (``height=abc``) falls back to the next source and
  is reported as a warning naming the feature.
* **Origin**: the south-west corner of the region (``alt`` 0 m AMSL unless given): the
  ``--bbox``'s south-west corner when there is one, else the buildings' south-west corner
  moved ``margin_m`` further south and west. So the region starts at (0, 0, 0) like the
  paper city. An explicit origin is used as given (the region may then reach below 0).
* **Region**: the bbox (its ENU bounds) when given, else the buildings' bounds plus
  ``margin_m`` (20 m) on every side; z from 0 to the top fly height.
* **Fly heights**: ``min_fly_height_m`` (10 m, the paper's) to
  max(``max_fly_height_m`` (70 m, the paper's), tallest top + ``fly_margin_m`` (10 m)).
* **Flight grid**: the paper's spacing, 100/12 × 100/12 × 70/8 m.
* **Geometry**: footprints are made valid (shapely ``make_valid``), simplified by at most
  ``simplify_m`` (0.1 m Hausdorff distance; 0 keeps every vertex), snapped to a 1 cm grid,
  oriented (outer rings counter-clockwise, holes clockwise) and split into one entry per
  outer ring (a multipolygon gives ``relation/N#1``, ``#2``, ...). Parts smaller than
  ``min_area_m2`` (1 m²) after clipping are dropped.

Projection: WGS-84 to local ENU at the origin with pymap3d (the up component, under 0.1 m
across 1 km, is dropped: footprints lie on the ground plane).
OSM data is ODbL: "© OpenStreetMap contributors" must travel with what is made from it.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from prfi_ros.planning.errors import ConfigError

#: The paper's flight-grid spacing (m): 12 × 12 × 8 points over 100 × 100 × 70 m.
PAPER_SPACING_M: tuple[float, float, float] = (100.0 / 12.0, 100.0 / 12.0, 70.0 / 8.0)

#: Attribution that must travel with anything made from OSM data (ODbL).
OSM_ATTRIBUTION = "© OpenStreetMap contributors, ODbL (https://www.openstreetmap.org/copyright)"

_OSM_SUFFIXES = (".osm.pbf", ".pbf", ".osm", ".osm.gz", ".osm.bz2", ".xml", ".osc")
_GEOJSON_SUFFIXES = (".geojson", ".json")
_FEET_M = 0.3048
_GRID_M = 0.01


class OsmImportError(ConfigError):
    """An input file that cannot be imported; ``field`` names the file (and the feature)."""


@dataclass(frozen=True)
class ImportOptions:
    """How :func:`import_buildings` turns footprints into a scene (lengths in metres)."""

    default_height_m: float = 10.0
    level_height_m: float = 3.0
    bbox: tuple[float, float, float, float] | None = None  # south, west, north, east (deg)
    origin: tuple[float, float, float] | None = None  # lat (deg), lon (deg), alt (m AMSL)
    alt_m: float = 0.0
    margin_m: float = 20.0
    simplify_m: float = 0.1
    min_area_m2: float = 1.0
    min_fly_height_m: float = 10.0
    max_fly_height_m: float = 70.0
    fly_margin_m: float = 10.0
    spacing_m: tuple[float, float, float] = PAPER_SPACING_M
    absorption_db_per_m: float = 1.0
    name: str = "imported"

    def __post_init__(self) -> None:
        positive = {
            "default_height_m": self.default_height_m,
            "level_height_m": self.level_height_m,
            "max_fly_height_m": self.max_fly_height_m,
        }
        non_negative = {
            "margin_m": self.margin_m,
            "simplify_m": self.simplify_m,
            "min_area_m2": self.min_area_m2,
            "min_fly_height_m": self.min_fly_height_m,
            "fly_margin_m": self.fly_margin_m,
            "absorption_db_per_m": self.absorption_db_per_m,
        }
        for key, value in {**positive, **non_negative}.items():
            if not math.isfinite(value) or value < 0 or (key in positive and value == 0):
                kind = "positive" if key in positive else ">= 0"
                raise ConfigError(key, f"must be a finite number {kind}, got {value}")
        if len(self.spacing_m) != 3 or not all(math.isfinite(s) and s > 0 for s in self.spacing_m):
            raise ConfigError("spacing_m", f"expected 3 positive metres, got {self.spacing_m}")
        if self.min_fly_height_m >= self.max_fly_height_m:
            raise ConfigError("min_fly_height_m", "must be below max_fly_height_m")
        if self.bbox is not None:
            check_bbox(self.bbox)
        if self.origin is not None:
            lat, lon, alt = self.origin
            if not (-90 <= lat <= 90 and -180 <= lon <= 180 and math.isfinite(alt)):
                raise ConfigError("origin", f"expected lat, lon (deg), alt (m), got {self.origin}")


def check_bbox(bbox: Sequence[float]) -> tuple[float, float, float, float]:
    """Return ``bbox`` (south, west, north, east in degrees) or raise naming the fault."""
    if len(bbox) != 4 or not all(math.isfinite(v) for v in bbox):
        raise ConfigError("bbox", f"expected SOUTH,WEST,NORTH,EAST in degrees, got {bbox}")
    south, west, north, east = (float(v) for v in bbox)
    if not (-90 <= south < north <= 90):
        raise ConfigError("bbox", f"need -90 <= south {south} < north {north} <= 90 (deg)")
    if not (-180 <= west < east <= 180):
        raise ConfigError("bbox", f"need -180 <= west {west} < east {east} <= 180 (deg)")
    return south, west, north, east


@dataclass(frozen=True)
class Feature:
    """One building read from a file: its name, tags and (Multi)Polygon in lon/lat degrees."""

    name: str
    tags: Mapping[str, str]
    geometry: Any  # shapely Polygon or MultiPolygon, x = lon, y = lat


@dataclass
class ImportResult:
    """A scene mapping (ready for YAML) and what the import decided on the way."""

    scene: dict[str, Any]
    source: str
    features_read: int
    warnings: list[str] = field(default_factory=list)

    @property
    def buildings(self) -> list[dict[str, Any]]:
        """The scene's building entries."""
        return self.scene["buildings"]


# ----------------------------------------------------------------------------- height tags
_NUMBER_UNIT = re.compile(
    r"^\s*([-+]?\d+(?:[.,]\d+)?|[-+]?\.\d+)\s*(m|meters?|metres?|ft|feet|')?\s*$"
)


def parse_length_m(value: Any) -> float:
    """A length tag in metres: ``12``, ``12.5``, ``12,5``, ``12 m``, ``40 ft``, ``40'``.

    A ``;``-separated list (OSM's multiple values) gives its largest entry. Raises
    ``ValueError`` naming the value when it is not a finite, non-negative length.
    """
    if isinstance(value, bool):
        raise ValueError(f"not a length: {value!r}")
    if isinstance(value, int | float):
        parts = [float(value)]
    else:
        parts = []
        for text in str(value).split(";"):
            match = _NUMBER_UNIT.match(text)
            if not match:
                raise ValueError(f"not a length: {value!r}")
            number = float(match.group(1).replace(",", "."))
            unit = match.group(2) or "m"
            parts.append(number * (_FEET_M if unit in ("ft", "feet", "'") else 1.0))
    best = max(parts)
    if not math.isfinite(best) or best < 0:
        raise ValueError(f"not a non-negative length: {value!r}")
    return best


def parse_levels(value: Any) -> float:
    """A ``building:levels`` count (``3``, ``3.5``, ``3;4`` gives 4); ``ValueError`` if odd."""
    if isinstance(value, bool):
        raise ValueError(f"not a number of levels: {value!r}")
    try:
        parts = [float(str(v).strip()) for v in str(value).split(";")]
    except ValueError:
        raise ValueError(f"not a number of levels: {value!r}") from None
    best = max(parts)
    if not math.isfinite(best) or best < 0:
        raise ValueError(f"not a non-negative number of levels: {value!r}")
    return best


def building_heights(
    tags: Mapping[str, Any], options: ImportOptions, warnings: list[str], name: str
) -> tuple[float, float, str]:
    """(base, top, how) in metres above ground from a feature's tags (module docstring)."""

    def tag(key: str, parse: Any) -> float | None:
        if key not in tags or tags[key] in (None, ""):
            return None
        try:
            return parse(tags[key])
        except ValueError as exc:
            warnings.append(f"{name}: {key}={tags[key]!r} ignored ({exc})")
            return None

    base = tag("min_height", parse_length_m)
    if base is None:
        min_level = tag("building:min_level", parse_levels)
        base = 0.0 if min_level is None else min_level * options.level_height_m
    top, how = tag("height", parse_length_m), "height"
    if top is None:
        levels, how = tag("building:levels", parse_levels), "building:levels"
        if levels is not None and levels > 0:
            top = levels * options.level_height_m
    if top is None:
        top, how = base + options.default_height_m, "default"
    if top <= base:
        warnings.append(
            f"{name}: top {top:g} m not above base {base:g} m; using base + "
            f"{options.default_height_m:g} m"
        )
        top, how = base + options.default_height_m, "default"
    return base, top, how


# ----------------------------------------------------------------------------- reading
def read_features(path: str | Path) -> list[Feature]:
    """Buildings of an OSM (PBF/XML) or GeoJSON file; :class:`OsmImportError` names faults."""
    path = Path(path)
    if not path.is_file():
        raise OsmImportError(str(path), "no such file")
    if path.stat().st_size == 0:
        raise OsmImportError(str(path), "the file is empty")
    name = path.name.lower()
    if name.endswith(_GEOJSON_SUFFIXES):
        return _read_geojson(path)
    if name.endswith(_OSM_SUFFIXES):
        return _read_osm(path)
    raise OsmImportError(
        str(path),
        f"unknown file type (expected {', '.join(_OSM_SUFFIXES + _GEOJSON_SUFFIXES)})",
    )


def _read_osm(path: Path) -> list[Feature]:
    import osmium
    import shapely

    wkb = osmium.geom.WKBFactory()
    features: list[Feature] = []
    problems: list[str] = []

    class _Buildings(osmium.SimpleHandler):
        def area(self, area: Any) -> None:
            building = area.tags.get("building")
            if building is None or building == "no":
                return
            kind = "way" if area.from_way() else "relation"
            name = f"{kind}/{area.orig_id()}"
            try:
                geometry = shapely.from_wkb(wkb.create_multipolygon(area), on_invalid="fix")
            except Exception as exc:  # osmium raises RuntimeError/InvalidLocationError
                problems.append(f"{name}: {exc}")
                return
            tags = {t.k: t.v for t in area.tags}
            features.append(Feature(name, tags, geometry))

    try:
        _Buildings().apply_file(str(path), locations=True)
    except Exception as exc:  # libosmium reports a broken file as RuntimeError
        raise OsmImportError(str(path), f"not a readable OSM file: {exc}") from None
    if problems:
        raise OsmImportError(f"{path}: {problems[0].split(':')[0]}", problems[0])
    return features


def _read_geojson(path: Path) -> list[Feature]:
    import shapely
    from shapely.geometry import shape

    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise OsmImportError(str(path), f"not a readable GeoJSON file: {exc}") from None
    if isinstance(data, Mapping) and data.get("type") == "Feature":
        items: list[Any] = [data]
    elif isinstance(data, Mapping) and data.get("type") == "FeatureCollection":
        items = data.get("features")
        if not isinstance(items, list):
            raise OsmImportError(f"{path}: features", "expected a list of features")
    else:
        raise OsmImportError(str(path), "expected a GeoJSON FeatureCollection or Feature")
    features: list[Feature] = []
    for i, item in enumerate(items):
        key = f"features[{i}]"
        if not isinstance(item, Mapping):
            raise OsmImportError(f"{path}: {key}", f"expected a Feature object, got {item!r}")
        props = item.get("properties") or {}
        if not isinstance(props, Mapping):
            raise OsmImportError(f"{path}: {key}.properties", "expected an object")
        name = str(props.get("@id") or item.get("id") or props.get("id") or key)
        geometry = item.get("geometry")
        if not isinstance(geometry, Mapping) or geometry.get("type") not in (
            "Polygon",
            "MultiPolygon",
        ):
            continue  # points, lines, null geometry: not a footprint
        if props.get("building") == "no":
            continue
        try:
            polygon = shape(geometry)
            if not np.all(np.isfinite(shapely.get_coordinates(polygon))):
                raise ValueError("non-finite coordinate")
        except Exception as exc:  # shapely raises ValueError/TypeError/GEOSException
            raise OsmImportError(
                f"{path}: {name}", f"unreadable {geometry.get('type')}: {exc}"
            ) from None
        tags = {str(k): v for k, v in props.items() if isinstance(v, str | int | float)}
        features.append(Feature(name, tags, polygon))
    return features


# ----------------------------------------------------------------------------- geometry
def _enu_transform(lat0: float, lon0: float, alt0: float) -> Any:
    import pymap3d

    def to_enu(lonlat: np.ndarray) -> np.ndarray:
        e, n, _u = pymap3d.geodetic2enu(lonlat[:, 1], lonlat[:, 0], alt0, lat0, lon0, alt0)
        return np.column_stack([np.asarray(e, dtype=float), np.asarray(n, dtype=float)])

    return to_enu


def _polygons(geometry: Any) -> list[Any]:
    """The polygons of a (possibly mixed) geometry, each with positive area."""
    import shapely
    from shapely.geometry import MultiPolygon, Polygon

    if geometry.is_empty:
        return []
    if isinstance(geometry, Polygon):
        return [geometry]
    if isinstance(geometry, MultiPolygon):
        return list(geometry.geoms)
    if hasattr(geometry, "geoms"):  # GeometryCollection from make_valid
        return [p for g in geometry.geoms for p in _polygons(g)]
    return [] if shapely.area(geometry) == 0 else [geometry]


def _clean(geometry: Any, options: ImportOptions) -> list[Any]:
    """Valid, simplified, cm-snapped, oriented polygons of a footprint in ENU metres."""
    import shapely
    from shapely.geometry.polygon import orient

    geometry = shapely.make_valid(geometry)
    if options.simplify_m > 0:
        geometry = shapely.simplify(geometry, options.simplify_m, preserve_topology=True)
    geometry = shapely.make_valid(shapely.set_precision(geometry, _GRID_M))
    out = []
    for polygon in _polygons(geometry):
        if polygon.area >= options.min_area_m2 and polygon.is_valid:
            out.append(orient(polygon, sign=1.0))
    return out


def _ring(coords: Any) -> list[list[float]]:
    """A ring as [[x, y], ...] rounded to the cm, without the repeated closing vertex."""
    xy = np.asarray(coords, dtype=float)[:-1, :2]
    return [[round(float(x), 2), round(float(y), 2)] for x, y in xy]


def import_buildings(path: str | Path, options: ImportOptions | None = None) -> ImportResult:
    """Read ``path`` and return the prism scene of its buildings (see the module docstring).

    Raises :class:`OsmImportError` naming the file (and the feature) when the file is
    missing, empty, broken, holds an unreadable feature or no building (in the bbox).
    """
    import pymap3d
    import shapely
    from shapely.geometry import box as shapely_box

    options = options or ImportOptions()
    path = Path(path)
    features = read_features(path)
    if not features:
        raise OsmImportError(str(path), "no buildings in the file (no 'building' footprint)")
    warnings: list[str] = []
    if options.bbox is not None:
        south, west, north, east = options.bbox
        window = shapely_box(west, south, east, north)
        clipped = []
        for f in features:
            if f.geometry.intersects(window):
                part = shapely.intersection(shapely.make_valid(f.geometry), window)
                clipped.append(Feature(f.name, f.tags, part))
        features = clipped
        if not features:
            raise OsmImportError(
                str(path), f"no buildings inside the bbox {list(options.bbox)} (S, W, N, E deg)"
            )

    # The origin: explicit, the bbox's south-west corner, or the data's moved by the margin.
    if options.origin is not None:
        lat0, lon0, alt0 = options.origin
    elif options.bbox is not None:
        lat0, lon0, alt0 = options.bbox[0], options.bbox[1], options.alt_m
    else:
        west, south, _e, _n = shapely.total_bounds([f.geometry for f in features])
        lat0, lon0, _h = pymap3d.enu2geodetic(
            -options.margin_m, -options.margin_m, 0.0, south, west, options.alt_m
        )
        lat0, lon0, alt0 = float(lat0), float(lon0), options.alt_m
    to_enu = _enu_transform(lat0, lon0, alt0)

    buildings: list[dict[str, Any]] = []
    for f in features:
        base, top, _how = building_heights(f.tags, options, warnings, f.name)
        parts = _clean(shapely.transform(f.geometry, to_enu), options)
        if not parts:
            warnings.append(f"{f.name}: footprint smaller than {options.min_area_m2:g} m², dropped")
        for j, polygon in enumerate(parts, start=1):
            entry: dict[str, Any] = {
                "name": f.name if len(parts) == 1 else f"{f.name}#{j}",
                "height": round(top, 2),
            }
            if base > 0:
                entry["base"] = round(base, 2)
            entry["footprint"] = _ring(polygon.exterior.coords)
            holes = [_ring(r.coords) for r in polygon.interiors]
            if holes:
                entry["holes"] = holes
            buildings.append(entry)
    if not buildings:
        raise OsmImportError(str(path), "no building footprint left after cleaning")

    xy = np.array([p for b in buildings for p in b["footprint"]])
    if options.bbox is not None and options.origin is None:
        south, west, north, east = options.bbox
        edge = np.linspace(0.0, 1.0, 33)
        lats = np.concatenate([south + 0 * edge, north + 0 * edge, south + (north - south) * edge])
        lons = np.concatenate([west + (east - west) * edge] * 2 + [east + 0 * edge])
        corners = to_enu(np.column_stack([lons, lats]))
        lo_xy = np.zeros(2)
        hi_xy = np.maximum(corners.max(axis=0), xy.max(axis=0))
    elif options.origin is None:
        lo_xy = np.zeros(2)  # the origin is margin_m south-west of every footprint
        hi_xy = xy.max(axis=0) + options.margin_m
    else:
        lo_xy = xy.min(axis=0) - options.margin_m
        hi_xy = xy.max(axis=0) + options.margin_m
    lo_xy = np.minimum(np.floor(lo_xy * 10) / 10, xy.min(axis=0)) + 0.0  # no -0.0
    hi_xy = np.ceil(hi_xy * 10) / 10
    tallest = max(b["height"] for b in buildings)
    fly_top = float(max(options.max_fly_height_m, math.ceil(tallest + options.fly_margin_m)))
    scene = {
        "name": options.name,
        "description": f"{len(buildings)} buildings imported from {path.name}; "
        f"map data {OSM_ATTRIBUTION}",
        "frame": "map",
        "origin": {"lat": round(lat0, 8), "lon": round(lon0, 8), "alt": round(alt0, 3)},
        "region": {
            "min": [float(lo_xy[0]), float(lo_xy[1]), 0.0],
            "max": [float(hi_xy[0]), float(hi_xy[1]), fly_top],
        },
        "fly_heights": {"min": options.min_fly_height_m, "max": fly_top},
        "flight_grid": {"spacing": [float(s) for s in options.spacing_m]},
        "default_absorption_db_per_m": options.absorption_db_per_m,
        "buildings": buildings,
    }
    return ImportResult(scene, str(path), len(features), warnings)


# ----------------------------------------------------------------------------- writing
def _lines(value: Any, indent: str) -> Iterator[str]:
    for key, item in value.items():
        if key == "buildings":
            yield f"{indent}buildings:"
            for b in item:
                first = True
                for k, v in b.items():
                    lead = f"{indent}  - " if first else f"{indent}    "
                    yield f"{lead}{k}: {json.dumps(v, ensure_ascii=False)}"
                    first = False
        else:
            yield f"{indent}{key}: {json.dumps(item, ensure_ascii=False)}"


def scene_yaml(result: ImportResult, header: str = "") -> str:
    """The scene as YAML text: ``header`` lines as comments, then one line per key.

    Values are written as JSON flow (valid YAML), one building key per line, so a 400-building
    city stays diffable.
    """
    comments = [f"# {line}".rstrip() for line in header.splitlines()]
    comments.append(f"# Map data {OSM_ATTRIBUTION}.")
    return "\n".join([*comments, *_lines(result.scene, "")]) + "\n"
