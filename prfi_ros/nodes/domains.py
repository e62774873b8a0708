"""Pick a free DDS domain (``ROS_DOMAIN_ID``) for a node set of our own, such as ``prfi demo``.

ROS 2 recommends domains 0–101 on Linux: higher ids put DDS ports into the kernel's
ephemeral range (32768 and up). Domain 0 is every ROS program's default, so we pick from
1–101. A domain counts as free when

1. no DDS participant of this machine uses it: RTPS gives domain ``d`` the ports
   ``7400 + 250·d`` (multicast discovery) and ``7410 + 250·d + 2·p`` / ``+ 1`` (unicast
   discovery and data of participant ``p``), the RTPS default port mapping; FastDDS (the
   RMW here) binds them while a participant exists, so a port we cannot bind means someone
   is there. This sees every such participant on this machine, of any program, at once and
   without joining the domain (which would take a discovery period); it does not see other
   machines (our node sets discover on loopback only);
2. and no other ``prfi`` process holds the domain's lock file
   (``<tmp>/prfi_ros-domain-<d>.lock``, an ``flock`` held while the node set runs): two
   demos started together cannot both take a domain that is still empty.

>>> lease = pick_free_domain()
>>> 1 <= lease.domain_id <= MAX_RECOMMENDED_DOMAIN
True
>>> lease.release()
"""

from __future__ import annotations

import errno
import fcntl
import os
import socket
import tempfile
from collections.abc import Iterable
from pathlib import Path

#: Highest domain id ROS 2 recommends on Linux.
MAX_RECOMMENDED_DOMAIN = 101
#: RTPS well-known ports: PB + DG·d (+ d2 / d1 + 2·p for unicast discovery / data).
PORT_BASE, DOMAIN_GAIN, PARTICIPANT_GAIN = 7400, 250, 2
#: Participants per domain whose ports are probed (ROS 2's limit for ids <= 101 is 120).
PROBED_PARTICIPANTS = 120


def domain_ports(domain_id: int, participants: int = PROBED_PARTICIPANTS) -> list[int]:
    """The UDP ports DDS participants of ``domain_id`` bind on this machine.

    >>> domain_ports(7, participants=2)
    [9150, 9151, 9160, 9161, 9162, 9163]
    """
    base = PORT_BASE + DOMAIN_GAIN * domain_id
    ports = [base, base + 1]  # discovery and user multicast
    for p in range(participants):
        ports += [base + 10 + PARTICIPANT_GAIN * p, base + 11 + PARTICIPANT_GAIN * p]
    return ports


def _port_taken(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        try:
            sock.bind(("0.0.0.0", port))  # no SO_REUSEADDR: any other bind of it collides
        except OSError as exc:
            return exc.errno in (errno.EADDRINUSE, errno.EACCES)
    return False


def domain_in_use(domain_id: int) -> bool:
    """True if a DDS participant on this machine uses ``domain_id`` (a port is bound)."""
    return any(_port_taken(port) for port in domain_ports(domain_id))


class DomainLease:
    """A domain id and the lock that keeps other ``prfi`` processes off it until released."""

    def __init__(self, domain_id: int, handle: int) -> None:
        self.domain_id = domain_id
        self._handle: int | None = handle

    def release(self) -> None:
        """Give the domain back (closing the lock file releases its ``flock``)."""
        if self._handle is not None:
            os.close(self._handle)
            self._handle = None

    def __enter__(self) -> DomainLease:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.release()


def lock_path(domain_id: int) -> Path:
    """The lock file of ``domain_id``."""
    return Path(tempfile.gettempdir()) / f"prfi_ros-domain-{domain_id}.lock"


def _try_lock(domain_id: int) -> int | None:
    handle = os.open(lock_path(domain_id), os.O_RDWR | os.O_CREAT, 0o666)
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(handle)
        return None
    return handle


def candidate_domains(start: int | None = None) -> list[int]:
    """Domains 1..101 starting at ``start`` (default: from this process id), wrapping."""
    first = (os.getpid() if start is None else start - 1) % MAX_RECOMMENDED_DOMAIN
    return [1 + (first + i) % MAX_RECOMMENDED_DOMAIN for i in range(MAX_RECOMMENDED_DOMAIN)]


def pick_free_domain(candidates: Iterable[int] | None = None) -> DomainLease:
    """Lease the first free domain of ``candidates`` (default :func:`candidate_domains`).

    RuntimeError if every candidate is in use.
    """
    for domain_id in candidate_domains() if candidates is None else candidates:
        handle = _try_lock(domain_id)
        if handle is None:
            continue
        if domain_in_use(domain_id):
            os.close(handle)
            continue
        return DomainLease(domain_id, handle)
    raise RuntimeError(
        f"no free ROS_DOMAIN_ID in 1..{MAX_RECOMMENDED_DOMAIN}: every one has DDS participants "
        "on this machine or is held by another prfi process; pass --domain-id"
    )
