"""PlanRelays requests to library plan requests, and plan results to Paths and RelayPlans.

Stamps: a plan's epoch is the time t = 0 of its trajectories (every UAV at its start: its
take-off point, or its position in the air for a plan from ``start_config``). Every
``nav_msgs/Path`` has ``header.stamp`` = epoch and each pose ``header.stamp`` = epoch + its
planned arrival time, so a consumer recovers the time of pose i as pose stamp − path stamp.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path

from prfi_interfaces.msg import RelayPlan
from prfi_interfaces.srv import PlanRelays
from prfi_ros.nodes.map_codec import geo_point_msg, point_array, point_msg
from prfi_ros.planning.plan_types import PlanRequest, PlanResult
from prfi_ros.planning.trajectory import Trajectory

#: Library request fields and the PlanRelays request fields they come from.
REQUEST_FIELDS = {
    "bs": "bs",
    "ue": "ue",
    "rate_bps": "min_ue_rate_bps",
    "relays": "num_relays",
    "r_cc_bps": "cc_rate_bps",
    "v_max": "max_speed_mps",
    "planner": "planner",
    "time_budget_s": "time_budget_s",
    "seed": "seed",
    "takeoff_spacing_m": "takeoff_spacing_m",
    "min_separation_m": "min_separation_m",
    "speed_reserve_mps": "speed_reserve_mps",
}

#: Library fields that are lists of points (same names in PlanRelays): one per relay, or
#: (ue_stretch) any number.
POINT_LIST_FIELDS = ("takeoff_points", "start_config", "ue_stretch")


def request_field(library_field: str | None) -> str:
    """The PlanRelays request field a library error field refers to.

    >>> request_field("rate_bps"), request_field("ue[2]"), request_field("bs_geo.lat")
    ('min_ue_rate_bps', 'ue.z', 'bs_geo.latitude')
    >>> request_field("start_config[1][2]"), request_field("takeoff_points[0]")
    ('start_config[1].z', 'takeoff_points[0]')
    """
    if not library_field:
        return ""
    base, dot, part = library_field.partition(".")
    if dot and base in ("bs_geo", "ue_geo"):
        return f"{base}.{GEO_PARTS.get(part, part)}"
    base, _, rest = library_field.partition("[")
    if base in POINT_LIST_FIELDS:  # a list of points: the first index is the relay's
        relay, _, axis = rest.partition("][")
        out = f"{base}[{relay.rstrip(']')}]" if relay else base
        if axis:
            out += "." + {"0": "x", "1": "y", "2": "z"}.get(axis.rstrip("]"), axis)
        return out
    name = REQUEST_FIELDS.get(base, base)
    if rest:
        index = rest.rstrip("]")
        axis = {"0": "x", "1": "y", "2": "z"}.get(index, index)
        return f"{name}.{axis}"
    return name


#: Library names of a geographic position's parts and the GeoPoint fields they come from.
GEO_PARTS = {"lat": "latitude", "lon": "longitude", "alt": "altitude"}


@dataclass(frozen=True)
class RequestDefaults:
    """What a zero or empty request field means: the planner node's parameters."""

    min_ue_rate_bps: float
    cc_rate_bps: float
    relays: int
    max_speed_mps: float
    planner: str
    time_budget_s: float
    seed: int
    takeoff_spacing_m: float = 6.0
    min_separation_m: float = 5.0
    speed_reserve_mps: float = 0.0


#: Float fields of a PlanRelays request, by name.
FLOAT_FIELDS = (
    "bs.x",
    "bs.y",
    "bs.z",
    "ue.x",
    "ue.y",
    "ue.z",
    "bs_geo.latitude",
    "bs_geo.longitude",
    "bs_geo.altitude",
    "ue_geo.latitude",
    "ue_geo.longitude",
    "ue_geo.altitude",
    "min_ue_rate_bps",
    "cc_rate_bps",
    "max_speed_mps",
    "time_budget_s",
    "takeoff_spacing_m",
    "min_separation_m",
    "speed_reserve_mps",
)


def subnormal_field(
    request: object, fields: tuple[str, ...] = FLOAT_FIELDS
) -> tuple[str, float] | None:
    """The first of ``fields`` holding a subnormal number (0 < |v| < 2.2e-308), if any.

    ``fields`` are dotted attribute names; by default a PlanRelays request's float fields.

    rclpy in Jazzy accepts a Python int in a float64 field and serialises it as garbage
    (5e-324 for any small positive int, NaN for a negative one); no real request holds a
    subnormal number, so one is reported instead of being planned with.

    >>> req = PlanRelays.Request()
    >>> req.ue.y = 5e-324
    >>> subnormal_field(req)
    ('ue.y', 5e-324)
    """
    for name in fields:
        obj: object = request
        for part in name.split("."):
            obj = getattr(obj, part)
        value = float(obj)  # type: ignore[arg-type]
        if value != 0.0 and abs(value) < sys.float_info.min:
            return name, value
    for list_name in POINT_LIST_FIELDS:
        for i, point in enumerate(getattr(request, list_name, ())):
            for axis in "xyz":
                value = float(getattr(point, axis))
                if value != 0.0 and abs(value) < sys.float_info.min:
                    return f"{list_name}[{i}].{axis}", value
    return None


def plan_request(request: PlanRelays.Request, defaults: RequestDefaults) -> PlanRequest:
    """The library request for a PlanRelays request (zero or empty: the node's default).

    Values are passed on unchecked (a negative rate stays negative) so that the library's
    validation reports them with their field.
    """

    def or_default(value: float, default: float) -> float:
        return default if value == 0 else float(value)  # NaN != 0: kept, reported later

    seed = int(request.seed) if request.seed else int(defaults.seed)
    sizes = [int(n) for n in getattr(request, "ue_stretch_sizes", [])]
    if request.geographic:
        local: dict[str, object] = {"bs": None, "ue": None}
        local["bs_geo"], local["ue_geo"] = (geo_values(request.bs_geo), geo_values(request.ue_geo))
    else:
        local = {
            "bs": tuple(point_array(request.bs).tolist()),
            "ue": tuple(point_array(request.ue).tolist()),
        }
    return PlanRequest(
        **local,
        rate_bps=or_default(request.min_ue_rate_bps, defaults.min_ue_rate_bps),
        relays=int(request.num_relays) if request.num_relays else int(defaults.relays),
        planner=request.planner or defaults.planner,
        seed=seed if seed > 0 else None,
        r_cc_bps=or_default(request.cc_rate_bps, defaults.cc_rate_bps),
        v_max=or_default(request.max_speed_mps, defaults.max_speed_mps),
        time_budget_s=or_default(request.time_budget_s, defaults.time_budget_s),
        takeoff_spacing_m=or_default(request.takeoff_spacing_m, defaults.takeoff_spacing_m),
        min_separation_m=or_default(request.min_separation_m, defaults.min_separation_m),
        speed_reserve_mps=or_default(request.speed_reserve_mps, defaults.speed_reserve_mps),
        takeoff_points=point_list(request.takeoff_points),
        start_config=point_list(request.start_config),
        ue_stretch=point_list(getattr(request, "ue_stretch", [])),
        ue_stretch_sizes=sizes or None,
    )


def point_list(points: list) -> list[list[float]] | None:
    """Positions (m) of a geometry_msgs/Point[] field; None when it is empty."""
    return [point_array(p).tolist() for p in points] if len(points) else None


def geo_values(point: object) -> tuple[float, ...]:
    """(lat, lon, alt) of a GeoPoint message, or (lat, lon) when the altitude is NaN."""
    lat, lon, alt = (float(point.latitude), float(point.longitude), float(point.altitude))  # type: ignore[attr-defined]
    return (lat, lon) if np.isnan(alt) else (lat, lon, alt)


def stamp_plus(epoch: Time, seconds: float) -> Time:
    """``epoch`` + ``seconds`` (s) as a builtin_interfaces/Time."""
    total = int(epoch.sec) * 1_000_000_000 + int(epoch.nanosec) + round(seconds * 1e9)
    sec, nanosec = divmod(total, 1_000_000_000)
    return Time(sec=int(sec), nanosec=int(nanosec))


def trajectory_path(trajectory: Trajectory, epoch: Time, frame_id: str) -> Path:
    """One UAV's trajectory as a Path; pose stamps = epoch + arrival time (s).

    Consecutive waypoints with the same time are merged (the later one is kept), so pose
    stamps strictly increase.
    """
    times = np.asarray(trajectory.times, dtype=float)
    positions = np.asarray(trajectory.positions, dtype=float)
    keep = np.ones(times.size, dtype=bool)
    keep[:-1] = np.diff(times) > 0
    path = Path()
    path.header.frame_id = frame_id
    path.header.stamp = epoch
    for t, p in zip(times[keep], positions[keep], strict=True):
        pose = PoseStamped()
        pose.header.frame_id = frame_id
        pose.header.stamp = stamp_plus(epoch, float(t))
        pose.pose.position = point_msg(p)
        pose.pose.orientation.w = 1.0
        path.poses.append(pose)
    return path


def result_paths(result: PlanResult, epoch: Time, frame_id: str) -> list[Path]:
    """One Path per UAV of a plan result, UAV-1 (next to the BS) first."""
    return [trajectory_path(t, epoch, frame_id) for t in result.trajectories]


def fill_response(
    response: PlanRelays.Response, result: PlanResult, paths: list[Path]
) -> PlanRelays.Response:
    """Copy a plan result into a PlanRelays response; the message names the request field."""
    response.error_code = int(result.error_code)
    if result.ok:
        response.error_msg = result.message
    else:
        field = request_field(result.field)
        prefix = f"{field}: " if field else ""
        response.error_msg = f"{result.error_code.name}: {prefix}{result.message}"
    response.paths = paths if result.ok else []
    response.connection_time_s = float(result.connection_time_s)
    response.ue_rate_bps = float(result.ue_rate_bps)
    response.planning_time_s = float(result.planning_time_s)
    response.min_relay_distance_m = float(result.min_relay_distance_m)
    if hasattr(response, "ue_stretch_part"):
        response.ue_stretch_part = int(result.diagnostics.get("ue_stretch_part", 0))
    return response


def vehicles_problem(vehicles: list[int], relays: int, most: int) -> str | None:
    """Why a PlanRelays ``vehicles`` list cannot map the plan's ``relays`` UAVs onto the
    bridge's vehicles 1..``most``, or None (an empty list: UAV k on vehicle k).

    >>> vehicles_problem([2], 1, 8) is None, vehicles_problem([1, 1], 2, 8)
    (True, 'give 2 distinct vehicle numbers 1..8 (one per relay, UAV-1 first), got [1, 1]')
    """
    if not vehicles:
        return None
    if (
        len(vehicles) != relays
        or len(set(vehicles)) != relays
        or not all(1 <= v <= most for v in vehicles)
    ):
        return (
            f"give {relays} distinct vehicle numbers 1..{most} (one per relay, UAV-1 first), "
            f"got {list(vehicles)}"
        )
    return None


def relay_plan_message(
    result: PlanResult,
    paths: list[Path],
    epoch: Time,
    frame_id: str,
    plan_id: int,
    map_revision: int,
    vehicles: list[int] | None = None,
) -> RelayPlan:
    """The latched RelayPlan of a successful result (``vehicles``: PlanRelays.vehicles)."""
    msg = RelayPlan()
    msg.vehicles = [int(v) for v in vehicles or []]
    msg.header.frame_id = frame_id
    msg.header.stamp = epoch
    msg.plan_id = int(plan_id)
    msg.map_revision = int(map_revision)
    msg.planner = result.planner
    msg.bs = point_msg(result.bs) if result.bs is not None else msg.bs
    msg.ue = point_msg(result.ue) if result.ue is not None else msg.ue
    msg.min_ue_rate_bps = float(result.rate_bps or 0.0)
    msg.cc_rate_bps = float(result.r_cc_bps or 0.0)
    msg.max_speed_mps = float(result.v_max_mps or 0.0)
    msg.connection_time_s = float(result.connection_time_s)
    msg.ue_rate_bps = float(result.ue_rate_bps)
    msg.paths = paths
    if result.origin is not None:
        msg.has_geo_origin = True
        msg.geo_origin = geo_point_msg(result.origin)
    return msg
