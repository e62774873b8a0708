"""``prfi experiment fig3|fig4|fig5|kfig``: reproduce one of the paper's figures (or kfig:
PRFI and benchmark 2 with K = 1 … 4 relays against the rate).

Writes ``DIR/<fig>.csv`` (one row per realization and method), ``DIR/<fig>.json`` (the run
settings, checked when resuming), ``DIR/<fig>.png`` (the plot in the paper's form) and
``DIR/<fig>_summary.md`` (its numbers); Fig. 3 also ``DIR/fig3_rates.csv``. Rerunning the
same command after an interruption completes the CSV instead of starting over.
"""

from __future__ import annotations

import argparse
import os
import sys

from prfi_ros.cli.exit_codes import EXIT_BAD_INPUT, EXIT_INTERRUPTED, EXIT_OK

#: Default output directory (relative to the working directory).
DEFAULT_OUT = "experiment-output"


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``experiment`` subcommand."""
    parser = subparsers.add_parser(
        "experiment",
        help="reproduce the paper's Fig. 3, 4 or 5 (parallel, resumable)",
        description=(
            "Run the Monte Carlo experiment of one of the paper's figures on the paper city "
            "with the 'paper' radio profile, and plot it. Interrupted runs resume from the "
            "CSV when the same command is run again."
        ),
    )
    parser.add_argument(
        "figure",
        choices=("fig3", "fig4", "fig5", "kfig"),
        help="which figure (kfig: T_c and P_fail vs the rate for K = 1 … 4 relays)",
    )
    parser.add_argument(
        "--mc", type=int, default=50, help="Monte Carlo realizations per point (default 50)"
    )
    parser.add_argument(
        "--rates",
        type=float,
        nargs="+",
        metavar="MBPS",
        help="required UE rates r_UE^min in Mbit/s (fig3: one, default 100; fig4: default "
        "10 30 ... 150 160 170 190 210)",
    )
    parser.add_argument(
        "--distances",
        type=float,
        nargs="+",
        metavar="M",
        help="BS-UE distances in m (fig5 only; default 20 25 ... 50)",
    )
    parser.add_argument(
        "--rate",
        type=float,
        metavar="MBPS",
        help="required UE rate of fig5 in Mbit/s (default 160)",
    )
    parser.add_argument("--seed", type=int, default=0, help="run seed (default 0)")
    parser.add_argument(
        "--jobs",
        type=int,
        default=None,
        help="worker processes (default: all cores)",
    )
    parser.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run the realizations on a Dask cluster instead of local processes: "
        "tcp://HOST:PORT of a running scheduler (e.g. tcp://10.0.0.5:8786), or local:N to "
        "start N worker processes here; same CSV, digest and resuming",
    )
    parser.add_argument("--out", default=DEFAULT_OUT, help=f"output directory ({DEFAULT_OUT})")
    parser.add_argument(
        "--methods",
        nargs="+",
        metavar="NAME",
        help="methods to run (default: prfi prfi_plus benchmark1 benchmark2 benchmark3 prm; "
        "kfig: prfi_k1 … prfi_k4 benchmark2_k1 … benchmark2_k4); NAME_kK flies K relays",
    )
    parser.add_argument(
        "--relays",
        type=int,
        nargs="+",
        metavar="K",
        help="relay counts (1 … 6) to fly prfi, prfi_plus and benchmark2 with: each method "
        "given (default: the figure's among those) runs as NAME_kK for every K",
    )
    parser.add_argument("--scene", default="paper_city", help="scene name or YAML path")
    parser.add_argument("--radio", default="paper", help="radio profile name or YAML path")
    parser.add_argument(
        "--time-budget",
        type=float,
        default=120.0,
        metavar="S",
        help="time budget of each plan in s (default 120)",
    )
    parser.add_argument(
        "--takeoff-spacing",
        type=float,
        default=0.0,
        metavar="M",
        help="take-off ring around the BS, neighbours M metres apart "
        "(default 0: all at the BS, the paper's setting)",
    )
    parser.add_argument(
        "--min-separation",
        type=float,
        default=0.0,
        metavar="M",
        help="every pair of relays at least M metres apart at every time (default 0, the "
        "paper's setting); the summary counts the rows that break it",
    )
    parser.add_argument(
        "--restart", action="store_true", help="discard this figure's existing results"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar, no tables")
    parser.set_defaults(func=run)


def _methods(args: argparse.Namespace) -> tuple[str, ...]:
    """The methods of ``--methods`` and ``--relays`` (empty: the figure's defaults)."""
    from prfi_ros.experiments import FIGURES
    from prfi_ros.experiments.figures import K_PLANNERS, K_RANGE, METHOD_PLANNER, k_method
    from prfi_ros.planning import InvalidArgumentError

    names = tuple(args.methods or ())
    if not args.relays:
        return names
    for k in args.relays:
        if k not in K_RANGE:
            raise InvalidArgumentError("relays", f"relay counts must be in 1 … 6, got {k}")
    defaults = (METHOD_PLANNER[m] for m in FIGURES[args.figure].default_methods)
    base = names or tuple(dict.fromkeys(p for p in defaults if p in K_PLANNERS))
    bad = [m for m in base if m not in K_PLANNERS]
    if bad:
        raise InvalidArgumentError(
            "relays", f"--relays applies to {', '.join(K_PLANNERS)}, not to {', '.join(bad)}"
        )
    return tuple(k_method(p, k) for p in base for k in dict.fromkeys(args.relays))


def _config(args: argparse.Namespace):
    from prfi_ros.experiments import ExperimentConfig
    from prfi_ros.planning import InvalidArgumentError, paper_settings

    if args.figure == "fig5":
        if args.rates:
            raise InvalidArgumentError("rates", "fig5 sweeps distances: use --distances, --rate")
        points = tuple(args.distances or ())
    else:
        if args.distances or args.rate is not None:
            raise InvalidArgumentError(
                "distances", f"{args.figure} sweeps the rate: use --rates only"
            )
        points = tuple(args.rates or ())
    if args.jobs is not None and args.scheduler is not None:
        raise InvalidArgumentError(
            "jobs", "--jobs and --scheduler exclude each other: a cluster has its own workers"
        )
    if args.jobs is None:
        args.jobs = os.cpu_count() or 1
    if args.jobs < 1:
        raise InvalidArgumentError("jobs", f"need at least 1 worker, got {args.jobs}")
    return ExperimentConfig(
        figure=args.figure,
        points=points,
        mc=args.mc,
        seed=args.seed,
        methods=_methods(args),
        rate_mbps=args.rate,
        scene=args.scene,
        radio=args.radio,
        time_budget_s=args.time_budget,
        settings=paper_settings(
            takeoff_spacing_m=args.takeoff_spacing, min_separation_m=args.min_separation
        ),
    )


def run(args: argparse.Namespace) -> int:
    """Run the experiment, write its files and print where they are and its tables."""
    from pathlib import Path

    from prfi_ros.experiments import (
        output_paths,
        run_experiment,
        write_figure,
        write_summary,
    )
    from prfi_ros.experiments.report import write_gap_figure
    from prfi_ros.planning import PrfiError

    def progress(total: int, done: int):
        from tqdm import tqdm

        return tqdm(
            total=total,
            initial=done,
            unit="plan",
            desc=args.figure,
            file=sys.stderr,
            dynamic_ncols=True,
            smoothing=0.05,
        )

    try:
        config = _config(args)
        outcome = run_experiment(
            config,
            Path(args.out),
            jobs=args.jobs,
            restart=args.restart,
            progress=None if args.quiet else progress,
            scheduler=args.scheduler,
        )
        png = write_figure(outcome)
        gap_png = write_gap_figure(outcome)
        summary_path = write_summary(outcome)
        summary = summary_path.read_text(encoding="utf-8")
    except PrfiError as err:
        print(f"prfi experiment: error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        csv_path = output_paths(Path(args.out), args.figure)[0]
        print(
            f"\nprfi experiment: interrupted; finished rows are kept in {csv_path}. "
            "Run the same command again to resume.",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    if not args.quiet:
        print(summary)
    files = [outcome.csv_path, outcome.sidecar_path, png, summary_path]
    if gap_png is not None:
        files.insert(3, gap_png)
    if outcome.curves_path is not None:
        files.insert(1, outcome.curves_path)
    print("wrote " + ", ".join(str(f) for f in files))
    return EXIT_OK
