"""The launch file and the process launcher start the same nodes with the same parameters.

There is no ``launch`` wheel, so the launch file is read as source: its executables and
parameter files must match ``NodeSet``'s, and the parameter files must declare exactly the
parameters the nodes declare.
"""

from __future__ import annotations

import ast
from pathlib import Path

import yaml

from prfi_ros.nodes.channel_map_node import PARAMETERS as CHANNEL_MAP_PARAMETERS
from prfi_ros.nodes.node_set import relay_mission_nodes
from prfi_ros.nodes.parameters import check_value
from prfi_ros.nodes.planner_node import PARAMETERS as PLANNER_PARAMETERS
from prfi_ros.nodes.relay_mission_node import PARAMETERS as MISSION_PARAMETERS
from prfi_ros.nodes.waypoint_bridge_node import PARAMETERS as BRIDGE_PARAMETERS

ROOT = Path(__file__).resolve().parents[1]
LAUNCH_FILE = ROOT / "launch" / "relay_mission.launch.py"


def _string_constants(tree: ast.AST) -> set[str]:
    return {
        n.value for n in ast.walk(tree) if isinstance(n, ast.Constant) and isinstance(n.value, str)
    }


def test_launch_file_starts_the_node_set_with_the_bundled_parameter_files():
    tree = ast.parse(LAUNCH_FILE.read_text())
    names = {n.name for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)}
    assert "generate_launch_description" in names
    strings = _string_constants(tree)
    for spec in relay_mission_nodes():
        assert spec.name in strings  # executable and node name
        assert spec.params_file is not None and spec.params_file.name in strings


def test_parameter_files_match_the_declared_parameters():
    for spec, declared in zip(
        relay_mission_nodes(),
        (CHANNEL_MAP_PARAMETERS, PLANNER_PARAMETERS, BRIDGE_PARAMETERS, MISSION_PARAMETERS),
        strict=True,
    ):
        data = yaml.safe_load(spec.params_file.read_text())
        values = data[spec.name]["ros__parameters"]
        by_name = {p.name: p for p in declared}
        assert set(values) == set(by_name), spec.name
        for name, value in values.items():
            default = by_name[name].default
            assert type(value) is type(default), (name, value, default)
            assert check_value(by_name[name], value) is None, name


def test_launch_file_and_node_set_have_the_recorder_option(tmp_path):
    from prfi_ros.nodes.node_set import NodeSet, recorder_node
    from prfi_ros.nodes.recorder_node import PARAMETERS as RECORDER_PARAMETERS

    strings = _string_constants(ast.parse(LAUNCH_FILE.read_text()))
    spec = recorder_node(tmp_path / "x.mcap")
    assert {spec.name, "record", "output_file"} <= strings
    assert set(spec.parameters) == {p.name for p in RECORDER_PARAMETERS}
    for p in RECORDER_PARAMETERS:
        if p.name != "output_file":
            assert check_value(p, spec.parameters[p.name]) is None, p.name
    assert check_value(RECORDER_PARAMETERS[0], "") is not None  # output_file is required
    # the recorder starts first, so it stops last
    nodes = NodeSet(relay_mission_nodes(), env={}, recorder=tmp_path / "x.mcap", relays=3)
    assert nodes.specs[0].name == "recorder_node"
    assert nodes.specs[0].parameters["relays"] == 3
