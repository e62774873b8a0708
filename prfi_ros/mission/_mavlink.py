"""The one place that imports pymavlink: MAVLink 2 is forced before its first import.

pymavlink chooses the wire protocol when :mod:`pymavlink.mavutil` is first imported, from the
``MAVLINK20`` environment variable; MAVLink 1 has no ``mission_type`` field. Every mission
module imports ``mavutil`` and ``mavlink`` from here. If something imported pymavlink earlier
in MAVLink 1 mode, the dialect is reloaded as MAVLink 2.

Outgoing frames are packed by :func:`prfi_ros.mission._wire.pack_frame` and signed by
:func:`prfi_ros.mission.signing.sign_packet` (the same bytes as pymavlink's ``_pack`` and
``sign_packet``, with fewer Python steps and a cached keyed SHA-256 state instead of hashing
the key for every message); our links also decode with :mod:`prfi_ros.mission._wire`.
"""

from __future__ import annotations

import os

os.environ["MAVLINK20"] = "1"

from pymavlink import mavutil

if mavutil.mavlink.WIRE_PROTOCOL_VERSION != "2.0":  # imported earlier without MAVLINK20
    mavutil.set_dialect(mavutil.current_dialect)

from pymavlink import mavwp

from prfi_ros.mission._wire import install_pack
from prfi_ros.mission.signing import sign_packet

mavlink = mavutil.mavlink
mavlink.MAVLink_message.sign_packet = sign_packet
install_pack(mavlink)

__all__ = ["mavlink", "mavutil", "mavwp"]
