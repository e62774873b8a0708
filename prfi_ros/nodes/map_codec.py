"""ChannelMap messages to and from the planning library's scene, voxels and radio profile.

The wire contract (``prfi_interfaces/msg/ChannelMap``): the voxel grid covers exactly the
region (``origin == region_min`` and ``origin + dims * voxel_size == region_max``), arrays
are flattened in C order over (ix, iy, iz), and exactly one of the flight grid's counts or
spacing is set. :func:`map_from_message` checks all of it and raises
:class:`~prfi_ros.planning.errors.InvalidMapError` naming the message field at fault.
"""

from __future__ import annotations

import array

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point

from prfi_interfaces.msg import Box as BoxMsg
from prfi_interfaces.msg import ChannelMap, GeoPoint
from prfi_interfaces.msg import RadioProfile as RadioProfileMsg
from prfi_ros.geodetic import GeoPoint as GeoOrigin
from prfi_ros.nodes.map_model import ChannelMapModel
from prfi_ros.planning.errors import InvalidMapError, PrfiError
from prfi_ros.planning.radio import RadioProfile
from prfi_ros.planning.scene import GridSpec, Scene
from prfi_ros.planning.voxels import VoxelField

#: Relative tolerance on the voxel grid covering the region.
_COVER_TOLERANCE = 1e-6


def point_msg(p: np.ndarray | tuple[float, ...] | list[float]) -> Point:
    """A geometry_msgs/Point from 3 metres."""
    return Point(x=float(p[0]), y=float(p[1]), z=float(p[2]))


def point_array(p: Point) -> np.ndarray:
    """3 metres from a geometry_msgs/Point."""
    return np.array([p.x, p.y, p.z], dtype=float)


def radio_to_msg(radio: RadioProfile) -> RadioProfileMsg:
    """The RadioProfile message of a library profile (Hz, dBm, dB)."""
    return RadioProfileMsg(
        name=radio.name,
        frequency_hz=radio.frequency_hz,
        bandwidth_hz=radio.bandwidth_hz,
        tx_power_dbm=radio.tx_power_dbm,
        tx_antenna_gain_db=radio.tx_antenna_gain_db,
        rx_antenna_gain_db=radio.rx_antenna_gain_db,
        noise_power_dbm=radio.noise_power_dbm,
    )


def radio_from_msg(msg: RadioProfileMsg) -> RadioProfile:
    """The library profile of a RadioProfile message; InvalidMapError names ``radio.<key>``."""
    try:
        return RadioProfile(
            frequency_hz=msg.frequency_hz,
            bandwidth_hz=msg.bandwidth_hz,
            tx_power_dbm=msg.tx_power_dbm,
            tx_antenna_gain_db=msg.tx_antenna_gain_db,
            rx_antenna_gain_db=msg.rx_antenna_gain_db,
            noise_power_dbm=msg.noise_power_dbm,
            name=msg.name or "custom",
        )
    except PrfiError as err:
        raise InvalidMapError(f"radio.{err.field}", err.message) from err


def channel_map_message(
    model: ChannelMapModel, revision: int, frame_id: str, stamp: Time | None = None
) -> ChannelMap:
    """The ChannelMap message of ``model`` at ``revision``, in frame ``frame_id``."""
    scene = model.base_scene
    voxels = model.voxels
    msg = ChannelMap()
    msg.header.frame_id = frame_id
    if stamp is not None:
        msg.header.stamp = stamp
    msg.revision = int(revision)
    msg.scene_name = scene.name
    msg.region_min = point_msg(scene.region_lo)
    msg.region_max = point_msg(scene.region_hi)
    msg.min_fly_height_m = scene.min_fly_height
    msg.max_fly_height_m = scene.max_fly_height
    if scene.grid.counts is not None:
        msg.flight_grid_counts = np.asarray(scene.grid.counts, dtype=np.uint32)
    else:
        msg.flight_grid_spacing_m = np.asarray(scene.grid.spacing, dtype=float)
    msg.origin = point_msg(voxels.origin)
    msg.voxel_size_m = np.asarray(voxels.voxel_size, dtype=float)
    msg.dims = np.asarray(voxels.dims, dtype=np.uint32)
    absorption = np.ascontiguousarray(voxels.absorption_db_per_m, dtype=np.float64)
    msg.absorption_db_per_m = array.array("d", absorption.tobytes())
    flags = voxels.obstacle.astype(np.uint8) * ChannelMap.FLAG_OBSTACLE
    flags |= voxels.no_fly.astype(np.uint8) * ChannelMap.FLAG_NO_FLY
    msg.cell_flags = array.array("B", np.ascontiguousarray(flags).tobytes())
    msg.no_fly_zones = [
        BoxMsg(min=point_msg(b.lo), max=point_msg(b.hi)) for b in scene.no_fly_zones
    ]
    msg.radio = radio_to_msg(model.radio)
    if scene.origin is not None:
        msg.has_geo_origin = True
        msg.geo_origin = GeoPoint(
            latitude=scene.origin.lat_deg,
            longitude=scene.origin.lon_deg,
            altitude=scene.origin.alt_m,
        )
    return msg


def geo_origin_from_message(msg: ChannelMap) -> GeoOrigin | None:
    """The map's geodetic origin, if it has one; InvalidMapError names ``geo_origin.<part>``."""
    if not msg.has_geo_origin:
        return None
    g = msg.geo_origin
    try:
        return GeoOrigin(float(g.latitude), float(g.longitude), float(g.altitude))
    except PrfiError as err:
        part = {"lat": "latitude", "lon": "longitude", "alt": "altitude"}
        name = part.get(str(err.field).rpartition(".")[2], "")
        raise InvalidMapError(f"geo_origin.{name}".rstrip("."), err.message) from err


def voxels_from_message(msg: ChannelMap) -> VoxelField:
    """The voxel field of a ChannelMap, checked against the wire contract."""
    dims = tuple(int(n) for n in msg.dims)
    if len(dims) != 3 or min(dims) < 1:
        raise InvalidMapError("dims", f"dims must be 3 positive counts, got {dims}")
    n = dims[0] * dims[1] * dims[2]
    absorption = np.frombuffer(memoryview(msg.absorption_db_per_m), dtype=np.float64)
    if absorption.size != n:
        raise InvalidMapError(
            "absorption_db_per_m", f"has {absorption.size} values, dims {dims} need {n}"
        )
    flags = np.frombuffer(memoryview(msg.cell_flags), dtype=np.uint8)
    if flags.size != n:
        raise InvalidMapError("cell_flags", f"has {flags.size} values, dims {dims} need {n}")
    size = np.asarray(msg.voxel_size_m, dtype=float)
    origin = point_array(msg.origin)
    lo, hi = point_array(msg.region_min), point_array(msg.region_max)
    if not np.all(np.isfinite(np.r_[origin, lo, hi])):
        raise InvalidMapError("origin", "origin and region corners must be finite metres")
    if not np.all(np.isfinite(size)) or np.any(size <= 0):
        raise InvalidMapError("voxel_size_m", f"must be 3 positive metres, got {size.tolist()}")
    scale = _COVER_TOLERANCE * max(1.0, float(np.max(np.abs(np.r_[lo, hi]))))
    if np.any(np.abs(origin - lo) > scale):
        raise InvalidMapError(
            "origin", f"origin {origin.tolist()} must equal region_min {lo.tolist()}"
        )
    upper = origin + size * np.asarray(dims)
    if np.any(np.abs(upper - hi) > scale):
        raise InvalidMapError(
            "dims",
            f"the voxels end at {upper.tolist()} m, not at region_max {hi.tolist()} m",
        )
    shape = dims
    return VoxelField(
        tuple(origin.tolist()),
        tuple(size.tolist()),
        absorption.reshape(shape).copy(),
        (flags.reshape(shape) & ChannelMap.FLAG_OBSTACLE).astype(bool),
        (flags.reshape(shape) & ChannelMap.FLAG_NO_FLY).astype(bool),
    )


def _grid_spec(msg: ChannelMap) -> GridSpec:
    counts = [int(c) for c in msg.flight_grid_counts]
    spacing = [float(s) for s in msg.flight_grid_spacing_m]
    has_counts, has_spacing = any(counts), any(spacing)
    if has_counts == has_spacing:
        raise InvalidMapError(
            "flight_grid_counts", "set exactly one of flight_grid_counts or flight_grid_spacing_m"
        )
    if has_counts:
        if min(counts) < 2:
            raise InvalidMapError("flight_grid_counts", f"need 3 counts >= 2, got {counts}")
        return GridSpec(counts=tuple(counts))  # type: ignore[arg-type]
    if not all(np.isfinite(spacing)) or min(spacing) <= 0:
        raise InvalidMapError("flight_grid_spacing_m", f"need 3 positive metres, got {spacing}")
    return GridSpec(spacing=tuple(spacing))  # type: ignore[arg-type]


def map_from_message(msg: ChannelMap) -> tuple[Scene, RadioProfile]:
    """The planning scene and radio profile a ChannelMap describes.

    Raises :class:`InvalidMapError` naming the message field at fault.
    """
    voxels = voxels_from_message(msg)
    grid = _grid_spec(msg)
    radio = radio_from_msg(msg.radio)
    origin = geo_origin_from_message(msg)
    try:
        scene = Scene.from_voxels(
            voxels,
            float(msg.min_fly_height_m),
            float(msg.max_fly_height_m),
            grid=grid,
            name=msg.scene_name or "channel_map",
            frame=msg.header.frame_id or "map",
            region_lo=tuple(point_array(msg.region_min).tolist()),
            region_hi=tuple(point_array(msg.region_max).tolist()),
            origin=origin,
        )
    except InvalidMapError:
        raise
    except PrfiError as err:
        field = {"fly_heights": "min_fly_height_m", "region": "region_min"}.get(
            str(err.field), str(err.field)
        )
        raise InvalidMapError(field, err.message) from err
    return scene, radio
