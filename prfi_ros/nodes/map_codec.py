"""ChannelMap messages to and from the planning library's scene, voxels and radio profile.

The wire contract (``prfi_interfaces/msg/ChannelMap``): a voxel map's grid covers exactly
the region (``origin == region_min`` and ``origin + dims * voxel_size == region_max``),
arrays are flattened in C order over (ix, iy, iz), and exactly one of the flight grid's
counts or spacing is set. An exact map (a scene with polygon prisms) has ``dims`` (0, 0, 0),
empty voxel arrays, and every solid in ``solids`` (``prfi_interfaces/msg/Prism``): boxes come
back as boxes, prisms as prisms with the same rings, heights and absorption.
:func:`map_from_message` checks all of it and raises
:class:`~prfi_ros.planning.errors.InvalidMapError` naming the message field at fault.
"""

from __future__ import annotations

import array

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point

from prfi_interfaces.msg import Box as BoxMsg
from prfi_interfaces.msg import ChannelMap, GeoPoint
from prfi_interfaces.msg import Prism as PrismMsg
from prfi_interfaces.msg import RadioProfile as RadioProfileMsg
from prfi_ros.geodetic import GeoPoint as GeoOrigin
from prfi_ros.nodes.map_model import ChannelMapModel
from prfi_ros.planning.errors import InvalidMapError, PrfiError
from prfi_ros.planning.geometry import Box
from prfi_ros.planning.prisms import Prism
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
    msg.no_fly_zones = [
        BoxMsg(min=point_msg(b.lo), max=point_msg(b.hi))
        for b in scene.no_fly_zones
        if isinstance(b, Box)
    ]
    msg.radio = radio_to_msg(model.radio)
    if scene.origin is not None:
        msg.has_geo_origin = True
        msg.geo_origin = geo_point_msg(scene.origin)
    if voxels is None:  # an exact map: the solids, no voxels
        msg.origin = point_msg(scene.region_lo)
        exact = model.scene
        msg.solids = [
            solid_to_msg(solid, kind)
            for kind, solids in (
                (PrismMsg.KIND_OBSTACLE, exact.obstacles),
                (PrismMsg.KIND_ABSORBER, exact.absorbers),
                (PrismMsg.KIND_NO_FLY, exact.no_fly_zones),
            )
            for solid in solids
        ]
        return msg
    msg.origin = point_msg(voxels.origin)
    msg.voxel_size_m = np.asarray(voxels.voxel_size, dtype=float)
    msg.dims = np.asarray(voxels.dims, dtype=np.uint32)
    absorption = np.ascontiguousarray(voxels.absorption_db_per_m, dtype=np.float64)
    msg.absorption_db_per_m = array.array("d", absorption.tobytes())
    flags = voxels.obstacle.astype(np.uint8) * ChannelMap.FLAG_OBSTACLE
    flags |= voxels.no_fly.astype(np.uint8) * ChannelMap.FLAG_NO_FLY
    msg.cell_flags = array.array("B", np.ascontiguousarray(flags).tobytes())
    return msg


def geo_point_msg(origin: GeoOrigin) -> GeoPoint:
    """The GeoPoint message of a geodetic origin (deg, deg, m AMSL)."""
    return GeoPoint(latitude=origin.lat_deg, longitude=origin.lon_deg, altitude=origin.alt_m)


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


def solid_to_msg(solid: Box | Prism, kind: int) -> PrismMsg:
    """The Prism message of a box or a prism of kind ``PrismMsg.KIND_*``."""
    if isinstance(solid, Box):
        (x0, y0, _), (x1, y1, _) = solid.lo, solid.hi
        rings = [[(x0, y0), (x1, y0), (x1, y1), (x0, y1)]]
    else:
        rings = [list(solid.footprint), *(list(h) for h in solid.holes)]
    xy = np.asarray([p for ring in rings for p in ring], dtype=np.float64)
    return PrismMsg(
        kind=kind,
        is_box=isinstance(solid, Box),
        name=solid.name,
        x_m=array.array("d", np.ascontiguousarray(xy[:, 0]).tobytes()),
        y_m=array.array("d", np.ascontiguousarray(xy[:, 1]).tobytes()),
        ring_ends=array.array("I", np.cumsum([len(r) for r in rings]).astype(np.uint32).tobytes()),
        z_min_m=float(solid.lo[2]),
        z_max_m=float(solid.hi[2]),
        absorption_db_per_m=float(solid.absorption_db_per_m),
    )


def solid_from_msg(msg: PrismMsg, key: str) -> Box | Prism:
    """The box or prism of a Prism message; InvalidMapError names ``key`` and the field."""
    x = np.frombuffer(memoryview(msg.x_m), dtype=np.float64)
    y = np.frombuffer(memoryview(msg.y_m), dtype=np.float64)
    ends = np.frombuffer(memoryview(msg.ring_ends), dtype=np.uint32).astype(np.int64)
    if x.size != y.size:
        raise InvalidMapError(f"{key}.y_m", f"has {y.size} values, x_m has {x.size}")
    if ends.size == 0 or ends[-1] != x.size or np.any(np.diff(np.r_[0, ends]) < 3):
        raise InvalidMapError(
            f"{key}.ring_ends",
            f"ring ends {ends.tolist()} must rise by >= 3 vertices each and end at {x.size}",
        )
    if not np.all(np.isfinite(np.r_[x, y])):
        raise InvalidMapError(f"{key}.x_m", "ring vertices must be finite metres")
    z0, z1, alpha = float(msg.z_min_m), float(msg.z_max_m), float(msg.absorption_db_per_m)
    rings = [
        tuple(zip(x[a:b].tolist(), y[a:b].tolist(), strict=True))
        for a, b in zip(np.r_[0, ends[:-1]], ends, strict=True)
    ]
    try:
        if msg.is_box:
            if len(rings) != 1 or len(rings[0]) != 4:
                raise InvalidMapError(f"{key}.ring_ends", "a box is one ring of its 4 corners")
            lo = (float(x.min()), float(y.min()), z0)
            hi = (float(x.max()), float(y.max()), z1)
            return Box(lo, hi, msg.name, alpha)
        return Prism(
            rings[0], z0, z1, holes=tuple(rings[1:]), name=msg.name, absorption_db_per_m=alpha
        )
    except InvalidMapError:
        raise
    except PrfiError as err:
        raise InvalidMapError(key, f"{msg.name or 'solid'}: {err.message}") from err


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
    grid = _grid_spec(msg)
    radio = radio_from_msg(msg.radio)
    origin = geo_origin_from_message(msg)
    if tuple(int(n) for n in msg.dims) == (0, 0, 0):
        return _exact_scene(msg, grid, origin), radio
    if msg.solids:
        raise InvalidMapError("solids", "a voxel map (dims > 0) must not list solids")
    voxels = voxels_from_message(msg)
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
        raise _map_error(err) from err
    return scene, radio


def _map_error(err: PrfiError) -> InvalidMapError:
    """A scene's ConfigError as an InvalidMapError naming the message field."""
    field = {"fly_heights": "min_fly_height_m", "region": "region_min"}.get(
        str(err.field), str(err.field)
    )
    return InvalidMapError(field, err.message)


def _exact_scene(msg: ChannelMap, grid: GridSpec, origin: GeoOrigin | None) -> Scene:
    """The scene of an exact map (dims 0, 0, 0): the region and the listed solids."""
    if len(msg.absorption_db_per_m) or len(msg.cell_flags):
        raise InvalidMapError("dims", "dims (0, 0, 0) is an exact map: voxel arrays must be empty")
    kinds: dict[int, list] = {
        PrismMsg.KIND_OBSTACLE: [],
        PrismMsg.KIND_ABSORBER: [],
        PrismMsg.KIND_NO_FLY: [],
    }
    for i, solid in enumerate(msg.solids):
        if solid.kind not in kinds:
            raise InvalidMapError(f"solids[{i}].kind", f"unknown kind {solid.kind} (0, 1 or 2)")
        kinds[solid.kind].append(solid_from_msg(solid, f"solids[{i}]"))
    try:
        return Scene(
            region_lo=tuple(point_array(msg.region_min).tolist()),
            region_hi=tuple(point_array(msg.region_max).tolist()),
            min_fly_height=float(msg.min_fly_height_m),
            max_fly_height=float(msg.max_fly_height_m),
            obstacles=tuple(kinds[PrismMsg.KIND_OBSTACLE]),
            absorbers=tuple(kinds[PrismMsg.KIND_ABSORBER]),
            no_fly_zones=tuple(kinds[PrismMsg.KIND_NO_FLY]),
            grid=grid,
            name=msg.scene_name or "channel_map",
            frame=msg.header.frame_id or "map",
            origin=origin,
        )
    except PrfiError as err:
        raise _map_error(err) from err
