"""Reproduce the paper's experiments (Figs. 3, 4 and 5) on the planning library (no ROS).

Public API:

:class:`ExperimentConfig`
    A figure (``"fig3"``, ``"fig4"``, ``"fig5"``), its swept values (Mbit/s or m), the
    realizations per value, the seed, the methods (:data:`METHODS`), scene, radio profile
    and planner settings. Per-realization seeds derive from the seed alone.
:func:`run_experiment`
    Computes the missing rows into ``DIR/<fig>.csv`` (one row per realization and method;
    columns :data:`COLUMNS`), in parallel worker processes, resuming from what is there
    if the settings sidecar ``DIR/<fig>.json`` matches; Fig. 3 also records r_UE(t) in
    ``DIR/fig3_rates.csv``. Returns a :class:`RunOutcome`.
:func:`write_figure`, :func:`summary_markdown`, :func:`write_summary`
    The PNG in the paper's form and the Markdown tables of a run (``write_summary`` puts
    them in ``DIR/<fig>_summary.md``, as ``prfi experiment`` does).
:func:`draw_below_rate`, :func:`draw_at_distance`
    The Monte Carlo draws of BS–UE pairs (Figs. 3–4 and Fig. 5).
:func:`draw_ground_points`
    Points uniform on the ground outside the padded buildings (no link condition).
:func:`draw_request`
    The :class:`~prfi_ros.planning.PlanRequest` of a draw, as the runner plans it.
:func:`summarize`, :func:`mean_rate_curves`, :func:`paired_with_prfi`
    Failure probability, E[T_c | T_c < ∞], E[r_UE(t)], and PRFI's T_c against each
    method's on the realizations where both succeed.
"""

from prfi_ros.experiments.config import ExperimentConfig, realization_seed
from prfi_ros.experiments.draws import Draw, draw_at_distance, draw_below_rate, draw_ground_points
from prfi_ros.experiments.figures import FIGURES, METHOD_LABELS, METHOD_RELAYS, METHODS
from prfi_ros.experiments.report import summary_markdown, write_figure, write_summary
from prfi_ros.experiments.runner import (
    COLUMNS,
    CURVE_COLUMNS,
    NONDETERMINISTIC_COLUMNS,
    RunOutcome,
    draw_request,
    output_paths,
    run_experiment,
)
from prfi_ros.experiments.summary import (
    MeanCurve,
    PairedComparison,
    PointSummary,
    mean_rate_curves,
    paired_with_prfi,
    summarize,
)

__all__ = [
    "COLUMNS",
    "CURVE_COLUMNS",
    "FIGURES",
    "METHODS",
    "METHOD_LABELS",
    "METHOD_RELAYS",
    "NONDETERMINISTIC_COLUMNS",
    "Draw",
    "ExperimentConfig",
    "MeanCurve",
    "PairedComparison",
    "PointSummary",
    "RunOutcome",
    "draw_at_distance",
    "draw_below_rate",
    "draw_ground_points",
    "draw_request",
    "mean_rate_curves",
    "output_paths",
    "paired_with_prfi",
    "realization_seed",
    "run_experiment",
    "summarize",
    "summary_markdown",
    "write_figure",
    "write_summary",
]
