"""MAVLink 2 message signing: the secret key, and how a link signs and checks messages.

A key file holds the 32-byte secret in one of three forms; the file itself says which:

- exactly 32 bytes, not starting with ``hex:`` or ``passphrase:``: the raw secret (what
  ``head -c 32 /dev/urandom > vehicle.key`` writes);
- ``hex:`` and 64 hexadecimal digits: the raw secret written as text;
- ``passphrase:`` and any text: the secret is SHA-256 of the UTF-8 text, as MAVProxy's
  ``signing setup`` and QGroundControl derive it, so a vehicle keyed by either accepts us.

One trailing newline (``\\n`` or ``\\r\\n``) of the text forms is not part of the key. The
secret is never printed: :class:`SigningKey` shows only where it came from and a short
fingerprint (the first 8 hex digits of SHA-256 of the secret, which does not reveal it).

>>> key = SigningKey.from_passphrase("correct horse", source="test")
>>> key
SigningKey(test, fingerprint bf7ffba9)
>>> len(key.secret)
32
"""

from __future__ import annotations

import hashlib
import hmac
import struct
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path
from typing import Any

from prfi_ros.mission.errors import MissionConfigError

KEY_BYTES = 32
HEX_PREFIX = b"hex:"
PASSPHRASE_PREFIX = b"passphrase:"
#: Seconds from 1970-01-01 to the MAVLink signing epoch, 2015-01-01 00:00:00 UTC.
SIGNING_EPOCH_UNIX_S = 1420070400
#: Largest key file read (a passphrase of a few kB is plenty).
MAX_KEY_FILE_BYTES = 4096


@dataclass(frozen=True)
class SigningKey:
    """A 32-byte MAVLink signing secret; ``source`` says where it came from (for messages)."""

    secret: bytes = field(repr=False)
    source: str = "key"

    def __post_init__(self) -> None:
        if len(self.secret) != KEY_BYTES:
            raise MissionConfigError("signing_key", f"a signing key has {KEY_BYTES} bytes")

    @classmethod
    def from_passphrase(cls, text: str, source: str = "passphrase") -> SigningKey:
        """SHA-256 of the UTF-8 passphrase (MAVProxy's and QGroundControl's derivation)."""
        return cls(hashlib.sha256(text.encode("utf-8")).digest(), source)

    @property
    def fingerprint(self) -> str:
        """8 hex digits of SHA-256(secret): tells keys apart without revealing them."""
        return hashlib.sha256(self.secret).hexdigest()[:8]

    @property
    def is_zero(self) -> bool:
        """All zeros: in SETUP_SIGNING (with timestamp 0) this switches signing off."""
        return not any(self.secret)

    def __repr__(self) -> str:
        return f"SigningKey({self.source}, fingerprint {self.fingerprint})"

    __str__ = __repr__


def read_signing_key(path: str | Path, field_name: str = "signing_key_file") -> SigningKey:
    """Read a key file (see the module docstring for its three forms).

    Raises :class:`MissionConfigError` naming ``field_name`` and saying what is wrong,
    never quoting the file's content.
    """
    path = Path(path)
    source = f"file {path.name}"
    try:
        with path.open("rb") as handle:
            data = handle.read(MAX_KEY_FILE_BYTES + 1)
    except OSError as exc:
        raise MissionConfigError(
            field_name, f"cannot read the signing key file {str(path)!r}: {exc.strerror or exc}"
        ) from None
    if len(data) > MAX_KEY_FILE_BYTES:
        raise MissionConfigError(
            field_name,
            f"{str(path)!r} is larger than {MAX_KEY_FILE_BYTES} bytes: not a signing key file",
        )
    if data.startswith(HEX_PREFIX):
        digits = _strip_newline(data[len(HEX_PREFIX) :]).strip()
        try:
            secret = bytes.fromhex(digits.decode("ascii"))
        except (UnicodeDecodeError, ValueError):
            secret = b""
        if len(secret) != KEY_BYTES:
            raise MissionConfigError(
                field_name,
                f"{str(path)!r} starts with 'hex:' but is not followed by "
                f"{2 * KEY_BYTES} hexadecimal digits",
            )
        return SigningKey(secret, source)
    if data.startswith(PASSPHRASE_PREFIX):
        raw = _strip_newline(data[len(PASSPHRASE_PREFIX) :])
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError:
            raise MissionConfigError(
                field_name, f"{str(path)!r}: the passphrase is not UTF-8 text"
            ) from None
        if not text:
            raise MissionConfigError(field_name, f"{str(path)!r}: the passphrase is empty")
        return SigningKey.from_passphrase(text, source)
    if len(data) == KEY_BYTES:
        return SigningKey(data, source)
    raise MissionConfigError(
        field_name,
        f"{str(path)!r} is not a signing key file: it must hold exactly {KEY_BYTES} bytes "
        f"(the raw secret), or 'hex:' and {2 * KEY_BYTES} hex digits, or 'passphrase:' and "
        f"the passphrase (it has {len(data)} bytes)",
    )


def _strip_newline(data: bytes) -> bytes:
    if data.endswith(b"\r\n"):
        return data[:-2]
    if data.endswith(b"\n"):
        return data[:-1]
    return data


#: A new signed stream is accepted if its timestamp is at most this far behind ours
#: (MAVLink signing spec: one minute, in 10 us units).
NEW_STREAM_WINDOW = 60 * 100_000
_LINK_AND_STAMP = struct.Struct("<BQ")


def sign_packet(message: Any, mav: Any) -> None:
    """Append the MAVLink 2 signature to ``message._msgbuf`` (:func:`sign_frame`). The same
    bytes as pymavlink's ``MAVLink_message.sign_packet``, which
    :mod:`prfi_ros.mission._mavlink` replaces with this."""
    sign_frame(message._msgbuf, mav.signing)


def sign_frame(buf: bytearray, signing: Any) -> None:
    """Append the signature to the packed frame ``buf`` (link id, 48-bit timestamp, the
    first 6 bytes of SHA-256(key + frame)) and advance ``signing.timestamp``."""
    key = signing.secret_key
    cached = getattr(signing, "_prfi_keyed", None)
    if cached is None or cached[0] is not key:
        cached = (key, hashlib.sha256(key))
        signing._prfi_keyed = cached
    buf += _LINK_AND_STAMP.pack(signing.link_id, signing.timestamp)[:7]
    digest = cached[1].copy()
    digest.update(buf)
    buf += digest.digest()[:6]
    signing.timestamp += 1


class Check(Enum):
    """What :func:`check_signature` found (only ``GOOD`` is true, as pymavlink's
    ``check_signature`` answers)."""

    GOOD = "good"
    BAD_SIGNATURE = "bad signature"
    REPLAYED = "replayed or reordered"
    STALE_STREAM = "new stream more than a minute behind"

    def __bool__(self) -> bool:
        return self is Check.GOOD


def signature_checker(
    signing: Any, on_stale: Callable[[], None] | None = None
) -> Callable[[bytearray, int, int], Check]:
    """The MAVLink 2 signature check of a signed packet for ``signing`` (pymavlink's
    ``MAVLinkSigning``), as one function ``check(msgbuf, src_system, src_component)`` to
    install as a ``MAVLink`` object's ``check_signature``: the keyed SHA-256 state is made
    once (again if the key changes), so a message costs one hash of its bytes.

    Signature first, as the MAVLink C library does: a forged message never moves a
    stream's timestamp (pymavlink's own check records the timestamp before it checks the
    signature, so one forged message with a huge timestamp would silence the vehicle). A
    good one updates the stream's timestamp and ``signing.timestamp``; a correctly signed
    new stream more than a minute behind calls ``on_stale``."""
    key = signing.secret_key
    keyed = hashlib.sha256(key)
    compare = hmac.compare_digest
    good, bad, replayed, stale = Check.GOOD, Check.BAD_SIGNATURE, Check.REPLAYED, Check.STALE_STREAM

    def check(msgbuf: bytearray, src_system: int, src_component: int) -> Check:
        nonlocal key, keyed
        if signing.secret_key is not key:
            key = signing.secret_key
            keyed = hashlib.sha256(key)
        digest = keyed.copy()
        digest.update(msgbuf[:-6])
        if not compare(digest.digest()[:6], msgbuf[-6:]):
            return bad
        stamp = int.from_bytes(msgbuf[-12:-6], "little")
        stream = (msgbuf[-13], src_system, src_component)
        streams = signing.stream_timestamps
        last = streams.get(stream)
        if last is not None:
            if stamp <= last:
                return replayed
        elif stamp + NEW_STREAM_WINDOW < signing.timestamp:
            if on_stale is not None:
                on_stale()
            return stale
        streams[stream] = stamp
        if stamp > signing.timestamp:
            signing.timestamp = stamp
        return good

    return check


def check_signature(signing: Any, msgbuf: bytearray, src_system: int, src_component: int) -> Check:
    """:func:`signature_checker`'s check of one packet (for a link, install the checker)."""
    return signature_checker(signing)(msgbuf, src_system, src_component)


def signing_timestamp(unix_s: float | None = None) -> int:
    """Now (or ``unix_s``) as a signing timestamp: 10 us units since 2015-01-01 UTC."""
    now = time.time() if unix_s is None else unix_s
    return max(0, int((now - SIGNING_EPOCH_UNIX_S) * 100_000))


@dataclass(frozen=True)
class SigningConfig:
    """How a link signs: the key, and whether unsigned messages from the vehicle are dropped.

    ``require_signed`` (default) drops every unsigned message; off, unsigned messages are
    accepted (a vehicle not yet keyed) but a message with a wrong signature or a replayed
    timestamp is still dropped. ``link_id`` is the signature's link id (0-255): the vehicle
    keeps one timestamp stream per (link id, our system id, our component id).
    """

    key: SigningKey
    require_signed: bool = True
    link_id: int = 1

    def __post_init__(self) -> None:
        if not (isinstance(self.link_id, int) and 0 <= self.link_id <= 255):
            raise MissionConfigError("signing_link_id", f"{self.link_id!r} is not in 0..255")
