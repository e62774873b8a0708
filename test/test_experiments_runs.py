"""Tiny runs of each figure: CSV columns, real PNGs, determinism, resume, parallel workers."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from prfi_ros.experiments import (
    COLUMNS,
    CURVE_COLUMNS,
    METHODS,
    NONDETERMINISTIC_COLUMNS,
    ExperimentConfig,
    run_experiment,
    write_figure,
)
from prfi_ros.experiments.store import rows_digest
from prfi_ros.planning import ConfigError

TINY = {
    "fig3": {"points": (100.0,), "mc": 3},
    "fig4": {"points": (50.0, 170.0), "mc": 2},
    "fig5": {"points": (25.0, 45.0), "mc": 2},
}


def read_csv(path: Path) -> tuple[list[str], list[dict[str, str]]]:
    with path.open(newline="") as f:
        reader = csv.DictReader(f)
        return list(reader.fieldnames or []), list(reader)


def deterministic(rows: list[dict[str, str]]) -> list[dict[str, str]]:
    return [{k: v for k, v in r.items() if k not in NONDETERMINISTIC_COLUMNS} for r in rows]


def assert_real_png(path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.image as mpimg

    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    img = mpimg.imread(path)
    assert img.ndim == 3 and img.shape[0] > 300 and img.shape[1] > 500
    assert float(np.std(img[..., :3])) > 0.05  # not a blank canvas


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, tuple[Path, object]]:
    out = {}
    for fig, kw in TINY.items():
        d = tmp_path_factory.mktemp(fig)
        outcome = run_experiment(ExperimentConfig(figure=fig, seed=7, **kw), d, jobs=1)
        out[fig] = (d, outcome)
    return out


@pytest.mark.parametrize("fig", sorted(TINY))
def test_tiny_run_writes_rows_and_a_real_png(runs, fig):
    d, outcome = runs[fig]
    header, rows = read_csv(d / f"{fig}.csv")
    assert tuple(header) == COLUMNS
    points = TINY[fig]["points"]
    mc = TINY[fig]["mc"]
    assert len(rows) == len(points) * mc * len(METHODS)
    keys = {(r["point"], r["realization"], r["method"]) for r in rows}
    assert len(keys) == len(rows)
    for r in rows:
        assert r["figure"] == fig and r["method"] in METHODS
        assert r["status"] in ("success", "failure")
        tc = r["connection_time_s"]
        if r["status"] == "success":
            assert r["error_name"] == "SUCCESS" and r["error_code"] == "0"
            assert math.isfinite(float(tc)) and float(tc) >= 0
            assert float(r["ue_rate_end_bps"]) >= float(r["rate_bps"]) * (1 - 1e-9)
        else:
            assert tc == "" and r["error_code"] != "0"
        assert float(r["planning_time_s"]) >= 0
        assert float(r["bs_z"]) == 0.0 and float(r["ue_z"]) == 0.0
        distance = math.dist(
            [float(r["bs_x"]), float(r["bs_y"])], [float(r["ue_x"]), float(r["ue_y"])]
        )
        assert distance == pytest.approx(float(r["distance_m"]), rel=1e-9)
        if fig == "fig5":
            assert distance == pytest.approx(float(r["point"]), rel=1e-9)
            assert float(r["rate_bps"]) == 160e6
        else:
            assert float(r["rate_bps"]) == float(r["point"]) * 1e6
            assert float(r["direct_rate_bps"]) < float(r["rate_bps"])
    # every method of a realization plans the same draw
    by_real = {}
    for r in rows:
        draw = tuple(r[c] for c in ("seed", "bs_x", "bs_y", "ue_x", "ue_y"))
        by_real.setdefault((r["point"], r["realization"]), set()).add(draw)
    assert all(len(v) == 1 for v in by_real.values())
    png = write_figure(outcome)
    assert png == d / f"{fig}.png"
    assert_real_png(png)


def test_fig3_records_rate_vs_time(runs):
    d, _ = runs["fig3"]
    header, curves = read_csv(d / "fig3_rates.csv")
    assert tuple(header) == CURVE_COLUMNS
    _, rows = read_csv(d / "fig3.csv")
    with_traj = {(r["point"], r["realization"], r["method"]) for r in rows if r["ue_rate_end_bps"]}
    assert {(c["point"], c["realization"], c["method"]) for c in curves} == with_traj
    for key in with_traj:
        samples = [c for c in curves if (c["point"], c["realization"], c["method"]) == key]
        times = [float(c["t_s"]) for c in samples]
        assert times[0] == 0.0 and times == sorted(times)
        assert np.allclose(np.diff(times), 0.5)
        row = next(r for r in rows if (r["point"], r["realization"], r["method"]) == key)
        # the last sample is the hovering end state: the CSV's final UE rate
        assert float(samples[-1]["ue_rate_bps"]) == pytest.approx(
            float(row["ue_rate_end_bps"]), rel=1e-6
        )
        if row["status"] == "success":
            reached = [
                t
                for t, c in zip(times, samples, strict=True)
                if float(c["ue_rate_bps"]) >= float(row["rate_bps"])
            ]
            assert reached, key
    # at t = 0 every UAV is at the BS: all methods share the initial rate of a realization
    starts = {}
    for c in curves:
        if c["t_s"] == "0":
            starts.setdefault(c["realization"], set()).add(round(float(c["ue_rate_bps"]), -3))
    assert starts and all(len(v) == 1 for v in starts.values())


def test_same_seed_same_csv_and_other_seed_differs(runs, tmp_path):
    d, _ = runs["fig4"]
    run_experiment(ExperimentConfig(figure="fig4", seed=7, **TINY["fig4"]), tmp_path / "a")
    _, first = read_csv(d / "fig4.csv")
    _, again = read_csv(tmp_path / "a" / "fig4.csv")
    assert deterministic(first) == deterministic(again)
    run_experiment(ExperimentConfig(figure="fig4", seed=8, **TINY["fig4"]), tmp_path / "b")
    _, other = read_csv(tmp_path / "b" / "fig4.csv")
    assert [r["bs_x"] for r in other] != [r["bs_x"] for r in first]
    digests = [
        rows_digest(rows, COLUMNS, NONDETERMINISTIC_COLUMNS) for rows in (first, again, other)
    ]
    assert digests[0] == digests[1] != digests[2]
    assert rows_digest(first, COLUMNS) != rows_digest(again, COLUMNS)  # planning times differ


def test_parallel_workers_give_the_same_csv(runs, tmp_path):
    d, _ = runs["fig5"]
    cfg = ExperimentConfig(figure="fig5", seed=7, **TINY["fig5"])
    run_experiment(cfg, tmp_path, jobs=2)
    _, serial = read_csv(d / "fig5.csv")
    _, parallel = read_csv(tmp_path / "fig5.csv")
    assert deterministic(parallel) == deterministic(serial)


def test_interrupted_csv_is_completed_not_restarted(runs, tmp_path):
    d, _ = runs["fig3"]
    cfg = ExperimentConfig(figure="fig3", seed=7, **TINY["fig3"])
    header, full = read_csv(d / "fig3.csv")
    _, full_curves = read_csv(d / "fig3_rates.csv")
    # a run killed part-way: the sidecar, 6 whole rows, and a 7th row cut mid-line; the
    # kept rows carry a marker planning time, to tell kept rows from recomputed ones
    (tmp_path / "fig3.json").write_bytes((d / "fig3.json").read_bytes())
    with (tmp_path / "fig3.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, header, lineterminator="\n")
        w.writeheader()
        w.writerows({**r, "planning_time_s": "999"} for r in full[:6])
    cut = (d / "fig3.csv").read_text().splitlines(keepends=True)[7]
    with (tmp_path / "fig3.csv").open("a") as f:
        f.write(cut[: len(cut) // 2])
    # r_UE(t) samples of every row, including rows whose main row never made it
    (tmp_path / "fig3_rates.csv").write_text((d / "fig3_rates.csv").read_text())
    outcome = run_experiment(cfg, tmp_path)
    assert (outcome.resumed_rows, outcome.computed_rows) == (6, len(full) - 6)
    _, resumed = read_csv(tmp_path / "fig3.csv")
    assert [r["planning_time_s"] == "999" for r in resumed] == [True] * 6 + [False] * (
        len(full) - 6
    )
    assert deterministic(resumed) == deterministic(full)
    _, curves = read_csv(tmp_path / "fig3_rates.csv")
    assert curves == full_curves
    # a complete run resumes to a no-op
    again = run_experiment(cfg, tmp_path)
    assert (again.resumed_rows, again.computed_rows) == (len(full), 0)


def test_resume_refuses_other_settings_and_restart_discards(runs, tmp_path):
    d, _ = runs["fig5"]
    for name in ("fig5.csv", "fig5.json"):
        (tmp_path / name).write_bytes((d / name).read_bytes())
    other = ExperimentConfig(figure="fig5", seed=7, rate_mbps=100.0, **TINY["fig5"])
    with pytest.raises(ConfigError) as err:
        run_experiment(other, tmp_path)
    assert err.value.field == "rate_mbps"
    assert "--restart" in err.value.message
    outcome = run_experiment(other, tmp_path, restart=True)
    assert outcome.resumed_rows == 0
    _, rows = read_csv(tmp_path / "fig5.csv")
    assert {r["rate_bps"] for r in rows} == {"100000000"}


def test_resume_without_sidecar_is_refused(runs, tmp_path):
    d, _ = runs["fig4"]
    (tmp_path / "fig4.csv").write_bytes((d / "fig4.csv").read_bytes())
    with pytest.raises(ConfigError) as err:
        run_experiment(ExperimentConfig(figure="fig4", seed=7, **TINY["fig4"]), tmp_path)
    assert err.value.field == "out"


def test_growing_the_extent_reuses_rows(runs, tmp_path):
    d, _ = runs["fig4"]
    for name in ("fig4.csv", "fig4.json"):
        (tmp_path / name).write_bytes((d / name).read_bytes())
    bigger = ExperimentConfig(figure="fig4", seed=7, points=(50.0, 170.0), mc=3)
    outcome = run_experiment(bigger, tmp_path)
    assert outcome.resumed_rows == 2 * 2 * len(METHODS)
    assert outcome.computed_rows == 2 * len(METHODS)
    _, first = read_csv(d / "fig4.csv")
    _, grown = read_csv(tmp_path / "fig4.csv")
    assert deterministic([r for r in grown if r["realization"] != "2"]) == deterministic(first)
