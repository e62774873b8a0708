"""Signed vs unsigned: upload + verify of two 40-item missions on loopback.

Two kinds of vehicle (``--peer``):

- ``sitl`` (real autopilots): two ArduCopter SITL vehicles (``run-copter`` from ``--sitl``,
  free instances among 0..7, the benchmarks' share). Before each signed run both are keyed
  with SETUP_SIGNING over SERIAL0 (ArduPilot's trusted port); before each unsigned run the
  all-zero key switches their signing off again. The uploads go over SERIAL1 (``tcp:``),
  where a keyed ArduPilot signs everything and drops what is not correctly signed. Run it
  un-niced: SITL runs in real time.
- ``standin``: the scripted stand-in peers (prfi_ros.mission.testing.ScriptedPeer,
  pymavlink, keyed for the signed runs) on UDP, in a child process of their own.

Each repeat opens fresh links and uploads both missions one after the other, each verified
by download; signed and unsigned runs alternate, so load changes hit both alike. Printed
per mode: the wall-time median (quartiles, fastest), the CPU time of this process (the
uploader: our product's own cost) and the CPU time of the vehicles (the stand-in peers'
pymavlink, or the ArduCopter processes: not our product's cost), and the ratios signed /
unsigned (issue 13's target: within 10 %). On a loaded machine the spread between runs is
larger than the difference: use many repeats and give ``uptime`` beside the figures.

    .venv/bin/python benchmarks/mission_signing.py [--peer sitl|standin] [--repeats 15]
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import multiprocessing
import os
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from prfi_ros.mission import (
    MavLink,
    MissionUploader,
    Origin,
    SigningConfig,
    SigningKey,
    build_missions,
    parse_plan,
)
from prfi_ros.mission.signing import signing_timestamp
from prfi_ros.mission.sitl import free_instance, open_link, start_vehicle, upload_when_ready
from prfi_ros.mission.testing import PeerScript, ScriptedPeer, demo_plan

ITEMS = 40
SECRET = hashlib.sha256(b"benchmark key").digest()
REPO = Path(__file__).resolve().parents[1]
#: ArduCopter SITL home (the SITL README's) and the stand-in's origin.
SITL_HOME = (-35.363261, 149.165230, 584.0)
STANDIN_ORIGIN = (47.397742, 8.545594, 488.0)
CLOCK_TICK_S = 1.0 / os.sysconf("SC_CLK_TCK")


def missions(profile: str, origin: tuple[float, float, float]) -> list:
    """Two missions of exactly ITEMS items (the demo plan resampled finely, cut to size)."""
    plan = parse_plan(demo_plan())
    built = build_missions(plan, Origin(*origin), profile, resample_s=0.3)
    assert all(m.count >= ITEMS for m in built), [m.count for m in built]
    return [dataclasses.replace(m, items=m.items[:ITEMS]) for m in built]


def timed_uploads(uploaders: list[MissionUploader], todo: list) -> tuple[float, float]:
    """Upload + verify each mission on its uploader; (wall s, CPU s of this process)."""
    t0, c0 = time.perf_counter(), time.process_time()
    for up, mission in zip(uploaders, todo, strict=True):
        assert up.upload(mission).verified
    return time.perf_counter() - t0, time.process_time() - c0


# -- stand-in peers, in a child process ---------------------------------------------------


def _peer_process(pipe: multiprocessing.connection.Connection) -> None:
    """Serve ("start", signed) -> connections, ("go",), ("stop",) -> CPU s since "go"."""
    peers: list[ScriptedPeer] = []
    c0 = 0.0
    while True:
        command = pipe.recv()
        if command[0] == "start":
            key = SECRET if command[1] else None
            peers = [ScriptedPeer(PeerScript(), system_id=k + 1, signing_key=key) for k in (0, 1)]
            pipe.send([p.connection for p in peers])
        elif command[0] == "go":
            c0 = time.process_time()
            pipe.send(None)
        elif command[0] == "stop":
            cpu = time.process_time() - c0
            for p in peers:
                p.close()
            pipe.send(cpu)
        else:
            return


class StandinPeers:
    """The two stand-in peers of a run, served by one child process for all runs."""

    def __init__(self) -> None:
        context = multiprocessing.get_context("spawn")
        self.pipe, child = context.Pipe()
        self.process = context.Process(target=_peer_process, args=(child,), daemon=True)
        self.process.start()

    def run(self, todo: list, signed: bool) -> tuple[float, float, float]:
        """(wall s, our CPU s, the peers' CPU s) of one run."""
        config = SigningConfig(SigningKey(SECRET, "benchmark")) if signed else None
        self.pipe.send(("start", signed))
        connections = self.pipe.recv()
        uploaders = [
            MissionUploader(MavLink(c, signing=config), k + 1, uav=k + 1)
            for k, c in enumerate(connections)
        ]
        try:
            for up in uploaders:
                up.connect()
            self.pipe.send(("go",))
            self.pipe.recv()
            took, cpu = timed_uploads(uploaders, todo)
            self.pipe.send(("stop",))
            return took, cpu, self.pipe.recv()
        finally:
            for up in uploaders:
                up.close()

    def close(self) -> None:
        self.pipe.send(("quit",))
        self.process.join(timeout=5)


# -- ArduCopter SITL ----------------------------------------------------------------------


def _process_cpu_s(pid: int) -> float:
    """User + system CPU time of process ``pid`` (Linux /proc), s."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) * CLOCK_TICK_S


class SitlVehicles:
    """Two ArduCopter SITL vehicles: SERIAL0 for the key, SERIAL1 for the uploads."""

    def __init__(self, sitl_dir: Path, instances: list[int] | None, todo: list) -> None:
        self._tmp = tempfile.TemporaryDirectory(prefix="sitl-signing-")
        self.vehicles = []
        taken: list[int] = []
        try:
            for k in range(2):
                n = instances[k] if instances else free_instance("ardupilot", range(8), taken)
                taken.append(n)
                workdir = Path(self._tmp.name) / str(n)
                self.vehicles.append(start_vehicle(sitl_dir, "ardupilot", n, SITL_HOME, workdir))
            self.control = [open_link(v) for v in self.vehicles]
            for v, link, mission in zip(self.vehicles, self.control, todo, strict=True):
                upload_when_ready(MissionUploader(link, v.system_id), mission)
        except BaseException:
            self.close()
            raise

    def _key(self, secret: bytes) -> None:
        """SETUP_SIGNING to both (all zeros: signing off), then wait for one heartbeat."""
        stamp = signing_timestamp() if any(secret) else 0
        for v, link in zip(self.vehicles, self.control, strict=True):
            link.mav.setup_signing_send(v.system_id, 1, secret, stamp)
        time.sleep(0.1)
        for v, link in zip(self.vehicles, self.control, strict=True):
            link.wait_autopilot(v.system_id, 5.0)

    def run(self, todo: list, signed: bool) -> tuple[float, float, float]:
        """(wall s, our CPU s, the vehicles' CPU s) of one run."""
        self._key(SECRET if signed else bytes(32))
        config = SigningConfig(SigningKey(SECRET, "benchmark")) if signed else None
        uploaders = []
        try:
            for v in self.vehicles:
                port = 5762 + 10 * v.instance
                link = MavLink(f"tcp:127.0.0.1:{port}", signing=config, connect_timeout_s=5.0)
                uploaders.append(MissionUploader(link, v.system_id, uav=v.instance))
            for up in uploaders:
                up.connect()
                assert (up.link.signed_heard > 0) == signed, "the vehicle's signing is not as set"
            v0 = sum(_process_cpu_s(v.pid) for v in self.vehicles)
            took, cpu = timed_uploads(uploaders, todo)
            return took, cpu, sum(_process_cpu_s(v.pid) for v in self.vehicles) - v0
        finally:
            for up in uploaders:
                up.close()

    def close(self) -> None:
        for link in getattr(self, "control", []):
            link.close()
        for v in self.vehicles:
            v.stop()
        self._tmp.cleanup()


# -- main ---------------------------------------------------------------------------------


def report(name: str, values: dict[str, list[float]]) -> None:
    """Median, quartiles and fastest of each mode, and the ratios signed / unsigned."""
    for mode, vs in values.items():
        q1, median, q3 = statistics.quantiles(vs, n=4)
        print(
            f"  {name} {mode:9s}: median {median * 1000:7.1f} ms (quartiles "
            f"{q1 * 1000:.1f}-{q3 * 1000:.1f}, fastest {min(vs) * 1000:.1f}, {len(vs)} runs)"
        )
    ratio = statistics.median(values["signed"]) / statistics.median(values["unsigned"])
    paired = statistics.median(
        s / u for s, u in zip(values["signed"], values["unsigned"], strict=True) if u > 0
    )
    print(f"  {name} signed / unsigned: {ratio:.3f} (medians), {paired:.3f} (median of pairs)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--peer", choices=("sitl", "standin"), default="sitl")
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--sitl", type=Path, default=REPO.parent / "shared" / "sitl")
    parser.add_argument(
        "--instances", help="two ArduCopter instance numbers (default: free ones among 0..7)"
    )
    args = parser.parse_args()
    if args.peer == "sitl":
        if not (args.sitl / "run-copter").exists():
            sys.exit(f"no ArduCopter SITL in {args.sitl} (--sitl DIR)")
        todo = missions("ardupilot", SITL_HOME)
        instances = [int(n) for n in args.instances.split(",")] if args.instances else None
        peers: StandinPeers | SitlVehicles = SitlVehicles(args.sitl, instances, todo)
        who = "ArduCopter SITL over tcp (SERIAL1)"
    else:
        todo = missions("px4", STANDIN_ORIGIN)
        peers = StandinPeers()
        who = "stand-in peers (pymavlink) over UDP"
    run: Callable[[list, bool], tuple[float, float, float]] = peers.run
    figures: dict[str, dict[str, list[float]]] = {
        k: {"unsigned": [], "signed": []} for k in ("wall", "our CPU", "peer CPU")
    }
    try:
        run(todo, True)  # warm-up: imports, caches, the first signed stream
        for _ in range(args.repeats):  # interleaved, so load changes hit both modes alike
            for mode in ("unsigned", "signed"):
                took, ours, theirs = run(todo, mode == "signed")
                figures["wall"][mode].append(took)
                figures["our CPU"][mode].append(ours)
                figures["peer CPU"][mode].append(theirs)
    finally:
        peers.close()
    load = os.getloadavg()
    print(
        f"2 x {ITEMS}-item missions, upload + verify, {who}; load average "
        f"{load[0]:.1f} {load[1]:.1f} {load[2]:.1f}"
    )
    report("wall    ", figures["wall"])
    report("our CPU ", figures["our CPU"])
    peer_name = "SITL CPU" if args.peer == "sitl" else "peer CPU"
    report(peer_name, figures["peer CPU"])


if __name__ == "__main__":
    main()
