"""One exit-status table for every ``prfi`` command (0 done, 1 the work failed, 2 bad input;
a dry run is 0), shown by ``--help``; bundled scenes and radio profiles are listed."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from prfi_ros.cli import build_parser, main
from prfi_ros.planning.config_paths import bundled_names

ROOT = Path(__file__).resolve().parents[1]
SCENES = ", ".join(bundled_names("scenes"))
RADIOS = ", ".join(bundled_names("radio"))
OK_REQUEST = ["--scene", "paper_city", "--bs", "5,5,0", "--ue", "95,95,0", "--rate", "1e8"]


def _prfi(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "prfi_ros.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=ROOT,
        check=False,
    )


def _help(*command: str) -> None:
    with pytest.raises(SystemExit) as info:
        build_parser().parse_args([*command, "--help"])
    assert info.value.code == 0


@pytest.mark.parametrize(
    "command",
    [
        [],
        ["info"],
        ["plan"],
        ["mission", "export"],
        ["mission", "upload"],
        ["mission", "start"],
        ["experiment"],
        ["demo"],
    ],
)
def test_every_help_ends_with_the_exit_status_table(capsys, command):
    _help(*command)
    text = capsys.readouterr().out
    assert "exit status (the same for every prfi command)" in text
    for line in ("0    done", "1    the work failed", "2    bad input", "130  interrupted"):
        assert line in text, (command, text)
    assert "dry run" in text
    if command in ([], ["plan"], ["experiment"], ["demo"]):
        scenes, radios = bundled_names("scenes"), bundled_names("radio")
        assert "paper_city" in scenes and "paper" in radios
        assert f"bundled scenes (--scene NAME): {', '.join(scenes)}" in text
        assert f"bundled radio profiles (--radio NAME): {', '.join(radios)}" in text


def test_info_lists_bundled_scenes_and_radio_profiles(capsys):
    assert main(["info"]) == 0
    text = capsys.readouterr().out
    assert "bundled scenes" in text and "bundled radio profiles" in text
    for name in (*bundled_names("scenes"), *bundled_names("radio")):
        assert f"  {name} " in text, name
    assert "paper_city.yaml" in text


@pytest.mark.parametrize(
    ("args", "code", "words"),
    [
        (OK_REQUEST, 0, "T_c"),
        (["--scene", "paper_city", "--ue", "95,95,0", "--rate", "1e8"], 2, "is required"),
        (["--scene", "paper_city", "--bs", "1,2", "--ue", "95,95,0", "--rate", "1e8"], 2, "bs"),
        (["--scene", "paper_city", "--bs", "a,b,c", "--ue", "95,95,0", "--rate", "1e8"], 2, "bs"),
        ([*OK_REQUEST[:6], "--rate", "5e9"], 1, "UNREACHABLE_RATE"),
        (["--scene", "nope", *OK_REQUEST[2:]], 2, f"bundled: {SCENES}"),
        ([*OK_REQUEST, "--radio", "nope"], 2, f"bundled: {RADIOS}"),
    ],
)
def test_plan_exit_codes(args, code, words):
    out = _prfi("plan", *args)
    assert out.returncode == code, out.stdout + out.stderr
    assert words in out.stdout + out.stderr


def test_batch_lines_take_the_json_output_names_or_the_short_ones(tmp_path):
    planned = json.loads(_prfi("plan", *OK_REQUEST, "--seed", "4", "--json").stdout)
    # A request written with the names of the --json output plans the same.
    again = {k: planned[k] for k in ("bs", "ue", "rate_bps", "seed", "planner", "relays")}
    lines = [
        again,
        {"bs": [5, 5, 0], "ue": [95, 95, 0], "rate": 1e8, "seed": 4, "v_max": 2.5},
        {"bs": [5, 5, 0], "ue": [95, 95, 0], "rate": 1e8, "rate_bps": 1e8},
        {"bs": [5, 5, 0], "ue": [95, 95, 0]},
    ]
    batch = tmp_path / "batch.jsonl"
    batch.write_text("\n".join(json.dumps(x) for x in lines))
    out = _prfi("plan", "--scene", "paper_city", "--batch", str(batch), "--json")
    assert out.returncode == 2, out.stderr  # lines 3 and 4 are bad input
    results = [json.loads(x) for x in out.stdout.splitlines()]
    assert [r["error_name"] for r in results] == [
        "SUCCESS",
        "SUCCESS",
        "INVALID_ARGUMENT",
        "INVALID_ARGUMENT",
    ]
    assert results[0]["trajectories"] == planned["trajectories"]
    assert results[0]["connection_time_s"] == planned["connection_time_s"]
    assert "name the same field" in results[2]["message"]
    assert results[3]["field"] == "rate_bps"
    help_text = _prfi("plan", "--help").stdout
    assert "rate_bps" in help_text and "--json output" in help_text


def test_a_batch_with_only_planning_failures_exits_1(tmp_path):
    batch = tmp_path / "batch.jsonl"
    batch.write_text(json.dumps({"bs": [5, 5, 0], "ue": [95, 95, 0], "rate_bps": 5e9}))
    out = _prfi("plan", "--scene", "paper_city", "--batch", str(batch), "--json")
    assert out.returncode == 1, out.stdout
    assert json.loads(out.stdout)["error_name"] == "UNREACHABLE_RATE"


def test_demo_with_an_unknown_scene_exits_2_listing_the_bundled_ones(tmp_path, capsys):
    with pytest.raises(SystemExit) as info:
        main(["demo", "--scene", "nope", "--out", str(tmp_path / "out")])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "--scene" in err and f"bundled: {SCENES}" in err
    assert not (tmp_path / "out").exists()  # no node was started


def test_experiment_bad_input_exits_2(tmp_path, capsys):
    code = main(["experiment", "fig4", "--jobs", "0", "--out", str(tmp_path), "--quiet"])
    assert code == 2
    assert "jobs" in capsys.readouterr().err
    code = main(["experiment", "fig3", "--scene", "nope", "--out", str(tmp_path), "--quiet"])
    assert code == 2
    assert "paper_city" in capsys.readouterr().err
