"""Aggregate the rows the way the paper reports them.

* Figs. 4 and 5: per swept value and method, the failure probability (the fraction of
  realizations whose UE rate never reaches r_UE^min) and E[T_c | T_c < ∞], the mean
  connection time over the successful realizations only.
* Paired: PRFI's and another method's mean T_c over the same realizations, those where
  both succeed, and how often PRFI connects later (a fair comparison: a method that only
  succeeds in easy realizations has a small E[T_c | success]).
* Fig. 3: E[r_UE(t)] over the realizations, each held at its last value after its
  trajectory ends (the UAVs hover there). Realizations without a trajectory (a planner
  that found none) are left out of that method's mean and counted.

>>> rows = [
...     {"point": "10", "method": "prfi", "status": "success", "connection_time_s": "2",
...      "planning_time_s": "0.1", "ue_rate_end_bps": "2e7"},
...     {"point": "10", "method": "prfi", "status": "failure", "connection_time_s": "",
...      "planning_time_s": "0.3", "ue_rate_end_bps": ""},
... ]
>>> s = summarize(rows)[0]
>>> s.n, s.failure_probability, s.mean_connection_time_s, s.mean_planning_time_s
(2, 0.5, 2.0, 0.2)
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from prfi_ros.experiments.figures import ALL_METHODS, METHOD_LABELS, METHODS

Row = dict[str, str]


@dataclass(frozen=True)
class PointSummary:
    """One (swept value, method): counts, failure probability, means (s, bit/s)."""

    point: float
    method: str
    n: int
    successes: int
    failure_probability: float
    mean_connection_time_s: float  # NaN when no realization succeeded
    mean_planning_time_s: float
    max_planning_time_s: float
    mean_final_rate_bps: float  # over realizations with a trajectory; NaN if none


def _float(text: str) -> float:
    return float(text) if text not in ("", None) else math.nan


def summarize(rows: Iterable[Row]) -> list[PointSummary]:
    """Per (point, method) summaries, sorted by point then method order."""
    groups: dict[tuple[float, str], list[Row]] = defaultdict(list)
    for r in rows:
        groups[(float(r["point"]), r["method"])].append(r)
    out = []
    for (point, method), rs in groups.items():
        ok = [r for r in rs if r["status"] == "success"]
        tc = [_float(r["connection_time_s"]) for r in ok]
        pt = [_float(r["planning_time_s"]) for r in rs]
        fr = [_float(r["ue_rate_end_bps"]) for r in rs if r["ue_rate_end_bps"] != ""]
        out.append(
            PointSummary(
                point=point,
                method=method,
                n=len(rs),
                successes=len(ok),
                failure_probability=1.0 - len(ok) / len(rs),
                mean_connection_time_s=float(np.mean(tc)) if tc else math.nan,
                mean_planning_time_s=float(np.mean(pt)),
                max_planning_time_s=float(np.max(pt)),
                mean_final_rate_bps=float(np.mean(fr)) if fr else math.nan,
            )
        )
    order = {m: i for i, m in enumerate(ALL_METHODS)}
    out.sort(key=lambda s: (s.point, order.get(s.method, len(order))))
    return out


@dataclass(frozen=True)
class MeanCurve:
    """E[r_UE(t)] of one method: ``times`` (s), ``mean_rate_bps``, realizations used/left."""

    method: str
    times: np.ndarray
    mean_rate_bps: np.ndarray
    realizations: int
    without_trajectory: int


def mean_rate_curves(
    curves: Iterable[Row], rows: Iterable[Row], dt_s: float, methods: Sequence[str] = METHODS
) -> list[MeanCurve]:
    """Mean UE rate vs time per method on the common grid 0, dt, …, the longest end."""
    samples: dict[str, dict[int, list[tuple[float, float]]]] = defaultdict(
        lambda: defaultdict(list)
    )
    for c in curves:
        samples[c["method"]][int(c["realization"])].append(
            (float(c["t_s"]), float(c["ue_rate_bps"]))
        )
    realizations: dict[str, set[int]] = defaultdict(set)
    for r in rows:
        realizations[r["method"]].add(int(r["realization"]))
    t_end = max((t for per in samples.values() for s in per.values() for t, _ in s), default=0.0)
    times = dt_s * np.arange(math.ceil(t_end / dt_s - 1e-9) + 1)
    out = []
    for method in methods:
        per = samples.get(method, {})
        if not per:
            continue
        stack = []
        for s in per.values():
            s.sort()
            t = np.array([a for a, _ in s])
            v = np.array([b for _, b in s])
            idx = np.clip(np.searchsorted(t, times + 1e-9, side="right") - 1, 0, t.size - 1)
            stack.append(v[idx])
        out.append(
            MeanCurve(
                method=method,
                times=times,
                mean_rate_bps=np.mean(stack, axis=0),
                realizations=len(per),
                without_trajectory=len(realizations.get(method, set()) - set(per)),
            )
        )
    return out


@dataclass(frozen=True)
class PairedComparison:
    """PRFI against ``method`` on the realizations of one point where both succeed (s)."""

    point: float
    method: str
    both_succeed: int
    prfi_mean_s: float
    other_mean_s: float
    prfi_slower: int  # realizations where PRFI connects later than ``method``


def paired_with_prfi(rows: Iterable[Row]) -> list[PairedComparison]:
    """E[T_c] of PRFI and of each other method over the same successful realizations."""
    tc: dict[tuple[float, str], dict[int, float]] = defaultdict(dict)
    for r in rows:
        if r["status"] == "success":
            tc[(float(r["point"]), r["method"])][int(r["realization"])] = float(
                r["connection_time_s"]
            )
    out = []
    points = sorted({p for p, _ in tc})
    for p in points:
        mine = tc.get((p, "prfi"), {})
        for m in METHODS[1:]:
            other = tc.get((p, m), {})
            both = sorted(set(mine) & set(other))
            a = np.array([mine[i] for i in both])
            b = np.array([other[i] for i in both])
            out.append(
                PairedComparison(
                    point=p,
                    method=m,
                    both_succeed=len(both),
                    prfi_mean_s=float(a.mean()) if both else math.nan,
                    other_mean_s=float(b.mean()) if both else math.nan,
                    prfi_slower=int(np.sum(a > b + 1e-9)),
                )
            )
    return out


def paired_table(pairs: Sequence[PairedComparison], point_header: str) -> str:
    """A Markdown table: per point and method, ``n: PRFI s / other s (PRFI slower k)``."""
    methods = [m for m in METHODS[1:] if any(c.method == m for c in pairs)]
    by = {(c.point, c.method): c for c in pairs}
    points = sorted({c.point for c in pairs})
    head = [point_header] + [f"PRFI vs {METHOD_LABELS[m]}" for m in methods]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for p in points:
        cells = [f"{p:g}"]
        for m in methods:
            c = by.get((p, m))
            if c is None or c.both_succeed == 0:
                cells.append("–")
            else:
                cells.append(
                    f"{c.both_succeed}: {c.prfi_mean_s:.1f} / {c.other_mean_s:.1f}"
                    f" ({c.prfi_slower})"
                )
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _fmt(x: float, digits: int = 2) -> str:
    return "–" if not math.isfinite(x) else f"{x:.{digits}f}"


def markdown_table(summaries: Sequence[PointSummary], point_header: str) -> str:
    """A Markdown table: one line per swept value, failure probability and E[T_c] per method."""
    methods = [m for m in ALL_METHODS if any(s.method == m for s in summaries)]
    by = {(s.point, s.method): s for s in summaries}
    points = sorted({s.point for s in summaries})
    head = [point_header]
    for m in methods:
        head += [f"{METHOD_LABELS[m]} P_fail", f"{METHOD_LABELS[m]} E[T_c] (s)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for p in points:
        cells = [f"{p:g}"]
        for m in methods:
            s = by.get((p, m))
            if s is None:
                cells += ["", ""]
            else:
                cells += [_fmt(s.failure_probability), _fmt(s.mean_connection_time_s, 1)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def planning_time_table(summaries: Sequence[PointSummary], point_header: str) -> str:
    """A Markdown table of mean (max) planning time per method (ms)."""
    methods = [m for m in ALL_METHODS if any(s.method == m for s in summaries)]
    by = {(s.point, s.method): s for s in summaries}
    points = sorted({s.point for s in summaries})
    head = [point_header] + [f"{METHOD_LABELS[m]} (ms)" for m in methods]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for p in points:
        cells = [f"{p:g}"]
        for m in methods:
            s = by.get((p, m))
            cells.append(
                ""
                if s is None
                else f"{1e3 * s.mean_planning_time_s:.0f} ({1e3 * s.max_planning_time_s:.0f})"
            )
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class GapSummary:
    """T_c against the per-realization lower bound, over one method's successes at a point."""

    point: float
    method: str
    n: int  # successful realizations with a finite bound
    mean_connection_time_s: float
    mean_bound_s: float
    below_bound: int  # realizations where T_c < the bound (0 if the bound holds)

    @property
    def ratio(self) -> float:
        """E[T_c] / E[T_lb] on the same realizations (NaN when the bound's mean is 0)."""
        if self.n == 0 or self.mean_bound_s <= 0:
            return math.nan
        return self.mean_connection_time_s / self.mean_bound_s


def optimality_gaps(rows: Iterable[Row]) -> list[GapSummary]:
    """Per (point, method): mean T_c and mean lower bound over the successes with a bound."""
    groups: dict[tuple[float, str], list[tuple[float, float]]] = defaultdict(list)
    seen: set[tuple[float, str]] = set()
    for r in rows:
        key = (float(r["point"]), r["method"])
        seen.add(key)
        lb = _float(r.get("lower_bound_s", ""))
        if r["status"] == "success" and math.isfinite(lb):
            groups[key].append((_float(r["connection_time_s"]), lb))
    out = []
    for key in seen:
        pairs = groups.get(key, [])
        tc = np.array([p[0] for p in pairs])
        lb = np.array([p[1] for p in pairs])
        out.append(
            GapSummary(
                point=key[0],
                method=key[1],
                n=len(pairs),
                mean_connection_time_s=float(tc.mean()) if pairs else math.nan,
                mean_bound_s=float(lb.mean()) if pairs else math.nan,
                below_bound=int(np.sum(tc < lb - 1e-9)),
            )
        )
    order = {m: i for i, m in enumerate(ALL_METHODS)}
    out.sort(key=lambda s: (s.point, order.get(s.method, len(order))))
    return out


def gap_table(gaps: Sequence[GapSummary], point_header: str) -> str:
    """A Markdown table: per swept value, mean bound and E[T_c] / E[T_lb] per method."""
    methods = [m for m in ALL_METHODS if any(g.method == m for g in gaps)]
    by = {(g.point, g.method): g for g in gaps}
    points = sorted({g.point for g in gaps})
    head = [point_header, "E[T_lb] (s)"] + [f"{METHOD_LABELS[m]} T_c / T_lb" for m in methods]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for p in points:
        ref = by.get((p, "prfi")) or next((g for g in gaps if g.point == p), None)
        cells = [f"{p:g}", _fmt(ref.mean_bound_s, 1) if ref else ""]
        for m in methods:
            g = by.get((p, m))
            if g is None:
                cells.append("")
            else:
                flag = f" ({g.below_bound} below!)" if g.below_bound else ""
                cells.append(f"{_fmt(g.ratio)}{flag}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class SeparationSummary:
    """Separation over a run's rows: violations, rows with a trajectory, closest approach
    (m), and rows refused because no flight kept it (SEPARATION_VIOLATION, nothing flown)."""

    violations: int
    rows_with_trajectory: int
    closest_m: float  # smallest min_relay_distance_m over those rows (NaN: none recorded)
    refused: int = 0

    def markdown(self, min_separation_m: float) -> str:
        """One line for the run's summary."""
        closest = "–" if math.isnan(self.closest_m) else f"{self.closest_m:.2f} m"
        return (
            f"Separation (min_separation_m = {min_separation_m:g} m): "
            f"{self.violations} violation(s) in {self.rows_with_trajectory} rows with a "
            f"trajectory; closest two relays came: {closest}; {self.refused} row(s) "
            "refused as SEPARATION_VIOLATION (no trajectory flown)\n"
        )


def separation_summary(rows: Iterable[Row]) -> SeparationSummary:
    """Count the rows whose trajectories break the run's separation (``separation_violations``)."""
    violations, with_traj, closest, refused = 0, 0, math.inf, 0
    for r in rows:
        violations += int(r.get("separation_violations") or 0)
        refused += r.get("error_name") == "SEPARATION_VIOLATION"
        d = r.get("min_relay_distance_m", "")
        if r.get("ue_rate_end_bps", "") != "":
            with_traj += 1
        if d not in ("", None):
            closest = min(closest, float(d))
    return SeparationSummary(
        violations, with_traj, closest if math.isfinite(closest) else math.nan, refused
    )
