"""Start and stop the node set as operating-system processes (no ``ros2 launch`` needed).

There are no PyPI wheels of ``launch``/``launch_ros``, so tests and ``prfi demo`` start each
node themselves. Each node runs in its own session with SIGINT restored (a process started
from a non-interactive shell inherits SIGINT ignored), and teardown signals the whole process
group: SIGINT first (the nodes' clean-shutdown path), then SIGTERM, then SIGKILL.

A node in its own session does not get the terminal's Ctrl-C, and a launcher killed outright
(SIGKILL, an out-of-memory kill) runs no teardown. So on Linux each node also asks the kernel
for SIGTERM when the thread that started it ends (``PR_SET_PDEATHSIG``); SIGTERM is a clean
shutdown for an rclpy node. Start nodes from a thread that outlives them (the main thread).
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import functools
import os
import signal
import subprocess
import sys
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

#: FastDDS profile with quick participant announcements, shipped in ``config/``.
FAST_DISCOVERY_PROFILE = "fastdds_fast_discovery.xml"


def config_dir() -> Path:
    """Return the directory of the bundled configuration (source tree or installed share)."""
    source = Path(__file__).resolve().parents[2] / "config"
    if source.is_dir():
        return source
    return Path(sys.prefix) / "share" / "prfi_ros" / "config"


def ros_environment(
    domain_id: int,
    base: Mapping[str, str] | None = None,
    localhost_only: bool = True,
) -> dict[str, str]:
    """Return an environment for ROS processes on DDS domain ``domain_id``.

    Discovery stays on this machine when ``localhost_only`` (ROS_AUTOMATIC_DISCOVERY_RANGE
    LOCALHOST), the RMW is FastDDS, and the quick-discovery profile is loaded unless the
    caller's environment already names a profile file.
    """
    if not 0 <= domain_id <= 232:
        raise ValueError(f"domain_id must be in 0..232, got {domain_id}")
    env = dict(os.environ if base is None else base)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    if localhost_only:
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    profile = config_dir() / FAST_DISCOVERY_PROFILE
    if profile.is_file():
        env.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE", str(profile))
    env.setdefault("PYTHONUNBUFFERED", "1")
    return env


#: prctl(2) option: the signal a process gets when its parent thread ends.
PR_SET_PDEATHSIG = 1

#: Environment variable naming the launcher's pid; a node whose parent is no longer that
#: process stops itself (see :mod:`prfi_ros.nodes.spin`), even if the parent-death signal
#: was lost or did not end it.
SUPERVISOR_PID_ENV = "PRFI_SUPERVISOR_PID"


def _load_prctl() -> object | None:
    """libc's prctl on Linux (looked up before any fork), else None."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        return libc.prctl
    except (OSError, AttributeError):
        return None


_PRCTL = _load_prctl()


def _restore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _child_setup(parent_pid: int, stop_with_parent: bool) -> None:
    """In the child before exec: default SIGINT; SIGTERM when the parent thread ends."""
    _restore_sigint()
    if stop_with_parent and _PRCTL is not None:
        _PRCTL(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)  # type: ignore[operator]
        if os.getppid() != parent_pid:  # the parent ended before prctl took effect
            os.kill(os.getpid(), signal.SIGTERM)


def ros_param_args(parameters: Mapping[str, object]) -> list[str]:
    """Return ``--ros-args -p name:=value ...`` for ``parameters`` (empty if none).

    >>> ros_param_args({"map_wait_s": 0.5, "planner": "prfi", "verbose": True})
    ['--ros-args', '-p', 'map_wait_s:=0.5', '-p', 'planner:=prfi', '-p', 'verbose:=true']
    """
    args: list[str] = []
    for name, value in parameters.items():
        text = str(value).lower() if isinstance(value, bool) else str(value)
        args += ["-p", f"{name}:={text}"]
    return ["--ros-args", *args] if args else []


@dataclass
class NodeProcess:
    """One node (or any command) running as a process group, with its output in a file.

    ``stop_with_parent`` (Linux): the process gets SIGTERM when the thread that started it
    ends, and is told the launcher's pid (``PRFI_SUPERVISOR_PID``) so that a node of ours
    also stops by itself once orphaned: a launcher killed outright leaves no node behind.
    """

    name: str
    argv: Sequence[str]
    env: Mapping[str, str] | None = None
    log_path: Path | None = None
    stop_with_parent: bool = True
    process: subprocess.Popen | None = field(default=None, init=False, repr=False)

    def start(self) -> NodeProcess:
        """Start the process in a new session; its stdout and stderr go to ``log_path``."""
        if self.log_path is None:
            handle, path = tempfile.mkstemp(prefix=f"{self.name}-", suffix=".log")
            os.close(handle)
            self.log_path = Path(path)
        env = dict(self.env) if self.env is not None else dict(os.environ)
        if self.stop_with_parent:
            env[SUPERVISOR_PID_ENV] = str(os.getpid())
        else:
            env.pop(SUPERVISOR_PID_ENV, None)
        with open(self.log_path, "wb") as log:
            self.process = subprocess.Popen(
                list(self.argv),
                env=env,
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=subprocess.STDOUT,
                start_new_session=True,
                preexec_fn=functools.partial(_child_setup, os.getpid(), self.stop_with_parent),
            )
        return self

    @property
    def pid(self) -> int | None:
        """Process id of the group leader, or None before ``start``."""
        return self.process.pid if self.process else None

    def alive(self) -> bool:
        """Whether the process is still running."""
        return self.process is not None and self.process.poll() is None

    def output(self) -> str:
        """Everything the process has printed so far."""
        if self.log_path is None or not self.log_path.exists():
            return ""
        return self.log_path.read_text(errors="replace")

    def stop(self, timeout_s: float = 5.0) -> int | None:
        """Stop the process group (SIGINT, then SIGTERM, then SIGKILL); return the exit code."""
        if self.process is None:
            return None
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            if self.process.poll() is not None:
                break
            try:
                os.killpg(self.process.pid, sig)
            except ProcessLookupError:
                break
            try:
                self.process.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                continue
        # Reap anything left in the group (children of the node).
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(self.process.pid, signal.SIGKILL)
        return self.process.wait(timeout=timeout_s)


def node_command(module: str, parameters: Mapping[str, object] | None = None) -> list[str]:
    """Return the argv that runs node module ``module`` with this interpreter.

    >>> node_command("prfi_ros.nodes.planner_node", {"map_wait_s": 1.0})[1:]
    ['-m', 'prfi_ros.nodes.planner_node', '--ros-args', '-p', 'map_wait_s:=1.0']
    """
    return [sys.executable, "-m", module, *ros_param_args(parameters or {})]
