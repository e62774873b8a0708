"""``prfi experiment`` end to end, and the aggregation of rows into the paper's numbers."""

from __future__ import annotations

import csv
import math
import re

import numpy as np
import pytest

from prfi_ros.cli import main
from prfi_ros.experiments import COLUMNS, mean_rate_curves, summarize
from prfi_ros.experiments.summary import markdown_table


def test_cli_runs_fig5_and_resumes(tmp_path, capsys):
    out = tmp_path / "out"
    argv = ["experiment", "fig5", "--mc", "2", "--distances", "30", "45", "--jobs", "1"]
    argv += ["--out", str(out), "--quiet", "--methods", "prfi", "benchmark3"]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    for name in ("fig5.csv", "fig5.json", "fig5.png", "fig5_summary.md"):
        assert (out / name).is_file(), name
        assert name in printed
    with (out / "fig5.csv").open(newline="") as f:
        reader = csv.DictReader(f)
        rows = list(reader)
    assert tuple(reader.fieldnames) == COLUMNS
    assert len(rows) == 2 * 2 * 2
    assert {r["method"] for r in rows} == {"prfi", "benchmark3"}
    assert "PRFI P_fail" in (out / "fig5_summary.md").read_text()
    # the same command again computes nothing
    assert main(argv) == 0
    assert "0 rows computed, 8 resumed" in (out / "fig5_summary.md").read_text()


@pytest.mark.parametrize(
    ("argv", "field"),
    [
        (["experiment", "fig5", "--rates", "100"], "rates"),
        (["experiment", "fig4", "--distances", "30"], "distances"),
        (["experiment", "fig3", "--rates", "50", "100"], "rates"),
        (["experiment", "fig4", "--jobs", "0"], "jobs"),
        (["experiment", "fig4", "--mc", "0"], "mc"),
        (["experiment", "fig4", "--methods", "dijkstra"], "methods"),
        (["experiment", "fig4", "--methods", "prfi_k7"], "methods"),
        (["experiment", "kfig", "--relays", "7"], "relays"),
        (["experiment", "kfig", "--relays", "2", "--methods", "prm"], "relays"),
        (["experiment", "fig4", "--scene", "no_such_scene"], "no_such_scene"),
    ],
)
def test_cli_bad_input_names_the_field(tmp_path, capsys, argv, field):
    assert main([*argv, "--out", str(tmp_path), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"({field})" in err
    assert not (tmp_path / "fig4.csv").exists()


def test_cli_runs_kfig_with_k_relays_and_its_k2_prfi_rows_are_fig4s(tmp_path, capsys):
    out = tmp_path / "out"
    base = ["--mc", "1", "--rates", "160", "--jobs", "1", "--out", str(out), "--quiet"]
    assert main(["experiment", "kfig", *base, "--relays", "2", "3"]) == 0
    with (out / "kfig.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    got = {(r["method"], r["relays"]) for r in rows}
    assert got == {
        ("prfi_k2", "2"),
        ("prfi_k3", "3"),
        ("benchmark2_k2", "2"),
        ("benchmark2_k3", "3"),
    }
    assert all(r["figure"] == "kfig" for r in rows)
    assert "PRFI, K = 3 P_fail" in (out / "kfig_summary.md").read_text()
    assert (out / "kfig.png").is_file()
    # the same draw and seed as fig4: PRFI with two relays is fig4's PRFI row
    assert main(["experiment", "fig4", *base, "--methods", "prfi"]) == 0
    with (out / "fig4.csv").open(newline="") as f:
        (fig4,) = list(csv.DictReader(f))
    (k2,) = [r for r in rows if r["method"] == "prfi_k2"]
    keep = ("seed", "bs_x", "ue_y", "status", "connection_time_s", "planned_cost_s", "message")
    assert {c: k2[c] for c in keep} == {c: fig4[c] for c in keep}


def test_cli_refuses_to_mix_settings(tmp_path, capsys):
    base = ["experiment", "fig4", "--mc", "1", "--rates", "90", "--jobs", "1", "--quiet"]
    base += ["--out", str(tmp_path), "--methods", "benchmark1"]
    assert main(base) == 0
    assert main([*base, "--seed", "3"]) == 2
    assert "(seed)" in capsys.readouterr().err
    assert main([*base, "--seed", "3", "--restart"]) == 0


def test_cli_shows_a_progress_bar_with_an_eta_that_counts_resumed_rows(tmp_path, capsys):
    argv = ["experiment", "fig4", "--mc", "2", "--rates", "90", "--jobs", "1"]
    argv += ["--out", str(tmp_path), "--methods", "benchmark1", "benchmark3"]
    assert main(argv) == 0
    err = capsys.readouterr().err
    # tqdm's "done/total [elapsed<remaining" is the bar's count and its ETA
    assert re.search(r"fig4: 100%.*\b4/4 \[\d\d:\d\d<\d\d:\d\d", err), err
    # one more realization: the bar starts at the 4 resumed rows and ends at 6
    assert main([*argv[:3], "3", *argv[4:]]) == 0
    err = capsys.readouterr().err
    assert re.search(r"\b4/6 \[", err) and re.search(r"\b6/6 \[", err), err
    # --quiet shows none
    assert main([*argv, "--quiet"]) == 0
    assert "%|" not in capsys.readouterr().err


def _row(point, method, status, tc="", pt="0.01", rate="1e8", real="0"):
    return {
        "point": point,
        "method": method,
        "status": status,
        "connection_time_s": tc,
        "planning_time_s": pt,
        "ue_rate_end_bps": rate,
        "realization": real,
    }


def test_summary_uses_only_successes_for_the_connection_time():
    rows = [
        _row("10", "prfi", "success", "4"),
        _row("10", "prfi", "success", "8"),
        _row("10", "prfi", "failure", rate=""),
        _row("10", "benchmark3", "failure"),
        _row("30", "prfi", "success", "1"),
    ]
    s = {(x.point, x.method): x for x in summarize(rows)}
    assert s[(10.0, "prfi")].failure_probability == pytest.approx(1 / 3)
    assert s[(10.0, "prfi")].mean_connection_time_s == pytest.approx(6.0)
    assert s[(10.0, "prfi")].mean_final_rate_bps == pytest.approx(1e8)
    assert s[(10.0, "benchmark3")].failure_probability == 1.0
    assert math.isnan(s[(10.0, "benchmark3")].mean_connection_time_s)
    assert [x.point for x in summarize(rows)] == [10.0, 10.0, 30.0]
    table = markdown_table(summarize(rows), "rate")
    assert "| 10 | 0.33 | 6.0 |" in table and "| 1.00 | – |" in table


def test_mean_curve_holds_each_realization_at_its_end():
    curves = [
        {"realization": "0", "method": "prfi", "t_s": "0", "ue_rate_bps": "10"},
        {"realization": "0", "method": "prfi", "t_s": "0.5", "ue_rate_bps": "30"},
        {"realization": "1", "method": "prfi", "t_s": "0", "ue_rate_bps": "10"},
        {"realization": "1", "method": "prfi", "t_s": "0.5", "ue_rate_bps": "20"},
        {"realization": "1", "method": "prfi", "t_s": "1", "ue_rate_bps": "50"},
        {"realization": "1", "method": "prfi", "t_s": "1.5", "ue_rate_bps": "70"},
    ]
    rows = [{"realization": r, "method": "prfi"} for r in ("0", "1", "2")]
    (c,) = mean_rate_curves(curves, rows, 0.5)
    assert np.allclose(c.times, [0, 0.5, 1.0, 1.5])
    assert np.allclose(c.mean_rate_bps, [10, 25, 40, 50])
    assert (c.realizations, c.without_trajectory) == (2, 1)


def test_paired_comparison_uses_realizations_where_both_succeed():
    from prfi_ros.experiments.summary import paired_table, paired_with_prfi

    rows = [
        _row("10", "prfi", "success", "2", real="0"),
        _row("10", "benchmark1", "success", "0", real="0"),
        _row("10", "prfi", "success", "4", real="1"),
        _row("10", "benchmark1", "failure", real="1"),
        _row("10", "prfi", "success", "3", real="2"),
        _row("10", "benchmark1", "success", "9", real="2"),
    ]
    (pair,) = [p for p in paired_with_prfi(rows) if p.method == "benchmark1"]
    assert pair.both_succeed == 2
    assert (pair.prfi_mean_s, pair.other_mean_s, pair.prfi_slower) == (2.5, 4.5, 1)
    assert "| 10 | 2: 2.5 / 4.5 (1) |" in paired_table([pair], "rate")


def test_the_python_example_of_reproduction_md_writes_what_the_cli_writes(tmp_path, capsys):
    """docs/REPRODUCTION.md's script, made small (1 point, 1 realization, 1 worker): the
    same files as `prfi experiment`, and the same results (digest) in the same summary."""
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[1] / "docs" / "REPRODUCTION.md").read_text()
    code = re.search(r"```python\n(.*?)```", doc, re.S).group(1)
    small = (
        code.replace("points=(20, 30, 40)", "points=(30,)")
        .replace("mc=10", "mc=1")
        .replace("jobs=2", "jobs=1")
        .replace('Path("experiment-output")', f"Path({str(tmp_path / 'api')!r})")
    )
    assert small.count("tmp") == 1 and "mc=1," in small, small
    exec(compile(small, "REPRODUCTION.md", "exec"), {"__name__": "__main__"})
    printed = capsys.readouterr().out
    api = tmp_path / "api"
    assert sorted(p.name for p in api.iterdir()) == [
        "fig5.csv",
        "fig5.json",
        "fig5.png",
        "fig5_summary.md",
    ]
    argv = ["experiment", "fig5", "--mc", "1", "--distances", "30", "--jobs", "1", "--quiet"]
    argv += ["--methods", "prfi", "benchmark3", "--out", str(tmp_path / "cli")]
    assert main(argv) == 0
    api_text = (api / "fig5_summary.md").read_text()
    cli_text = (tmp_path / "cli" / "fig5_summary.md").read_text()

    def digest(text: str) -> str:
        return re.search(r"equal results\): `([0-9a-f]+)`", text).group(1)

    assert digest(api_text) == digest(cli_text)
    assert digest(api_text) in printed  # the script printed the summary
    assert api_text.count("|") == cli_text.count("|")  # the same tables
