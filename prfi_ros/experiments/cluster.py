"""Run an experiment's tasks on a Dask distributed cluster (``--scheduler``).

``--scheduler tcp://HOST:PORT`` (or ``tls://HOST:PORT``) sends the tasks to a running Dask
scheduler and its workers, on this machine or others; ``--scheduler local:N`` starts a
LocalCluster of N worker processes on loopback for the run. Each worker thread prepares the
planner once per configuration and keeps it for the next tasks, as a local worker process
does. Before its first task a worker compares its own run settings (scene and radio file
contents, planner settings, the SHA-256 of the planning code) with the client's and refuses
to compute when they differ, so a worker with another prfi_ros cannot mix its rows in.

Results come back to the client, which writes the CSV as for local processes: the rows,
their digest, resuming and the progress bar do not depend on where tasks ran.

>>> parse_scheduler("local:2")
Scheduler(address='local:2', local_workers=2)
>>> parse_scheduler("tcp://10.0.0.5:8786").local_workers is None
True
"""

from __future__ import annotations

import hashlib
import json
import logging
import re
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from prfi_ros.experiments.config import ExperimentConfig
from prfi_ros.experiments.runner import Task, TaskOutput, Worker
from prfi_ros.experiments.store import settings_differences
from prfi_ros.planning import ConfigError, InvalidArgumentError

#: How long the client waits for the scheduler to answer and for a first worker, s.
CONNECT_TIMEOUT_S = 30.0
#: Tasks in flight per worker thread: enough to keep workers busy, little lost on Ctrl-C.
IN_FLIGHT_PER_THREAD = 2
#: Dask settings for runs of a few hundred ms per task: no statistical profiler (it walks
#: every thread's stack each 10 ms), a slower event-loop health tick and system monitor,
#: and no work stealing (tasks are alike). They halved the CPU a small LocalCluster run
#: spent beyond the tasks; remote workers take them as DASK_* environment variables
#: (docs/REPRODUCTION.md).
QUIET_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.admin.system-monitor.disk": False,
    "distributed.scheduler.work-stealing": False,
}

_ADDRESS = re.compile(r"^(tcp|tls)://(\[[0-9a-fA-F:]+\]|[A-Za-z0-9.\-_]+):(\d{1,5})$")


@dataclass(frozen=True)
class Scheduler:
    """Where tasks run: a scheduler ``address``, or ``local_workers`` processes started here."""

    address: str
    local_workers: int | None = None


def parse_scheduler(text: str, field: str = "scheduler") -> Scheduler:
    """Check ``tcp://HOST:PORT``, ``tls://HOST:PORT`` or ``local:N`` (N >= 1 workers)."""
    text = str(text).strip()
    if text.startswith("local:"):
        count = text[len("local:") :]
        if not count.isdigit() or int(count) < 1:
            raise InvalidArgumentError(
                field, f"{text!r}: local:N needs a worker count N >= 1 (e.g. local:2)"
            )
        return Scheduler(text, int(count))
    match = _ADDRESS.match(text)
    if match is None or not 0 < int(match.group(3)) <= 65535:
        raise InvalidArgumentError(
            field,
            f"{text!r} is not a Dask scheduler address; use tcp://HOST:PORT (a running "
            "scheduler, e.g. tcp://10.0.0.5:8786), tls://HOST:PORT, or local:N",
        )
    return Scheduler(text)


# ---------------------------------------------------------------------- on the workers
@dataclass(frozen=True)
class RemoteFailure:
    """A task that a worker refused or could not start (returned, not raised: project
    errors carry a field and a code that the client re-raises as they were)."""

    error: str
    field: str | None
    message: str
    worker: str


_LOCAL = threading.local()


def settings_key(settings: dict[str, Any]) -> str:
    """SHA-256 of a run's settings (JSON, sorted keys): names one prepared planner."""
    text = json.dumps(settings, sort_keys=True, default=str)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _worker_address() -> str:
    try:
        from distributed import get_worker

        return str(get_worker().address)
    except (ImportError, ValueError):
        return "this process"


def _prepared(config: ExperimentConfig, settings: dict[str, Any]) -> Worker:
    """This thread's prepared :class:`Worker` for ``config`` (one kept per thread)."""
    key = (settings_key(settings), repr(config))
    cached = getattr(_LOCAL, "worker", None)
    if cached is not None and cached[0] == key:
        return cached[1]
    _LOCAL.worker = None  # free the old planner before preparing the next
    ours = json.loads(json.dumps(config.result_settings(), default=str))
    diff = settings_differences(settings, ours)
    if diff:
        raise ConfigError(
            diff[0],
            f"this worker's run settings differ from the client's ({', '.join(diff)}): "
            "install the same prfi_ros (and scene and radio files) on every worker",
        )
    worker = Worker(config)
    _LOCAL.worker = (key, worker)
    return worker


def run_task(config: ExperimentConfig, settings: dict[str, Any], task: Task) -> Any:
    """Run one task on a Dask worker: its :class:`TaskOutput`, or a :class:`RemoteFailure`."""
    from prfi_ros.planning import PrfiError

    try:
        return _prepared(config, settings).run(task)
    except PrfiError as err:
        return RemoteFailure(type(err).__name__, err.field, err.message, _worker_address())


def raise_remote_failure(failure: RemoteFailure) -> None:
    """Raise ``failure`` on the client as the project error it was, naming the worker."""
    from prfi_ros.planning import errors

    cls = getattr(errors, failure.error, None)
    if not (isinstance(cls, type) and issubclass(cls, errors.PrfiError)):
        cls = ConfigError
    raise cls(failure.field, f"on Dask worker {failure.worker}: {failure.message}")


# ---------------------------------------------------------------------- on the client
def run_on_dask(
    config: ExperimentConfig,
    tasks: list[Task],
    scheduler: Scheduler,
    record: Callable[[TaskOutput], None],
    connect_timeout_s: float = CONNECT_TIMEOUT_S,
) -> None:
    """Run ``tasks`` on the cluster, calling ``record`` with each output as it comes back.

    At most :data:`IN_FLIGHT_PER_THREAD` tasks per worker thread are submitted at a time
    (re-counted as workers join or leave), so an interruption loses little work. A worker
    that dies is replaced by Dask and its task retried elsewhere.
    """
    import dask
    from distributed import as_completed

    settings = json.loads(json.dumps(config.result_settings(), default=str))
    with dask.config.set(QUIET_CONFIG):
        cluster, client = _open(scheduler, connect_timeout_s)
    queue = iter(tasks)
    running = as_completed()
    try:

        def limit() -> int:
            threads = sum(client.nthreads().values())
            return IN_FLIGHT_PER_THREAD * max(threads, 1)

        def submit_more() -> None:
            while running.count() < limit():
                task = next(queue, None)
                if task is None:
                    return
                running.add(client.submit(run_task, config, settings, task, pure=False))

        submit_more()
        for future in running:
            output = _result(future)
            if isinstance(output, RemoteFailure):
                raise_remote_failure(output)
            record(output)
            submit_more()
    except BaseException:
        client.cancel(list(running.futures), force=True)
        raise
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _open(scheduler: Scheduler, timeout_s: float) -> tuple[Any, Any]:
    """(LocalCluster or None, Client) for ``scheduler``, with at least one worker up."""
    from distributed import Client, LocalCluster

    if scheduler.local_workers is not None:
        cluster = LocalCluster(
            n_workers=scheduler.local_workers,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            scheduler_port=0,
            dashboard_address="127.0.0.1:0",  # its HTTP server: loopback, any free port
            memory_limit=0,  # like --jobs: a plan may need GBs; no nanny restarts
            silence_logs=logging.ERROR,
        )
        return cluster, Client(cluster)
    try:
        client = Client(scheduler.address, timeout=timeout_s)
    except (OSError, TimeoutError) as exc:
        raise ConfigError(
            "scheduler",
            f"cannot reach the Dask scheduler at {scheduler.address} within {timeout_s:g} s "
            f"({exc}); start it with `dask scheduler` (docs/REPRODUCTION.md)",
        ) from None
    try:
        client.wait_for_workers(1, timeout=timeout_s)
    except (OSError, TimeoutError):
        client.close()
        raise ConfigError(
            "scheduler",
            f"no worker joined the Dask scheduler at {scheduler.address} within "
            f"{timeout_s:g} s; start workers with `dask worker {scheduler.address} "
            "--nthreads 1` (docs/REPRODUCTION.md)",
        ) from None
    return None, client


def _result(future: Any) -> Any:
    from distributed import KilledWorker

    try:
        return future.result()
    except KilledWorker as exc:
        raise RuntimeError(
            f"Dask workers died running a task ({exc}); look at the workers' logs "
            "(out of memory? a different prfi_ros?)"
        ) from exc
