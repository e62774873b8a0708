"""A node whose launcher dies stops by itself, even without the parent-death signal.

The launcher here is a small Python process that starts planner_node with plain
``subprocess.Popen`` (no PR_SET_PDEATHSIG) but tells it its pid in PRFI_SUPERVISOR_PID, as
NodeProcess does; the launcher is then SIGKILLed, so nothing but the node's own watch of its
parent can stop it.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

LAUNCHER = textwrap.dedent(
    """
    import os, subprocess, sys
    env = dict(os.environ, PRFI_SUPERVISOR_PID=str(os.getpid()))
    node = subprocess.Popen(
        [sys.executable, "-m", "prfi_ros.nodes.planner_node"],
        env=env, stdout=open(sys.argv[1], "wb"), stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    print(node.pid, flush=True)
    node.wait()
    """
)


def _running(pid: int) -> bool:
    try:
        return b"prfi_ros.nodes.planner_node" in Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return False


def test_an_orphaned_node_stops_by_itself(ros_env, tmp_path):
    log = tmp_path / "planner.log"
    launcher = subprocess.Popen(
        [sys.executable, "-c", LAUNCHER, str(log)], env=ros_env, stdout=subprocess.PIPE, text=True
    )
    node_pid = int(launcher.stdout.readline())
    try:
        deadline = time.monotonic() + 30.0
        while "waiting for channel_map" not in (log.read_text() if log.exists() else ""):
            assert time.monotonic() < deadline, "planner_node did not start"
            time.sleep(0.05)
        launcher.kill()
        launcher.wait(timeout=10)
        deadline = time.monotonic() + 15.0
        while _running(node_pid) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not _running(node_pid), log.read_text()
        assert "launcher" in log.read_text() and "is gone" in log.read_text()
    finally:
        if _running(node_pid):
            os.kill(node_pid, signal.SIGKILL)
        if launcher.poll() is None:
            launcher.kill()
