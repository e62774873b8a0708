"""RelayPlan messages to the mission library's trajectories, and mission state to messages.

A RelayPlan path's poses are stamped with their planned arrival time: the time of pose i is
``pose.header.stamp - path.header.stamp`` (s), see ``prfi_interfaces/msg/RelayPlan.msg``.
"""

from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time
from nav_msgs.msg import Path

from prfi_interfaces.msg import RelayPlan
from prfi_ros.mission import Trajectory, trajectory_from_arrays
from prfi_ros.mission.errors import PlanFileError


def seconds_between(start: Time, end: Time) -> float:
    """``end - start`` in seconds.

    >>> seconds_between(Time(sec=10, nanosec=500_000_000), Time(sec=12, nanosec=0))
    1.5
    """
    return (int(end.sec) - int(start.sec)) + (int(end.nanosec) - int(start.nanosec)) * 1e-9


def path_trajectory(uav: int, path: Path) -> Trajectory:
    """UAV ``uav``'s trajectory from its Path (times from the pose stamps, positions in m)."""
    if not path.poses:
        raise PlanFileError(f"paths[{uav - 1}]", "the path has no poses")
    t = np.array([seconds_between(path.header.stamp, p.header.stamp) for p in path.poses])
    xyz = np.array([(p.pose.position.x, p.pose.position.y, p.pose.position.z) for p in path.poses])
    return trajectory_from_arrays(uav, t, xyz)


def plan_trajectories(plan: RelayPlan) -> list[Trajectory]:
    """Every UAV's trajectory of ``plan``, UAV-1 first."""
    if not plan.paths:
        raise PlanFileError("paths", "the relay plan has no paths")
    return [path_trajectory(k, path) for k, path in enumerate(plan.paths, start=1)]
