"""The shipped viewer configurations point at topics and fields the node set publishes.

config/prfi.foxglove.json (Foxglove: Layouts, Import from file) and config/prfi.rviz (rviz2 -d)
are checked against the node set's topic list and the capacity cloud's fields, so a renamed
topic or field breaks this test rather than the views.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import yaml

from prfi_ros.nodes.processes import config_dir
from prfi_ros.nodes.recorder import node_set_topics
from prfi_ros.nodes.visualization import CAPACITY_FIELDS

ROOT = Path(__file__).resolve().parents[1]
#: Every topic the node set can publish (K up to 6), plus the bridge's telemetry poses.
TOPICS = {"/" + name for name, _ in node_set_topics(6)} | {f"/uav{k}/pose" for k in range(1, 7)}


def _panels(tree: object) -> list[str]:
    if isinstance(tree, str):
        return [tree]
    assert isinstance(tree, dict) and {"first", "second", "direction"} <= set(tree)
    return _panels(tree["first"]) + _panels(tree["second"])


def test_foxglove_layout_shows_city_cloud_and_paths_of_real_topics():
    layout = json.loads((ROOT / "config" / "prfi.foxglove.json").read_text())
    config = layout["configById"]
    assert sorted(_panels(layout["layout"])) == sorted(config)
    three_d = config["3D!prfi"]
    assert three_d["followTf"] == "map"
    topics = three_d["topics"]
    assert set(topics) <= TOPICS, set(topics) - TOPICS
    assert topics["/scene_markers"]["visible"] and topics["/capacity_map"]["visible"]
    assert topics["/capacity_map"]["colorField"] in CAPACITY_FIELDS
    paths = [t for t in topics if t.endswith("/planned_path")]
    assert len(paths) == 6 and all(topics[t]["visible"] for t in paths)
    for name, panel in config.items():
        if name.startswith("RawMessages!"):
            assert panel["topicPath"] in TOPICS, name
    # installed beside the other configuration files
    assert (config_dir() / "prfi.foxglove.json").is_file()


def test_rviz_config_subscribes_to_node_set_topics():
    text = (ROOT / "config" / "prfi.rviz").read_text()
    rviz = yaml.safe_load(text)
    assert rviz["Visualization Manager"]["Global Options"]["Fixed Frame"] == "map"
    topics = set(re.findall(r"^\s+Value: (/\S+)$", text, re.M))
    assert topics and topics <= TOPICS, topics - TOPICS
    assert {"/scene_markers", "/capacity_map", "/uav1/planned_path"} <= topics
