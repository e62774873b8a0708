"""RViz views of a channel map: a capacity point cloud and scene markers.

Boxes are CUBE markers; polygon prisms are TRIANGLE_LIST markers of their extruded
footprints (walls and roof, see :mod:`prfi_ros.viz.prism_mesh`), one marker per solid.
"""

from __future__ import annotations

import array
from typing import Any

import numpy as np
from geometry_msgs.msg import Point
from sensor_msgs.msg import PointCloud2, PointField
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

from prfi_ros.planning.channels import Channel
from prfi_ros.planning.geometry import Box
from prfi_ros.planning.grid import grid_points
from prfi_ros.planning.scene import Scene
from prfi_ros.viz.prism_mesh import solid_triangles

#: Fields of the capacity cloud: float32 x, y, z (m) and capacity (bit/s).
CAPACITY_FIELDS = ("x", "y", "z", "capacity")

_COLOURS = {
    "obstacles": ColorRGBA(r=0.55, g=0.55, b=0.6, a=0.85),
    "absorbers": ColorRGBA(r=0.2, g=0.7, b=0.3, a=0.4),
    "no_fly_zones": ColorRGBA(r=0.9, g=0.15, b=0.1, a=0.3),
}


def capacity_points(
    scene: Scene, channel: Channel, source: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Flight-grid points (N, 3) m and the capacity (N,) bit/s from ``source`` to each."""
    points = grid_points(scene)
    return points, np.asarray(channel.capacity(np.asarray(source, dtype=float), points))


def capacity_cloud(points: np.ndarray, capacity_bps: np.ndarray, header: Header) -> PointCloud2:
    """A PointCloud2 with float32 fields x, y, z (m) and capacity (bit/s), one point each."""
    pts = np.asarray(points, dtype=np.float32).reshape(-1, 3)
    cap = np.asarray(capacity_bps, dtype=np.float32).reshape(-1, 1)
    data = np.ascontiguousarray(np.hstack([pts, cap]), dtype="<f4")
    msg = PointCloud2()
    msg.header = header
    msg.height = 1
    msg.width = int(pts.shape[0])
    msg.fields = [
        PointField(name=name, offset=4 * i, datatype=PointField.FLOAT32, count=1)
        for i, name in enumerate(CAPACITY_FIELDS)
    ]
    msg.is_bigendian = False
    msg.point_step = 16
    msg.row_step = 16 * msg.width
    msg.is_dense = bool(np.all(np.isfinite(data)))
    msg.data = array.array("B", data.tobytes())
    return msg


def cloud_arrays(msg: PointCloud2) -> dict[str, np.ndarray]:
    """The float32 fields of a PointCloud2 as arrays, by name (inverse of capacity_cloud)."""
    raw = np.frombuffer(memoryview(msg.data), dtype=np.uint8).reshape(-1, msg.point_step)
    out = {}
    for f in msg.fields:
        out[f.name] = raw[:, f.offset : f.offset + 4].copy().view("<f4").reshape(-1)
    return out


def _marker(solid: Any, ns: str, marker_id: int, header: Header, kind: int) -> Marker:
    """An ADD marker of type ``kind`` for ``solid`` in namespace ``ns``, identity pose."""
    m = Marker()
    m.header = header
    m.ns = ns
    m.id = marker_id
    m.type = kind
    m.action = Marker.ADD
    m.pose.orientation.w = 1.0
    m.color = _COLOURS[ns]
    m.text = solid.name
    return m


def _cube(box: Box, ns: str, marker_id: int, header: Header) -> Marker:
    lo, hi = np.asarray(box.lo), np.asarray(box.hi)
    m = _marker(box, ns, marker_id, header, Marker.CUBE)
    m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(v) for v in (lo + hi) / 2)
    m.scale.x, m.scale.y, m.scale.z = (float(v) for v in hi - lo)
    return m


def _mesh(solid: Any, ns: str, marker_id: int, header: Header) -> Marker:
    """A TRIANGLE_LIST marker of a prism's walls and roof (map frame, m)."""
    m = _marker(solid, ns, marker_id, header, Marker.TRIANGLE_LIST)
    m.scale.x = m.scale.y = m.scale.z = 1.0
    m.points = [Point(x=x, y=y, z=z) for x, y, z in solid_triangles(solid).reshape(-1, 3).tolist()]
    return m


def scene_markers(scene: Scene, header: Header) -> MarkerArray:
    """Markers of the scene's obstacles, absorbers and no-fly zones (namespaces by kind):
    a CUBE per box, a TRIANGLE_LIST of the extruded footprint per polygon prism.

    The first marker deletes all earlier ones, so a republished scene replaces the old.
    """
    clear = Marker()
    clear.header = header
    clear.action = Marker.DELETEALL
    markers = [clear]
    for ns in ("obstacles", "absorbers", "no_fly_zones"):
        for i, solid in enumerate(getattr(scene, ns)):
            draw = _cube if isinstance(solid, Box) else _mesh
            markers.append(draw(solid, ns, i, header))
    return MarkerArray(markers=markers)
