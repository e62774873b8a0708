"""From a run's rows to its figure (PNG) and its tables (Markdown)."""

from __future__ import annotations

from pathlib import Path

from prfi_ros.experiments.figures import METHOD_LABELS
from prfi_ros.experiments.plots import plot_gap, plot_rate_vs_time, plot_sweep
from prfi_ros.experiments.runner import (
    COLUMNS,
    CURVE_COLUMNS,
    NONDETERMINISTIC_COLUMNS,
    RunOutcome,
)
from prfi_ros.experiments.store import rows_digest
from prfi_ros.experiments.summary import (
    gap_table,
    markdown_table,
    mean_rate_curves,
    optimality_gaps,
    paired_table,
    paired_with_prfi,
    planning_time_table,
    separation_summary,
    summarize,
)


def point_header(outcome: RunOutcome) -> str:
    """The swept quantity with its unit, for table headers and axis labels."""
    spec = outcome.config.spec
    if spec.sweep == "rate":
        return "r_UE^min (Mbit/s)"
    return "BS–UE distance (m)"


def write_figure(outcome: RunOutcome, path: Path | None = None) -> Path:
    """Plot the run in the paper's form; default path ``DIR/<fig>.png``."""
    cfg = outcome.config
    path = Path(path) if path is not None else outcome.csv_path.with_suffix(".png")
    if cfg.spec.curves:
        curves = mean_rate_curves(outcome.curves, outcome.rows, cfg.curve_dt_s, cfg.methods)
        return plot_rate_vs_time(curves, cfg.points[0], cfg.mc, path)
    if cfg.spec.sweep == "rate":
        xlabel = "required UE rate $r_{UE}^{min}$ (Mbit/s)"
    else:
        xlabel = f"BS–UE distance (m), $r_{{UE}}^{{min}}$ = {cfg.rate_mbps:g} Mbit/s"
    return plot_sweep(summarize(outcome.rows), xlabel, cfg.spec.title, path)


def write_gap_figure(outcome: RunOutcome, path: Path | None = None) -> Path | None:
    """Plot E[T_c] / E[T_lb] per method (sweeps only); default ``DIR/<fig>_gap.png``."""
    cfg = outcome.config
    if cfg.spec.curves:
        return None
    path = Path(path) if path is not None else outcome.csv_path.with_name(f"{cfg.figure}_gap.png")
    if cfg.spec.sweep == "rate":
        xlabel = "required UE rate $r_{UE}^{min}$ (Mbit/s)"
    else:
        xlabel = f"BS–UE distance (m), $r_{{UE}}^{{min}}$ = {cfg.rate_mbps:g} Mbit/s"
    return plot_gap(optimality_gaps(outcome.rows), xlabel, cfg.spec.title, path)


def write_summary(outcome: RunOutcome, path: Path | None = None) -> Path:
    """Write :func:`summary_markdown` to ``path`` (default ``DIR/<fig>_summary.md``, where
    ``prfi experiment`` writes it) and return the path."""
    path = (
        Path(path)
        if path is not None
        else outcome.csv_path.with_name(f"{outcome.config.figure}_summary.md")
    )
    path.write_text(summary_markdown(outcome), encoding="utf-8")
    return path


def summary_markdown(outcome: RunOutcome) -> str:
    """Tables of the run: failure probability and E[T_c | success], then planning times."""
    cfg = outcome.config
    summaries = summarize(outcome.rows)
    head = point_header(outcome)
    parts = [
        f"{cfg.figure}: {cfg.mc} realizations per point, seed {cfg.seed}, "
        f"{outcome.computed_rows} rows computed, {outcome.resumed_rows} resumed, "
        f"{outcome.wall_time_s:.1f} s wall time\n",
        f"Digest of the rows without planning times (equal digests, equal results): "
        f"`{rows_digest(outcome.rows, COLUMNS, NONDETERMINISTIC_COLUMNS)}`\n",
        "Failure probability and mean connection time given success:\n",
        markdown_table(summaries, head),
        separation_summary(outcome.rows).markdown(cfg.settings.min_separation_m),
        "Mean (max) planning time per plan:\n",
        planning_time_table(summaries, head),
    ]
    if "prfi" in cfg.methods and len(cfg.methods) > 1:
        parts += [
            "PRFI against each method on the same realizations, where both succeed "
            "(realizations: PRFI E[T_c] / other E[T_c] in s (realizations where PRFI is "
            "slower)):\n",
            paired_table(paired_with_prfi(outcome.rows), head),
        ]
    parts += [
        "Optimality gap: E[T_c] / E[T_lb] over each method's successes, T_lb the "
        "reachability lower bound of the same realizations (`lower_bound_s`):\n",
        gap_table(optimality_gaps(outcome.rows), head),
    ]
    if cfg.spec.curves:
        curves = mean_rate_curves(outcome.curves, outcome.rows, cfg.curve_dt_s, cfg.methods)
        lines = [
            "| method | E[r_UE] at t = 0, 10, 20, 40, 60 s (Mbit/s) | left out |",
            "|---|---|---|",
        ]
        for c in curves:
            vals = []
            for t in (0.0, 10.0, 20.0, 40.0, 60.0):
                i = min(round(t / cfg.curve_dt_s), c.times.size - 1)
                vals.append(f"{c.mean_rate_bps[i] / 1e6:.1f}")
            lines.append(
                f"| {METHOD_LABELS[c.method]} | {', '.join(vals)} | {c.without_trajectory} |"
            )
        parts += [
            "Mean UE rate vs time:\n",
            "\n".join(lines) + "\n",
            f"Digest of the r_UE(t) samples: `{rows_digest(outcome.curves, CURVE_COLUMNS)}`\n",
        ]
    return "\n".join(parts)
