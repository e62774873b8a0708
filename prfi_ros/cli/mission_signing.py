"""``prfi mission signing-setup``: give vehicles the MAVLink 2 signing key (SETUP_SIGNING).

Per UAV: open its link unsigned, wait for its heartbeat, send SETUP_SIGNING (the key and
the current signing timestamp) to it, then switch the link to signing with that key and wait
for a heartbeat that verifies with it: proof that the vehicle holds the key and signs. The
key travels in clear, so use a link you trust (USB, a cable). On ArduPilot the first serial
port (SERIAL0, channel 0) always accepts unsigned messages: set the key up there, fly over
the others.

Exit status: 0 every vehicle keyed, 1 one did not take the key, 2 bad input.
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

EXIT_FAILED = 1
EXIT_BAD_INPUT = 2
MAV_COMP_ID_AUTOPILOT1 = 1


def run_signing_setup(args: argparse.Namespace) -> int:
    """Run ``prfi mission signing-setup``; print what happened; return the exit status."""
    from prfi_ros.cli.mission import _pairs, _sysid
    from prfi_ros.mission import MissionConfigError, MissionError
    from prfi_ros.mission.signing import read_signing_key

    try:
        links = _pairs(args.uav, "uav")
        sysids = {k: _sysid(v) for k, v in _pairs(args.sysid, "sysid").items()}
        if args.signing_key is None:
            raise MissionConfigError("signing-key", "give the key file to send (--signing-key)")
        if not args.connect_timeout >= 0 or not args.heartbeat_timeout > 0:
            raise MissionConfigError("timeout", "timeouts must be positive seconds")
        key = read_signing_key(args.signing_key, "signing-key")
        if key.is_zero:
            raise MissionConfigError(
                "signing-key", "an all-zero key would switch signing off; use another key"
            )
    except MissionConfigError as err:
        print(f"prfi mission signing-setup: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    who = ", ".join(f"UAV {k} over {c}" for k, c in sorted(links.items()))
    if not args.confirm:
        print(
            f"would send signing key {key.fingerprint} to {who}; the key travels in clear, "
            "so use a trusted link (USB, a cable). Add --confirm to do it."
        )
        return EXIT_BAD_INPUT
    failed = []
    for k, connection in sorted(links.items()):
        try:
            system = _setup_one(args, connection, sysids.get(k), key, field=f"uav{k}.connection")
        except MissionError as err:
            print(f"UAV {k}: FAILED: {err}", file=sys.stderr)
            failed.append(k)
            continue
        print(
            f"UAV {k} (system {system}): holds signing key {key.fingerprint} and signs its "
            "messages (checked)"
        )
    if failed:
        print(f"signing is NOT set up on UAV {', '.join(map(str, failed))}", file=sys.stderr)
        return EXIT_FAILED
    return 0


def _setup_one(
    args: argparse.Namespace, connection: str, system: int | None, key: Any, field: str
) -> int:
    """Send the key to one vehicle and check that it signs with it; its system id."""
    from prfi_ros.mission import LinkError, MavLink
    from prfi_ros.mission.signing import SigningConfig, signing_timestamp

    link = MavLink(connection, field=field, connect_timeout_s=args.connect_timeout)
    try:
        beat = link.wait_autopilot(system, args.heartbeat_timeout)
        config = SigningConfig(key, require_signed=True)
        for _attempt in range(args.retries + 1):
            link.mav.setup_signing_send(
                beat.system, MAV_COMP_ID_AUTOPILOT1, list(key.secret), signing_timestamp()
            )
            if link.signing is None:
                link.enable_signing(config)
            deadline = time.monotonic() + max(args.timeout, 2.5 * link.heartbeat_period_s)
            signed = link.recv(
                ["HEARTBEAT"],
                deadline,
                lambda msg: msg.get_srcSystem() == beat.system and msg.get_signed(),
            )
            if signed is not None:
                return beat.system
        raise LinkError(
            field,
            link.with_signing_hint(
                f"system {beat.system} sent no heartbeat signed with key {key.fingerprint} "
                f"after {args.retries + 1} SETUP_SIGNING messages; it may not accept "
                "SETUP_SIGNING on this link (PX4: set MAV_SIGN_CFG), or the link loses them"
            ),
        )
    finally:
        link.close()
