"""The planner facade used by the CLI, the ROS node and the experiments.

>>> from prfi_ros.planning import Planner, PlanRequest, load_scene, load_radio_profile
>>> planner = Planner(load_scene("paper_city"), load_radio_profile("paper"))
>>> result = planner.plan(PlanRequest(bs=(5, 5, 0), ue=(95, 95, 0), rate_bps=100e6, seed=1))
>>> result.status, len(result.trajectories), result.connection_time_s < 60
('success', 2, True)
>>> planner.plan(PlanRequest(bs=(5, 5, 0), ue=(15, 15, 0), rate_bps=1e8)).error_code.name
'INSIDE_OBSTACLE'
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Iterable
from dataclasses import replace

import numpy as np

from prfi_ros.planning.baselines import benchmark_trajectories, stop_at_best_rate
from prfi_ros.planning.channels import Channel, make_channel
from prfi_ros.planning.errors import (
    ErrorCode,
    NoValidTrajectoryError,
    PrfiError,
    SeparationViolationError,
    UnreachableRateError,
)
from prfi_ros.planning.evaluation import Evaluation, evaluate
from prfi_ros.planning.feasible_init import feasible_initialization
from prfi_ros.planning.grid import FlightGrid
from prfi_ros.planning.lattice_search import lattice_candidates, prepare_lattice, retimed
from prfi_ros.planning.memory_guard import check_memory, grid_bytes, memory_limit_bytes
from prfi_ros.planning.plan_types import Deadline, PlannerSettings, PlanRequest, PlanResult
from prfi_ros.planning.prepared import (
    PreparedScene,
    RequestContext,
    hop_name,
    limiting_hop_message,
    path_cost_s,
)
from prfi_ros.planning.radio import RadioProfile
from prfi_ros.planning.refine import (
    Settled,
    ball_targets,
    direct_flights,
    grid_targets,
    path_times,
    paths_feasible,
    sampled_keys,
    settle,
    shortcut,
)
from prfi_ros.planning.roadmap import roadmap_shortest_path
from prfi_ros.planning.sampling import sample_around_path, sample_uniform
from prfi_ros.planning.scene import Scene
from prfi_ros.planning.separation import closest_approach, configs_separated, start_separation
from prfi_ros.planning.trajectory import Trajectory, trajectories_from_configs
from prfi_ros.planning.validation import (
    STRETCH_PLANNERS,
    ValidRequest,
    stretch_parts,
    validate_request,
)


class Planner:
    """Plans on one scene with one radio profile; per-scene preparation is cached.

    ``plan`` never raises for a bad request: every :class:`PrfiError` becomes a failure
    result with its code, field and message. ``validate`` raises them instead.
    Thread-safe: preparation happens once, plans share it read-only.
    """

    def __init__(
        self, scene: Scene, radio: RadioProfile, settings: PlannerSettings | None = None
    ) -> None:
        self.scene = scene
        self.radio = radio
        self.settings = settings or PlannerSettings()
        self.planning_channel: Channel = make_channel(self.settings.planning_channel, scene, radio)
        self.evaluation_channel: Channel = make_channel(
            self.settings.evaluation_channel, scene, radio
        )
        self._prepared: PreparedScene | None = None
        self._lock = threading.Lock()
        self.preparation_time_s = 0.0

    # ------------------------------------------------------------------ preparation
    def prepare(self, planners: Iterable[str] = ()) -> float:
        """Build the flight grid, its capacity cache and the scene's solid sets once; with
        ``"prfi_plus"`` among ``planners`` also PRFI+'s search lattice (else its first plan
        builds it). Returns the time all preparation took so far (s)."""
        with self._lock:
            if self._prepared is None:
                t0 = time.perf_counter()
                s = self.settings
                grid = FlightGrid(
                    self.scene,
                    counts=s.grid_counts,
                    spacing=s.grid_spacing,
                    memory_check=self._memory_check,
                )
                self._prepared = PreparedScene(
                    self.scene,
                    self.planning_channel,
                    grid,
                    s.edge_check_spacing_m,
                    s.capacity_cache_mb,
                    s.dense_capacity_max_points,
                    memory_limit_bytes(s.memory_limit_mb),
                )
                self.preparation_time_s = time.perf_counter() - t0
            if "prfi_plus" in set(planners) and self.settings.refine_lattice_m > 0:
                t0 = time.perf_counter()
                if prepare_lattice(self._prepared, self.settings.refine_lattice_m):
                    self.preparation_time_s += time.perf_counter() - t0
        return self.preparation_time_s

    def _memory_check(self, n_all: int, n_upper: int) -> None:
        """Refuse a grid whose preparation and plans would not fit (INVALID_CONFIG)."""
        s = self.settings
        field = (
            "grid_counts"
            if s.grid_counts is not None
            else "grid_spacing"
            if s.grid_spacing is not None
            else "flight_grid"
        )
        check_memory(
            field,
            grid_bytes(n_all, n_upper, s.capacity_cache_mb, s.dense_capacity_max_points),
            f"up to {n_upper:,} flight-grid points (their adjacency, capacity cache and a "
            "plan's sets)",
            memory_limit_bytes(s.memory_limit_mb),
        )

    @property
    def prepared(self) -> PreparedScene:
        """The per-scene preparation (built on first use)."""
        self.prepare()
        assert self._prepared is not None
        return self._prepared

    @property
    def grid(self) -> FlightGrid:
        """The flight grid F̄_G."""
        return self.prepared.grid

    # ------------------------------------------------------------------ requests
    def validate(self, request: PlanRequest) -> ValidRequest:
        """Check ``request``; raises the typed error of its first bad field."""
        return validate_request(request, self.scene, self.settings)

    def context(self, valid: ValidRequest) -> RequestContext:
        """The per-request context (BS/UE capacity vectors) on the prepared scene."""
        return RequestContext(
            self.prepared,
            valid.bs,
            valid.ue,
            valid.relays,
            valid.rate_bps,
            valid.r_cc_bps,
            valid.v_max_mps,
            launch=valid.launch,
            starts=valid.starts,
            min_separation_m=valid.min_separation_m,
            ue_stretch=valid.ue_stretch,
        )

    def evaluate(
        self, trajectories: list[Trajectory], valid: ValidRequest, channel: Channel | None = None
    ) -> Evaluation:
        """Evaluate trajectories for a request on ``channel`` (default: evaluation channel)."""
        return evaluate(
            trajectories,
            channel or self.evaluation_channel,
            valid.bs,
            valid.ue,
            valid.rate_bps,
            valid.r_cc_bps,
            valid.v_max_mps,
            dt_s=self.settings.eval_dt_s,
            scene=self.scene,
            min_separation_m=start_separation(valid.starts, valid.min_separation_m),
        )

    def plan(self, request: PlanRequest) -> PlanResult:
        """Plan one request; failures are results, never exceptions.

        With ``ue_stretch_sizes``: the stretches in turn, the first that plans
        (:meth:`_plan_first_stretch`)."""
        if request.ue_stretch_sizes is not None:
            return self._plan_first_stretch(request)
        return self._plan_one(request)

    def _plan_first_stretch(self, request: PlanRequest) -> PlanResult:
        """Plan ``request``'s ``ue_stretch`` parts in turn, sharing its time budget; the
        first success, else the last failure. A failure no other stretch can mend (a bad
        field, the start, the budget) ends the tries."""
        t0 = time.perf_counter()
        try:
            self.validate(request)  # every field and stretch point, named as given
        except PrfiError as err:
            if err.field != "ue_stretch" or request.planner in STRETCH_PLANNERS:
                return self._plan_one(request)  # the same error, as a failure result
            # a planner judging ue alone (a benchmark): its stretches are refused one by
            # one below, and the UE alone (a size 0) planned
        parts = stretch_parts(request)
        budget = request.time_budget_s
        tries: list[dict[str, object]] = []
        result = None
        for part in parts:
            left = None if budget is None else float(budget) - (time.perf_counter() - t0)
            if left is not None and left <= 0 and result is not None:
                break
            sub = replace(request, ue_stretch=part, ue_stretch_sizes=None)
            if left is not None:
                sub = replace(sub, time_budget_s=max(left, 1e-6))
            result = self._plan_one(sub)
            tries.append(
                {
                    "points": 0 if part is None else len(part),
                    "error": result.error_code.name,
                    "planning_time_s": result.planning_time_s,
                }
            )
            if result.ok or not _another_stretch_may_plan(result):
                break
        assert result is not None
        result.diagnostics["ue_stretch_part"] = len(tries) - 1
        result.diagnostics["ue_stretch_tries"] = tries
        result.planning_time_s = time.perf_counter() - t0
        return result

    def _plan_one(self, request: PlanRequest) -> PlanResult:
        """Plan one request (its ``ue_stretch`` one stretch)."""
        is_benchmark = isinstance(request.planner, str) and request.planner.startswith("benchmark")
        t0 = time.perf_counter()
        result = PlanResult(
            status="failure",
            error_code=ErrorCode.UNKNOWN,
            message="",
            planner=str(request.planner),
            relays=request.relays if isinstance(request.relays, int) else 0,
            scene_name=self.scene.name,
            scene_path=self.scene.source,
            frame=self.scene.frame,
            origin=self.scene.origin,
            preparation_time_s=self.preparation_time_s,
        )
        try:
            if not is_benchmark:
                # a grid too fine for the memory limit is a failure result (INVALID_CONFIG)
                result.preparation_time_s = self.prepare()
                t0 = time.perf_counter()
            valid = self.validate(request)
            result.bs, result.ue = tuple(valid.bs.tolist()), tuple(valid.ue.tolist())
            result.rate_bps, result.r_cc_bps = valid.rate_bps, valid.r_cc_bps
            result.v_max_mps, result.seed = valid.speed_limit_mps, valid.seed
            result.speed_reserve_mps = valid.speed_reserve_mps
            result.starts, result.airborne = valid.starts.tolist(), valid.airborne
            result.min_separation_m = valid.min_separation_m
            deadline = Deadline(valid.time_budget_s)
            if valid.planner.startswith("benchmark"):
                self._plan_benchmark(valid, result)
            else:
                self._plan_roadmap(valid, deadline, result)
        except PrfiError as err:
            result.status = "failure"
            result.error_code = err.code
            result.field = err.field
            result.message = err.message
            if not _keeps_failed_trajectory(result):
                result.trajectories = []
            result.connection_time_s = math.inf
        except Exception as exc:  # a bug must not take a node down: report it as UNKNOWN
            result.status = "failure"
            result.error_code = ErrorCode.UNKNOWN
            result.field = None
            result.message = f"internal error: {type(exc).__name__}: {exc}"
            result.trajectories = []
            result.connection_time_s = math.inf
        result.planning_time_s = time.perf_counter() - t0
        return result

    # ------------------------------------------------------------------ planners
    def _finish(
        self, result: PlanResult, trajs: list[Trajectory], valid: ValidRequest
    ) -> Evaluation:
        ev = self.evaluate(trajs, valid)
        result.trajectories = trajs
        result.connection_time_s = ev.connection_time_s
        result.ue_rate_bps = ev.final_ue_rate_bps
        result.min_relay_distance_m = ev.min_relay_distance_m
        result.diagnostics["evaluation_valid"] = ev.valid
        result.diagnostics["evaluation_problems"] = ev.problems
        if not ev.separation_ok:
            # the planners check every edge exactly; this is the last line of defence
            need = start_separation(valid.starts, valid.min_separation_m)
            raise SeparationViolationError(
                "min_separation_m",
                f"{valid.planner}: " + closest_approach(trajs, need).describe(need),
            )
        return ev

    def _plan_roadmap(self, valid: ValidRequest, deadline: Deadline, result: PlanResult) -> None:
        s = self.settings
        ctx = self.context(valid)
        deadline.check("request set-up")
        rng = np.random.default_rng(valid.seed)
        k = valid.relays
        diag = result.diagnostics
        start = np.full((1, k), -1)
        if not ctx.starts_at_launch and not ctx.is_feasible(start)[0]:
            raise NoValidTrajectoryError(valid.starts_field, _start_problem(ctx, valid))
        if ctx.c_bs_ue >= valid.rate_bps if ctx.starts_at_launch else ctx.is_destination(start)[0]:
            # The BS already serves the UE directly on the planning channel: the start CP
            # [q_BS, q_BS] is a destination of Sec. III-C, so the relays stay at the BS
            # (at their take-off points, or where they are in the air).
            # Deliberately the planning channel, not the evaluation one: PRFI plans with the
            # model it assumes (LOS in the paper). When BS and UE are out of LOS but the
            # tomographic direct rate suffices, it plans a flight whose T_c, judged on the
            # evaluation channel, is 0 all the same (docs/PLANNING.md, "Direct link").
            trajs = [Trajectory(np.zeros(1), ctx.starts[j][None, :]) for j in range(k)]
            result.planned_cost_s = result.initial_cost_s = 0.0
            diag["direct_link"] = True
        else:
            if valid.planner in ("prfi", "prfi_plus"):
                init = feasible_initialization(
                    ctx, deadline, s.extended_graph_weights, s.max_lazy_iterations
                )
                init_dest = np.nonzero(ctx.is_destination(init.nodes))[0]
                first_dest = int(init_dest[0]) if init_dest.size else init.nodes.shape[0] - 1
                result.initial_cost_s = path_cost_s(init.configs[: first_dest + 1], valid.v_max_mps)
                diag.update(lifts=init.lifts, initial_cps=int(init.nodes.shape[0]))
                samples, stats = sample_around_path(
                    ctx, init.configs, s.n_samples, rng, deadline, s.max_sampling_rounds
                )
                nodes = np.concatenate([init.nodes, samples], axis=0)
                forced = [(i, i + 1) for i in range(init.nodes.shape[0] - 1)]
            else:
                reachable, message = limiting_hop_message(ctx)
                if not reachable:
                    raise UnreachableRateError("rate_bps", message)
                samples, stats = sample_uniform(
                    ctx, s.n_samples, rng, deadline, s.max_sampling_rounds
                )
                nodes = np.concatenate([np.full((1, k), -1), samples], axis=0)
                forced = []
            if ctx.min_separation_m > 0:  # CPs with two relays too close are no nodes
                n0 = nodes.shape[0] - samples.shape[0]
                near = ~configs_separated(ctx.positions(samples), ctx.min_separation_m)
                nodes = np.delete(nodes, n0 + np.nonzero(near)[0], axis=0)
                diag["samples_too_close"] = int(near.sum())
            diag.update(
                samples=stats.accepted,
                sample_draws=stats.draws,
                single_element_uavs=stats.single_element_uavs,
                sampling_set_sizes=stats.set_sizes,
            )
            deadline.check("roadmap construction")
            rm = roadmap_shortest_path(
                ctx, nodes, s.neighbours, deadline, forced, s.max_lazy_iterations
            )
            diag.update(roadmap_nodes=rm.n_nodes, roadmap_edges=rm.n_edges)
            result.planned_cost_s = rm.cost_s
            configs = rm.configs
            if valid.planner == "prfi_plus":
                configs = self._refine(ctx, configs, ctx.positions(nodes), rng, deadline)
                result.planned_cost_s = path_cost_s(configs, valid.v_max_mps)
                diag.update(roadmap_cost_s=rm.cost_s, refined_cps=int(configs.shape[0]))
            trajs = trajectories_from_configs(configs, valid.v_max_mps)
        diag["edges_checked"] = ctx.edges_checked
        if ctx.takeoff_widenings:
            diag["takeoff_widenings"] = ctx.takeoff_widenings
        deadline.check("evaluation")
        ev = self._finish(result, trajs, valid)
        if not math.isfinite(ev.connection_time_s):
            raise NoValidTrajectoryError(
                None, "the planned trajectory does not reach the rate on the evaluation channel"
            )
        result.status = "success"
        result.error_code = ErrorCode.SUCCESS
        result.message = (
            f"{valid.planner}: {k} relay(s), connection after {ev.connection_time_s:.2f} s"
        )

    def _refine(
        self,
        ctx: RequestContext,
        configs: np.ndarray,
        nodes: np.ndarray,
        rng: np.random.Generator,
        deadline: Deadline,
    ) -> np.ndarray:
        """PRFI+: the roadmap path shortcut and cut at its earliest connection, or a
        direct step towards a roadmap CP if that connects sooner (:mod:`.refine`)."""
        s = self.settings
        judge = self.evaluation_channel if s.refine_channel == "evaluation" else None
        dt = s.eval_dt_s
        best = shortcut(ctx, configs, rng, deadline, s.refine_rounds, s.refine_batch, dt, judge)
        start = configs[0]
        if best.t_end > 0:
            radius = ctx.v_max_mps * best.t_end
            targets = np.concatenate(
                [
                    nodes,
                    grid_targets(ctx, start, judge),
                    ball_targets(ctx, start, radius, judge),
                ],
                axis=0,
            )
            # one straight step from the take-off, or from a waypoint of the best path
            path = best.configs
            times = path_times(path, ctx.v_max_mps)
            for n in range(min(path.shape[0] - 1, s.refine_starts)):
                t0 = float(times[n])
                rel = (best.t_c - t0, best.t_end - t0)
                direct = direct_flights(ctx, path[n], targets, rel, dt, judge)
                if direct is None:
                    continue
                new = settle(ctx, np.concatenate([path[:n], direct], axis=0), dt, judge)
                if new.key() < best.key():
                    best = new
        if s.refine_lattice_m > 0 and best.t_end > 0:
            best = self._lattice_refine(ctx, best, rng, deadline)
        if best.t_end > 0 and best.configs.shape[0] > 2:
            # each relay on its own at v_max instead of eq. (5) lockstep, if that holds
            own = retimed(best.configs, ctx.v_max_mps)
            if paths_feasible(ctx, [own])[0]:
                new = settle(ctx, own, dt, judge)
                if new.key() < best.key():
                    best = new
        return best.configs

    def _lattice_refine(
        self, ctx: RequestContext, best: Settled, rng: np.random.Generator, deadline: Deadline
    ) -> Settled:
        """PRFI+: the relays' own shortest lattice paths to the destinations they reach
        soonest (:mod:`.lattice_search`), if one passes every check and connects sooner."""
        s = self.settings
        judge = self.evaluation_channel if s.refine_channel == "evaluation" else None
        dt = s.eval_dt_s
        cands = lattice_candidates(ctx, s.refine_lattice_m, best.t_end, judge)
        if not cands:
            return best
        keys = sampled_keys(ctx, cands, dt, judge)
        order = sorted(
            (key, i) for i, key in enumerate(keys) if key < best.key() and math.isfinite(key[0])
        )
        if not order:
            return best
        picked = [cands[i] for _, i in order]
        ok = np.nonzero(paths_feasible(ctx, picked))[0]
        rounds, batch = s.refine_rounds, s.refine_batch
        for i in ok[:2]:  # the two best that pass, each shortcut
            new = shortcut(ctx, picked[i], rng, deadline, rounds, batch, dt, judge)
            if new.key() < best.key():
                best = new
        return best

    def _plan_benchmark(self, valid: ValidRequest, result: PlanResult) -> None:
        trajs = benchmark_trajectories(
            valid.planner,
            self.scene,
            valid.bs,
            valid.ue,
            valid.relays,
            valid.v_max_mps,
            self.settings.benchmark_height_m,
            launch=valid.launch,
            starts=valid.starts,
            min_separation_m=valid.min_separation_m,
        )
        trajs = stop_at_best_rate(
            trajs,
            self.evaluation_channel,
            valid.bs,
            valid.ue,
            valid.r_cc_bps,
            self.settings.eval_dt_s,
        )
        ev = self._finish(result, trajs, valid)
        result.planned_cost_s = ev.connection_time_s
        result.diagnostics["feasible_rates"] = ev.feasible_rates
        if not ev.positions_ok:
            raise NoValidTrajectoryError(None, f"{valid.planner}: " + "; ".join(ev.problems))
        if not math.isfinite(ev.connection_time_s):
            raise NoValidTrajectoryError(
                "rate_bps",
                f"{valid.planner} never reaches {valid.rate_bps:.4g} bit/s "
                f"(best {ev.final_ue_rate_bps:.4g} bit/s)",
            )
        result.status = "success"
        result.error_code = ErrorCode.SUCCESS
        result.message = f"{valid.planner}: connection after {ev.connection_time_s:.2f} s"


def _start_problem(ctx: RequestContext, valid: ValidRequest) -> str:
    """Why the relays' start configuration is not connected (r_k < r_CC)."""
    caps = ctx.node_hop_capacities(np.full((1, ctx.relays), -1))[0]
    hop = int(np.argmax(caps[:-1] < ctx.thr_feasible[:-1]))
    where = {
        "start_config": "at start_config",
        "takeoff_points": "at takeoff_points",
    }.get(valid.starts_field, "on the take-off ring")
    return (
        f"the relays {where} are not connected: the {hop_name(hop, ctx.relays)} hop "
        f"carries {caps[hop]:.4g} bit/s, below the {ctx.thr_feasible[hop]:.4g} bit/s the "
        "relays' command and control need (r_k >= r_CC)"
    )


#: Failures of one ``ue_stretch`` another (shorter) stretch may not have.
_STRETCH_FAILURES = (
    ErrorCode.UNREACHABLE_RATE,
    ErrorCode.NO_VALID_TRAJECTORY,
    ErrorCode.SEPARATION_VIOLATION,
)


def _another_stretch_may_plan(result: PlanResult) -> bool:
    """Whether a failed try of one stretch leaves the next one a chance (not a failure
    of the start, which every stretch shares)."""
    if result.field == "ue_stretch":
        return True  # a planner that judges ue alone refused it: the UE alone may plan
    return result.error_code in _STRETCH_FAILURES and result.field not in (
        "start_config",
        "takeoff_points",
    )


def _keeps_failed_trajectory(result: PlanResult) -> bool:
    """Benchmarks keep their (failed) trajectory, for rate-vs-time curves, unless it breaks
    the separation: such a trajectory is not flown."""
    return (
        result.planner.startswith("benchmark")
        and bool(result.trajectories)
        and result.error_code != ErrorCode.SEPARATION_VIOLATION
    )
