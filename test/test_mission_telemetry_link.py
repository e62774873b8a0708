"""One MAVLink connection per vehicle, read all the time by its own thread, shared with uploads.

Against the simulated relay vehicle (prfi_ros.mission.sim_vehicle, the stand-in for ArduCopter
SITL) over loopback UDP: telemetry fills in from the stream, keeps coming while an upload
holds the link, and a silent vehicle is lost after the timeout; an exchange gets only the
messages that came after it began.
"""

from __future__ import annotations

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


@pytest.fixture
def vehicle():
    plan = parse_plan(demo_plan())
    with SimVehicle(2, home_of(plan, ORIGIN)[1], SimConfig(speedup=4.0)) as v:
        yield v, build_missions(plan, ORIGIN, "ardupilot")[1]


def test_telemetry_flows_through_an_upload_and_a_silent_vehicle_is_lost(vehicle):
    sim, mission = vehicle
    heard = []
    tlink = TelemetryLink(
        MavLink(sim.connection), [2], rate_hz=10.0, on_message=lambda s, k, st: heard.append(k)
    )
    try:
        _wait(
            lambda: None not in (tlink.state(2).position_at, tlink.state(2).heartbeat_at),
            5.0,
            "a heartbeat and a position",
        )
        state = tlink.state(2)
        assert state.link_state(1.0) == LINK_OK and state.mode == "STABILIZE"
        assert state.autopilot == 3 and not state.armed and state.gps_fix == 3
        assert state.position_enu(ORIGIN) is not None
        assert abs(state.position_enu(ORIGIN) - sim.position_enu(ORIGIN)).max() < 0.05
        _wait(lambda: sim._intervals.get(33) == 0.1, 3.0, "GLOBAL_POSITION_INT asked at 10 Hz")
        # An upload on the same connection (the reader keeps reading; the hook sees all).
        up = MissionUploader(tlink.link, 2, uav=2)
        before = len(heard)
        with tlink.link.lock:  # hold it a while, as a start does, without reading
            time.sleep(0.5)
            report = up.upload(mission)
        assert report.verified
        positions = heard[before:].count("GLOBAL_POSITION_INT")
        assert positions >= 4  # 10 Hz while the exchange held the link
        _wait(lambda: tlink.state(2).mission_current == 1, 3.0, "MISSION_CURRENT after upload")
        assert tlink.state(2).mission_total == mission.count - 1
        # The radio falls silent: lost after the timeout, back when it speaks again.
        sim.link_down()
        _wait(lambda: tlink.state(2).link_state(1.5) == LINK_LOST, 4.0, "lost")
        sim.link_down(False)
        _wait(lambda: tlink.state(2).link_state(1.5) == LINK_OK, 3.0, "back")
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
    assert link.wait_autopilot(2, 3.0).system == 2
    yield link
    link.close()


def test_an_exchange_sees_only_what_came_after_it_began(read_link):
    link = read_link
    # A command answered while nobody waits: its ACK is not kept for a later exchange.
    link.mav.command_long_send(2, 1, 512, 0, 242, 0, 0, 0, 0, 0, 0)
    time.sleep(1.0)
    with link.lock:
        assert link.recv(["COMMAND_ACK"], time.monotonic() + 0.5) is None
        link.mav.command_long_send(2, 1, 512, 0, 242, 0, 0, 0, 0, 0, 0)
        got = {}
        while len(got) < 2:
            msg = link.recv(["COMMAND_ACK", "HOME_POSITION"], time.monotonic() + 2.0)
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
        _wait(lambda: first.state(2).heartbeat_at is not None, 3.0, "a heartbeat")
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
        ack = link.recv(["COMMAND_ACK"], time.monotonic() + 2.0, lambda m: m.command == 512)
        assert ack is not None, f"attempt {attempt}"
    link.mav.command_long_send(2, 1, 512, 0, 242, 0, 0, 0, 0, 0, 0)
    time.sleep(STALE_S + 0.5)  # its ACK was kept (a send was just made), then grew old
    assert link.recv(["COMMAND_ACK"], time.monotonic() + 0.3) is None
