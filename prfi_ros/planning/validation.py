"""Check a :class:`PlanRequest` against a scene; every problem is a typed error naming the field.

The flight region limits the UAVs only: the BS and the UE may stand anywhere outside a
building (and not below the ground), inside or outside the region; the channel covers the
link to them. The relays take off around the launch point: the BS when it is in the
region, else the nearest free ground point of the region (:func:`launch_point`); each on
its own point of a ring of ``takeoff_spacing_m`` (:mod:`prfi_ros.planning.takeoff`), or
at the ``takeoff_points`` the request gives, or the plan starts in the air from the
request's ``start_config``. Every pair of take-off points is ``min_separation_m`` apart;
relays in the air (``start_config``) may be closer, where they are: such a pair then never
comes closer than it starts (:func:`~prfi_ros.planning.separation.start_separation`).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from prfi_ros.geodetic import check_geodetic, geodetic_to_enu
from prfi_ros.planning.errors import (
    InsideObstacleError,
    InvalidArgumentError,
    NonFiniteInputError,
    OutsideRegionError,
    UnknownPlannerError,
    UnsupportedRelayCountError,
)
from prfi_ros.planning.geometry import Box
from prfi_ros.planning.plan_types import (
    PLANNER_NAMES,
    SUPPORTED_RELAYS,
    PlannerSettings,
    PlanRequest,
)
from prfi_ros.planning.scene import Scene
from prfi_ros.planning.separation import SEPARATION_TOLERANCE_M
from prfi_ros.planning.takeoff import free_takeoff, takeoff_ring


@dataclass(frozen=True)
class ValidRequest:
    """A checked request with every default resolved (m, bit/s, m/s, s)."""

    bs: np.ndarray
    ue: np.ndarray
    rate_bps: float
    #: where the relays take off (m): the BS, or the region's ground point nearest to it
    launch: np.ndarray
    relays: int
    planner: str
    seed: int
    r_cc_bps: float
    #: the speed the trajectories are planned at (m/s): the limit less the reserve
    v_max_mps: float
    time_budget_s: float | None
    #: (K, 3) where each relay's trajectory begins (m): its take-off point, or its
    #: position in the air when ``airborne``
    starts: np.ndarray | None = None
    #: whether the plan starts from ``start_config`` (relays in the air)
    airborne: bool = False
    #: the request field the starts come from: start_config, takeoff_points or the ring's
    #: takeoff_spacing_m
    starts_field: str = "takeoff_spacing_m"
    #: every pair of relays keeps at least this distance (m) at every time
    min_separation_m: float = 0.0
    #: neighbours of the default take-off ring are this far apart (m)
    takeoff_spacing_m: float = 0.0
    #: (N, 3) further UE positions a destination must serve too (m); None: ``ue`` alone
    ue_stretch: np.ndarray | None = None
    #: speed (m/s) kept back below the limit for catching up
    speed_reserve_mps: float = 0.0
    #: the UAVs' speed limit (m/s): the request's ``v_max`` as given (None: ``v_max_mps``
    #: plus the reserve; their sum is off by a rounding step for some values)
    speed_limit_mps: float | None = None

    def __post_init__(self) -> None:
        if self.speed_limit_mps is None:
            object.__setattr__(self, "speed_limit_mps", self.v_max_mps + self.speed_reserve_mps)
        if self.starts is None:
            starts = np.repeat(np.asarray(self.launch, dtype=float)[None, :], self.relays, 0)
            object.__setattr__(self, "starts", starts)


def _number(value: object, name: str, allow_none: bool = False) -> float | None:
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise InvalidArgumentError(name, f"{name} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise NonFiniteInputError(name, f"{name} must be finite, got {v}")
    return v


def _point(value: object, name: str, scene: Scene) -> np.ndarray:
    label = name.upper()
    if isinstance(value, str) or not isinstance(value, Sequence | np.ndarray):
        raise InvalidArgumentError(name, f"{label} must be 3 coordinates (m), got {value!r}")
    if len(value) != 3:
        raise InvalidArgumentError(name, f"{label} must have 3 coordinates (m), got {len(value)}")
    coords = [_number(v, f"{name}[{i}]") for i, v in enumerate(value)]
    p = np.asarray(coords, dtype=float)
    ground = scene.region_lo[2]
    if p[2] < ground - 1e-9:
        raise OutsideRegionError(
            name,
            f"{label} at ({p[0]:g}, {p[1]:g}, {p[2]:g}) m is below the ground (z = {ground:g} m)",
        )
    idx = int(scene.obstacle_index(p)[0])
    if idx >= 0:
        box = scene.obstacles[idx]
        raise InsideObstacleError(
            name,
            f"{label} at ({p[0]:g}, {p[1]:g}, {p[2]:g}) m is inside building "
            f"{box.name or idx} ({box.lo}..{box.hi} m)",
        )
    return p


def _geo_point(value: object, name: str, scene: Scene) -> list[float]:
    """``[lat, lon]`` or ``[lat, lon, alt]`` (deg, deg, m above the origin's altitude) -> ENU m.

    Without an altitude the terminal stands on the scene's ground (z = region min z).
    """
    label = name.upper().replace("_GEO", "")
    if scene.origin is None:
        raise InvalidArgumentError(
            name,
            f"{name} needs a scene with a geodetic origin; scene {scene.name!r} has none "
            f"(add origin: {{lat, lon, alt}} to its YAML, or give {name[:-4]} in metres)",
        )
    if isinstance(value, str) or not isinstance(value, Sequence | np.ndarray):
        raise InvalidArgumentError(
            name, f"{label} must be LAT,LON[,ALT] (deg, deg, m), got {value!r}"
        )
    if len(value) not in (2, 3):
        raise InvalidArgumentError(
            name, f"{label} must have 2 or 3 values LAT,LON[,ALT], got {len(value)}"
        )
    parts = ("lat", "lon", "alt")[: len(value)]
    values = [_number(v, f"{name}.{part}") for part, v in zip(parts, value, strict=True)]
    lat, lon, _ = check_geodetic(values[0], values[1], 0.0, name, InvalidArgumentError)
    height = values[2] if len(values) == 3 else scene.region_lo[2]
    x, y, z = geodetic_to_enu(lat, lon, height, scene.origin)
    return [float(x), float(y), float(z)]


def _position(request: PlanRequest, name: str, scene: Scene) -> np.ndarray:
    """The request's ``bs`` or ``ue`` in metres, from the ENU or the geographic field."""
    local, geo = getattr(request, name), getattr(request, f"{name}_geo")
    if geo is None:
        return _point(local, name, scene)
    if local is not None:
        raise InvalidArgumentError(
            f"{name}_geo", f"give {name} (m) or {name}_geo (lat, lon), not both"
        )
    return _point(_geo_point(geo, f"{name}_geo", scene), name, scene)


def _not_in_no_fly_zone(bs: np.ndarray, scene: Scene) -> None:
    """The relays take off at a BS in the region: it must not lie inside a no-fly zone.

    A zone standing on the ground also holds the ground points of its footprint (as
    obstacles do), since the climb from there enters it at once.
    """
    if not scene.no_fly_zones:
        return
    idx = int(scene.no_fly_index(bs)[0])
    if idx >= 0:
        zone = scene.no_fly_zones[idx]
        raise InsideObstacleError(
            "bs",
            f"BS at ({bs[0]:g}, {bs[1]:g}, {bs[2]:g}) m is inside no-fly zone "
            f"{zone.name or idx} ({zone.lo}..{zone.hi} m), where the relays would take off",
        )


#: Step (m) of the rings searched for a free take-off point around a blocked one.
_LAUNCH_STEP_M = 0.5


def launch_point(bs: np.ndarray, scene: Scene) -> np.ndarray:
    """Where the relays take off for a BS at ``bs`` (m).

    A BS in the region is its own take-off point. For a BS outside, the UAVs (which may not
    leave the region) take off at the nearest free ground point of the region: the BS
    projected onto the region's ground, or, if a building or a ground-standing no-fly zone
    covers that point, the nearest free point on rings of growing radius around it (0.5 m
    steps). Raises :class:`InsideObstacleError` naming ``bs`` if the whole ground is taken.
    """
    if scene.in_region(bs)[0]:
        return bs
    lo, hi = np.asarray(scene.region_lo), np.asarray(scene.region_hi)
    foot = np.array([*np.clip(bs[:2], lo[:2], hi[:2]), lo[2]])

    def free(points: np.ndarray) -> np.ndarray:
        return scene.in_free_space(points) & (scene.no_fly_index(points) < 0)

    if free(foot)[0]:
        return foot
    reach = float(np.linalg.norm(hi[:2] - lo[:2]))
    for radius in np.arange(_LAUNCH_STEP_M, reach + _LAUNCH_STEP_M, _LAUNCH_STEP_M):
        n = max(8, int(np.ceil(2 * np.pi * radius / _LAUNCH_STEP_M)))
        angle = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
        ring = np.column_stack(
            [foot[0] + radius * np.cos(angle), foot[1] + radius * np.sin(angle), np.full(n, lo[2])]
        )
        ring[:, :2] = np.clip(ring[:, :2], lo[:2], hi[:2])
        ok = free(ring)
        if np.any(ok):
            cand = ring[ok]
            return cand[int(np.argmin(np.linalg.norm(cand[:, :2] - bs[:2], axis=1)))]
    raise InsideObstacleError(
        "bs", "no free ground point in the region for the relays to take off from"
    )


def _point_list(value: object, name: str, k: int) -> np.ndarray:
    """(K, 3) points (m) of a request field: one point of 3 coordinates per relay."""
    if isinstance(value, str) or not isinstance(value, Sequence | np.ndarray):
        raise InvalidArgumentError(
            name, f"{name} must be {k} points of 3 coordinates (m), one per relay, got {value!r}"
        )
    if len(value) != k:
        raise InvalidArgumentError(
            name, f"{name} must give one point per relay: {k} point(s), got {len(value)}"
        )
    rows = []
    for i, p in enumerate(value):
        label = f"{name}[{i}]"
        if isinstance(p, str) or not isinstance(p, Sequence | np.ndarray) or len(p) != 3:
            raise InvalidArgumentError(
                label, f"{label} (UAV-{i + 1}) must be 3 coordinates X,Y,Z (m), got {p!r}"
            )
        rows.append([_number(v, f"{label}[{c}]") for c, v in enumerate(p)])
    return np.asarray(rows, dtype=float).reshape(k, 3)


def _where(p: np.ndarray) -> str:
    return f"({p[0]:g}, {p[1]:g}, {p[2]:g}) m"


#: Start points at most this far (m) outside the region are moved onto its boundary: the
#: round-off of positions converted back and forth (a relay hovering at a grid point on
#: the region's edge reported at -1e-10 m), not a position outside.
START_SNAP_M = 0.01


#: Relays in the air (``start_config``) at most this far (m) outside the region are planned
#: from its boundary: an autopilot overshoots a mission's corner on the region's edge by
#: decimetres (the simulated fleet by 0.24-0.26 m in ``replan_latency.py --walk``), and a
#: relay flying there cannot be refused; it flies the few decimetres to the plan's start.
START_AIR_SNAP_M = 1.0


def _snap_into_region(
    points: np.ndarray, scene: Scene, limit_m: float = START_SNAP_M
) -> np.ndarray:
    """(K, 3) ``points`` with coordinates within ``limit_m`` outside the region set onto
    its boundary; others unchanged (and refused by the checks)."""
    lo, hi = np.asarray(scene.region_lo, dtype=float), np.asarray(scene.region_hi, dtype=float)
    clipped = np.clip(points, lo, hi)
    near = np.abs(clipped - points) <= limit_m
    return np.where(near, clipped, points)


#: Relays in the air (``start_config``) at most this far (m) inside a box building, past
#: one of its walls or its roof, are planned from just outside that face: a relay cutting
#: a mission corner at a building (0.35 m inside once, ``replan_latency.py --from
#: takeoff``) flies there and cannot be refused. Deeper is refused (INSIDE_OBSTACLE).
START_AIR_PUSH_M = 1.0

#: How far (m) outside a face a pushed start is put (the interiors are open).
_PUSH_MARGIN_M = 1e-6


def _push_out_of_boxes(points: np.ndarray, scene: Scene) -> np.ndarray:
    """(K, 3) ``points``; each within :data:`START_AIR_PUSH_M` inside a box obstacle moved
    to just outside its nearest wall or roof if that is free, others unchanged."""
    out = points.copy()
    idx = scene.obstacle_index(points)
    for i in np.nonzero(idx >= 0)[0]:
        box = scene.obstacles[int(idx[i])]
        if not isinstance(box, Box):
            continue  # a prism's walls are not axis-aligned: refused as before
        lo, hi = np.asarray(box.lo, dtype=float), np.asarray(box.hi, dtype=float)
        depth = np.concatenate([points[i] - lo, hi - points[i]])
        depth[2] = np.inf  # not out through the floor
        face = int(np.argmin(depth))
        if depth[face] > START_AIR_PUSH_M:
            continue
        q = points[i].copy()
        axis = face % 3
        q[axis] = lo[axis] - _PUSH_MARGIN_M if face < 3 else hi[axis] + _PUSH_MARGIN_M
        if int(scene.obstacle_index(q)[0]) < 0 and bool(scene.in_region(q)[0]):
            out[i] = q
    return out


def _check_start_points(points: np.ndarray, name: str, scene: Scene) -> None:
    """Each point in the region, above the ground, outside buildings and no-fly zones."""
    for i, p in enumerate(points):
        label = f"{name}[{i}]"
        what = f"{label} (UAV-{i + 1}) at {_where(p)}"
        if not scene.in_region(p)[0]:
            raise OutsideRegionError(
                label,
                f"{what} is outside the flight region "
                f"({tuple(scene.region_lo)}..{tuple(scene.region_hi)} m)",
            )
        idx = int(scene.obstacle_index(p)[0])
        if idx >= 0:
            box = scene.obstacles[idx]
            raise InsideObstacleError(
                label, f"{what} is inside building {box.name or idx} ({box.lo}..{box.hi} m)"
            )
        zone_idx = int(scene.no_fly_index(p)[0])
        if zone_idx >= 0:
            zone = scene.no_fly_zones[zone_idx]
            raise InsideObstacleError(
                label,
                f"{what} is inside no-fly zone {zone.name or zone_idx} ({zone.lo}..{zone.hi} m)",
            )
        if not free_takeoff(p, scene)[0]:
            raise InsideObstacleError(label, f"{what} is not in free space")


def _check_separated(points: np.ndarray, name: str, min_separation_m: float) -> None:
    """Every pair of the (K, 3) start points at least ``min_separation_m`` apart."""
    k = points.shape[0]
    for i in range(k):
        for j in range(i + 1, k):
            d = float(np.linalg.norm(points[i] - points[j]))
            if d < min_separation_m - SEPARATION_TOLERANCE_M:
                raise InvalidArgumentError(
                    name,
                    f"{name}: UAV-{i + 1} and UAV-{j + 1} are {d:.3g} m apart, below "
                    f"min_separation_m = {min_separation_m:g} m",
                )


def _distance_setting(value: object, name: str, default: float) -> float:
    v = _number(value, name, allow_none=True)
    v = default if v is None else v
    if v < 0:
        raise InvalidArgumentError(name, f"{name} must be >= 0 m, got {v:g}")
    return v


def resolve_starts(
    request: PlanRequest,
    scene: Scene,
    launch: np.ndarray,
    ue: np.ndarray,
    relays: int,
    spacing_m: float,
    min_separation_m: float,
) -> tuple[np.ndarray, str]:
    """(K, 3) start of each relay's trajectory (m) and the field it comes from.

    ``start_config`` (in the air) or ``takeoff_points`` as the request gives them, else
    the take-off ring around ``launch``; checked to be free, in the region, and (on the
    ground) pairwise ``min_separation_m`` apart. Relays in the air are where they are: a
    pair of ``start_config`` closer than that is planned to never come closer.
    """
    if request.start_config is not None and request.takeoff_points is not None:
        raise InvalidArgumentError(
            "start_config",
            "give takeoff_points (on the ground) or start_config (in the air), not both",
        )
    for name in ("start_config", "takeoff_points"):
        value = getattr(request, name)
        if value is not None:
            limit = START_AIR_SNAP_M if name == "start_config" else START_SNAP_M
            points = _snap_into_region(_point_list(value, name, relays), scene, limit)
            if name == "start_config":
                points = _push_out_of_boxes(points, scene)
            _check_start_points(points, name, scene)
            if name == "takeoff_points":
                _check_separated(points, name, min_separation_m)
            return points, name
    if relays >= 2 and spacing_m < min_separation_m - SEPARATION_TOLERANCE_M:
        raise InvalidArgumentError(
            "takeoff_spacing_m",
            f"takeoff_spacing_m = {spacing_m:g} m puts neighbouring relays closer than "
            f"min_separation_m = {min_separation_m:g} m at take-off",
        )
    return takeoff_ring(launch, ue, relays, spacing_m, scene), "takeoff_spacing_m"


#: Planners whose destinations honour ``ue_stretch`` (the benchmarks' fixed points are
#: judged at ``ue`` alone; prfi_plus' refinement ends where the stretch is served too).
STRETCH_PLANNERS = ("prfi", "prfi_plus", "prm")


def _ue_stretch(request: PlanRequest, scene: Scene, planner: str) -> np.ndarray | None:
    """(N, 3) checked ``ue_stretch`` points (m), or None when the request gives none."""
    value = request.ue_stretch
    if value is None:
        return None
    if isinstance(value, str) or not isinstance(value, Sequence | np.ndarray):
        raise InvalidArgumentError(
            "ue_stretch", f"ue_stretch must be a list of X,Y,Z points (m), got {value!r}"
        )
    if len(value) == 0:
        return None
    if planner not in STRETCH_PLANNERS:
        raise InvalidArgumentError(
            "ue_stretch",
            f"planner {planner} judges its destination at ue alone; ue_stretch needs "
            f"{' or '.join(STRETCH_PLANNERS)}",
        )
    return np.stack([_point(p, f"ue_stretch[{i}]", scene) for i, p in enumerate(value)])


def stretch_parts(request: PlanRequest) -> list[list | None]:
    """The ``ue_stretch`` alternatives of a request with ``ue_stretch_sizes``, best first
    (None: ``ue`` alone); :class:`InvalidArgumentError` naming ``ue_stretch_sizes`` if the
    sizes do not split ``ue_stretch``."""
    sizes = request.ue_stretch_sizes
    points = [] if request.ue_stretch is None else request.ue_stretch
    if isinstance(sizes, str) or not isinstance(sizes, Sequence | np.ndarray):
        raise InvalidArgumentError(
            "ue_stretch_sizes", f"ue_stretch_sizes must be a list of counts, got {sizes!r}"
        )
    if len(sizes) == 0 or any(
        isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 0 for n in sizes
    ):
        raise InvalidArgumentError(
            "ue_stretch_sizes",
            f"ue_stretch_sizes must be one or more counts >= 0 (0: ue alone), got {list(sizes)}",
        )
    if isinstance(points, str) or not isinstance(points, Sequence | np.ndarray):
        raise InvalidArgumentError(
            "ue_stretch", f"ue_stretch must be a list of X,Y,Z points (m), got {points!r}"
        )
    if int(sum(sizes)) != len(points):
        raise InvalidArgumentError(
            "ue_stretch_sizes",
            f"ue_stretch_sizes {list(sizes)} add up to {int(sum(sizes))} points, "
            f"ue_stretch has {len(points)}",
        )
    bounds = np.concatenate([[0], np.cumsum(np.asarray(sizes, dtype=np.int64))])
    return [list(points[a:b]) if b > a else None for a, b in itertools.pairwise(bounds)]


def validate_request(request: PlanRequest, scene: Scene, settings: PlannerSettings) -> ValidRequest:
    """Return the checked request, or raise the typed error of its first bad field."""
    planner = request.planner
    if planner not in PLANNER_NAMES:
        raise UnknownPlannerError(
            "planner", f"unknown planner {planner!r}; choose one of {', '.join(PLANNER_NAMES)}"
        )
    relays = request.relays
    if isinstance(relays, bool) or not isinstance(relays, int | np.integer):
        raise InvalidArgumentError("relays", f"relays must be an integer, got {relays!r}")
    supported = SUPPORTED_RELAYS[planner]
    if int(relays) not in supported:
        raise UnsupportedRelayCountError(
            "relays",
            f"planner {planner} supports {', '.join(map(str, supported))} relay(s), not {relays}",
        )
    bs = _position(request, "bs", scene)
    _not_in_no_fly_zone(bs, scene)
    launch = launch_point(bs, scene)
    ue = _position(request, "ue", scene)
    if request.ue_stretch_sizes is not None:
        stretch_parts(request)  # the sizes split the points (each is checked below)
    ue_stretch = _ue_stretch(request, scene, planner)
    rate = _number(request.rate_bps, "rate_bps")
    if rate <= 0:
        raise InvalidArgumentError("rate_bps", f"rate_bps must be > 0 bit/s, got {rate:g}")
    r_cc = _number(request.r_cc_bps, "r_cc_bps", allow_none=True)
    r_cc = settings.r_cc_bps if r_cc is None else r_cc
    if r_cc < 0:
        raise InvalidArgumentError("r_cc_bps", f"r_cc_bps must be >= 0 bit/s, got {r_cc:g}")
    v_max = _number(request.v_max, "v_max", allow_none=True)
    v_max = settings.v_max_mps if v_max is None else v_max
    if v_max <= 0:
        raise InvalidArgumentError("v_max", f"v_max must be > 0 m/s, got {v_max:g}")
    reserve = _number(request.speed_reserve_mps, "speed_reserve_mps", allow_none=True)
    reserve = settings.speed_reserve_mps if reserve is None else reserve
    if not 0 <= reserve < v_max:
        raise InvalidArgumentError(
            "speed_reserve_mps",
            f"speed_reserve_mps must be >= 0 and below v_max ({v_max:g} m/s), got {reserve:g}",
        )
    budget = _number(request.time_budget_s, "time_budget_s", allow_none=True)
    if budget is not None and budget <= 0:
        raise InvalidArgumentError("time_budget_s", f"time_budget_s must be > 0 s, got {budget:g}")
    spacing = _distance_setting(
        request.takeoff_spacing_m, "takeoff_spacing_m", settings.takeoff_spacing_m
    )
    separation = _distance_setting(
        request.min_separation_m, "min_separation_m", settings.min_separation_m
    )
    starts, starts_field = resolve_starts(
        request, scene, launch, ue, int(relays), spacing, separation
    )
    seed = request.seed
    if seed is None:
        seed = int(np.random.SeedSequence().entropy % (2**32))
    elif isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise InvalidArgumentError("seed", f"seed must be an integer >= 0, got {seed!r}")
    return ValidRequest(
        bs=bs,
        ue=ue,
        rate_bps=rate,
        launch=launch,
        relays=int(relays),
        planner=planner,
        seed=int(seed),
        r_cc_bps=r_cc,
        v_max_mps=v_max - reserve,
        time_budget_s=budget,
        starts=starts,
        airborne=starts_field == "start_config",
        starts_field=starts_field,
        min_separation_m=separation,
        takeoff_spacing_m=spacing,
        ue_stretch=ue_stretch,
        speed_reserve_mps=reserve,
        speed_limit_mps=v_max,
    )
