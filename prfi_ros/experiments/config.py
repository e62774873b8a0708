"""An experiment's configuration, its per-realization seeds and its settings sidecar.

Every realization has its own seed, derived from the run's ``seed``, the kind of draw, the
swept value and the realization index, and from nothing else: results do not depend on the
worker count, the order tasks finish in, which points are swept alongside, or whether the
run was interrupted and resumed. Figs. 3 and 4 draw the same way, so at the same rate they
share their BS–UE pairs.

>>> config = ExperimentConfig(figure="fig4", points=(50.0, 90.0), mc=3, seed=1)
>>> config.rate_bps(50.0), config.point_key(50.0)
(50000000.0, 50000000)
>>> a, b = (realization_seed(1, "below_rate", 50_000_000, r) for r in (0, 1))
>>> a == realization_seed(1, "below_rate", 50_000_000, 0), a != b
(True, True)
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from prfi_ros.experiments.draws import DEFAULT_PADDING_M
from prfi_ros.experiments.figures import ALL_METHODS, FIGURES, FigureSpec
from prfi_ros.planning import InvalidArgumentError, PlannerSettings, paper_settings

#: Version of the CSV / sidecar layout; bumped when the columns change.
FORMAT_VERSION = 3

#: Codes of the draw kinds in the seed derivation (never renumber: it changes every draw).
DRAW_CODES: dict[str, int] = {"below_rate": 1, "at_distance": 2}


def realization_seed(seed: int, draw: str, point_key: int, realization: int) -> int:
    """The seed (a 32-bit integer) of one realization, from the run's ``seed``."""
    ss = np.random.SeedSequence(
        entropy=int(seed), spawn_key=(DRAW_CODES[draw], int(point_key), int(realization))
    )
    return int(ss.generate_state(1, np.uint32)[0])


def draw_rng(realization_seed_value: int) -> np.random.Generator:
    """The generator of a realization's BS–UE draw."""
    return np.random.default_rng(np.random.SeedSequence([int(realization_seed_value), 0]))


def planner_seed(realization_seed_value: int) -> int:
    """The ``PlanRequest.seed`` every method gets in a realization (32-bit integer)."""
    ss = np.random.SeedSequence([int(realization_seed_value), 1])
    return int(ss.generate_state(1, np.uint32)[0])


def format_point(value: float) -> str:
    """The swept value as written in the CSV's ``point`` column (``160``, ``12.5``)."""
    return f"{float(value):.12g}"


@dataclass(frozen=True)
class ExperimentConfig:
    """A run of one figure: swept ``points`` (Mbit/s or m), ``mc`` realizations each.

    ``rate_mbps`` is the fixed required rate of a distance sweep (Fig. 5). ``scene`` and
    ``radio`` are bundled names or YAML paths. ``time_budget_s`` bounds each plan;
    ``curve_dt_s`` is the time step (s) of the recorded UE rate vs time (Fig. 3).
    ``bound_lattice_m`` is the lattice spacing (m) of the per-realization lower bound on
    T_c (:mod:`prfi_ros.planning.bound`).
    """

    figure: str
    points: tuple[float, ...] = ()
    mc: int = 50
    seed: int = 0
    methods: tuple[str, ...] = ()  # default: the figure's (FigureSpec.default_methods)
    rate_mbps: float | None = None
    scene: str = "paper_city"
    radio: str = "paper"
    settings: PlannerSettings = field(default_factory=paper_settings)
    time_budget_s: float | None = 120.0
    curve_dt_s: float = 0.5
    padding_m: float = DEFAULT_PADDING_M
    bound_lattice_m: float = 2.0

    def __post_init__(self) -> None:
        if self.figure not in FIGURES:
            raise InvalidArgumentError(
                "figure", f"unknown figure {self.figure!r}; choose one of {', '.join(FIGURES)}"
            )
        spec = FIGURES[self.figure]
        points = tuple(float(p) for p in (self.points or spec.default_points))
        object.__setattr__(self, "points", points)
        field_name = "rates" if spec.sweep == "rate" else "distances"
        for p in points:
            if not math.isfinite(p) or p <= 0:
                raise InvalidArgumentError(field_name, f"swept values must be > 0, got {p:g}")
        if len(set(map(format_point, points))) != len(points):
            raise InvalidArgumentError(field_name, f"swept values repeat: {points}")
        if self.figure == "fig3" and len(points) != 1:
            raise InvalidArgumentError("rates", "fig3 plots one required rate; give exactly one")
        if spec.sweep == "distance":
            rate = spec.default_rate_mbps if self.rate_mbps is None else float(self.rate_mbps)
            if rate is None or not math.isfinite(rate) or rate <= 0:
                raise InvalidArgumentError("rate", f"rate must be > 0 Mbit/s, got {rate}")
            object.__setattr__(self, "rate_mbps", float(rate))
        elif self.rate_mbps is not None:
            raise InvalidArgumentError("rate", f"{self.figure} sweeps the rate; use --rates")
        if isinstance(self.mc, bool) or not isinstance(self.mc, int) or self.mc < 1:
            raise InvalidArgumentError("mc", f"need at least 1 realization, got {self.mc!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise InvalidArgumentError("seed", f"seed must be an integer >= 0, got {self.seed!r}")
        methods = tuple(self.methods) or spec.default_methods
        unknown = [m for m in methods if m not in ALL_METHODS]
        if unknown or len(set(methods)) != len(methods):
            raise InvalidArgumentError(
                "methods",
                f"methods must be distinct names from {', '.join(ALL_METHODS[:6])} or "
                "<planner>_k<K> (planner prfi, prfi_plus or benchmark2, K = 1 … 6); "
                f"got {', '.join(map(str, unknown or methods))}",
            )
        object.__setattr__(self, "methods", tuple(m for m in ALL_METHODS if m in methods))
        if self.time_budget_s is not None and not self.time_budget_s > 0:
            raise InvalidArgumentError("time_budget_s", "the time budget must be > 0 s")
        if not (math.isfinite(self.curve_dt_s) and self.curve_dt_s > 0):
            raise InvalidArgumentError("curve_dt_s", "the curve time step must be > 0 s")
        if not (math.isfinite(self.padding_m) and self.padding_m >= 0):
            raise InvalidArgumentError("padding_m", "the padding must be >= 0 m")
        if not (math.isfinite(self.bound_lattice_m) and self.bound_lattice_m > 0):
            raise InvalidArgumentError("bound_lattice_m", "the bound's lattice must be > 0 m")

    @property
    def spec(self) -> FigureSpec:
        """The figure's specification."""
        return FIGURES[self.figure]

    def rate_bps(self, point: float) -> float:
        """The required UE rate (bit/s) at a swept value."""
        if self.spec.sweep == "rate":
            return float(point) * 1e6
        assert self.rate_mbps is not None
        return self.rate_mbps * 1e6

    def point_key(self, point: float) -> int:
        """The integer naming a swept value in the seed: bit/s for rates, mm for distances."""
        scale = 1e6 if self.spec.sweep == "rate" else 1e3
        return round(float(point) * scale)

    def seed_of(self, point: float, realization: int) -> int:
        """The realization seed of ``(point, realization)``."""
        return realization_seed(self.seed, self.spec.draw, self.point_key(point), realization)

    # ------------------------------------------------------------------ sidecar
    def result_settings(self) -> dict[str, Any]:
        """Everything that changes a row's numbers: must match to resume a run."""
        from prfi_ros.planning import load_radio_profile
        from prfi_ros.planning.config_paths import resolve_config_file

        scene_file = resolve_config_file(self.scene, "scenes")
        return {
            "format": FORMAT_VERSION,
            "figure": self.figure,
            "seed": self.seed,
            "rate_mbps": self.rate_mbps,
            "scene": {
                "name": str(self.scene),
                "sha256": hashlib.sha256(scene_file.read_bytes()).hexdigest(),
            },
            "radio": load_radio_profile(self.radio).to_dict(),
            "planner_settings": _jsonable(asdict(self.settings)),
            "time_budget_s": self.time_budget_s,
            "curve_dt_s": self.curve_dt_s,
            "padding_m": self.padding_m,
            "bound_lattice_m": self.bound_lattice_m,
            "code_sha256": code_fingerprint(),
        }

    def extent(self) -> dict[str, Any]:
        """What is computed (may grow between resumed runs): points, realizations, methods."""
        return {"points": list(self.points), "mc": self.mc, "methods": list(self.methods)}


def _jsonable(value: Any) -> Any:
    if isinstance(value, tuple | list):
        return [_jsonable(v) for v in value]
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    return value


def code_fingerprint() -> str:
    """SHA-256 of the sources the numbers depend on: the planning library, draws, runner."""
    import prfi_ros.planning as planning

    here = Path(__file__).parent
    files = sorted(Path(planning.__file__).parent.glob("*.py"))
    files += [here / "draws.py", here / "runner.py"]
    h = hashlib.sha256()
    for f in files:
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()
