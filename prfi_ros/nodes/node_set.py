"""Start the prfi_ros node set as processes, where ``ros2 launch`` is unavailable.

The same nodes and parameter files as ``launch/relay_mission.launch.py``: channel_map_node
with ``config/channel_map.yaml`` and planner_node with ``config/planner.yaml`` (overrides
on top), each in its own process group with its output in a log file. ``start`` waits,
bounded, until the map is published and the planner has received and prepared it; a node
that dies is reported with its log. ``stop`` (or leaving the ``with`` block) stops all.

::

    with NodeSet(env=ros_environment(42)) as nodes:
        ...  # call plan_relays on domain 42
"""

from __future__ import annotations

import os
import tempfile
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from prfi_ros.nodes.processes import NodeProcess, config_dir, ros_environment, ros_param_args

#: Log lines that show a node is ready (printed by the nodes themselves).
CHANNEL_MAP_READY = "published channel_map revision"
PLANNER_READY = "prepared map revision"
BRIDGE_READY = "waiting for relay_plan"
MISSION_READY = "serving relay_mission"
RECORDER_READY = "recording to"


class NodeSetError(RuntimeError):
    """A node of the set died or did not become ready; ``node`` and ``log`` say which, why.

    ``exit_code`` is the dead node's exit status (``None`` if it did not exit).
    """

    def __init__(self, node: str, message: str, log: str, exit_code: int | None = None) -> None:
        super().__init__(f"{node}: {message}\n--- {node} log ---\n{log.rstrip()}\n---")
        self.node = node
        self.log = log
        self.exit_code = exit_code


@dataclass
class NodeSpec:
    """One node of the set: module to run, parameter file, overrides, readiness log line."""

    name: str
    module: str
    params_file: Path | None = None
    parameters: Mapping[str, object] = field(default_factory=dict)
    ready_marker: str | None = None

    def argv(self, python: str) -> list[str]:
        """The command line that runs this node with ``python``."""
        args = [python, "-m", self.module]
        overrides = ros_param_args(self.parameters)
        if self.params_file is not None:
            args += ["--ros-args", "--params-file", str(self.params_file)]
            args += overrides[1:]
        else:
            args += overrides
        return args


def _params_file(name: str) -> Path | None:
    """The bundled parameter file ``name``, if it is there."""
    path = config_dir() / name
    return path if path.is_file() else None


def default_nodes(
    channel_map_parameters: Mapping[str, object] | None = None,
    planner_parameters: Mapping[str, object] | None = None,
) -> list[NodeSpec]:
    """channel_map_node and planner_node with the bundled parameter files."""
    return [
        NodeSpec(
            "channel_map_node",
            "prfi_ros.nodes.channel_map_node",
            _params_file("channel_map.yaml"),
            dict(channel_map_parameters or {}),
            CHANNEL_MAP_READY,
        ),
        NodeSpec(
            "planner_node",
            "prfi_ros.nodes.planner_node",
            _params_file("planner.yaml"),
            dict(planner_parameters or {}),
            PLANNER_READY,
        ),
    ]


def bridge_node(parameters: Mapping[str, object] | None = None) -> NodeSpec:
    """waypoint_bridge_node with the bundled ``waypoint_bridge.yaml``."""
    return NodeSpec(
        "waypoint_bridge_node",
        "prfi_ros.nodes.waypoint_bridge_node",
        _params_file("waypoint_bridge.yaml"),
        dict(parameters or {}),
        BRIDGE_READY,
    )


def mission_node(parameters: Mapping[str, object] | None = None) -> NodeSpec:
    """relay_mission_node (the RelayMission action) with the bundled ``relay_mission.yaml``."""
    return NodeSpec(
        "relay_mission_node",
        "prfi_ros.nodes.relay_mission_node",
        _params_file("relay_mission.yaml"),
        dict(parameters or {}),
        MISSION_READY,
    )


def relay_mission_nodes(
    channel_map_parameters: Mapping[str, object] | None = None,
    planner_parameters: Mapping[str, object] | None = None,
    bridge_parameters: Mapping[str, object] | None = None,
    mission_parameters: Mapping[str, object] | None = None,
) -> list[NodeSpec]:
    """The whole node set of ``launch/relay_mission.launch.py``: map, planner, bridge and
    the RelayMission action server."""
    return [
        *default_nodes(channel_map_parameters, planner_parameters),
        bridge_node(bridge_parameters),
        mission_node(mission_parameters),
    ]


def recorder_node(
    output_file: str | Path, relays: int = 2, record_telemetry: bool = True
) -> NodeSpec:
    """recorder_node writing the set's topics to the MCAP file ``output_file``."""
    return NodeSpec(
        "recorder_node",
        "prfi_ros.nodes.recorder_node",
        None,
        {
            "output_file": str(output_file),
            "relays": int(relays),
            "record_telemetry": bool(record_telemetry),
        },
        RECORDER_READY,
    )


class NodeSet:
    """A set of node processes on one DDS domain, started and stopped together.

    ``recorder`` (an ``.mcap`` path) adds recorder_node, started first and stopped last, so
    the file holds everything the set published (its ``relays`` UAVs' paths and statuses,
    telemetry topics as they appear); it is complete once :meth:`stop` returns.
    """

    def __init__(
        self,
        nodes: Sequence[NodeSpec] | None = None,
        env: Mapping[str, str] | None = None,
        log_dir: str | Path | None = None,
        startup_timeout_s: float = 30.0,
        python: str | None = None,
        recorder: str | Path | None = None,
        relays: int = 2,
    ) -> None:
        import sys

        self.specs = list(nodes) if nodes is not None else default_nodes()
        if recorder is not None:
            self.specs.insert(0, recorder_node(recorder, relays))
        if env is None:
            env = ros_environment(int(os.environ.get("ROS_DOMAIN_ID", "0")))
        self.env = dict(env)
        self.log_dir = Path(log_dir) if log_dir else Path(tempfile.mkdtemp(prefix="prfi-nodes-"))
        self.startup_timeout_s = float(startup_timeout_s)
        self.python = python or sys.executable
        self.processes: dict[str, NodeProcess] = {}

    def __enter__(self) -> NodeSet:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def start(self) -> NodeSet:
        """Start every node, then wait until each is ready; NodeSetError if one is not."""
        self.log_dir.mkdir(parents=True, exist_ok=True)
        try:
            for spec in self.specs:
                self.processes[spec.name] = NodeProcess(
                    spec.name,
                    spec.argv(self.python),
                    env=self.env,
                    log_path=self.log_dir / f"{spec.name}.log",
                ).start()
            self.wait_ready(self.startup_timeout_s)
        except BaseException:
            self.stop()
            raise
        return self

    def wait_ready(self, timeout_s: float) -> None:
        """Wait until every node printed its ready line; NodeSetError on death or timeout."""
        deadline = time.monotonic() + timeout_s
        pending = [s for s in self.specs if s.ready_marker]
        while pending:
            self.check_alive()
            pending = [s for s in pending if s.ready_marker not in self.processes[s.name].output()]
            if not pending:
                return
            if time.monotonic() > deadline:
                spec = pending[0]
                raise NodeSetError(
                    spec.name,
                    f"not ready within {timeout_s} s (no '{spec.ready_marker}' in its log)",
                    self.processes[spec.name].output(),
                )
            time.sleep(0.05)

    def check_alive(self) -> None:
        """Raise NodeSetError for the first node that is no longer running."""
        for name, proc in self.processes.items():
            if not proc.alive():
                code = proc.process.returncode if proc.process else None
                raise NodeSetError(name, f"died with exit code {code}", proc.output(), code)

    def dead(self) -> dict[str, str]:
        """Logs of the nodes that are no longer running, by name."""
        return {n: p.output() for n, p in self.processes.items() if not p.alive()}

    def log(self, name: str) -> str:
        """Everything node ``name`` printed so far."""
        return self.processes[name].output()

    def stop(self, timeout_s: float = 5.0) -> dict[str, int | None]:
        """Stop every node (reverse start order); return their exit codes by name."""
        codes: dict[str, int | None] = {}
        for name in reversed(list(self.processes)):
            codes[name] = self.processes[name].stop(timeout_s)
        return codes
