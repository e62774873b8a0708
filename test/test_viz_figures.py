"""Pictures a reader can trust: curves that coincide are all visible (own widths, dashes,
nested hollow markers, a note naming them) and legends never cover the axes' data."""

from __future__ import annotations

import math

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.lines import Line2D

from prfi_ros.experiments.plots import rate_vs_time_figure, sweep_figure
from prfi_ros.experiments.summary import MeanCurve, PointSummary
from prfi_ros.planning import Evaluation, Trajectory, load_scene
from prfi_ros.viz.mission_figures import rates_figure, top_view_figure, view_3d_figure
from prfi_ros.viz.overlap import coinciding_groups, legend_overlaps_axes


def _lines(ax) -> dict[str, Line2D]:
    return {line.get_label(): line for line in ax.get_lines()}


def _texts(fig) -> str:
    return "\n".join(t.get_text() for ax in fig.axes for t in ax.texts)


def _distinct(a: Line2D, b: Line2D) -> bool:
    """Drawn so that b over a leaves a visible: another width, dash or marker size."""
    return (
        a.get_linewidth() != b.get_linewidth()
        or a.get_linestyle() != b.get_linestyle()
        or (a.get_marker() not in (None, "None") and a.get_markersize() != b.get_markersize())
    )


def _evaluation(r1: np.ndarray, r2: np.ndarray) -> Evaluation:
    t = np.linspace(0.0, 30.0, r1.size)
    return Evaluation(
        times=t,
        relay_rates_bps=np.c_[r1, r2],
        ue_rate_bps=np.minimum(r1, r2) * np.linspace(0.1, 1.0, r1.size),
        connection_time_s=20.0,
        feasible_rates=True,
        speed_ok=True,
        positions_ok=True,
        max_speed_mps=2.5,
        final_ue_rate_bps=float(min(r1[-1], r2[-1])),
    )


def test_coincident_hop_rates_are_both_visible_and_named():
    """The demo's r_1 lay exactly under r_2 (both hops equally long): r_1 was invisible."""
    r = np.r_[np.inf, np.linspace(500e6, 150e6, 59)]  # infinite at t = 0, as at the BS
    fig = rates_figure(_evaluation(r, r * 1.001), 100e6)
    try:
        lines = _lines(fig.axes[0])
        assert _distinct(lines["r_1"], lines["r_2"])
        assert "r_1 and r_2 coincide" in _texts(fig)
        assert legend_overlaps_axes(fig) == []
    finally:
        plt.close(fig)
    fig = rates_figure(_evaluation(r, r * 0.5), 100e6)  # apart: no note
    try:
        assert "coincide" not in _texts(fig)
    finally:
        plt.close(fig)


def _summaries() -> list[PointSummary]:
    out = []
    for method, fail in (
        ("prfi", [0.0, 0.0, 0.0]),
        ("benchmark1", [0.0, 0.4, 0.9]),
        ("benchmark2", [0.0, 0.3, 0.6]),
        ("benchmark3", [0.0, 0.0, 0.0]),
        ("prm", [0.0, 0.0, 0.0]),
    ):
        for point, pf in zip((20.0, 30.0, 40.0), fail, strict=True):
            tc = {"prfi": 2, "prm": 3, "benchmark1": 8, "benchmark2": 10}.get(method, 12)
            tc += point / 10
            out.append(
                PointSummary(point, method, 50, int(50 * (1 - pf)), pf, tc, 0.01, 0.02, 1.6e8)
            )
    return out


def test_sweep_panels_nest_coinciding_markers_and_name_them():
    """In Fig. 5 the zero failure probabilities of PRFI, benchmark 3 and PR hid each other."""
    fig = sweep_figure(_summaries(), "BS-UE distance (m)", "Fig. 5")
    try:
        ax_t, ax_p = fig.axes
        lines = _lines(ax_p)
        same = [lines["PRFI"], lines["Benchmark 3"], lines["PR (uniform sampling)"]]
        sizes = [line.get_markersize() for line in same]
        assert sizes == sorted(sizes, reverse=True) and len(set(sizes)) == 3  # nested
        assert all(line.get_markerfacecolor() == "none" for line in same)  # hollow
        note = "\n".join(t.get_text() for t in ax_p.texts)
        assert "PRFI, Benchmark 3 and PR (uniform sampling) coincide at every point" in note
        assert not ax_t.texts  # the connection times differ: no note there
        assert legend_overlaps_axes(fig) == []
    finally:
        plt.close(fig)


def test_fig3_curves_that_coincide_are_distinct_and_the_legend_is_off_the_data():
    t = np.arange(0.0, 40.0, 0.5)
    shared = 60e6 + 1e6 * t
    curves = [
        MeanCurve("prfi", t, 60e6 + 3e6 * t, 50, 0),
        MeanCurve("benchmark1", t, shared, 50, 0),
        MeanCurve("benchmark2", t, shared, 50, 0),
    ]
    fig = rate_vs_time_figure(curves, 100.0, 50)
    try:
        lines = _lines(fig.axes[0])
        assert _distinct(lines["Benchmark 1"], lines["Benchmark 2"])
        assert "Benchmark 1 and Benchmark 2 coincide" in _texts(fig)
        assert legend_overlaps_axes(fig) == []
    finally:
        plt.close(fig)


@pytest.mark.parametrize("make", [top_view_figure, view_3d_figure])
def test_scene_views_keep_the_legend_beside_the_axes(make):
    scene = load_scene("paper_city")
    path = np.array([[5.0, 5.0, 0.0], [5.0, 5.0, 30.0], [90.0, 90.0, 30.0]])
    traj = Trajectory(times=np.array([0.0, 10.0, 60.0]), positions=path)
    fig = make(scene, [5.0, 5.0, 0.0], [95.0, 95.0, 0.0], [traj])
    try:
        assert legend_overlaps_axes(fig) == []
    finally:
        plt.close(fig)


def test_coinciding_groups_compare_where_both_are_defined():
    x = np.arange(10.0)
    groups = coinciding_groups(
        {"a": (x, x), "b": (x[:5], x[:5]), "c": (x, x + 0.5), "d": (x, np.full(10, math.nan))}
    )
    assert groups == [["a", "b"]]
