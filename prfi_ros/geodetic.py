"""WGS-84 positions and a scene's local ENU frame (pymap3d); shared by planning and mission.

A scene's geodetic origin is the latitude, longitude (degrees) and altitude (m AMSL) of its
ENU point (0, 0, 0). Heights stay local: a point's height is its ENU ``z``, metres above the
origin's altitude along the local vertical (the Earth's curvature moves x and y only, by
millimetres over a district). This module imports no ROS and nothing of ``prfi_ros`` but
the shared error codes, so both ``planning/`` and ``mission/`` may use it.

>>> origin = GeoPoint(60.1699, 24.9384, 5.0)
>>> lat, lon, h = enu_to_geodetic(-30.0, 120.0, 2.0, origin)
>>> x, y, z = geodetic_to_enu(lat, lon, h, origin)
>>> bool(abs(x + 30) < 1e-6 and abs(y - 120) < 1e-6 and z == 2.0)
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np
import pymap3d

if TYPE_CHECKING:
    from prfi_ros.planning.errors import PrfiError

#: Altitudes (m AMSL) an origin may have: from the Dead Sea shore's depth with margin to
#: well above any city.
ALTITUDE_RANGE_M = (-1000.0, 10000.0)


def check_geodetic(
    lat: object, lon: object, alt: object, key: str, error: type[PrfiError] | None = None
) -> tuple[float, float, float]:
    """Return ``(lat, lon, alt)`` as floats or raise ``error`` naming ``key.lat`` etc.

    Latitude in (-90, 90) degrees (the poles have no east), longitude in [-180, 180]
    degrees, altitude in :data:`ALTITUDE_RANGE_M` metres; every value finite. ``error``
    defaults to :class:`~prfi_ros.planning.errors.ConfigError`.
    """
    if error is None:
        # Imported here: the planning package imports this module while it initialises.
        from prfi_ros.planning.errors import ConfigError as error
    out = []
    for name, value in (("lat", lat), ("lon", lon), ("alt", alt)):
        if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
            raise error(f"{key}.{name}", f"expected a number, got {value!r}")
        if not math.isfinite(float(value)):
            raise error(f"{key}.{name}", f"{value} is not a finite number")
        out.append(float(value))
    lat_f, lon_f, alt_f = out
    if not -90.0 < lat_f < 90.0:
        raise error(f"{key}.lat", f"latitude {lat_f} deg is outside (-90, 90)")
    if not -180.0 <= lon_f <= 180.0:
        raise error(f"{key}.lon", f"longitude {lon_f} deg is outside [-180, 180]")
    lo, hi = ALTITUDE_RANGE_M
    if not lo <= alt_f <= hi:
        raise error(f"{key}.alt", f"altitude {alt_f} m is outside [{lo:g}, {hi:g}]")
    return lat_f, lon_f, alt_f


@dataclass(frozen=True)
class GeoPoint:
    """A WGS-84 position: latitude and longitude in degrees, altitude in metres AMSL.

    Checked at construction (:func:`check_geodetic`); a bad value raises
    :attr:`error_type` naming ``origin.lat``, ``origin.lon`` or ``origin.alt``.
    """

    lat_deg: float
    lon_deg: float
    alt_m: float

    #: What a bad value raises (None: ConfigError).
    error_type: ClassVar[type[PrfiError] | None] = None

    def __post_init__(self) -> None:
        lat, lon, alt = check_geodetic(
            self.lat_deg, self.lon_deg, self.alt_m, "origin", self.error_type
        )
        object.__setattr__(self, "lat_deg", lat)
        object.__setattr__(self, "lon_deg", lon)
        object.__setattr__(self, "alt_m", alt)

    def to_json_dict(self) -> dict[str, float]:
        """``{"lat": deg, "lon": deg, "alt": m}`` (the scene YAML and PLAN.json form)."""
        return {"lat": self.lat_deg, "lon": self.lon_deg, "alt": self.alt_m}


def enu_to_geodetic(
    x: np.ndarray | float, y: np.ndarray | float, z: np.ndarray | float, origin: GeoPoint
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Local ENU (m) to (latitude deg, longitude deg, height m above the origin's altitude)."""
    x, y, z = (np.asarray(v, dtype=float) for v in (x, y, z))
    lat, lon, _ = pymap3d.enu2geodetic(x, y, z, origin.lat_deg, origin.lon_deg, origin.alt_m)
    return np.asarray(lat, dtype=float), np.asarray(lon, dtype=float), z


def geodetic_to_enu(
    lat: np.ndarray | float,
    lon: np.ndarray | float,
    height_m: np.ndarray | float,
    origin: GeoPoint,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Inverse of :func:`enu_to_geodetic`: degrees, degrees, height (m) to ENU (m)."""
    lat, lon, h = (np.asarray(v, dtype=float) for v in (lat, lon, height_m))
    o = (origin.lat_deg, origin.lon_deg, origin.alt_m)
    # The height only moves x, y through the curvature (by 0.1 mm at 1.5 km): one
    # correction with the ellipsoidal height of the ENU point found makes the round trip
    # with enu_to_geodetic exact to micrometres.
    x, y, _ = pymap3d.geodetic2enu(lat, lon, origin.alt_m + h, *o)
    _, _, alt = pymap3d.enu2geodetic(x, y, h, *o)
    x, y, _ = pymap3d.geodetic2enu(lat, lon, alt, *o)
    return np.asarray(x, dtype=float), np.asarray(y, dtype=float), h
