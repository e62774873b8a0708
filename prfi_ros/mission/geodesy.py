"""Tie the plan's local ENU frame (m) to WGS-84 through an origin (:mod:`prfi_ros.geodetic`).

The origin is the latitude, longitude (degrees) and altitude (m) of the scene's map origin,
ENU (0, 0, 0). Mission items carry latitude and longitude as degrees x 1e7 in int32 and the
altitude relative to the take-off ground (``MAV_FRAME_GLOBAL_RELATIVE_ALT_INT``), which is
the scene's ``z`` minus the take-off ground height (0 in the paper's flat city).

>>> origin = parse_origin("47.397742,8.545594,488")
>>> lat, lon, rel = enu_to_global([100.0], [50.0], [30.0], origin)
>>> x, y, z = global_to_enu(lat, lon, rel, origin)
>>> bool(abs(x[0] - 100) < 0.02 and abs(y[0] - 50) < 0.02 and abs(z[0] - 30) < 1e-9)
True
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from prfi_ros.geodetic import GeoPoint, enu_to_geodetic, geodetic_to_enu
from prfi_ros.mission.errors import MissionConfigError
from prfi_ros.planning.errors import PrfiError

#: Scale of MAVLink's integer latitude and longitude (degrees x 1e7).
DEG_E7 = 1e7


@dataclass(frozen=True)
class Origin(GeoPoint):
    """WGS-84 position of the scene's ENU origin: degrees, degrees, metres.

    A bad value raises :class:`MissionConfigError` naming ``origin.lat`` etc.
    """

    error_type: ClassVar[type[PrfiError] | None] = MissionConfigError


def parse_origin(text: str) -> Origin:
    """Parse ``"LAT,LON,ALT"`` (degrees, degrees, metres) into an :class:`Origin`."""
    parts = [p.strip() for p in str(text).split(",")]
    if len(parts) != 3:
        raise MissionConfigError(
            "origin", f"expected LAT,LON,ALT (degrees, degrees, metres), got {text!r}"
        )
    try:
        lat, lon, alt = (float(p) for p in parts)
    except ValueError as exc:
        raise MissionConfigError(
            "origin", f"expected three numbers LAT,LON,ALT, got {text!r}"
        ) from exc
    return Origin(lat, lon, alt)


def origin_from_mapping(data: object, key: str = "origin") -> Origin:
    """An :class:`Origin` from ``{"lat": deg, "lon": deg, "alt": m}`` (PLAN.json, scene YAML)."""
    if not isinstance(data, dict):
        raise MissionConfigError(key, f"expected an object {{lat, lon, alt}}, got {data!r}")
    missing = [k for k in ("lat", "lon", "alt") if k not in data]
    if missing:
        raise MissionConfigError(f"{key}.{missing[0]}", "missing key")
    try:
        return Origin(data["lat"], data["lon"], data["alt"])
    except MissionConfigError as err:
        raise MissionConfigError(err.field.replace("origin", key, 1), err.message) from None


def enu_to_global(
    x: np.ndarray | list[float],
    y: np.ndarray | list[float],
    z: np.ndarray | list[float],
    origin: GeoPoint,
    ground_z_m: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ENU positions (m) to (lat x 1e7 int, lon x 1e7 int, altitude above take-off ground m).

    Vectorized over arrays.
    """
    lat, lon, z = enu_to_geodetic(x, y, z, origin)
    lat_e7 = np.rint(lat * DEG_E7).astype(np.int64)
    lon_e7 = np.rint(lon * DEG_E7).astype(np.int64)
    return lat_e7, lon_e7, z - ground_z_m


def global_to_enu(
    lat_e7: np.ndarray | list[int],
    lon_e7: np.ndarray | list[int],
    rel_alt_m: np.ndarray | list[float],
    origin: GeoPoint,
    ground_z_m: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Inverse of :func:`enu_to_global`: back to ENU (m)."""
    lat = np.asarray(lat_e7, dtype=float) / DEG_E7
    lon = np.asarray(lon_e7, dtype=float) / DEG_E7
    z = np.asarray(rel_alt_m, dtype=float) + ground_z_m
    return geodetic_to_enu(lat, lon, z, origin)


def amsl_of(z: float, origin: GeoPoint) -> float:
    """Altitude (m, the origin's datum) of a point at ENU height ``z`` m near the origin."""
    return origin.alt_m + float(z)
