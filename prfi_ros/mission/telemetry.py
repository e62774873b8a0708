"""Record where the relays really fly: ``GLOBAL_POSITION_INT`` in the scene's ENU frame.

Both autopilots send ``GLOBAL_POSITION_INT`` (latitude/longitude x 1e7, altitude above
home in mm, velocity north/east/down in cm/s); :func:`record` asks for it at ``rate_hz``
(``MAV_CMD_SET_MESSAGE_INTERVAL``) and turns it into positions and velocities in the
scene's ENU frame (m, m/s), times counted from ``t0`` (``time.monotonic()``, e.g. the
synchronised release).
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from prfi_ros.mission.geodesy import Origin, global_to_enu
from prfi_ros.mission.link import MavLink

MSG_GLOBAL_POSITION_INT = 33
MAV_CMD_SET_MESSAGE_INTERVAL = 511


@dataclass(frozen=True)
class Recording:
    """One relay's recorded flight: ``t`` (s), ``xyz`` (m, ENU), ``velocity`` (m/s, ENU)."""

    t: np.ndarray
    xyz: np.ndarray
    velocity: np.ndarray

    def position_at(self, times: np.ndarray | float) -> np.ndarray:
        """Linearly interpolated positions (m) at ``times`` (s), shape ``(len(times), 3)``."""
        times = np.atleast_1d(np.asarray(times, dtype=float))
        return np.stack([np.interp(times, self.t, self.xyz[:, k]) for k in range(3)], axis=1)


def request_messages(link: MavLink, system: int, rates_hz: Mapping[int, float]) -> None:
    """Ask ``system`` to send each message id of ``rates_hz`` at its rate (Hz):
    ``MAV_CMD_SET_MESSAGE_INTERVAL``, one per message (ArduPilot streams only what a
    ground station asks for)."""
    for message_id, hz in rates_hz.items():
        link.mav.command_long_send(
            system, 1, MAV_CMD_SET_MESSAGE_INTERVAL, 0, message_id, 1e6 / hz, 0, 0, 0, 0, 0
        )


def request_position(link: MavLink, system: int, rate_hz: float) -> None:
    """Ask ``system`` for ``GLOBAL_POSITION_INT`` at ``rate_hz``."""
    request_messages(link, system, {MSG_GLOBAL_POSITION_INT: rate_hz})


def position_row(msg: object, t: float) -> tuple[float, ...]:
    """``(t, lat e7, lon e7, alt above home m, v north, v east, v down m/s)`` of a
    ``GLOBAL_POSITION_INT``."""
    m = msg  # a pymavlink message
    return (
        t,
        m.lat,  # type: ignore[attr-defined]
        m.lon,  # type: ignore[attr-defined]
        m.relative_alt / 1000.0,  # type: ignore[attr-defined]
        m.vx / 100.0,  # type: ignore[attr-defined]
        m.vy / 100.0,  # type: ignore[attr-defined]
        m.vz / 100.0,  # type: ignore[attr-defined]
    )


def recording_from_rows(
    rows: Sequence[tuple[float, ...]], origin: Origin, ground_z_m: float = 0.0
) -> Recording:
    """A :class:`Recording` in the scene's ENU frame from :func:`position_row` rows."""
    a = np.array(rows, dtype=float).reshape(-1, 7)
    x, y, z = global_to_enu(a[:, 1], a[:, 2], a[:, 3], origin, ground_z_m)
    xyz = np.stack([x, y, z], axis=1).reshape(-1, 3)
    velocity = np.stack([a[:, 5], a[:, 4], -a[:, 6]], axis=1)  # NED -> ENU
    return Recording(a[:, 0], xyz, velocity)


def record(
    vehicles: Sequence[tuple[MavLink, int]],
    origin: Origin,
    until: float,
    *,
    t0: float | None = None,
    ground_z_m: float = 0.0,
    rate_hz: float = 10.0,
) -> list[Recording]:
    """Record each ``(link, system)`` until ``until`` (``time.monotonic()``); one
    :class:`Recording` per vehicle, in order (empty arrays if it sent nothing)."""
    t0 = time.monotonic() if t0 is None else t0
    rows: list[list[tuple[float, ...]]] = [[] for _ in vehicles]
    for link, system in vehicles:
        request_position(link, system, rate_hz)
    while time.monotonic() < until:
        for k, (link, system) in enumerate(vehicles):
            msg = link.recv(
                ["GLOBAL_POSITION_INT"],
                min(until, time.monotonic() + 0.02),
                lambda m, system=system: m.get_srcSystem() == system,
            )
            if msg is not None:
                rows[k].append(position_row(msg, time.monotonic() - t0))
    return [recording_from_rows(r, origin, ground_z_m) for r in rows]
