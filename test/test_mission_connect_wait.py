"""Links to a vehicle that is not up yet: retried until its first heartbeat or the connect
timeout, over loopback TCP and UDP.

The vehicle is the scripted stand-in peer (``ScriptedPeer``, pymavlink), started a few
seconds after the ground side begins to connect, on a port chosen beforehand; a vehicle that
never comes is a port nobody listens on.
"""

from __future__ import annotations

import json
import socket
import threading
import time

import pytest

from prfi_ros.cli import main
from prfi_ros.mission import (
    LinkError,
    MavLink,
    MissionConfigError,
    MissionUploader,
    Origin,
    ProtocolSettings,
    build_missions,
    parse_plan,
)
from prfi_ros.mission.testing import LOOPBACK, PeerScript, ScriptedPeer, demo_plan

ORIGIN = Origin(47.397742, 8.545594, 488.0)
FAST = ProtocolSettings(count_timeout_s=0.2, item_timeout_s=0.1, heartbeat_timeout_s=1.0)
LATE_S = 2.5


def _free_port(kind: int) -> int:
    with socket.socket(socket.AF_INET, kind) as sock:
        sock.bind((LOOPBACK, 0))
        return sock.getsockname()[1]


class LatePeer:
    """A ScriptedPeer that starts listening ``delay_s`` after this object is made."""

    def __init__(self, delay_s: float, port: int, **kw) -> None:
        self.peer: ScriptedPeer | None = None
        self._timer = threading.Timer(delay_s, self._start, kwargs=dict(port=port, **kw))
        self._timer.start()

    def _start(self, **kw) -> None:
        self.peer = ScriptedPeer(PeerScript(), **kw)

    def close(self) -> None:
        self._timer.cancel()
        self._timer.join(5)
        if self.peer is not None:
            self.peer.close()

    def __enter__(self) -> LatePeer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@pytest.fixture(scope="module")
def mission():
    return build_missions(parse_plan(demo_plan()), ORIGIN, "px4", resample_s=2.0)[0]


def test_tcp_to_a_vehicle_that_listens_seconds_later(mission):
    port = _free_port(socket.SOCK_STREAM)
    with LatePeer(LATE_S, port, tcp=True) as late:
        t0 = time.monotonic()
        link = MavLink(f"tcp:{LOOPBACK}:{port}", connect_timeout_s=10.0)
        opened = time.monotonic() - t0
        up = MissionUploader(link, 1, uav=1, settings=FAST)
        try:
            report = up.upload(mission)
        finally:
            up.close()
        assert report.verified
        assert len(late.peer.stored) == mission.count
    assert LATE_S - 0.6 < opened < LATE_S + 2.0
    assert link.connect_attempts >= 3  # refused, refused, ..., accepted


def test_tcp_to_a_vehicle_that_never_comes_fails_within_the_bound():
    port = _free_port(socket.SOCK_STREAM)
    t0 = time.monotonic()
    with pytest.raises(LinkError) as err:
        MavLink(f"tcp:{LOOPBACK}:{port}", field="uav1.connection", connect_timeout_s=1.5)
    took = time.monotonic() - t0
    assert 1.0 < took < 2.5
    assert err.value.field == "uav1.connection"
    assert "Connection refused" in err.value.message and "tries" in err.value.message
    assert "connect timeout, now 1.5 s" in err.value.message
    # no wait asked for: one try, at once (what every tcp: link did before)
    t0 = time.monotonic()
    with pytest.raises(LinkError, match=r"\(1 try in"):
        MavLink(f"tcp:{LOOPBACK}:{port}")
    assert time.monotonic() - t0 < 0.5


def test_udp_to_a_vehicle_that_binds_seconds_later(mission):
    port = _free_port(socket.SOCK_DGRAM)
    with LatePeer(LATE_S, port) as late:
        t0 = time.monotonic()
        link = MavLink(f"udpout:{LOOPBACK}:{port}", connect_timeout_s=10.0)
        up = MissionUploader(link, 1, uav=1, settings=FAST)  # heartbeat timeout only 1 s
        try:
            up.connect()
            heard = time.monotonic() - t0
            report = up.upload(mission)
        finally:
            up.close()
        assert report.verified and late.peer.stored
    assert LATE_S - 0.2 < heard < LATE_S + 2.5


def test_udp_to_a_vehicle_that_never_comes_fails_within_the_bound():
    port = _free_port(socket.SOCK_DGRAM)
    link = MavLink(f"udpout:{LOOPBACK}:{port}", connect_timeout_s=2.0)
    t0 = time.monotonic()
    try:
        with pytest.raises(LinkError, match="no heartbeat from any autopilot") as err:
            link.wait_autopilot(None, 0.5)
    finally:
        link.close()
    assert 1.5 < time.monotonic() - t0 < 3.0
    assert "within 2 s" in err.value.message


def test_a_negative_connect_timeout_is_a_config_error():
    with pytest.raises(MissionConfigError) as err:
        MavLink(f"udpin:{LOOPBACK}:0", connect_timeout_s=-1)
    assert err.value.field == "connect_timeout_s"


def test_cli_upload_waits_for_vehicles_that_come_up_late(tmp_path, capsys):
    plan = tmp_path / "PLAN.json"
    plan.write_text(json.dumps(demo_plan()))
    ports = [_free_port(socket.SOCK_STREAM) for _ in range(2)]
    with (
        LatePeer(LATE_S, ports[0], tcp=True, system_id=1),
        LatePeer(LATE_S, ports[1], tcp=True, system_id=2),
    ):
        code = main(
            [
                "mission", "upload", str(plan), "--origin", "47.397742,8.545594,488",
                "--autopilot", "px4", "--uav", f"1=tcp:{LOOPBACK}:{ports[0]}",
                "--uav", f"2=tcp:{LOOPBACK}:{ports[1]}", "--connect-timeout", "10",
            ]
        )  # fmt: skip
    out = capsys.readouterr()
    assert code == 0, out.err
    assert "all missions in place" in out.out
    # and with the wait switched off: refused at once, exit 1 naming the link
    code = main(
        [
            "mission", "upload", str(plan), "--origin", "47.397742,8.545594,488",
            "--autopilot", "px4", "--uav", f"1=tcp:{LOOPBACK}:{ports[0]}",
            "--uav", f"2=tcp:{LOOPBACK}:{ports[1]}", "--connect-timeout", "0",
        ]
    )  # fmt: skip
    err = capsys.readouterr().err
    assert code == 1 and "uav1.connection" in err and "Connection refused" in err
