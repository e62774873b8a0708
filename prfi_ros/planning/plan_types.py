"""Plan requests, planner settings and plan results (the ``prfi plan --json`` contract)."""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from dataclasses import field as dc_field
from numbers import Integral, Real
from typing import Any

from prfi_ros.geodetic import GeoPoint
from prfi_ros.planning.channels import CHANNEL_NAMES
from prfi_ros.planning.errors import ConfigError, ErrorCode, PlanningTimeoutError
from prfi_ros.planning.trajectory import Trajectory

#: Planner names accepted by :class:`PlanRequest`.
PLANNER_NAMES = ("prfi", "prfi_plus", "prm", "benchmark1", "benchmark2", "benchmark3")

#: Largest relay count any planner accepts (Q-space has 3K dimensions; beyond 6 relays the
#: nearest-neighbour roadmap no longer covers it with a few hundred samples).
MAX_RELAYS = 6

#: Relay counts each planner supports. PRFI is the paper's two-relay algorithm (its
#: feasible initialisation plans UAV-2, then UAV-1 to serve it); with one relay the same
#: steps apply to the single UAV, with K relays they run along the chain (UAV-K's tentative
#: path, then UAV-(K−1) … UAV-1 each serving the ones above it). Plain PR works for any K.
#: Benchmark 1 is one UAV,
#: benchmark 2 spreads K UAVs evenly on the BS–UE line (K = 2 is the paper's), benchmark 3
#: is the paper's two-UAV construction of Proposition 1. PRFI+ is PRFI followed by the
#: continuous-time refinement of :mod:`prfi_ros.planning.refine`.
SUPPORTED_RELAYS: dict[str, tuple[int, ...]] = {
    "prfi": tuple(range(1, MAX_RELAYS + 1)),
    "prfi_plus": tuple(range(1, MAX_RELAYS + 1)),
    "prm": tuple(range(1, MAX_RELAYS + 1)),
    "benchmark1": (1,),
    "benchmark2": tuple(range(1, MAX_RELAYS + 1)),
    "benchmark3": (2,),
}


@dataclass(frozen=True)
class PlannerSettings:
    """Per-planner defaults and algorithm parameters (units: bit/s, m/s, m, s)."""

    r_cc_bps: float = 1_000.0
    v_max_mps: float = 2.5
    #: speed (m/s) of v_max kept back for catching up: trajectories fly at most v_max minus this
    speed_reserve_mps: float = 0.0
    n_samples: int = 500  # C, the number of sampled configuration points
    neighbours: int = 50  # nearest neighbours per node of the roadmap
    planning_channel: str = "los"  # what PRFI/PRM plan on: "los" or "tomographic"
    evaluation_channel: str = "tomographic"  # what T_c and the UE rate are reported on
    grid_counts: tuple[int, int, int] | None = None  # override the scene's flight grid
    grid_spacing: tuple[float, float, float] | None = None
    edge_check_spacing_m: float | None = None  # default: half of min(grid step, feature)
    eval_dt_s: float = 0.1  # time step of the evaluation grid
    extended_graph_weights: str = "paper"  # eq. (4) "paper" (UAV-1 distance) or "time"
    benchmark_height_m: float | None = None  # default: 1 m above the tallest obstacle
    max_lazy_iterations: int = 1000  # shortest-path rounds of lazy edge checking
    max_sampling_rounds: int = 200  # rejection-sampling rounds per plan
    capacity_cache_mb: float = 256.0  # bound of the per-scene cache of grid capacity rows
    dense_capacity_max_points: int = 2000  # grids up to this size compute all pairs at once
    memory_limit_mb: float | None = None  # refuse larger preparations; default: half the RAM
    refine_rounds: int = 12  # prfi_plus: shortcut rounds (each applies the best of a batch)
    refine_batch: int = 32  # prfi_plus: random candidate shortcuts per round
    refine_starts: int = 4  # prfi_plus: waypoints a direct step towards the UE may start from
    refine_channel: str = "evaluation"  # prfi_plus judges r_UE on: "evaluation" | "planning"
    refine_lattice_m: float = 2.5  # prfi_plus: spacing (m) of its destination lattice (0: off)
    # take-off ring: neighbours this far apart (0: all at the launch point, as in the paper)
    takeoff_spacing_m: float = 0.0
    min_separation_m: float = 0.0  # every pair of relays at least this far apart at all times

    def __post_init__(self) -> None:
        """Reject a bad setting at construction, naming it (:class:`ConfigError`)."""
        _check_number(self.r_cc_bps, "r_cc_bps", minimum=0.0)
        _check_number(self.v_max_mps, "v_max_mps", positive=True)
        _check_number(self.speed_reserve_mps, "speed_reserve_mps", minimum=0.0)
        if self.speed_reserve_mps >= self.v_max_mps:
            raise ConfigError(
                "speed_reserve_mps",
                f"must be below v_max_mps ({self.v_max_mps:g} m/s), got {self.speed_reserve_mps!r}",
            )
        _check_int(self.n_samples, "n_samples", minimum=0)
        _check_int(self.neighbours, "neighbours", minimum=1)
        _check_int(self.max_lazy_iterations, "max_lazy_iterations", minimum=1)
        _check_int(self.max_sampling_rounds, "max_sampling_rounds", minimum=1)
        _check_int(self.refine_rounds, "refine_rounds", minimum=0)
        _check_int(self.refine_batch, "refine_batch", minimum=1)
        _check_int(self.refine_starts, "refine_starts", minimum=0)
        _check_number(self.eval_dt_s, "eval_dt_s", positive=True)
        _check_number(self.refine_lattice_m, "refine_lattice_m", minimum=0.0)
        _check_number(self.capacity_cache_mb, "capacity_cache_mb", minimum=0.0)
        _check_int(self.dense_capacity_max_points, "dense_capacity_max_points", minimum=0)
        _check_number(self.takeoff_spacing_m, "takeoff_spacing_m", minimum=0.0)
        _check_number(self.min_separation_m, "min_separation_m", minimum=0.0)
        if self.memory_limit_mb is not None:
            _check_number(self.memory_limit_mb, "memory_limit_mb", positive=True)
        if self.edge_check_spacing_m is not None:
            _check_number(self.edge_check_spacing_m, "edge_check_spacing_m", positive=True)
        if self.benchmark_height_m is not None:
            _check_number(self.benchmark_height_m, "benchmark_height_m")
        for key, choices in (
            ("planning_channel", CHANNEL_NAMES),
            ("evaluation_channel", CHANNEL_NAMES),
            ("extended_graph_weights", EXTENDED_GRAPH_WEIGHTS),
            ("refine_channel", ("evaluation", "planning")),
        ):
            value = getattr(self, key)
            if value not in choices:
                raise ConfigError(key, f"must be one of {', '.join(choices)}, got {value!r}")


#: The paper's take-off (Sec. II): every relay at the launch point, no separation enforced.
#: The experiments of Figs. 3–5 and the pinned plans use it.
PAPER_TAKEOFF: dict[str, float] = {"takeoff_spacing_m": 0.0, "min_separation_m": 0.0}


#: What ``prfi plan`` and the planner node default to: relays on a ring 6 m apart, kept at
#: least 5 m apart at all times (real vehicles cannot share one spot).
RING_TAKEOFF: dict[str, float] = {"takeoff_spacing_m": 6.0, "min_separation_m": 5.0}


def paper_settings(**overrides: Any) -> PlannerSettings:
    """:class:`PlannerSettings` at the paper's take-off (:data:`PAPER_TAKEOFF`), plus overrides."""
    return PlannerSettings(**{**PAPER_TAKEOFF, **overrides})


#: Edge weights of the extended graph (eq. 4): UAV-1's distance, or the step's travel time.
EXTENDED_GRAPH_WEIGHTS = ("paper", "time")


def _check_number(
    value: object, key: str, minimum: float | None = None, positive: bool = False
) -> None:
    ok = isinstance(value, Real) and not isinstance(value, bool) and math.isfinite(value)
    if ok and minimum is not None:
        ok = value >= minimum
    if ok and positive:
        ok = value > 0
    if not ok:
        bound = " > 0" if positive else f" >= {minimum:g}" if minimum is not None else ""
        raise ConfigError(key, f"must be a finite number{bound}, got {value!r}")


def _check_int(value: object, key: str, minimum: int) -> None:
    if isinstance(value, bool) or not isinstance(value, Integral) or value < minimum:
        raise ConfigError(key, f"must be an integer >= {minimum}, got {value!r}")


@dataclass(frozen=True)
class PlanRequest:
    """One plan request: positions (m), rates (bit/s), speed (m/s), budget (s).

    ``None`` means the planner's setting (``r_cc_bps``, ``v_max``), no budget, or a fresh
    seed (reported in the result). ``time_budget_s`` bounds planning alone, not the
    per-scene preparation.

    ``bs_geo``/``ue_geo`` give a terminal as ``(lat, lon[, alt])`` instead (degrees, degrees,
    metres above the scene origin's altitude; without ``alt`` on the scene's ground), on a
    scene with a geodetic origin; then ``bs``/``ue`` are ``None``.

    Take-off and separation (m): ``takeoff_points`` gives each relay's take-off point
    (K × 3, scene frame; default a ring of ``takeoff_spacing_m`` around the launch point,
    :mod:`prfi_ros.planning.takeoff`); ``start_config`` (K × 3) instead starts the plan from
    the relays' current positions in the air (replanning in flight). ``min_separation_m``
    is kept by every pair of relays at every time. ``None``: the planner's setting.

    ``ue_stretch`` (N × 3, m): further UE positions the destination must serve as well as
    ``ue`` (a walking UE's predicted positions): a destination CP then gives r_UE >= rate
    at every one of them. ``None`` (the default): ``ue`` alone. The sets of ``prfi``,
    ``prfi_plus`` and ``prm`` honour it; T_c is judged at ``ue``.

    ``speed_reserve_mps`` (m/s, >= 0, below ``v_max``): speed kept back for a vehicle that
    falls behind its plan to catch up without flying faster than ``v_max``: the
    trajectories are planned at ``v_max - speed_reserve_mps`` (T_c is theirs), the result's
    ``v_max_mps`` stays the limit. ``None``: the planner's setting (0: plan at ``v_max``).

    ``ue_stretch_sizes`` (ints >= 0, summing to the number of ``ue_stretch`` points):
    ``ue_stretch`` then holds several stretches one after the other, best first (a size 0:
    ``ue`` alone); they are planned in turn, in one call sharing ``time_budget_s``, and
    the first that plans is the result (``diagnostics["ue_stretch_part"]``: its index;
    ``["ue_stretch_tries"]``: each try). ``None``: ``ue_stretch`` is one stretch.
    """

    bs: Sequence[float] | None
    ue: Sequence[float] | None
    rate_bps: float
    relays: int = 2
    planner: str = "prfi"
    seed: int | None = None
    r_cc_bps: float | None = None
    v_max: float | None = None
    time_budget_s: float | None = None
    bs_geo: Sequence[float] | None = None
    ue_geo: Sequence[float] | None = None
    takeoff_points: Sequence[Sequence[float]] | None = None
    start_config: Sequence[Sequence[float]] | None = None
    takeoff_spacing_m: float | None = None
    min_separation_m: float | None = None
    ue_stretch: Sequence[Sequence[float]] | None = None
    ue_stretch_sizes: Sequence[int] | None = None
    speed_reserve_mps: float | None = None


def _finite_or_none(value: float | None) -> float | None:
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


@dataclass
class PlanResult:
    """The outcome of one request. Failures carry an ``error_code`` and a ``message``.

    ``connection_time_s`` and ``ue_rate_bps`` are evaluated on the evaluation channel
    (tomographic by default); ``connection_time_s`` is finite exactly when ``status`` is
    ``"success"``. Benchmarks also return their trajectory when they fail (for rate-vs-time
    curves); other planners return none on failure.
    """

    status: str
    error_code: ErrorCode
    message: str
    planner: str = ""
    relays: int = 0
    seed: int | None = None
    field: str | None = None
    planning_time_s: float = 0.0
    preparation_time_s: float = 0.0
    trajectories: list[Trajectory] = dc_field(default_factory=list)
    connection_time_s: float = math.inf
    ue_rate_bps: float = 0.0
    planned_cost_s: float = math.inf
    initial_cost_s: float = math.inf
    bs: tuple[float, ...] | None = None
    ue: tuple[float, ...] | None = None
    rate_bps: float | None = None
    r_cc_bps: float | None = None
    v_max_mps: float | None = None
    speed_reserve_mps: float = 0.0
    starts: list[list[float]] | None = None
    airborne: bool = False
    min_separation_m: float | None = None
    min_relay_distance_m: float = math.inf
    scene_name: str = ""
    scene_path: str | None = None
    frame: str = "map"
    origin: GeoPoint | None = None
    diagnostics: dict[str, Any] = dc_field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """Whether the plan succeeded."""
        return self.status == "success"

    def to_json_dict(self) -> dict[str, Any]:
        """The ``prfi plan --json`` object (non-finite numbers become ``null``).

        ``origin`` (``{"lat", "lon", "alt"}``: deg, deg, m AMSL of the ENU origin) is there
        whenever the scene has a geodetic origin. ``starts`` is each relay's take-off point
        (or, with ``airborne``, its position in the air when the plan starts), m;
        ``min_relay_distance_m`` the closest two relays come on the returned trajectories
        (exact; ``null`` with one relay).
        """

        def vec(v: Sequence[float] | None) -> list[float] | None:
            return None if v is None else [float(x) for x in v]

        out = {
            "status": self.status,
            "error_code": int(self.error_code),
            "error_name": self.error_code.name,
            "message": self.message,
            "field": self.field,
            "planner": self.planner,
            "relays": self.relays,
            "seed": self.seed,
            "scene": {"name": self.scene_name, "path": self.scene_path},
            "frame": self.frame,
            "bs": vec(self.bs),
            "ue": vec(self.ue),
            "rate_bps": _finite_or_none(self.rate_bps),
            "r_cc_bps": _finite_or_none(self.r_cc_bps),
            "v_max_mps": _finite_or_none(self.v_max_mps),
            "speed_reserve_mps": float(self.speed_reserve_mps),
            "starts": self.starts,
            "airborne": self.airborne,
            "min_separation_m": _finite_or_none(self.min_separation_m),
            "min_relay_distance_m": _finite_or_none(self.min_relay_distance_m),
            "planning_time_s": self.planning_time_s,
            "preparation_time_s": self.preparation_time_s,
            "connection_time_s": _finite_or_none(self.connection_time_s),
            "ue_rate_bps": _finite_or_none(self.ue_rate_bps),
            "planned_cost_s": _finite_or_none(self.planned_cost_s),
            "initial_cost_s": _finite_or_none(self.initial_cost_s),
            "trajectories": [tr.to_waypoints() for tr in self.trajectories],
            "diagnostics": self.diagnostics,
        }
        if self.origin is not None:
            out["origin"] = self.origin.to_json_dict()
        return out


class Deadline:
    """A wall-clock budget; :meth:`check` raises :class:`PlanningTimeoutError` once spent."""

    def __init__(self, budget_s: float | None) -> None:
        self.budget_s = budget_s
        self.start = time.perf_counter()
        self.end = math.inf if budget_s is None else self.start + budget_s

    def remaining_s(self) -> float:
        """Seconds left (inf without a budget)."""
        return self.end - time.perf_counter()

    def check(self, stage: str) -> None:
        """Raise if the budget is spent, naming the ``stage`` that was running."""
        if time.perf_counter() > self.end:
            raise PlanningTimeoutError(
                "time_budget_s",
                f"planning exceeded its budget of {self.budget_s:.3g} s during {stage}",
            )
