"""Run a figure's Monte Carlo realizations, in parallel and resumably, into CSV files.

One task is one (swept value, realization): draw the BS–UE pair from the realization's
seed, plan it with every method still missing, and evaluate each plan on the evaluation
channel (the tomographic model by default; the planners assume the LOS model). Workers are
separate processes, each preparing the planner once. Every finished task's rows are
appended to ``DIR/<fig>.csv`` at once; at the end the rows are sorted by (point,
realization, method), so the file does not depend on the worker count or timing. Only the
``planning_time_s`` column (wall-clock time) differs between runs.

Fig. 3 also writes ``DIR/fig3_rates.csv``: the UE rate r_UE(t) of every realization and
method on the evaluation channel, every ``curve_dt_s`` seconds from take-off to the end of
the trajectory (the UAVs hover at their last waypoint afterwards).
"""

from __future__ import annotations

import math
import signal
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from multiprocessing import get_context
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from prfi_ros.experiments.config import (
    ExperimentConfig,
    draw_rng,
    format_point,
    planner_seed,
)
from prfi_ros.experiments.draws import Draw, draw_at_distance, draw_below_rate
from prfi_ros.experiments.figures import ALL_METHODS, METHOD_PLANNER, METHOD_RELAYS
from prfi_ros.experiments.store import (
    CsvStore,
    Row,
    read_sidecar,
    settings_differences,
    write_sidecar,
)
from prfi_ros.planning import ConfigError, Planner, PlanRequest, PlanResult, PrfiError
from prfi_ros.planning.bound import ReachabilityBound
from prfi_ros.planning.separation import closest_approach
from prfi_ros.planning.takeoff import takeoff_ring
from prfi_ros.planning.validation import launch_point

#: Columns of ``DIR/<fig>.csv``: one row per realization and method.
COLUMNS: tuple[str, ...] = (
    "figure",
    "point",
    "realization",
    "seed",
    "planner_seed",
    "rate_bps",
    "bs_x",
    "bs_y",
    "bs_z",
    "ue_x",
    "ue_y",
    "ue_z",
    "distance_m",
    "direct_rate_bps",
    "method",
    "relays",
    "status",
    "error_code",
    "error_name",
    "connection_time_s",
    "ue_rate_end_bps",
    "planning_time_s",
    "planned_cost_s",
    "lower_bound_s",
    "min_relay_distance_m",
    "separation_violations",
    "message",
)

#: Columns of ``DIR/fig3_rates.csv``: r_UE(t) samples of every realization and method.
CURVE_COLUMNS: tuple[str, ...] = ("point", "realization", "method", "t_s", "ue_rate_bps")

#: Columns that legitimately differ between two runs of the same settings.
NONDETERMINISTIC_COLUMNS: tuple[str, ...] = ("planning_time_s",)

Key = tuple[str, int, str]


def _num(x: float | None) -> str:
    """A number as written in the CSV; empty for None and non-finite values."""
    if x is None or not math.isfinite(float(x)):
        return ""
    return f"{float(x):.12g}"


def separation_violations(result: PlanResult, min_separation_m: float) -> int:
    """1 if the result's trajectories bring two relays closer than ``min_separation_m`` (m,
    exact closest approach), else 0 (also with no trajectory)."""
    if not result.trajectories:
        return 0
    return int(not closest_approach(result.trajectories).keeps(min_separation_m))


def draw_request(
    draw: Draw,
    seed: int,
    rate_bps: float,
    relays: int = 2,
    planner: str = "prfi",
    time_budget_s: float | None = None,
) -> PlanRequest:
    """The plan request of an experiment draw, as :class:`Worker` makes it: the draw's BS
    and UE, the required UE rate ``rate_bps`` (bit/s), ``relays`` relays planned by
    ``planner``, the planner seed of the realization ``seed`` (:func:`planner_seed`) and
    ``time_budget_s`` (s; None: no budget)."""
    return PlanRequest(
        bs=tuple(draw.bs.tolist()),
        ue=tuple(draw.ue.tolist()),
        rate_bps=rate_bps,
        relays=relays,
        planner=planner,
        seed=planner_seed(seed),
        time_budget_s=time_budget_s,
    )


def row_key(row: Row) -> Key:
    """(point, realization, method) of a row."""
    return (row["point"], int(row["realization"]), row["method"])


def row_order(row: Row) -> tuple[float, int, int, float]:
    """Canonical order: point, realization, method (in :data:`ALL_METHODS` order), time."""
    m = ALL_METHODS.index(row["method"]) if row["method"] in ALL_METHODS else len(ALL_METHODS)
    t = float(row["t_s"]) if "t_s" in row else 0.0
    return (float(row["point"]), int(row["realization"]), m, t)


@dataclass(frozen=True)
class Task:
    """One (swept value, realization) and the methods still to run on it."""

    point: float
    realization: int
    methods: tuple[str, ...]


@dataclass
class TaskOutput:
    """Rows (and r_UE(t) samples) of one task."""

    rows: list[Row]
    curves: list[Row] = field(default_factory=list)


class Worker:
    """Plans tasks of one configuration; holds the prepared planner."""

    def __init__(self, config: ExperimentConfig) -> None:
        from prfi_ros.planning import load_radio_profile, load_scene

        self.config = config
        scene = load_scene(config.scene)
        radio = load_radio_profile(config.radio)
        self.planner = Planner(scene, radio, config.settings)
        self.planner.prepare([METHOD_PLANNER[m] for m in config.methods])
        self.channel = self.planner.evaluation_channel
        self._bound: ReachabilityBound | None = None

    def lower_bound_s(self, d: Draw, relays: int, rate_bps: float) -> float:
        """The reachability lower bound on T_c (s) of this draw on the evaluation channel."""
        if self._bound is None:
            self._bound = ReachabilityBound(
                self.planner.scene, self.channel, self.config.bound_lattice_m
            )
        s = self.config.settings
        launch = launch_point(d.bs, self.planner.scene)
        lb = self._bound.bound_s(d.bs, d.ue, launch, relays, rate_bps, s.r_cc_bps, s.v_max_mps)
        # on a take-off ring every relay starts that close to the launch point, or closer
        try:
            ring = takeoff_ring(launch, d.ue, relays, s.takeoff_spacing_m, self.planner.scene)
        except PrfiError:  # no ring fits: the plans fail, the bound is the launch point's
            ring = launch[None, :]
        offset = float(np.linalg.norm(ring - launch, axis=1).max())
        return max(0.0, lb - offset / s.v_max_mps)

    def draw(self, point: float, realization: int) -> tuple[int, Draw]:
        """The realization seed and BS–UE draw of ``(point, realization)``."""
        cfg = self.config
        seed = cfg.seed_of(point, realization)
        rng = draw_rng(seed)
        if cfg.spec.draw == "below_rate":
            d = draw_below_rate(rng, self.channel, cfg.rate_bps(point), cfg.padding_m)
        else:
            d = draw_at_distance(rng, self.channel, float(point), cfg.padding_m)
        return seed, d

    def run(self, task: Task) -> TaskOutput:
        """Draw the realization and run each of ``task.methods`` on it."""
        cfg = self.config
        seed, d = self.draw(task.point, task.realization)
        p_seed = planner_seed(seed)
        rate = cfg.rate_bps(task.point)
        out = TaskOutput(rows=[])
        bounds: dict[int, float] = {}
        for method in task.methods:
            k = METHOD_RELAYS[method]
            if k not in bounds:
                bounds[k] = self.lower_bound_s(d, k, rate)
            result = self.planner.plan(
                draw_request(d, seed, rate, k, METHOD_PLANNER[method], cfg.time_budget_s)
            )
            row = self._row(task, seed, p_seed, d, method, rate, result)
            row["lower_bound_s"] = _num(bounds[k])
            out.rows.append(row)
            if cfg.spec.curves and result.trajectories:
                out.curves += self._curve(task, method, d, result)
        return out

    def _row(
        self,
        task: Task,
        seed: int,
        p_seed: int,
        d: Draw,
        method: str,
        rate: float,
        result: PlanResult,
    ) -> Row:
        ok = result.status == "success" and math.isfinite(result.connection_time_s)
        return {
            "figure": self.config.figure,
            "point": format_point(task.point),
            "realization": str(task.realization),
            "seed": str(seed),
            "planner_seed": str(p_seed),
            "rate_bps": _num(rate),
            "bs_x": _num(d.bs[0]),
            "bs_y": _num(d.bs[1]),
            "bs_z": _num(d.bs[2]),
            "ue_x": _num(d.ue[0]),
            "ue_y": _num(d.ue[1]),
            "ue_z": _num(d.ue[2]),
            "distance_m": _num(d.distance_m),
            "direct_rate_bps": _num(d.direct_rate_bps),
            "method": method,
            "relays": str(METHOD_RELAYS[method]),
            "status": "success" if ok else "failure",
            "error_code": str(int(result.error_code)),
            "error_name": result.error_code.name,
            "connection_time_s": _num(result.connection_time_s) if ok else "",
            "ue_rate_end_bps": _num(result.ue_rate_bps) if result.trajectories else "",
            "planning_time_s": f"{result.planning_time_s:.6f}",
            "planned_cost_s": _num(result.planned_cost_s),
            "min_relay_distance_m": _num(result.min_relay_distance_m)
            if result.trajectories
            else "",
            "separation_violations": str(
                separation_violations(result, self.config.settings.min_separation_m)
            ),
            "message": result.message,
        }

    def _curve(self, task: Task, method: str, d: Draw, result: PlanResult) -> list[Row]:
        from prfi_ros.planning import relay_rates
        from prfi_ros.planning.evaluation import positions_at

        dt = self.config.curve_dt_s
        t_end = max(tr.duration_s for tr in result.trajectories)
        times = dt * np.arange(math.ceil(t_end / dt - 1e-9) + 1)
        pos = positions_at(result.trajectories, times)
        _, r_ue = relay_rates(self.channel, d.bs, pos, d.ue, self.config.settings.r_cc_bps)
        point, real = format_point(task.point), str(task.realization)
        return [
            {
                "point": point,
                "realization": real,
                "method": method,
                "t_s": _num(t),
                "ue_rate_bps": _num(r),
            }
            for t, r in zip(times, r_ue, strict=True)
        ]


# ---------------------------------------------------------------------- worker processes
_WORKER: Worker | None = None


def _init_worker(config: ExperimentConfig) -> None:
    global _WORKER
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C
    _WORKER = Worker(config)


def _run_in_worker(task: Task) -> TaskOutput:
    assert _WORKER is not None, "worker not initialised"
    return _WORKER.run(task)


# ---------------------------------------------------------------------- the run
class Progress(Protocol):
    """What the runner reports progress to (a ``tqdm`` bar fits)."""

    def update(self, n: int = 1) -> Any:
        """``n`` more rows are done."""

    def close(self) -> Any:
        """The run ended."""


#: Builds a progress reporter from (total rows, rows already done).
ProgressFactory = Callable[[int, int], Progress]


@dataclass
class RunOutcome:
    """What a run did: the rows of its extent, file paths, counts and wall time (s)."""

    config: ExperimentConfig
    rows: list[Row]
    curves: list[Row]
    csv_path: Path
    curves_path: Path | None
    sidecar_path: Path
    computed_rows: int
    resumed_rows: int
    wall_time_s: float


def output_paths(out_dir: Path, figure: str) -> tuple[Path, Path, Path]:
    """(rows CSV, r_UE(t) CSV, settings sidecar) of ``figure`` in ``out_dir``."""
    out_dir = Path(out_dir)
    return (
        out_dir / f"{figure}.csv",
        out_dir / f"{figure}_rates.csv",
        out_dir / f"{figure}.json",
    )


def _check_resume(sidecar: Path, csv_path: Path, settings: dict[str, Any]) -> None:
    import json

    old = read_sidecar(sidecar)
    if old is None:
        raise ConfigError(
            "out",
            f"{csv_path} exists but its settings file {sidecar.name} does not, so it cannot "
            "be resumed safely: use --restart to start over, or another --out",
        )
    new = json.loads(json.dumps(settings))
    diff = settings_differences(old["settings"], new)
    if diff:
        raise ConfigError(
            diff[0],
            f"{csv_path} was made with different settings ({', '.join(diff)}); "
            "resuming would mix results: use --restart to start over, or another --out",
        )


def plan_tasks(config: ExperimentConfig, done: set[Key]) -> list[Task]:
    """Tasks of the extent still missing rows, realization-major (spreads partial results)."""
    tasks = []
    for r in range(config.mc):
        for p in config.points:
            key_p = format_point(p)
            missing = tuple(m for m in config.methods if (key_p, r, m) not in done)
            if missing:
                tasks.append(Task(p, r, missing))
    return tasks


def in_extent(config: ExperimentConfig, row: Row) -> bool:
    """Whether a row belongs to the configuration's points, realizations and methods."""
    points = {format_point(p) for p in config.points}
    return (
        row["point"] in points
        and int(row["realization"]) < config.mc
        and row["method"] in config.methods
    )


def run_experiment(
    config: ExperimentConfig,
    out_dir: Path,
    jobs: int = 1,
    restart: bool = False,
    progress: ProgressFactory | None = None,
    scheduler: str | None = None,
) -> RunOutcome:
    """Compute every missing row of ``config`` into ``out_dir``; returns the extent's rows.

    Existing rows are kept if the sidecar's settings match (else :class:`ConfigError`,
    unless ``restart``, which deletes the figure's files first). ``jobs`` > 1 runs tasks in
    that many worker processes; ``scheduler`` (``tcp://HOST:PORT`` or ``local:N``) runs them
    on a Dask cluster instead (:mod:`prfi_ros.experiments.cluster`), with the same rows.
    """
    t0 = time.perf_counter()
    cluster = None
    if scheduler is not None:
        from prfi_ros.experiments.cluster import parse_scheduler

        cluster = parse_scheduler(scheduler)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    csv_path, curves_path, sidecar = output_paths(out_dir, config.figure)
    rows_store = CsvStore(csv_path, COLUMNS)
    curve_store = CsvStore(curves_path, CURVE_COLUMNS) if config.spec.curves else None
    settings = config.result_settings()
    if restart:
        rows_store.remove()
        if curve_store is not None:
            curve_store.remove()
        sidecar.unlink(missing_ok=True)
    if rows_store.exists():
        _check_resume(sidecar, csv_path, settings)
    rows = {row_key(r): r for r in rows_store.load()}
    curves: list[Row] = []
    if curve_store is not None:
        curves = [c for c in curve_store.load() if row_key(c) in rows]
        curve_store.rewrite(curves)
    write_sidecar(sidecar, settings, config.extent())

    tasks = plan_tasks(config, set(rows))
    total = sum(len(t.methods) for t in tasks)
    resumed = sum(1 for r in rows.values() if in_extent(config, r))
    bar = progress(total + resumed, resumed) if progress else None

    def record(output: TaskOutput) -> None:
        if curve_store is not None and output.curves:
            curve_store.append(output.curves)
            curves.extend(output.curves)
        rows_store.append(output.rows)
        for r in output.rows:
            rows[row_key(r)] = r
        if bar is not None:
            bar.update(len(output.rows))

    try:
        if cluster is not None and tasks:
            from prfi_ros.experiments.cluster import run_on_dask

            run_on_dask(config, tasks, cluster, record)
        elif jobs <= 1 or len(tasks) <= 1:
            worker = Worker(config) if tasks else None
            for task in tasks:
                assert worker is not None
                record(worker.run(task))
        else:
            _run_pool(config, tasks, jobs, record)
    finally:
        if bar is not None:
            bar.close()
        rows_store.close()
        if curve_store is not None:
            curve_store.close()
    rows_store.rewrite(rows.values(), sort_key=row_order)
    if curve_store is not None:
        curve_store.rewrite(curves, sort_key=row_order)
    final = sorted((r for r in rows.values() if in_extent(config, r)), key=row_order)
    final_curves = sorted((c for c in curves if in_extent(config, c)), key=row_order)
    return RunOutcome(
        config=config,
        rows=final,
        curves=final_curves,
        csv_path=csv_path,
        curves_path=curves_path if curve_store is not None else None,
        sidecar_path=sidecar,
        computed_rows=total,
        resumed_rows=resumed,
        wall_time_s=time.perf_counter() - t0,
    )


def _run_pool(
    config: ExperimentConfig,
    tasks: list[Task],
    jobs: int,
    record: Callable[[TaskOutput], None],
) -> None:
    """Run ``tasks`` on ``jobs`` spawned worker processes, recording outputs as they end.

    At most ``2 × jobs`` tasks are in flight, so an interruption loses little work.
    """
    ctx = get_context("spawn")
    pool = ProcessPoolExecutor(
        max_workers=jobs, mp_context=ctx, initializer=_init_worker, initargs=(config,)
    )
    pending: set[Future[TaskOutput]] = set()
    queue = iter(tasks)
    try:
        for task in queue:
            pending.add(pool.submit(_run_in_worker, task))
            if len(pending) >= 2 * jobs:
                break
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in finished:
                try:
                    output = fut.result()
                except BrokenProcessPool as exc:
                    raise RuntimeError(
                        "a worker process died (its traceback is above). Scripts that call "
                        "run_experiment with jobs > 1 must do so under "
                        "`if __name__ == '__main__':` (workers are spawned)"
                    ) from exc
                record(output)
                nxt = next(queue, None)
                if nxt is not None:
                    pending.add(pool.submit(_run_in_worker, nxt))
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)
