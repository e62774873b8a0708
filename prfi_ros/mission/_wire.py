"""Our fast path for MAVLink 2 frames: pymavlink's messages and bytes, in fewer Python steps.

pymavlink packs and parses in pure Python. Its generic ``MAVLink.decode`` slices the frame
several times, reorders the fields and terminates strings in Python loops, and checks a
signature through several calls; its ``MAVLink_message._pack`` builds the header through an
object and signs through another method. Here:

- :func:`pack_frame` replaces ``MAVLink_message._pack`` (installed by
  :mod:`prfi_ros.mission._mavlink`): the same bytes (trailing zeros of the payload cut,
  CRC with the message's extra byte, the signature of
  :func:`~prfi_ros.mission.signing.sign_frame`), the same ``_header``, ``_payload``,
  ``_crc`` and ``_msgbuf`` left on the message;
- :func:`install_decoder` gives one ``MAVLink`` object (our links) a decoder that prepares
  each message type once (its struct, field order as an ``itemgetter``, string fields) and
  decodes a frame in one pass, the signature checked by the link's own
  ``check_signature`` with pymavlink's counters and ``allow_unsigned_callback`` rules. It
  hands MAVLink 1 frames, unknown ids, messages with array fields and any frame with a
  wrong length or CRC to pymavlink's own decode (which raises its usual errors).

``test_mission_signing.py`` checks both against an unpatched copy of the dialect.
"""

from __future__ import annotations

import operator
import re
import struct
import sys
from collections.abc import Callable
from typing import Any

from prfi_ros.mission.signing import Check, sign_frame

try:  # pymavlink uses it too when installed
    from fastcrc.crc16 import mcrf4xx as _mcrf4xx
except ImportError:  # pragma: no cover - pymavlink then falls back to Python as well
    _mcrf4xx = None

PROTOCOL_MARKER_V2 = 253
IFLAG_SIGNED = 1
HEADER_V2 = struct.Struct("<BBBBBBBHB")
_CRC = struct.Struct("<H")
_CRC_EXTRA = [bytes([n]) for n in range(256)]
_STRUCT_ITEM = re.compile(r"(\d*)([a-zA-Z?])")
_MISSING = object()


def frame_crc(body: bytes | bytearray, crc_extra: int, x25crc: Any) -> int:
    """MAVLink's CRC-16/MCRF4XX of ``body`` (the frame after its first byte, before the
    CRC) and the message's extra byte; ``x25crc`` is the dialect's (for no fastcrc)."""
    if _mcrf4xx is not None:
        return _mcrf4xx(_CRC_EXTRA[crc_extra], _mcrf4xx(bytes(body), 0xFFFF))
    crc = x25crc(body)
    crc.accumulate(_CRC_EXTRA[crc_extra])
    return int(crc.crc)


def pack_frame(
    message: Any, mav: Any, crc_extra: int, payload: bytes, force_mavlink1: bool = False
) -> bytes:
    """``MAVLink_message._pack`` for MAVLink 2 (MAVLink 1 goes to pymavlink's own)."""
    dialect = sys.modules[type(message).__module__]
    if force_mavlink1 or dialect.WIRE_PROTOCOL_VERSION != "2.0":
        return _ORIGINAL_PACK[dialect](message, mav, crc_extra, payload, force_mavlink1)
    body = payload.rstrip(b"\x00") or payload[:1]
    sign = bool(mav.signing.sign_outgoing)
    msg_id = message._header.msgId
    mlen = len(body)
    message._payload = body
    message._header = dialect.MAVLink_header(
        msg_id, 1 if sign else 0, 0, mlen, mav.seq, mav.srcSystem, mav.srcComponent
    )
    buf = bytearray(
        HEADER_V2.pack(
            PROTOCOL_MARKER_V2,
            mlen,
            1 if sign else 0,
            0,
            mav.seq,
            mav.srcSystem,
            mav.srcComponent,
            msg_id & 0xFFFF,
            msg_id >> 16,
        )
    )
    buf += body
    crc = frame_crc(buf[1:], crc_extra, dialect.x25crc)
    message._crc = crc
    buf += _CRC.pack(crc)
    message._msgbuf = buf
    if sign:
        sign_frame(buf, mav.signing)
    return bytes(buf)


#: pymavlink's own ``_pack`` per dialect module, for MAVLink 1 frames.
_ORIGINAL_PACK: dict[Any, Callable[..., bytes]] = {}


def install_pack(dialect: Any) -> None:
    """Make every message of ``dialect`` pack with :func:`pack_frame` (idempotent)."""
    current = dialect.MAVLink_message.__dict__["_pack"]
    if current is not pack_frame:
        _ORIGINAL_PACK[dialect] = current
        dialect.MAVLink_message._pack = pack_frame


def _string_fields(msgtype: Any) -> tuple[int, ...]:
    """Indices (in field order) of the fields struct unpacks as bytes (``char[N]``)."""
    codes = []
    for count, code in _STRUCT_ITEM.findall(msgtype.unpacker.format):
        if code == "s":
            codes.append(code)
        else:
            codes.extend(code * int(count or 1))
    return tuple(i for i, position in enumerate(msgtype.orders) if codes[position] == "s")


def _prepare(msgtype: Any) -> tuple | None:
    """What decoding ``msgtype`` needs, or None when pymavlink's decode must do it
    (a message with array fields)."""
    lengths = msgtype.lengths
    if sum(lengths) != len(lengths):
        return None
    orders = tuple(msgtype.orders)
    if len(orders) == 1:
        only = orders[0]

        def reorder(values: tuple, only: int = only) -> tuple:
            return (values[only],)
    else:
        reorder = operator.itemgetter(*orders)
    unpacker = msgtype.unpacker
    return (msgtype, unpacker.unpack_from, unpacker.size, msgtype.crc_extra, reorder,
            _string_fields(msgtype))  # fmt: skip


def install_decoder(mav: Any) -> None:
    """Give ``mav`` (a pymavlink ``MAVLink``) the one-pass decoder (see the module doc)."""
    dialect = sys.modules[type(mav).__module__]
    if dialect.WIRE_PROTOCOL_VERSION != "2.0" or dialect.MAVLINK_IGNORE_CRC:
        return
    original = type(mav).decode.__get__(mav)
    specs: dict[int, Any] = {}
    signing = mav.signing
    unpack_header = HEADER_V2.unpack_from
    header_class = dialect.MAVLink_header
    mav_error = dialect.MAVError
    mavlink_map = dialect.mavlink_map
    x25crc = dialect.x25crc
    good = Check.GOOD

    def decode(msgbuf: bytearray) -> Any:
        if len(msgbuf) < 12 or msgbuf[0] != PROTOCOL_MARKER_V2:
            return original(msgbuf)
        _, mlen, incompat, compat, seq, system, component, low, high = unpack_header(msgbuf)
        msg_id = low | (high << 16)
        spec = specs.get(msg_id, _MISSING)
        if spec is _MISSING:
            msgtype = mavlink_map.get(msg_id)
            spec = specs[msg_id] = _prepare(msgtype) if msgtype is not None else None
        if spec is None:
            return original(msgbuf)
        signed = incompat & IFLAG_SIGNED
        end = len(msgbuf) - (15 if signed else 2)
        msgtype, unpack, size, crc_extra, reorder, strings = spec
        if mlen != end - 10:
            return original(msgbuf)
        crc = msgbuf[end] | (msgbuf[end + 1] << 8)
        if frame_crc(msgbuf[1:end], crc_extra, x25crc) != crc:
            return original(msgbuf)
        sig_ok = False
        if signed:
            signing.sig_count += 1
        if signing.secret_key is not None:
            accept = False
            if signed:
                verdict = mav.check_signature(msgbuf, system, component)
                sig_ok = verdict is True or verdict is good  # pymavlink's or ours
                accept = sig_ok
                if sig_ok:
                    signing.goodsig_count += 1
                else:
                    signing.badsig_count += 1
            if not accept and signing.allow_unsigned_callback is not None:
                accept = signing.allow_unsigned_callback(mav, msg_id)
                if accept:
                    signing.unsigned_count += 1
                else:
                    signing.reject_count += 1
            if not accept:
                raise mav_error("Invalid signature")
        payload = msgbuf[10:end]
        if len(payload) < size:
            payload += bytes(size - len(payload))
        values = reorder(unpack(payload))
        if strings:
            values = list(values)
            for i in strings:
                values[i] = values[i].rstrip(b"\x00")
        msg = msgtype(*values)
        msg._signed = sig_ok
        if sig_ok:
            msg._link_id = msgbuf[-13]
        msg._msgbuf = msgbuf
        msg._payload = msgbuf[6:end]  # as pymavlink has it
        msg._crc = crc
        msg._header = header_class(msg_id, incompat, compat, mlen, seq, system, component)
        return msg

    mav.decode = decode
