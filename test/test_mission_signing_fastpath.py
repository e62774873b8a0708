"""Our MAVLink 2 fast path (prfi_ros.mission._wire) against pymavlink's own code.

Frames packed by our ``_pack`` (installed for the whole dialect) must be pymavlink's bytes;
frames decoded by a link's one-pass decoder must give the messages pymavlink's decode gives
(fields, header, signature flags, counters), and the same errors. The reference is an
unpatched copy of the dialect module, loaded afresh.
"""

from __future__ import annotations

import importlib.util
import math

import pytest

from prfi_ros.mission._mavlink import mavlink
from prfi_ros.mission._wire import install_decoder, pack_frame
from prfi_ros.mission.signing import Check, signature_checker, signing_timestamp

SECRET = bytes(range(7, 39))


@pytest.fixture(scope="module")
def fresh():
    spec = importlib.util.find_spec(mavlink.__name__)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)  # pymavlink's own _pack, sign_packet and decode
    assert module.MAVLink_message.__dict__["_pack"] is not pack_frame
    return module


def _messages(module):
    """Messages of the kinds our links send and hear: no arrays, strings, arrays, a
    trailing-zero payload cut to one byte, NaN params, 24-bit message ids."""
    return [
        module.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3),
        module.MAVLink_heartbeat_message(0, 0, 0, 0, 0, 0),
        module.MAVLink_mission_count_message(1, 1, 40, 0),
        module.MAVLink_mission_request_message(255, 190, 7, 0),
        module.MAVLink_mission_request_int_message(1, 1, 39, 0),
        module.MAVLink_mission_ack_message(255, 190, 0, 0),
        module.MAVLink_mission_item_int_message(
            1, 1, 5, 6, 16, 0, 1, 0.5, 2.0, 0.0, float("nan"), 473977420, 85455940, 30.25, 0
        ),
        module.MAVLink_mission_current_message(3, 40, 2, 1),
        module.MAVLink_statustext_message(4, b"Arm: EKF attitude is bad", 0, 0),
        module.MAVLink_global_position_int_message(
            1234, -353632610, 1491652300, 584000, 10, 1, 2, 3, 9000
        ),
        module.MAVLink_param_value_message(b"WPNAV_SPEED", 500.0, 9, 900, 12),
        module.MAVLink_setup_signing_message(1, 1, list(range(32)), 1234567),
        module.MAVLink_command_long_message(1, 1, 176, 0, 1.0, 4.0, 0, 0, 0, 0, 0),
    ]  # fmt: skip


def _sender(module, key, link_id=3, start=1000):
    mav = module.MAVLink(None, srcSystem=255, srcComponent=190)
    if key is not None:
        mav.signing.secret_key, mav.signing.sign_outgoing = key, True
        mav.signing.link_id, mav.signing.timestamp = link_id, start
    return mav


def _frames(module, key):
    mav = _sender(module, key)
    out = []
    for msg in _messages(module):
        out.append(msg.pack(mav))
        mav.seq = (mav.seq + 7) % 256
    return out, mav.signing.timestamp


@pytest.mark.parametrize("key", [None, SECRET])
def test_our_pack_writes_pymavlink_s_bytes(fresh, key):
    ours, end_ours = _frames(mavlink, key)
    theirs, end_theirs = _frames(fresh, key)
    assert ours == theirs and end_ours == end_theirs
    assert all(f[2] == (1 if key else 0) for f in ours)  # incompat flags: signed or not


def _receiver(module, key, ours: bool):
    mav = module.MAVLink(None)
    if key is not None:
        mav.signing.secret_key, mav.signing.timestamp = key, 0
        mav.signing.allow_unsigned_callback = lambda _mav, msg_id: msg_id == 0
        mav.check_signature = signature_checker(mav.signing)
    if ours:
        install_decoder(mav)
    return mav


def _same(a, b) -> None:
    assert type(a).__name__ == type(b).__name__
    for name in a._fieldnames:
        x, y = getattr(a, name), getattr(b, name)
        assert x == y or (isinstance(x, float) and math.isnan(x) and math.isnan(y)), name
    assert vars(a._header) == vars(b._header)
    assert (bool(a._signed), a._link_id, a._crc) == (bool(b._signed), b._link_id, b._crc)
    assert bytes(a._msgbuf) == bytes(b._msgbuf) and bytes(a._payload) == bytes(b._payload)


def _counters(mav):
    s = mav.signing
    return (s.sig_count, s.goodsig_count, s.badsig_count, s.unsigned_count, s.reject_count)


@pytest.mark.parametrize("key", [None, SECRET])
def test_our_decoder_reads_what_pymavlink_reads(fresh, key):
    frames, _ = _frames(fresh, SECRET)
    frames += _frames(fresh, None)[0]  # unsigned ones too: dropped or let in by the callback
    broken = bytearray(frames[6])
    broken[12] ^= 0xFF  # a payload byte: the CRC no longer matches
    forged = bytearray(frames[3])
    forged[-1] ^= 1
    frames += [bytes(broken), bytes(forged), frames[4]]  # and a replay
    ours, theirs = _receiver(mavlink, key, True), _receiver(mavlink, key, False)
    assert ours.decode is not theirs.decode
    for frame in frames:
        results = []
        for mav in (ours, theirs):
            try:
                results.append(mav.decode(bytearray(frame)))
            except mavlink.MAVError as err:
                results.append(str(err))
        a, b = results
        if isinstance(a, str) or isinstance(b, str):
            assert a == b
        else:
            _same(a, b)
        assert _counters(ours) == _counters(theirs)
    assert ours.signing.stream_timestamps == theirs.signing.stream_timestamps
    if key is not None:
        assert ours.signing.badsig_count == 2 and ours.signing.goodsig_count == 13


def test_the_checker_follows_a_new_key_and_tells_the_reason():
    tx = _sender(mavlink, SECRET, start=signing_timestamp())
    frames = [m.pack(tx) for m in _messages(mavlink)[:3]]
    rx = mavlink.MAVLink(None)
    rx.signing.secret_key, rx.signing.timestamp = SECRET, signing_timestamp()
    stale: list[int] = []
    check = signature_checker(rx.signing, lambda: stale.append(1))
    assert [check(bytearray(f), 255, 190) for f in frames] == [Check.GOOD] * 3
    assert check(bytearray(frames[1]), 255, 190) is Check.REPLAYED
    assert not check(bytearray(frames[1]), 255, 190)  # pymavlink reads the answer as a bool
    rx.signing.secret_key = bytes(32)
    assert check(bytearray(frames[2]), 255, 191) is Check.BAD_SIGNATURE
    old = _sender(mavlink, bytes(32), start=signing_timestamp() - 2 * 6_000_000)
    assert check(bytearray(_messages(mavlink)[0].pack(old)), 255, 192) is Check.STALE_STREAM
    assert stale == [1]
