"""Check a :class:`PlanRequest` against a scene; every problem is a typed error naming the field."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from prfi_ros.planning.errors import (
    InsideObstacleError,
    InvalidArgumentError,
    NonFiniteInputError,
    OutsideRegionError,
    UnknownPlannerError,
    UnsupportedRelayCountError,
)
from prfi_ros.planning.plan_types import (
    PLANNER_NAMES,
    SUPPORTED_RELAYS,
    PlannerSettings,
    PlanRequest,
)
from prfi_ros.planning.scene import Scene


@dataclass(frozen=True)
class ValidRequest:
    """A checked request with every default resolved (m, bit/s, m/s, s)."""

    bs: np.ndarray
    ue: np.ndarray
    rate_bps: float
    relays: int
    planner: str
    seed: int
    r_cc_bps: float
    v_max_mps: float
    time_budget_s: float | None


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
    if not scene.in_region(p)[0]:
        raise OutsideRegionError(
            name,
            f"{label} at ({p[0]:g}, {p[1]:g}, {p[2]:g}) m is outside the region "
            f"{scene.region_lo}..{scene.region_hi} m",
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


def _not_in_no_fly_zone(bs: np.ndarray, scene: Scene) -> None:
    """The relays take off at the BS: it must not lie inside a no-fly zone.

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
            f"{zone.name or idx} ({zone.lo}..{zone.hi} m), where the "
            "relays would take off",
        )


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
    bs = _point(request.bs, "bs", scene)
    _not_in_no_fly_zone(bs, scene)
    ue = _point(request.ue, "ue", scene)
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
    budget = _number(request.time_budget_s, "time_budget_s", allow_none=True)
    if budget is not None and budget <= 0:
        raise InvalidArgumentError("time_budget_s", f"time_budget_s must be > 0 s, got {budget:g}")
    seed = request.seed
    if seed is None:
        seed = int(np.random.SeedSequence().entropy % (2**32))
    elif isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise InvalidArgumentError("seed", f"seed must be an integer >= 0, got {seed!r}")
    return ValidRequest(
        bs=bs,
        ue=ue,
        rate_bps=rate,
        relays=int(relays),
        planner=planner,
        seed=int(seed),
        r_cc_bps=r_cc,
        v_max_mps=v_max,
        time_budget_s=budget,
    )
