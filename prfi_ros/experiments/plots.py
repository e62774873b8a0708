"""The figures, in the paper's form, drawn with matplotlib's Agg canvas (no display needed).

* Fig. 3: E[r_UE(t)] (Mbit/s) vs t (s), one curve per method, the required rate dashed.
* The optimality gap of Figs. 4 and 5: E[T_c] / E[T_lb] per method against the swept
  value (log scale), T_lb the per-realization reachability bound.
* Figs. 4 and 5: two panels sharing the x axis (the required rate in Mbit/s, or the BS–UE
  distance in m): E[T_c | T_c < ∞] (s) on top, the failure probability below.

Curves that coincide stay visible: each method is drawn a little thinner than the one
before it with its own dashes, markers are hollow and a little smaller each, and a note
names the methods that coincide at every point (e.g. three zero failure probabilities).
The legend sits under the plot, never on the data (:mod:`prfi_ros.viz.overlap`).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from prfi_ros.experiments.figures import (
    ALL_METHODS,
    METHOD_LABELS,
    METHOD_PLANNER,
    METHOD_RELAYS,
    METHODS,
)
from prfi_ros.experiments.summary import GapSummary, MeanCurve, PointSummary
from prfi_ros.viz.overlap import (
    coincidence_note,
    coinciding_groups,
    legend_below,
    marker_size,
    style_of,
)

#: Line style per method: (colour, marker, line style).
STYLES: dict[str, tuple[str, str, str]] = {
    "prfi": ("tab:red", "o", "-"),
    "prfi_plus": ("tab:orange", "D", "-"),
    "benchmark1": ("tab:blue", "s", "--"),
    "benchmark2": ("tab:green", "^", "-."),
    "benchmark3": ("tab:purple", "v", ":"),
    "prm": ("tab:gray", "x", "-"),
}
#: The ``<planner>_k<K>`` methods: a colour per K, the planner's marker and line style.
_K_COLOURS = ("tab:blue", "tab:red", "tab:green", "tab:purple", "tab:brown", "tab:olive")
for _m in ALL_METHODS[len(METHODS) :]:
    _p, _k = METHOD_PLANNER[_m], METHOD_RELAYS[_m]
    STYLES[_m] = (_K_COLOURS[(_k - 1) % len(_K_COLOURS)], STYLES[_p][1], STYLES[_p][2])


def _figure(height: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, height), dpi=120)
    FigureCanvasAgg(fig)
    return fig


def _note(ax, groups: list[list[str]], where: str = "") -> None:
    note = coincidence_note(groups, where)
    if note:
        ax.text(
            0.01,
            0.99,
            note,
            transform=ax.transAxes,
            ha="left",
            va="top",
            fontsize=7,
            bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.8, "pad": 1.5},
        )


def rate_vs_time_figure(curves: Sequence[MeanCurve], rate_mbps: float, mc: int):
    """Fig. 3: mean UE rate vs time for each method (a matplotlib Figure)."""
    fig = _figure(5.2)
    ax = fig.add_subplot(1, 1, 1)
    drawn: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for i, c in enumerate(curves):
        colour, marker, _ = STYLES.get(c.method, ("black", ".", "-"))
        label = METHOD_LABELS.get(c.method, c.method)
        if c.without_trajectory:
            label += f" ({c.without_trajectory} without a plan left out)"
        y = c.mean_rate_bps / 1e6
        ax.plot(
            c.times,
            y,
            color=colour,
            label=label,
            marker=marker,
            markevery=max(len(y) // 8, 1),
            markersize=marker_size(i, len(curves)),
            markerfacecolor="none",
            **style_of(i, len(curves), base_width=1.3),
        )
        drawn[METHOD_LABELS.get(c.method, c.method)] = (np.asarray(c.times), y)
    ax.axhline(rate_mbps, color="black", linewidth=0.8, linestyle="--", label="$r_{UE}^{min}$")
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("E[$r_{UE}$(Q(t))] (Mbit/s)")
    ax.set_title(
        f"Mean UE rate vs time, {mc} realizations, $r_{{UE}}^{{min}}$ = {rate_mbps:g} Mbit/s",
        fontsize=10,
    )
    ax.grid(True, alpha=0.3)
    ax.set_xlim(left=0)
    ax.set_ylim(bottom=0)
    _note(ax, coinciding_groups(drawn, rtol=0.01), " at every time")
    legend_below(ax, ncol=3, offset=0.13, fontsize=8)
    fig.tight_layout()
    return fig


def plot_rate_vs_time(curves: Sequence[MeanCurve], rate_mbps: float, mc: int, path: Path) -> Path:
    """Fig. 3: mean UE rate vs time for each method; writes a PNG to ``path``."""
    path = Path(path)
    rate_vs_time_figure(curves, rate_mbps, mc).savefig(path, bbox_inches="tight")
    return path


def sweep_figure(summaries: Sequence[PointSummary], xlabel: str, title: str):
    """Figs. 4/5: E[T_c | success] and failure probability vs the swept value (a Figure)."""
    fig = _figure(7.0)
    ax_t = fig.add_subplot(2, 1, 1)
    ax_p = fig.add_subplot(2, 1, 2, sharex=ax_t)
    methods = [m for m in ALL_METHODS if any(s.method == m for s in summaries)]
    times: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    failures: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for i, method in enumerate(methods):
        ss = sorted((s for s in summaries if s.method == method), key=lambda s: s.point)
        colour, marker, _ = STYLES[method]
        x = np.array([s.point for s in ss])
        tc = np.array([s.mean_connection_time_s for s in ss])
        pf = np.array([s.failure_probability for s in ss])
        label = METHOD_LABELS[method]
        style = {
            "color": colour,
            "marker": marker,
            "markersize": marker_size(i, len(methods), base=5.5),
            "markerfacecolor": "none",
            "markeredgewidth": 1.3,
            **style_of(i, len(methods), base_width=1.3),
        }
        ax_t.plot(x, tc, label=label, **style)
        ax_p.plot(x, pf, label=label, **style)
        times[label], failures[label] = (x, tc), (x, pf)
    n = max((s.n for s in summaries), default=0)
    ax_t.set_ylabel("E[$T_c$ | $T_c$ < ∞] (s)")
    ax_t.set_title(f"{title}\n{n} realizations per point", fontsize=10)
    ax_t.grid(True, alpha=0.3)
    ax_t.set_ylim(bottom=0, top=max(ax_t.get_ylim()[1] * 1.15, 1.0))
    ax_p.set_ylabel("probability of failure")
    ax_p.set_xlabel(xlabel)
    ax_p.set_ylim(-0.05, 1.2)
    ax_p.set_yticks(np.linspace(0.0, 1.0, 6))
    ax_p.grid(True, alpha=0.3)
    ax_t.tick_params(labelbottom=False)
    _note(ax_t, coinciding_groups(times, atol=1e-9, rtol=0.0), " at every point")
    _note(ax_p, coinciding_groups(failures, atol=1e-9, rtol=0.0), " at every point")
    points = np.array(sorted({s.point for s in summaries}))
    steps = np.diff(points)
    if 1 < points.size <= 16 and np.allclose(steps, steps[0]):
        ax_p.set_xticks(points)
    legend_below(ax_p, ncol=3, offset=0.24, fontsize=8)
    fig.tight_layout()
    return fig


def plot_sweep(summaries: Sequence[PointSummary], xlabel: str, title: str, path: Path) -> Path:
    """Figs. 4/5: E[T_c | success] and failure probability vs the swept value (PNG)."""
    path = Path(path)
    sweep_figure(summaries, xlabel, title).savefig(path, bbox_inches="tight")
    return path


def plot_gap(gaps: Sequence[GapSummary], xlabel: str, title: str, path: Path) -> Path:
    """The optimality gap: E[T_c] / E[T_lb] (same successful realizations) vs the swept value."""
    fig = _figure(4.4)
    ax = fig.add_subplot(1, 1, 1)
    for method in ALL_METHODS:
        gs = sorted((g for g in gaps if g.method == method), key=lambda g: g.point)
        gs = [g for g in gs if np.isfinite(g.ratio)]
        if not gs:
            continue
        colour, marker, style = STYLES[method]
        ax.plot(
            [g.point for g in gs],
            [g.ratio for g in gs],
            style,
            color=colour,
            marker=marker,
            label=METHOD_LABELS[method],
        )
    ax.axhline(1.0, color="black", linewidth=0.8, linestyle="--", label="lower bound")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("E[$T_c$] / E[$T_{lb}$]")
    ax.set_yscale("log")
    ax.set_title(f"Optimality gap against the reachability lower bound\n{title}", fontsize=9)
    ax.grid(True, alpha=0.3, which="both")
    legend_below(ax, ncol=3, offset=0.16, fontsize=8)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, bbox_inches="tight")
    return path
