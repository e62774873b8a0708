"""Shared test set-up: ROS 2 on loopback only, a DDS domain of this run's own.

Every test process and every node it starts uses ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and
a ROS_DOMAIN_ID derived from the pid, so parallel runs on one machine do not see each other.
"""

from __future__ import annotations

import os

import pytest
from hypothesis import settings

from prfi_ros.nodes.processes import ros_environment

# Property tests: random exploration on developers' machines; in CI (CI=true) the same
# examples every run, so a red CI always points at a change, never at a lucky draw.
settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")

#: This run's DDS domain (1..100); fixed before any rclpy.init in this process.
DOMAIN_ID = 1 + os.getpid() % 100
os.environ.update(ros_environment(DOMAIN_ID))


@pytest.fixture(scope="session")
def ros_env() -> dict[str, str]:
    """Environment for node processes started by tests (same domain as the test process)."""
    return ros_environment(DOMAIN_ID)
