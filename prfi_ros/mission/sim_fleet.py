"""A fleet of simulated relay vehicles on consecutive loopback ports (tests and the demo).

Vehicle k (1-based) is system k, listens on ``base_port + k - 1`` (``base_port`` 0: each
on a free port) and stands on the ground at its take-off point: ``home`` (deg, deg, m AMSL)
shifted ``spacing_m`` east per vehicle, or the points given. The simulated vehicles stand
in for PX4/ArduPilot SITL where those are not installed (:mod:`~prfi_ros.mission.sim_vehicle`).

>>> with start_fleet(2, (47.397742, 8.545594, 488.0)) as fleet:
...     len(fleet.connections), fleet.system_ids
(2, [1, 2])
"""

from __future__ import annotations

import contextlib
from collections.abc import Sequence
from dataclasses import dataclass, field

from prfi_ros.geodetic import GeoPoint, enu_to_geodetic
from prfi_ros.mission.errors import MissionConfigError
from prfi_ros.mission.sim_vehicle import SimConfig, SimVehicle

#: Default spacing of the take-off points (m, east).
DEFAULT_SPACING_M = 5.0


@dataclass
class SimFleet:
    """Running simulated vehicles, vehicle k at index k - 1."""

    vehicles: list[SimVehicle] = field(default_factory=list)

    @property
    def connections(self) -> list[str]:
        """The ground side's connection string of each vehicle."""
        return [v.connection for v in self.vehicles]

    @property
    def system_ids(self) -> list[int]:
        """MAVLink system id of each vehicle."""
        return [v.system_id for v in self.vehicles]

    def close(self) -> None:
        """Stop every vehicle."""
        for vehicle in self.vehicles:
            with contextlib.suppress(Exception):
                vehicle.close()

    def __enter__(self) -> SimFleet:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def takeoff_points(
    count: int, home: tuple[float, float, float], spacing_m: float = DEFAULT_SPACING_M
) -> list[tuple[float, float, float]]:
    """``count`` take-off points (deg, deg, m AMSL) ``spacing_m`` apart eastwards of ``home``."""
    origin = GeoPoint(*home)
    out = []
    for k in range(count):
        lat, lon, _ = enu_to_geodetic(k * spacing_m, 0.0, 0.0, origin)
        out.append((float(lat), float(lon), origin.alt_m))
    return out


def start_fleet(
    count: int,
    home: tuple[float, float, float] = (47.397742, 8.545594, 488.0),
    *,
    base_port: int = 0,
    config: SimConfig | None = None,
    homes: Sequence[tuple[float, float, float]] | None = None,
    spacing_m: float = DEFAULT_SPACING_M,
    tcp: bool = False,
) -> SimFleet:
    """Start ``count`` vehicles (see the module doc); every one is stopped if one fails."""
    if not (isinstance(count, int) and 1 <= count <= 255):
        raise MissionConfigError("count", f"{count!r} must be an integer in 1..255")
    if not (isinstance(base_port, int) and (base_port == 0 or 1024 <= base_port <= 65535 - count)):
        raise MissionConfigError("base_port", f"{base_port!r}: 0 (free ports) or 1024..65535")
    points = list(homes) if homes is not None else takeoff_points(count, home, spacing_m)
    if len(points) != count:
        raise MissionConfigError("homes", f"{len(points)} take-off points for {count} vehicles")
    fleet = SimFleet()
    try:
        for k in range(1, count + 1):
            port = base_port + k - 1 if base_port else 0
            fleet.vehicles.append(SimVehicle(k, points[k - 1], config, port=port, tcp=tcp))
    except OSError as exc:
        fleet.close()
        raise MissionConfigError("base_port", f"cannot listen on 127.0.0.1: {exc}") from exc
    except Exception:
        fleet.close()
        raise
    return fleet
