"""The path flown after the release: the plan raised to the safe take-off height."""

from __future__ import annotations

import numpy as np
import pytest

from prfi_ros.mission import MissionConfigError, trajectory_from_arrays
from prfi_ros.mission.flight_path import flight_path, floor_path, velocity_at


def test_the_floor_keeps_the_times_and_adds_the_crossings():
    traj = trajectory_from_arrays(
        1, [0, 10, 20, 30], [[0, 0, 0], [10, 0, 10], [20, 0, 2], [30, 0, 2]]
    )
    path = flight_path(traj, 5.0)
    # crossings at t = 5 (climbing through 5 m) and at t = 10 + 10 * 5/8 (descending)
    np.testing.assert_allclose(path.t, [0, 5, 10, 16.25, 20, 30])
    times = np.linspace(0, 30, 301)
    expected = traj.position_at(times)
    expected[:, 2] = np.maximum(expected[:, 2], 5.0)
    np.testing.assert_allclose(path.position_at(times), expected, atol=1e-9)


def test_a_path_above_the_floor_is_unchanged():
    t, xyz = floor_path(np.array([0.0, 4.0]), np.array([[0.0, 0, 6], [4, 0, 9]]), 5.0)
    np.testing.assert_allclose(t, [0, 4])
    np.testing.assert_allclose(xyz, [[0, 0, 6], [4, 0, 9]])


def test_the_floor_counts_from_the_take_off_ground():
    traj = trajectory_from_arrays(1, [0, 10], [[0, 0, 2], [0, 10, 2]])
    assert flight_path(traj, 5.0, ground_z_m=2.0).xyz[:, 2].tolist() == [7.0, 7.0]


def test_velocity_is_the_leg_s_and_zero_outside():
    traj = trajectory_from_arrays(1, [0, 10, 20], [[0, 0, 10], [10, 0, 10], [10, 5, 15]])
    v = velocity_at(traj, [-1.0, 0.0, 5.0, 15.0, 20.0, 25.0])
    np.testing.assert_allclose(
        v, [[0, 0, 0], [1, 0, 0], [1, 0, 0], [0, 0.5, 0.5], [0, 0, 0], [0, 0, 0]]
    )


def test_a_negative_height_is_refused_naming_it():
    traj = trajectory_from_arrays(1, [0, 10], [[0, 0, 0], [0, 10, 0]])
    with pytest.raises(MissionConfigError) as err:
        flight_path(traj, -1.0)
    assert err.value.field == "takeoff_alt_m"
