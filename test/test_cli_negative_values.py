"""Negative numbers as option values, in every ``prfi`` subcommand.

argparse alone takes ``--bs -30,-30,0`` or ``--origin -35.36,149.16,584`` for two options
("expected one argument"); ``prfi`` joins such values to their option before parsing.
"""

from __future__ import annotations

import json
import math

import pytest

from prfi_ros.cli import _parsers, build_parser, join_negative_values, main


@pytest.fixture(scope="module")
def parser():
    return build_parser()


@pytest.mark.parametrize(
    ("argv", "name", "value"),
    [
        (["plan", "--scene", "s", "--bs", "-30,-30,0"], "bs", "-30,-30,0"),
        (["plan", "--scene", "s", "--ue", "-0.85,50,0"], "ue", "-0.85,50,0"),
        (["plan", "--scene", "s", "--bs-geo", "-35.36,149.16"], "bs_geo", "-35.36,149.16"),
        (["plan", "--scene", "s", "--ue-geo", "-35.36,149.16,2"], "ue_geo", "-35.36,149.16,2"),
        (["plan", "--scene", "s", "--rate", "-1e3"], "rate", -1e3),  # argparse alone: error
        (["plan", "--scene", "s", "--seed", "-2"], "seed", -2),  # a plain number: as before
        (["mission", "export", "P", "--origin", "-35.36,149.16,584", "--autopilot", "px4",
          "--out", "d"], "origin", "-35.36,149.16,584"),
        (["mission", "upload", "P", "--origin", "-35.36,-149.16,584", "--autopilot", "px4",
          "--uav", "1=udpin:127.0.0.1:1"], "origin", "-35.36,-149.16,584"),
        (["mission", "start", "P", "--origin", "-1,-2,-3", "--autopilot", "px4",
          "--uav", "1=udpin:127.0.0.1:1"], "origin", "-1,-2,-3"),
        (["demo", "--bs", "-30,-30,0", "--ue", "-.5,3,0"], "bs", "-30,-30,0"),
        (["demo", "--origin", "-35.36,149.16,584"], "origin", "-35.36,149.16,584"),
        (["demo", "--ue", "-.5,3,0"], "ue", "-.5,3,0"),
        (["experiment", "fig5", "--rate", "-1e2"], "rate", -100.0),
    ],
)  # fmt: skip
def test_negative_values_reach_their_option(parser, argv, name, value):
    args = parser.parse_args(join_negative_values(parser, argv))
    assert getattr(args, name) == value


def test_without_the_join_argparse_refuses_them(parser, capsys):
    with pytest.raises(SystemExit):
        parser.parse_args(["plan", "--scene", "s", "--bs", "-30,-30,0"])
    assert "expected one argument" in capsys.readouterr().err


def test_what_is_not_a_negative_value_is_left_alone(parser):
    argv = ["plan", "--scene", "s", "--bs=-1,2,3", "--json", "--ue", "--", "-5"]
    assert join_negative_values(parser, argv) == argv
    # options of several values keep argparse's own rule (plain negative numbers work)
    args = parser.parse_args(
        join_negative_values(parser, ["experiment", "fig4", "--rates", "-5", "7"])
    )
    assert args.rates == [-5.0, 7.0]


def test_every_subcommand_parser_is_covered(parser):
    """Each subcommand's single-value options are joined (nothing registered on the side)."""
    names = {p.prog.split()[-1] for p in _parsers(parser)}
    assert {"plan", "export", "upload", "start", "demo", "info"} <= names


def test_prfi_plan_with_a_bs_30_m_outside_the_city(capsys):
    code = main(
        [
            "plan",
            "--scene",
            "paper_city",
            "--bs",
            "-30,-30,0",
            "--ue",
            "95,95,0",
            "--rate",
            "6e7",
            "--json",
        ]
    )
    doc = json.loads(capsys.readouterr().out)
    assert code == 0, doc["message"]
    assert doc["bs"] == [-30.0, -30.0, 0.0]
    # the relays take off around the region's corner (0, 0, 0), the launch point
    for traj, start in zip(doc["trajectories"], doc["starts"], strict=True):
        assert [traj[0]["x"], traj[0]["y"], traj[0]["z"]] == start
        assert math.hypot(start[0], start[1]) < 10.0 and min(start[:2]) >= 0.0
