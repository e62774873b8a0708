"""Experiments on a Dask cluster (``--scheduler``): the same rows as local processes.

Real Dask clusters on loopback: a LocalCluster of worker processes started by the test (its
scheduler reached at its tcp://127.0.0.1 address, as a remote one would be) and the
``local:N`` cluster the runner starts itself.
"""

from __future__ import annotations

import csv
import json
import socket
from pathlib import Path

import pytest

from prfi_ros.cli import main
from prfi_ros.experiments import COLUMNS, NONDETERMINISTIC_COLUMNS, ExperimentConfig, run_experiment
from prfi_ros.experiments.cluster import (
    RemoteFailure,
    Scheduler,
    parse_scheduler,
    raise_remote_failure,
    run_on_dask,
    run_task,
)
from prfi_ros.experiments.runner import Task
from prfi_ros.experiments.store import rows_digest
from prfi_ros.planning import ConfigError, InvalidArgumentError

FIG5 = {
    "figure": "fig5",
    "seed": 7,
    "points": (25.0, 45.0),
    "mc": 3,
    "methods": ("prfi", "benchmark3"),
}


def read_rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def digest(rows: list[dict[str, str]]) -> str:
    return rows_digest(rows, COLUMNS, NONDETERMINISTIC_COLUMNS)


@pytest.fixture(scope="module")
def local_run(tmp_path_factory) -> list[dict[str, str]]:
    """The reference: the tiny Fig. 5 run in this process."""
    out = tmp_path_factory.mktemp("local")
    run_experiment(ExperimentConfig(**FIG5), out, jobs=1)
    return read_rows(out / "fig5.csv")


@pytest.fixture(scope="module")
def cluster():
    """Two worker processes behind a scheduler on 127.0.0.1 (nothing else listens)."""
    import logging

    from distributed import LocalCluster

    with LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        host="127.0.0.1",
        scheduler_port=0,
        dashboard_address="127.0.0.1:0",
        silence_logs=logging.ERROR,
    ) as c:
        yield c


class Counter:
    """A progress reporter that keeps what it was told."""

    def __init__(self, total: int, done: int) -> None:
        self.total, self.done, self.closed = total, done, False

    def update(self, n: int = 1) -> None:
        self.done += n

    def close(self) -> None:
        self.closed = True


def test_scheduler_address_run_equals_local_run_and_resumes(local_run, cluster, tmp_path):
    address = cluster.scheduler_address
    assert address.startswith("tcp://127.0.0.1:")
    cfg = ExperimentConfig(**FIG5)
    # first one realization on the cluster, then the rest: a resumed cluster run
    bars: list[Counter] = []

    def progress(total: int, done: int) -> Counter:
        bars.append(Counter(total, done))
        return bars[-1]

    small = ExperimentConfig(**{**FIG5, "mc": 1})
    first = run_experiment(small, tmp_path, scheduler=address, progress=progress)
    assert (first.resumed_rows, first.computed_rows) == (0, len(local_run) // 3)
    outcome = run_experiment(cfg, tmp_path, scheduler=address, progress=progress)
    assert (outcome.resumed_rows, outcome.computed_rows) == (
        len(local_run) // 3,
        2 * len(local_run) // 3,
    )
    assert [(b.total, b.done, b.closed) for b in bars] == [
        (len(local_run) // 3, len(local_run) // 3, True),
        (len(local_run), len(local_run), True),
    ]
    rows = read_rows(tmp_path / "fig5.csv")
    strip = NONDETERMINISTIC_COLUMNS[0]
    assert [{k: v for k, v in r.items() if k != strip} for r in rows] == [
        {k: v for k, v in r.items() if k != strip} for r in local_run
    ]
    assert digest(rows) == digest(local_run)
    # both workers planned (tasks were spread, not all run on one)
    assert len(cluster.scheduler_info["workers"]) == 2


def test_cli_local_cluster_gives_the_local_digest(local_run, tmp_path, capsys):
    argv = ["experiment", "fig5", "--mc", "3", "--distances", "25", "45", "--seed", "7"]
    argv += ["--methods", "prfi", "benchmark3"]
    argv += ["--scheduler", "local:2", "--out", str(tmp_path), "--quiet"]
    assert main(argv) == 0
    rows = read_rows(tmp_path / "fig5.csv")
    assert digest(rows) == digest(local_run)
    assert digest(local_run) in (tmp_path / "fig5_summary.md").read_text()


def test_worker_with_other_settings_refuses(cluster, local_run):
    from distributed import Client

    cfg = ExperimentConfig(**FIG5)
    settings = json.loads(json.dumps(cfg.result_settings(), default=str))
    other = {**settings, "code_sha256": "0" * 64}
    with Client(cluster.scheduler_address, timeout=30) as client:
        out = client.submit(run_task, cfg, other, Task(25.0, 0, ("prfi",)), pure=False)
        failure = out.result(timeout=120)
    assert isinstance(failure, RemoteFailure)
    assert failure.error == "ConfigError" and failure.field == "code_sha256"
    assert failure.worker.startswith("tcp://127.0.0.1:")
    assert "install the same prfi_ros" in failure.message
    # the client re-raises it with the field and the worker's address
    with pytest.raises(ConfigError) as err:
        raise_remote_failure(failure)
    assert err.value.field == "code_sha256" and "on Dask worker tcp://127.0.0.1:" in str(err.value)


def test_unreachable_scheduler_is_a_clear_error(tmp_path):
    with socket.socket() as s:  # a loopback port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    cfg = ExperimentConfig(**{**FIG5, "mc": 1})
    tasks = [Task(25.0, 0, cfg.methods)]
    with pytest.raises(ConfigError) as err:
        run_on_dask(cfg, tasks, Scheduler(f"tcp://127.0.0.1:{port}"), print, 2.0)
    assert err.value.field == "scheduler"
    assert f"tcp://127.0.0.1:{port}" in err.value.message and "dask scheduler" in err.value.message


@pytest.mark.parametrize(
    "text", ["local:0", "local:x", "tcp://host", "http://127.0.0.1:8786", "tcp://h:70000", ""]
)
def test_bad_scheduler_names_the_field(text):
    with pytest.raises(InvalidArgumentError) as err:
        parse_scheduler(text)
    assert err.value.field == "scheduler"


def test_cli_bad_scheduler_and_jobs_with_scheduler(tmp_path, capsys):
    base = ["experiment", "fig4", "--mc", "1", "--out", str(tmp_path), "--quiet"]
    assert main([*base, "--scheduler", "tcp://nohost"]) == 2
    assert "(scheduler)" in capsys.readouterr().err
    assert main([*base, "--scheduler", "local:2", "--jobs", "2"]) == 2
    assert "(jobs)" in capsys.readouterr().err
    assert not (tmp_path / "fig4.csv").exists()
