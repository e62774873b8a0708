"""MAVLink 2 signing: key files, signed uploads, and what is refused, over loopback.

The vehicle side is the scripted stand-in peer (``ScriptedPeer``) given pymavlink's own
signing (``setup_signing``): it signs what it sends and, when it requires signing, drops
unsigned and badly signed messages, as a keyed ArduPilot does on its non-USB ports. Raw
replays and forgeries are built with pymavlink's encoder and sent from a plain UDP socket.
The same behaviours against a real autopilot: test_mission_sitl_signing.py.
"""

from __future__ import annotations

import hashlib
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
    MissionTimeoutError,
    MissionUploader,
    Origin,
    ProtocolSettings,
    SigningConfig,
    SigningKey,
    build_missions,
    parse_plan,
    read_signing_key,
)
from prfi_ros.mission.signing import signing_timestamp
from prfi_ros.mission.testing import LOOPBACK, PeerScript, ScriptedPeer, demo_plan

ORIGIN = Origin(47.397742, 8.545594, 488.0)
SECRET = hashlib.sha256(b"test vehicle key").digest()
OTHER = hashlib.sha256(b"another key").digest()
FAST = ProtocolSettings(
    count_timeout_s=0.2, item_timeout_s=0.1, request_timeout_s=0.5, max_retries=2,
    heartbeat_timeout_s=1.5,
)  # fmt: skip


@pytest.fixture(scope="module")
def mission():
    return build_missions(parse_plan(demo_plan()), ORIGIN, "px4", resample_s=2.0)[0]


def _signed(secret: bytes = SECRET, require: bool = True) -> SigningConfig:
    return SigningConfig(SigningKey(secret, "test"), require_signed=require)


def _uploader(peer: ScriptedPeer, signing: SigningConfig | None) -> MissionUploader:
    link = MavLink(peer.connection, field="uav1.connection", signing=signing)
    return MissionUploader(link, peer.system_id, uav=1, settings=FAST)


# -- key files -----------------------------------------------------------------------------


def test_the_three_key_file_forms(tmp_path):
    raw = tmp_path / "raw.key"
    raw.write_bytes(SECRET)
    hexed = tmp_path / "hex.key"
    hexed.write_text(f"hex:{SECRET.hex().upper()}\n")
    phrase = tmp_path / "phrase.key"
    phrase.write_text("passphrase:correct horse battery staple\r\n")
    assert read_signing_key(raw).secret == SECRET
    assert read_signing_key(hexed).secret == SECRET
    # MAVProxy's `signing setup PASSPHRASE` and QGroundControl: SHA-256 of the UTF-8 text
    assert (
        read_signing_key(phrase).secret == hashlib.sha256(b"correct horse battery staple").digest()
    )
    # 32 bytes that happen to be text are still a raw key, unless they carry a prefix
    text32 = tmp_path / "text32.key"
    text32.write_bytes(b"abcdefghijklmnopqrstuvwxyz012345")
    assert read_signing_key(text32).secret == b"abcdefghijklmnopqrstuvwxyz012345"
    prefixed32 = tmp_path / "prefixed32.key"
    prefixed32.write_bytes(b"passphrase:abcdefghijklmnopqrstu")
    assert read_signing_key(prefixed32).secret == hashlib.sha256(b"abcdefghijklmnopqrstu").digest()


@pytest.mark.parametrize(
    ("content", "words"),
    [
        (SECRET[:31], "exactly 32 bytes"),
        (SECRET + b"\n", "exactly 32 bytes"),
        (b"hex:" + SECRET.hex()[:60].encode(), "64 hexadecimal digits"),
        (b"hex:" + b"zz" * 32, "64 hexadecimal digits"),
        (b"passphrase:\n", "empty"),
        (b"passphrase:\xff\xfe", "UTF-8"),
        (b"x" * 5000, "larger than"),
    ],
)
def test_a_bad_key_file_names_the_field_and_never_quotes_it(tmp_path, content, words):
    path = tmp_path / "bad.key"
    path.write_bytes(content)
    with pytest.raises(MissionConfigError) as err:
        read_signing_key(path, "signing-key")
    assert err.value.field == "signing-key"
    assert words in err.value.message
    text = str(err.value)
    assert SECRET.hex()[:16] not in text and SECRET.hex()[:16].upper() not in text
    assert "zzzz" not in text


def test_a_missing_key_file_is_a_config_error(tmp_path):
    with pytest.raises(MissionConfigError, match="cannot read the signing key file") as err:
        read_signing_key(tmp_path / "none.key")
    assert err.value.field == "signing_key_file"


def test_a_key_shows_only_a_fingerprint():
    key = SigningKey(SECRET, "file vehicle.key")
    shown = f"{key} {key!r} {SigningConfig(key)!r}"
    assert SECRET.hex()[:12] not in shown and repr(SECRET)[:20] not in shown
    assert "vehicle.key" in shown and key.fingerprint in shown
    assert key.fingerprint != SigningKey(OTHER).fingerprint


# -- uploads against a peer that requires signing ------------------------------------------


def test_a_signed_upload_is_accepted_and_everything_sent_is_signed(mission):
    with ScriptedPeer(PeerScript(), signing_key=SECRET) as peer:
        up = _uploader(peer, _signed())
        report = up.upload(mission)
        up.close()
        assert report.verified
        assert [i.seq for i in peer.stored] == list(range(mission.count))
        assert peer.rejected == 0
        state = peer.conn.mav.signing
        assert state.goodsig_count > mission.count  # items, heartbeats, requests of the check
        # One stream from us: link id 1, system 255, component 190, stamped by the wall clock
        ours = state.stream_timestamps[(1, 255, 190)]
        assert abs(ours - signing_timestamp()) < 5 * 100_000  # within 5 s


def test_no_key_gets_no_answer_and_asks_whether_the_vehicle_requires_signing(mission):
    with ScriptedPeer(PeerScript(), signing_key=SECRET) as peer:
        up = _uploader(peer, None)
        with pytest.raises(MissionTimeoutError) as err:
            up.upload(mission)
        up.close()
    assert "no answer: does the vehicle require signing?" in err.value.message
    assert "--signing-key" in err.value.message
    assert peer.rejected > 0 and peer.stored == ()
    assert up.last_good is None and up.last_error is err.value


def test_a_wrong_key_is_refused_both_ways_with_a_clear_error(mission):
    with ScriptedPeer(PeerScript(), signing_key=SECRET) as peer:
        up = _uploader(peer, _signed(OTHER))
        with pytest.raises(LinkError) as err:
            up.upload(mission)
        up.close()
    message = err.value.message
    assert "no heartbeat" in message and "wrong signature" in message
    assert SigningKey(OTHER).fingerprint in message
    assert OTHER.hex()[:12] not in message and SECRET.hex()[:12] not in message
    assert peer.rejected > 0 and peer.stored == ()


def test_an_unsigned_vehicle_is_not_heard_when_signing_is_required(mission):
    with ScriptedPeer(PeerScript()) as peer:
        up = _uploader(peer, _signed())
        with pytest.raises(LinkError) as err:
            up.upload(mission)
        up.close()
    assert "unsigned messages were dropped because signing is required" in err.value.message
    # allowing unsigned replies: the upload goes through, still signed on our side
    with ScriptedPeer(PeerScript()) as peer:
        up = _uploader(peer, _signed(require=False))
        assert up.upload(mission).verified
        up.close()
        assert peer.conn.mav.signing.sig_count > 0


def test_unsigned_messages_injected_during_a_signed_upload_are_ignored(mission):
    """A third party on the link sends unsigned NACKs and heartbeats as system 1 while a
    signed upload runs: none of them is heard."""
    from prfi_ros.mission._mavlink import mavlink

    with ScriptedPeer(PeerScript(), signing_key=SECRET) as peer:
        up = _uploader(peer, _signed())
        up.link.heartbeat()  # binds our udpout socket to a port
        target = (LOOPBACK, up.link.conn.port.getsockname()[1])
        forger = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        nack = forger.mission_ack_encode(255, 190, 1, 0).pack(forger)  # MAV_MISSION_ERROR
        stop = threading.Event()

        def inject() -> None:
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
                while not stop.wait(0.002):
                    sock.sendto(nack, target)

        thread = threading.Thread(target=inject, daemon=True)
        thread.start()
        try:
            time.sleep(0.1)
            report = up.upload(mission)
        finally:
            stop.set()
            thread.join(2)
            up.close()
    assert report.verified  # an accepted NACK would have ended it with MAV_MISSION_ERROR
    assert up.link.unsigned_dropped >= 5, up.link.unsigned_dropped


# -- the link itself: replays, forgeries, unsigned -----------------------------------------


def _vehicle_encoder(secret: bytes, timestamp: int):
    from prfi_ros.mission._mavlink import mavlink

    enc = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    enc.signing.secret_key = secret
    enc.signing.sign_outgoing = True
    enc.signing.link_id = 0
    enc.signing.timestamp = timestamp
    return enc


def _heartbeat(enc) -> bytes:
    return enc.heartbeat_encode(2, 12, 0, 0, 3).pack(enc)


def test_a_replayed_or_forged_message_is_dropped_and_the_vehicle_still_heard():
    link = MavLink(f"udpin:{LOOPBACK}:0", signing=_signed())
    target = link.conn.port.getsockname()
    enc = _vehicle_encoder(SECRET, signing_timestamp())
    first = _heartbeat(enc)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:

        def heard(data: bytes, wait_s: float = 0.4):
            sock.sendto(data, target)
            return link.recv(["HEARTBEAT"], time.monotonic() + wait_s)

        try:
            assert heard(first) is not None  # genuine: accepted
            assert heard(first) is None  # the same bytes again: a replay
            # a forgery stamped far in the future must not move the stream's clock
            assert heard(_heartbeat(_vehicle_encoder(OTHER, 2**48 - 2))) is None
            assert link.bad_signatures == 2
            assert heard(_heartbeat(enc)) is not None  # the vehicle's next message: heard
            unsigned = _vehicle_encoder(SECRET, 0)
            unsigned.signing.sign_outgoing = False
            assert heard(_heartbeat(unsigned)) is None
            assert link.unsigned_dropped == 1
        finally:
            link.close()


def test_our_signing_timestamps_follow_the_wall_clock_and_never_go_back():
    from prfi_ros.mission._mavlink import mavlink

    link = MavLink(f"udpin:{LOOPBACK}:0", signing=_signed())
    try:
        state = link.mav.signing
        state.timestamp -= 10 * 100_000  # as if many seconds passed without a message
        link.heartbeat()
        assert abs(state.timestamp - signing_timestamp()) < 100_000
        ahead = signing_timestamp() + 30 * 100_000  # a vehicle whose clock is 30 s ahead
        state.timestamp = ahead
        link.heartbeat()
        assert state.timestamp > ahead
    finally:
        link.close()
    assert mavlink.MAVLINK_IFLAG_SIGNED == 1


def test_our_signer_writes_pymavlink_s_bytes_and_our_check_reads_them():
    """The faster signer (a cached keyed SHA-256 state) against pymavlink's own sign_packet,
    byte for byte, over messages of several types, links, timestamps and keys."""
    import importlib.util

    from prfi_ros.mission._mavlink import mavlink
    from prfi_ros.mission.signing import Check, check_signature

    original = importlib.import_module(mavlink.__name__)  # the module our patch lives in
    reference = original.MAVLink_message.__dict__["sign_packet"]
    assert reference.__module__ == "prfi_ros.mission.signing"  # ours is installed
    dialect = importlib.util.find_spec(mavlink.__name__)
    assert dialect is not None
    fresh = importlib.util.module_from_spec(dialect)
    dialect.loader.exec_module(fresh)  # an unpatched copy of the dialect: pymavlink's signer

    def packets(module, key, link_id, start):
        mav = module.MAVLink(None, srcSystem=255, srcComponent=190)
        mav.signing.secret_key, mav.signing.sign_outgoing = key, True
        mav.signing.link_id, mav.signing.timestamp = link_id, start
        out = [module.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(mav)]
        for seq in range(20):
            out.append(
                module.MAVLink_mission_item_int_message(
                    1, 1, seq, 6, 16, 0, 1, 0.5, 2.0, 0.0, float("nan"), 47 + seq, 8, 30.0, 0
                ).pack(mav)
            )
        out.append(module.MAVLink_mission_count_message(1, 1, 20, 0).pack(mav))
        return out, mav.signing.timestamp

    for key, link_id, start in ((SECRET, 1, signing_timestamp()), (bytes(range(32)), 7, 5)):
        ours, end_ours = packets(mavlink, key, link_id, start)
        theirs, end_theirs = packets(fresh, key, link_id, start)
        assert ours == theirs and end_ours == end_theirs == start + len(ours)
        rx = mavlink.MAVLink(None)
        rx.signing.secret_key, rx.signing.timestamp = key, 0
        assert [check_signature(rx.signing, bytearray(b), 255, 190) for b in ours] == [
            Check.GOOD
        ] * len(ours)
        assert check_signature(rx.signing, bytearray(ours[3]), 255, 190) is Check.REPLAYED
        forged = bytearray(ours[-1])
        forged[-1] ^= 1
        assert check_signature(rx.signing, forged, 255, 190) is Check.BAD_SIGNATURE


# -- the command line ----------------------------------------------------------------------


@pytest.fixture
def plan_file(tmp_path):
    path = tmp_path / "PLAN.json"
    path.write_text(json.dumps(demo_plan()))
    return path


def _cli(plan_file, peers, *extra):
    uavs = [f"--uav={k}={p.connection}" for k, p in enumerate(peers, start=1)]
    return main(
        [
            "mission",
            "upload",
            str(plan_file),
            "--origin",
            "47.397742,8.545594,488",
            "--autopilot",
            "px4",
            *uavs,
            "--timeout",
            "0.2",
            "--retries",
            "2",
            *extra,
        ]
    )


def test_cli_upload_signed_with_a_passphrase_file_and_the_key_stays_out_of_the_output(
    plan_file, tmp_path, capsys
):
    phrase = "correct horse battery staple"
    key_file = tmp_path / "fleet.key"
    key_file.write_text(f"passphrase:{phrase}\n")
    secret = hashlib.sha256(phrase.encode()).digest()
    with (
        ScriptedPeer(PeerScript(), signing_key=secret) as p1,
        ScriptedPeer(PeerScript(), signing_key=secret) as p2,
    ):
        code = _cli(plan_file, [p1, p2], "--signing-key", str(key_file))
        stored = p1.stored + p2.stored
    out = capsys.readouterr()
    assert code == 0, out.err
    assert len(stored) > 5
    for text in (out.out, out.err):
        assert phrase not in text and secret.hex()[:12] not in text
    # and no key: exit 1 with the question
    with ScriptedPeer(PeerScript(), signing_key=secret) as peer:
        code = _cli(plan_file, [peer])
    err = capsys.readouterr().err
    assert code == 1
    assert "does the vehicle require signing?" in err


def test_cli_bad_key_file_and_allow_unsigned_alone_exit_2(plan_file, tmp_path, capsys):
    bad = tmp_path / "bad.key"
    bad.write_bytes(b"short")
    with ScriptedPeer(PeerScript()) as peer:
        assert _cli(plan_file, [peer], "--signing-key", str(bad)) == 2
        assert "signing-key" in capsys.readouterr().err
        assert _cli(plan_file, [peer], "--allow-unsigned") == 2
        assert "allow-unsigned" in capsys.readouterr().err


def test_cli_signing_setup_keys_a_vehicle_that_then_signs(tmp_path, capsys):
    """The stand-in takes SETUP_SIGNING as ArduPilot does (it starts signing with that key),
    so the check that follows (a heartbeat signed with the key) has something to see."""
    key_file = tmp_path / "fleet.key"
    key_file.write_bytes(SECRET)
    with ScriptedPeer(PeerScript(accept_setup_signing=True)) as peer:
        args = ["mission", "signing-setup", "--uav", f"1={peer.connection}"]
        assert main([*args, "--signing-key", str(key_file)]) == 2  # no --confirm
        assert "would send signing key" in capsys.readouterr().out
        code = main([*args, "--signing-key", str(key_file), "--confirm"])
        out = capsys.readouterr()
        assert code == 0, out.err
        assert peer.conn.mav.signing.secret_key == SECRET
    assert "holds signing key" in out.out and SigningKey(SECRET).fingerprint in out.out
    assert SECRET.hex()[:12] not in out.out + out.err
    # a vehicle that ignores SETUP_SIGNING: exit 1, said so
    with ScriptedPeer(PeerScript()) as peer:
        code = main(
            [
                "mission", "signing-setup", "--uav", f"1={peer.connection}",
                "--signing-key", str(key_file), "--confirm", "--retries", "1", "--timeout", "0.5",
            ]
        )  # fmt: skip
    assert code == 1
    assert "sent no heartbeat signed with key" in capsys.readouterr().err


def test_a_new_stream_more_than_a_minute_behind_our_clock_is_dropped_and_explained():
    link = MavLink(f"udpin:{LOOPBACK}:0", signing=_signed())
    target = link.conn.port.getsockname()
    late = _vehicle_encoder(SECRET, signing_timestamp() - 120 * 100_000)  # 2 min behind
    recent = _vehicle_encoder(SECRET, signing_timestamp() - 30 * 100_000)  # 30 s behind
    recent.srcComponent = 2  # another stream
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            sock.sendto(_heartbeat(late), target)
            assert link.recv(["HEARTBEAT"], time.monotonic() + 0.4) is None
            sock.sendto(_heartbeat(recent), target)
            assert link.recv(["HEARTBEAT"], time.monotonic() + 0.4) is not None
        assert link.stale_streams == 1
        hint = link.signing_hint()
        assert "more than a minute behind" in hint and "wrong signature" not in hint
    finally:
        link.close()
