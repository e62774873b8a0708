"""Shared test set-up: ROS 2 on loopback only, a DDS domain of this run's own.

Every test process and every node it starts uses ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and
a ROS_DOMAIN_ID leased for the whole run (prfi_ros.nodes.domains: no DDS participant on it, no
other prfi process holding it), so parallel runs on one machine do not see each other.
"""

from __future__ import annotations

import os

import pytest
from hypothesis import settings

from prfi_ros.nodes.domains import pick_free_domain
from prfi_ros.nodes.processes import ros_environment

# Property tests: random exploration on developers' machines; in CI (CI=true) the same
# examples every run, so a red CI always points at a change, never at a lucky draw.
settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")

#: This run's DDS domain (1..101), held until the run ends; fixed before any rclpy.init in
#: this process. (It was 1 + pid % 100: two concurrent runs could draw the same domain and
#: see each other's maps and plans.)
_DOMAIN_LEASE = pick_free_domain()
DOMAIN_ID = _DOMAIN_LEASE.domain_id
os.environ.update(ros_environment(DOMAIN_ID))


@pytest.fixture(scope="session")
def ros_env() -> dict[str, str]:
    """Environment for node processes started by tests (same domain as the test process)."""
    return ros_environment(DOMAIN_ID)
