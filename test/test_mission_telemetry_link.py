"""One MAVLink connection per vehicle, read all the time by its own thread, shared with uploads.

Against the simulated relay vehicle (prfi_ros.mission.sim_vehicle, the stand-in for ArduCopter
SITL) over loopback UDP: telemetry fills in from the stream, keeps coming while an upload
holds the link, and a silent vehicle is lost after the timeout; an exchange gets only the
messages that came after it began. Every wait is for the message or state it asserts
(bounded generously: the vehicle is a thread of this process, slow on a loaded machine).
"""

from __future__ import annotations

import threading
import time

import pytest

from prfi_ros.mission import MavLink, MissionUploader, Origin, build_missions, parse_plan
from prfi_ros.mission.link import STALE_S
from prfi_ros.mission.link_reader import LinkPool, TelemetryLink
from prfi_ros.mission.sim_vehicle import SimConfig, SimVehicle
from prfi_ros.mission.sitl import home_of
from prfi_ros.mission.testing import demo_plan
from prfi_ros.mission.vehicle_state import LINK_LOST, LINK_NONE, LINK_OK

ORIGIN = Origin(47.397742, 8.545594, 488.0)


def _wait(predicate, timeout_s, what):
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"{what} not within {timeout_s} s")
        time.sleep(0.02)


def _heard(link: MavLink) -> list[tuple[float, str]]:
    """(monotonic s, type) of every message the link's reader takes from now on."""
    heard: list[tuple[float, str]] = []
    link.conn.message_hooks.append(
        lambda _conn, msg: heard.append((time.monotonic(), msg.get_type()))
    )
    return heard


def _taken(heard: list[tuple[float, str]], kind: str) -> float | None:
    """When the reader took the last ``kind`` message, once it has read another message
    after it (the reader hands a message on before it reads the next), else None."""
    times = [i for i, (_, k) in enumerate(heard) if k == kind]
    if not times or times[-1] == len(heard) - 1:
        return None
    return heard[times[-1]][0]


@pytest.fixture
def vehicle():
    plan = parse_plan(demo_plan())
    with SimVehicle(2, home_of(plan, ORIGIN)[1], SimConfig(speedup=4.0)) as v:
        yield v, build_missions(plan, ORIGIN, "ardupilot")[1]


def test_telemetry_flows_through_an_upload_and_a_silent_vehicle_is_lost(vehicle):
    sim, mission = vehicle
    heard = []  # (type, whether the test held the link then), as the hook saw them
    holding = threading.Event()
    tlink = TelemetryLink(
        MavLink(sim.connection),
        [2],
        rate_hz=10.0,
        on_message=lambda s, k, st: heard.append((k, holding.is_set())),
    )
    try:

        def heard_all() -> bool:  # what is asserted on below (the streams come at 1-10 Hz)
            s = tlink.state(2)
            return s.position_at is not None and s.gps_fix >= 0 and s.link_state(1.5) == LINK_OK

        _wait(heard_all, 10.0, "a heartbeat (within 1.5 s), a position and GPS_RAW_INT")
        state = tlink.state(2)
        assert state.mode == "STABILIZE"
        assert state.autopilot == 3 and not state.armed and state.gps_fix == 3
        assert state.position_enu(ORIGIN) is not None
        assert abs(state.position_enu(ORIGIN) - sim.position_enu(ORIGIN)).max() < 0.05
        _wait(lambda: sim._intervals.get(33) == 0.1, 10.0, "GLOBAL_POSITION_INT asked at 10 Hz")
        # An upload on the same connection (the reader keeps reading; the hook sees all).
        up = MissionUploader(tlink.link, 2, uav=2)
        with tlink.link.lock:  # hold it a while, as a start does, without reading
            holding.set()
            _wait(
                lambda: heard.count(("GLOBAL_POSITION_INT", True)) >= 4,
                10.0,
                "4 positions heard while an exchange held the link",
            )
            report = up.upload(mission)
            holding.clear()
        assert report.verified
        _wait(lambda: tlink.state(2).mission_current == 1, 10.0, "MISSION_CURRENT after upload")
        assert tlink.state(2).mission_total == mission.count - 1
        # The radio falls silent: lost after the timeout, back when it speaks again.
        sim.link_down()
        _wait(lambda: tlink.state(2).link_state(1.5) == LINK_LOST, 10.0, "lost")
        sim.link_down(False)
        _wait(lambda: tlink.state(2).link_state(1.5) == LINK_OK, 10.0, "back")
        assert tlink.state(7).link_state(1.5) == LINK_NONE  # a system never heard
    finally:
        tlink.close()


@pytest.fixture
def read_link(vehicle):
    """A link to the vehicle with a reader of its own, the vehicle heard."""
    sim, _ = vehicle
    link = MavLink(sim.connection)
    link.start_reader()
    link.heartbeat()
    assert link.wait_autopilot(2, 10.0).system == 2
    yield link
    link.close()


def test_an_exchange_sees_only_what_came_after_it_began(read_link):
    link = read_link
    heard = _heard(link)
    # A command answered while nobody waits: its ACK is not kept for a later exchange.
    link.mav.command_long_send(2, 1, 512, 0, 242, 0, 0, 0, 0, 0, 0)
    _wait(
        lambda: None not in (_taken(heard, "COMMAND_ACK"), _taken(heard, "HOME_POSITION")),
        10.0,
        "the ACK and HOME_POSITION taken by the reader",
    )
    with link.lock:
        assert link.recv(["COMMAND_ACK"], time.monotonic() + 0.5) is None
        link.mav.command_long_send(2, 1, 512, 0, 242, 0, 0, 0, 0, 0, 0)
        got = {}
        while len(got) < 2:
            msg = link.recv(["COMMAND_ACK", "HOME_POSITION"], time.monotonic() + 10.0)
            assert msg is not None, f"only {sorted(got)}"
            got[msg.get_type()] = msg
        assert got["COMMAND_ACK"].command == 512 and got["COMMAND_ACK"].result == 0


def test_the_pool_shares_one_link_per_connection(vehicle):
    sim, _ = vehicle
    opened = []

    def open_link(connection):
        opened.append(connection)
        return MavLink(connection)

    pool = LinkPool(open_link, {sim.connection: [2]})
    try:
        first = pool.get(sim.connection)
        assert pool.get(sim.connection) is first and opened == [sim.connection]
        _wait(lambda: first.state(2).heartbeat_at is not None, 10.0, "a heartbeat")
    finally:
        pool.close()
    assert pool.opened(sim.connection) is None


def test_an_exchange_without_the_lock_gets_its_replies_but_not_old_ones(read_link):
    """Code that sends and waits without holding the link (the timed mode, the in-flight
    mode changes) gets every reply; what waited longer than STALE_S is not handed to it."""
    link = read_link
    for attempt in range(20):
        link.mav.command_long_send(2, 1, 512, attempt, 242, 0, 0, 0, 0, 0, 0)
        time.sleep(0.01 * (attempt % 3))  # a busy caller, late to recv
        ack = link.recv(["COMMAND_ACK"], time.monotonic() + 10.0, lambda m: m.command == 512)
        assert ack is not None, f"attempt {attempt}"
    heard = _heard(link)
    link.mav.command_long_send(2, 1, 512, 0, 242, 0, 0, 0, 0, 0, 0)
    _wait(lambda: _taken(heard, "COMMAND_ACK") is not None, 10.0, "the ACK taken by the reader")
    # its ACK was kept (a send was just made), then grows old
    time.sleep(max(0.0, _taken(heard, "COMMAND_ACK") + STALE_S + 1.0 - time.monotonic()))
    assert link.recv(["COMMAND_ACK"], time.monotonic() + 0.3) is None
