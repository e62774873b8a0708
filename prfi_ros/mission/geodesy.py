"""Tie the plan's local ENU frame (m) to WGS-84 through a configured origin (pymap3d).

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

import math
from dataclasses import dataclass

import numpy as np
import pymap3d

from prfi_ros.mission.errors import MissionConfigError

#: Scale of MAVLink's integer latitude and longitude (degrees x 1e7).
DEG_E7 = 1e7


@dataclass(frozen=True)
class Origin:
    """WGS-84 position of the scene's ENU origin: degrees, degrees, metres."""

    lat_deg: float
    lon_deg: float
    alt_m: float

    def __post_init__(self) -> None:
        for name, value in (("lat", self.lat_deg), ("lon", self.lon_deg), ("alt", self.alt_m)):
            if not math.isfinite(value):
                raise MissionConfigError(f"origin.{name}", f"{value} is not a finite number")
        if not -90.0 < self.lat_deg < 90.0:
            raise MissionConfigError(
                "origin.lat", f"latitude {self.lat_deg} deg is outside (-90, 90)"
            )
        if not -180.0 <= self.lon_deg <= 180.0:
            raise MissionConfigError(
                "origin.lon", f"longitude {self.lon_deg} deg is outside [-180, 180]"
            )
        if not -1000.0 <= self.alt_m <= 10000.0:
            raise MissionConfigError(
                "origin.alt", f"altitude {self.alt_m} m is outside [-1000, 10000]"
            )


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


def enu_to_global(
    x: np.ndarray | list[float],
    y: np.ndarray | list[float],
    z: np.ndarray | list[float],
    origin: Origin,
    ground_z_m: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ENU positions (m) to (lat x 1e7 int, lon x 1e7 int, altitude above take-off ground m).

    Vectorized over arrays.
    """
    x, y, z = (np.asarray(v, dtype=float) for v in (x, y, z))
    lat, lon, _ = pymap3d.enu2geodetic(x, y, z, origin.lat_deg, origin.lon_deg, origin.alt_m)
    lat_e7 = np.rint(np.asarray(lat) * DEG_E7).astype(np.int64)
    lon_e7 = np.rint(np.asarray(lon) * DEG_E7).astype(np.int64)
    return lat_e7, lon_e7, z - ground_z_m


def global_to_enu(
    lat_e7: np.ndarray | list[int],
    lon_e7: np.ndarray | list[int],
    rel_alt_m: np.ndarray | list[float],
    origin: Origin,
    ground_z_m: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Inverse of :func:`enu_to_global`: back to ENU (m)."""
    lat = np.asarray(lat_e7, dtype=float) / DEG_E7
    lon = np.asarray(lon_e7, dtype=float) / DEG_E7
    z = np.asarray(rel_alt_m, dtype=float) + ground_z_m
    # The altitude only shifts x, y through the Earth's curvature; pass the ENU height so the
    # round trip with enu_to_global is exact up to the 1e-7 degree quantization.
    x, y, _ = pymap3d.geodetic2enu(
        lat, lon, origin.alt_m + z, origin.lat_deg, origin.lon_deg, origin.alt_m
    )
    return np.asarray(x, dtype=float), np.asarray(y, dtype=float), z


def amsl_of(z: float, origin: Origin) -> float:
    """Altitude (m, the origin's datum) of a point at ENU height ``z`` m near the origin."""
    return origin.alt_m + float(z)
