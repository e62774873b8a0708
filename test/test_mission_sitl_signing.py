"""MAVLink 2 signing against a real autopilot: ArduCopter SITL (../shared/sitl/).

The vehicle is keyed with ``prfi mission signing-setup`` over SERIAL0 (MAVLink channel 0,
which ArduPilot treats as a trusted port and where it always accepts unsigned messages);
uploads then go over SERIAL1, where a keyed ArduPilot drops everything unsigned or badly
signed. Skipped where the SITL folder is absent. One vehicle per module, on an instance
whose ports are free, killed at teardown; it starts from a wiped EEPROM in tmp_path.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import threading
import time
from pathlib import Path

import pytest

from prfi_ros.cli import main
from prfi_ros.mission import (
    LinkError,
    MavLink,
    MissionRejectedError,
    MissionTimeoutError,
    MissionUploader,
    Origin,
    ProtocolSettings,
    SigningConfig,
    SigningKey,
    build_missions,
    parse_plan,
)
from prfi_ros.mission.testing import LOOPBACK, demo_plan

SITL = Path(__file__).resolve().parents[1].parent / "shared" / "sitl"
HOME = "-35.363261,149.165230,584"
ORIGIN = Origin(-35.363261, 149.165230, 584.0)
SECRET = bytes(range(1, 33))
OTHER = bytes(range(101, 133))
QUICK = ProtocolSettings(count_timeout_s=0.5, max_retries=2, heartbeat_timeout_s=5.0)

pytestmark = pytest.mark.skipif(
    not (SITL / "run-copter").is_file(),
    reason=f"ArduCopter SITL not found at {SITL} (the machine's shared/sitl folder)",
)


def _free(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        try:
            sock.bind((LOOPBACK, port))
        except OSError:
            return False
    return True


def _free_instance() -> int:
    """An instance whose TCP ports (SERIAL0, SERIAL1, SERIAL2) nobody holds; 20-59 stay
    clear of the numbers people use by hand."""
    start = 20 + os.getpid() % 40
    for i in range(40):
        n = 20 + (start - 20 + i) % 40
        if all(_free(5760 + 10 * n + k) for k in range(4)):
            return n
    pytest.skip("no free ArduCopter SITL instance between 20 and 59")


@pytest.fixture(scope="module")
def copter(tmp_path_factory):
    n = _free_instance()
    workdir = tmp_path_factory.mktemp("copter")
    early: dict[str, object] = {}
    waiting = threading.Thread(target=_connect_early, args=(5760 + 10 * n, early), daemon=True)
    waiting.start()  # a ground station that is up before the vehicle
    time.sleep(1.5)
    out = subprocess.run(
        [str(SITL / "run-copter"), str(n), HOME, str(workdir)],
        capture_output=True,
        text=True,
        check=True,
        timeout=30,
    ).stdout
    pid = int(out.split()[1])
    started = time.monotonic()
    try:
        waiting.join(35.0)
        early["after_start_s"] = float(early.get("heard_at", 0.0)) - started
        _wait_mission_ready(5760 + 10 * n, n + 1)
        yield {
            "sysid": n + 1,
            "port0": 5760 + 10 * n,
            "port1": 5762 + 10 * n,
            "dir": workdir,
            "early": early,
        }
    finally:
        with_timeout_kill(pid)


def _connect_early(port: int, out: dict) -> None:
    """Open a tcp: link with a 30 s connect timeout before the vehicle exists."""
    try:
        link = MavLink(f"tcp:{LOOPBACK}:{port}", connect_timeout_s=30.0)
        try:
            out["heartbeat"] = link.wait_autopilot(None, 5.0)
            out["heard_at"] = time.monotonic()
            out["attempts"] = link.connect_attempts
        finally:
            link.close()
    except Exception as exc:  # reported by the test that reads it
        out["error"] = exc


def _wait_mission_ready(port: int, sysid: int, timeout_s: float = 30.0) -> None:
    """Seen: in its first ~2 s ArduCopter answers MISSION_COUNT with MAV_MISSION_NO_SPACE
    (its mission storage is not set up yet); upload (unsigned, on SERIAL0) until accepted."""
    mission = build_missions(parse_plan(demo_plan()), ORIGIN, "ardupilot", resample_s=2.0)[0]
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            _upload(port, sysid, mission, None)
            return
        except MissionRejectedError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.5)


def with_timeout_kill(pid: int) -> None:
    """SIGTERM, then SIGKILL after 5 s."""
    try:
        os.kill(pid, signal.SIGTERM)
    except ProcessLookupError:
        return
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return
        time.sleep(0.1)
    os.kill(pid, signal.SIGKILL)


@pytest.fixture(scope="module")
def keyed(copter, tmp_path_factory):
    """The vehicle after `prfi mission signing-setup` over SERIAL0."""
    key_file = tmp_path_factory.mktemp("key") / "fleet.key"
    key_file.write_text(f"hex:{SECRET.hex()}\n")
    started = time.monotonic()
    code = main(
        [
            "mission", "signing-setup", "--uav", f"1=tcp:{LOOPBACK}:{copter['port0']}",
            "--signing-key", str(key_file), "--connect-timeout", "30", "--confirm",
        ]
    )  # fmt: skip
    assert code == 0
    copter["setup_s"] = time.monotonic() - started
    return copter


@pytest.fixture(scope="module")
def mission():
    return build_missions(parse_plan(demo_plan()), ORIGIN, "ardupilot", resample_s=2.0)[0]


def _upload(port: int, sysid: int, mission, signing: SigningConfig | None, wait_s: float = 20.0):
    link = MavLink(f"tcp:{LOOPBACK}:{port}", connect_timeout_s=wait_s, signing=signing)
    up = MissionUploader(link, sysid, uav=1, settings=QUICK)
    try:
        return up.upload(mission)
    finally:
        up.close()


def _key(secret: bytes) -> SigningConfig:
    return SigningConfig(SigningKey(secret, "test"))


def test_a_keyed_arducopter_takes_a_signed_upload_over_serial1(keyed, mission):
    report = _upload(keyed["port1"], keyed["sysid"], mission, _key(SECRET))
    assert report.verified and report.items == mission.count
    assert report.legacy_requests > 0  # it is ArduPilot asking, with MISSION_REQUEST


def test_a_keyed_arducopter_ignores_an_unsigned_upload_and_we_say_why(keyed, mission):
    with pytest.raises(MissionTimeoutError) as err:
        _upload(keyed["port1"], keyed["sysid"], mission, None)
    assert "no answer: does the vehicle require signing?" in err.value.message


def test_a_keyed_arducopter_and_a_wrong_key_do_not_hear_each_other(keyed, mission):
    with pytest.raises(LinkError) as err:
        _upload(keyed["port1"], keyed["sysid"], mission, _key(OTHER), wait_s=3.0)
    assert "wrong signature" in err.value.message
    assert SigningKey(OTHER).fingerprint in err.value.message


def test_serial0_still_accepts_unsigned_messages_as_arducopter_documents(keyed, mission):
    """ArduPilot's accept_unsigned_callback always accepts channel 0 (its USB port): an
    unsigned upload there goes through. This is why the key is set up there and flights
    use another port."""
    assert _upload(keyed["port0"], keyed["sysid"], mission, None).verified


def test_a_link_opened_before_the_vehicle_started_waited_for_it(copter):
    """The fixture opened tcp: to SERIAL0 1.5 s before starting ArduCopter (connection
    refused until it listens), with a 30 s connect timeout."""
    early = copter["early"]
    assert "error" not in early, early.get("error")
    assert early["heartbeat"].system == copter["sysid"]
    assert early["attempts"] >= 3
    assert 0.0 < early["after_start_s"] < 10.0
