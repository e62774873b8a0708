"""Load scenes from YAML; every error is a :class:`ConfigError` naming the dotted key.

Schema (lengths in metres, absorption in dB/m)::

    name: paper_city
    frame: map                      # optional, default "map"
    region: {min: [0, 0, 0], max: [100, 100, 70]}
    fly_heights: {min: 10, max: 70}
    flight_grid: {counts: [12, 12, 8]}      # or {spacing: [8.33, 8.33, 8.75]}
    default_absorption_db_per_m: 1.0        # for buildings without their own value
    buildings:                              # obstacles: block LOS and flight, absorb
      - {name: b0, min: [10, 10, 0], max: [20, 20, 40], absorption_db_per_m: 1.0}
    absorbers: []                           # absorb only (e.g. trees), same fields
    no_fly_zones: []                        # block flight only: {name, min, max}
    origin: {lat: 60.1699, lon: 24.9384, alt: 0.0}  # optional: WGS-84 position of ENU (0, 0, 0)
                                                    # (deg, deg, m AMSL)

Any building, absorber or no-fly zone may instead be a vertical prism with a polygon
footprint (:class:`~prfi_ros.planning.prisms.Prism`)::

    buildings:
      - name: way/123456789                 # optional
        footprint: [[x, y], [x, y], ...]    # outer ring, >= 3 vertices, either winding
        holes: [[[x, y], ...], ...]         # optional inner rings (courtyards)
        height: 24.0                        # top, m above the ground (region min z)
        base: 0.0                           # optional bottom above the ground, default 0
        absorption_db_per_m: 1.0            # optional (not for no-fly zones)

A ring is not repeated at its end (a repeated closing vertex is dropped). The footprint
must be a simple polygon inside the region's x–y extent, holes must lie inside it, and
``base < height <=`` the region's height. ``origin`` is the geodetic origin of the local
frame (:class:`~prfi_ros.geodetic.GeoPoint`, ``Scene.origin``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from prfi_ros.geodetic import GeoPoint, check_geodetic
from prfi_ros.planning.config_paths import (
    key_name,
    kind_of,
    read_config_yaml,
    shown,
    yaml_number,
)
from prfi_ros.planning.errors import ConfigError
from prfi_ros.planning.geometry import Box
from prfi_ros.planning.prisms import Prism, Solid, footprint_polygon
from prfi_ros.planning.scene import GridSpec, Scene

_TOP_KEYS = {
    "name",
    "description",
    "frame",
    "region",
    "fly_heights",
    "flight_grid",
    "default_absorption_db_per_m",
    "buildings",
    "absorbers",
    "no_fly_zones",
    "radio_profile",
    "origin",
}


def _number(value: Any, key: str) -> float:
    """A finite number from YAML (see :func:`yaml_number`)."""
    number = yaml_number(value, key)
    if not np.isfinite(number):
        raise ConfigError(key, f"expected a finite number, got {shown(value)}")
    return number


def _vector(value: Any, key: str, n: int = 3) -> tuple[float, ...]:
    if not isinstance(value, Sequence) or isinstance(value, str) or len(value) != n:
        raise ConfigError(key, f"expected a list of {n} numbers, got {shown(value)}")
    return tuple(_number(v, f"{key}[{i}]") for i, v in enumerate(value))


def _mapping(value: Any, key: str) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise ConfigError(key, f"expected a mapping, got {shown(value)}")
    return value


def _require(data: Mapping[str, Any], name: str, key: str) -> Any:
    if name not in data:
        raise ConfigError(f"{key}.{name}" if key else name, "required key is missing")
    return data[name]


def _rings(value: Any, key: str, depth: int) -> list:
    """A list of [x, y] pairs (depth 1) or a list of such lists (depth 2), shape-checked."""
    if not isinstance(value, Sequence) or isinstance(value, str):
        raise ConfigError(key, f"expected a list, got {shown(value)}")
    if depth == 2:
        return [_rings(v, f"{key}[{i}]", 1) for i, v in enumerate(value)]
    return [list(_vector(v, f"{key}[{i}]", 2)) for i, v in enumerate(value)]


def _prism(
    item: Mapping[str, Any], k: str, name: str, alpha: float, region: tuple[tuple, tuple]
) -> Prism:
    (lo, hi) = region
    shell, holes, poly = footprint_polygon(
        _rings(item["footprint"], f"{k}.footprint", 1),
        _rings(item.get("holes", []), f"{k}.holes", 2),
        k,
    )
    x0, y0, x1, y1 = poly.bounds
    if x0 < lo[0] - 1e-9 or y0 < lo[1] - 1e-9 or x1 > hi[0] + 1e-9 or y1 > hi[1] + 1e-9:
        raise ConfigError(
            f"{k}.footprint",
            f"footprint spans x {x0:g}..{x1:g}, y {y0:g}..{y1:g} m, outside the region "
            f"x {lo[0]:g}..{hi[0]:g}, y {lo[1]:g}..{hi[1]:g} m",
        )
    height = _number(_require(item, "height", k), f"{k}.height")
    base = _number(item.get("base", 0.0), f"{k}.base")
    if base < 0:
        raise ConfigError(f"{k}.base", f"must be >= 0 m above the ground, got {base}")
    if not height > base:
        raise ConfigError(f"{k}.height", f"height {height} m must exceed base {base} m")
    if lo[2] + height > hi[2] + 1e-9:
        raise ConfigError(
            f"{k}.height", f"top {lo[2] + height:g} m is above the region's top {hi[2]:g} m"
        )
    return Prism(shell, lo[2] + base, lo[2] + height, holes, name, alpha)


def _boxes(
    items: Any, key: str, default_alpha: float, absorbing: bool, region: tuple[tuple, tuple]
) -> tuple[Solid, ...]:
    if items is None:
        return ()
    if not isinstance(items, Sequence) or isinstance(items, str):
        raise ConfigError(key, f"expected a list of boxes or prisms, got {shown(items)}")
    out: list[Solid] = []
    for i, item in enumerate(items):
        k = f"{key}[{i}]"
        item = _mapping(item, k)
        polygon = "footprint" in item
        allowed = (
            {"name", "footprint", "holes", "height", "base"} if polygon else {"name", "min", "max"}
        )
        allowed |= {"absorption_db_per_m"} if absorbing else set()
        unknown = set(item) - allowed
        if unknown:
            raise ConfigError(
                f"{k}.{key_name(sorted(unknown, key=str)[0])}",
                f"unknown key (allowed: {sorted(allowed)})",
            )
        alpha = default_alpha
        if absorbing and "absorption_db_per_m" in item:
            alpha = _number(item["absorption_db_per_m"], f"{k}.absorption_db_per_m")
        if alpha < 0:
            raise ConfigError(f"{k}.absorption_db_per_m", f"must be >= 0 dB/m, got {alpha}")
        name = str(item.get("name", f"{key}{i}"))
        if polygon:
            out.append(_prism(item, k, name, alpha, region))
            continue
        lo = _vector(_require(item, "min", k), f"{k}.min")
        hi = _vector(_require(item, "max", k), f"{k}.max")
        for a in range(3):
            if not lo[a] < hi[a]:
                raise ConfigError(f"{k}.max", f"max {hi} must exceed min {lo} on every axis")
        out.append(Box(lo, hi, name, alpha))
    return tuple(out)


def _origin(data: Any) -> GeoPoint | None:
    """The optional geodetic origin ``{lat, lon, alt}`` (deg, deg, m AMSL)."""
    if data is None:
        return None
    data = _mapping(data, "origin")
    unknown = set(data) - {"lat", "lon", "alt"}
    if unknown:
        raise ConfigError(f"origin.{sorted(unknown)[0]}", "unknown key (lat, lon, alt)")
    keys = ("lat", "lon", "alt")
    values = [yaml_number(_require(data, k, "origin"), f"origin.{k}") for k in keys]
    return GeoPoint(*check_geodetic(*values, key="origin"))


def _grid(data: Any) -> GridSpec:
    if data is None:
        return GridSpec(counts=(12, 12, 8))
    data = _mapping(data, "flight_grid")
    unknown = set(data) - {"counts", "spacing"}
    if unknown:
        raise ConfigError(
            f"flight_grid.{key_name(sorted(unknown, key=str)[0])}", "unknown key (counts, spacing)"
        )
    if ("counts" in data) == ("spacing" in data):
        raise ConfigError("flight_grid", "give exactly one of 'counts' or 'spacing'")
    if "counts" in data:
        counts = data["counts"]
        if (
            not isinstance(counts, Sequence)
            or len(counts) != 3
            or not all(isinstance(c, int) and not isinstance(c, bool) and c >= 2 for c in counts)
        ):
            raise ConfigError(
                "flight_grid.counts", f"expected 3 integers >= 2, got {shown(counts)}"
            )
        return GridSpec(counts=tuple(int(c) for c in counts))
    spacing = _vector(data["spacing"], "flight_grid.spacing")
    if min(spacing) <= 0:
        raise ConfigError("flight_grid.spacing", f"spacing must be positive, got {spacing}")
    return GridSpec(spacing=spacing)


def scene_from_mapping(data: Mapping[str, Any], source: str | None = None) -> Scene:
    """Build a :class:`Scene` from a parsed YAML mapping (see the module docstring)."""
    data = _mapping(data, "")
    unknown = set(data) - _TOP_KEYS
    if unknown:
        raise ConfigError(
            key_name(sorted(unknown, key=str)[0]), f"unknown key (allowed: {sorted(_TOP_KEYS)})"
        )
    region = _mapping(_require(data, "region", ""), "region")
    lo = _vector(_require(region, "min", "region"), "region.min")
    hi = _vector(_require(region, "max", "region"), "region.max")
    for a in range(3):
        if not lo[a] < hi[a]:
            raise ConfigError("region.max", f"max {hi} must exceed min {lo} on every axis")
    heights = _mapping(_require(data, "fly_heights", ""), "fly_heights")
    zmin = _number(_require(heights, "min", "fly_heights"), "fly_heights.min")
    zmax = _number(_require(heights, "max", "fly_heights"), "fly_heights.max")
    if not lo[2] <= zmin < zmax <= hi[2]:
        raise ConfigError(
            "fly_heights", f"need region z {lo[2]} <= min {zmin} < max {zmax} <= {hi[2]} (m)"
        )
    alpha = 0.0
    if "default_absorption_db_per_m" in data:
        alpha = _number(data["default_absorption_db_per_m"], "default_absorption_db_per_m")
        if alpha < 0:
            raise ConfigError("default_absorption_db_per_m", "must be >= 0 dB/m")
    buildings = _boxes(data.get("buildings"), "buildings", alpha, True, (lo, hi))
    absorbers = _boxes(data.get("absorbers"), "absorbers", 0.0, True, (lo, hi))
    no_fly = _boxes(data.get("no_fly_zones"), "no_fly_zones", 0.0, False, (lo, hi))
    return Scene(
        region_lo=lo,
        region_hi=hi,
        min_fly_height=zmin,
        max_fly_height=zmax,
        obstacles=buildings,
        absorbers=absorbers,
        no_fly_zones=no_fly,
        grid=_grid(data.get("flight_grid")),
        name=str(data.get("name", Path(source).stem if source else "scene")),
        frame=str(data.get("frame", "map")),
        source=source,
        description=str(data.get("description", "")),
        origin=_origin(data.get("origin")),
    )


def load_scene(path: str | Path) -> Scene:
    """Load a scene from a YAML file, or a bundled scene by name (e.g. ``"paper_city"``)."""
    data, file = read_config_yaml(path, "scenes")
    if not isinstance(data, Mapping):  # e.g. any text file: name it, never quote it
        raise ConfigError(
            str(path), f"{file} is not a scene file: it holds {kind_of(data)}, not scene keys"
        )
    return scene_from_mapping(data, source=str(file))
