"""Uniform resampling that keeps every change of motion (paper Sec. III-D)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from prfi_ros.mission import MissionConfigError, resample_trajectory
from prfi_ros.mission.resample import motion_changes


def _trajectory(draw_steps, draw_points):
    t = np.concatenate(([0.0], np.cumsum(draw_steps)))
    return t, np.asarray(draw_points, dtype=float)


@st.composite
def trajectories(draw):
    n = draw(st.integers(2, 8))
    steps = draw(st.lists(st.floats(0.2, 9.0), min_size=n - 1, max_size=n - 1))
    coord = st.floats(-50, 50)
    points = draw(st.lists(st.tuples(coord, coord, coord), min_size=n, max_size=n))
    interval = draw(st.sampled_from([0.5, 1.0, 2.0]))
    return (*_trajectory(steps, points), interval)


@settings(max_examples=60, deadline=None)
@given(trajectories())
def test_samples_lie_on_the_path_and_keep_motion_changes(case):
    t, xyz, interval = case
    ts, ps = resample_trajectory(t, xyz, interval)
    # Every waypoint where the motion changes is kept, with its exact position.
    kept = t[motion_changes(t, xyz)]
    assert np.all(np.isin(kept, ts))
    # Samples follow the piecewise-linear plan.
    expected = np.stack([np.interp(ts, t, xyz[:, k]) for k in range(3)], axis=1)
    np.testing.assert_allclose(ps, expected, atol=1e-9)
    # Times increase; a gap is at most the interval plus a dropped-sample margin at each end
    # (0.25 of it, the default min_gap_fraction); uniform samples are multiples of it.
    gaps = np.diff(ts)
    assert np.all(gaps > 0) and np.all(gaps <= 1.5 * interval + 1e-9)
    extra = ts[~np.isin(ts, kept)]
    np.testing.assert_allclose(extra / interval, np.round(extra / interval), atol=1e-9)


def test_turns_and_waits_are_kept_straight_runs_are_not():
    t = np.array([0.0, 1.0, 2.0, 3.5, 5.0])
    # Straight at constant speed to (2,0,0), then a wait, then a turn north.
    xyz = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [2, 0, 0], [2, 3, 0]], dtype=float)
    mask = motion_changes(t, xyz)
    assert mask.tolist() == [True, False, True, True, True]


def test_uniform_samples_near_a_kept_waypoint_are_dropped():
    t = np.array([0.0, 2.1, 4.0])
    xyz = np.array([[0, 0, 0], [2.1, 0, 0], [2.1, 1.9, 0]], dtype=float)
    ts, _ = resample_trajectory(t, xyz, 1.0)
    assert ts.tolist() == [0.0, 1.0, 2.1, 3.0, 4.0]  # 2.0 is 0.1 s from the turn at 2.1


def test_bad_interval():
    with pytest.raises(MissionConfigError) as err:
        resample_trajectory(np.array([0.0, 1.0]), np.zeros((2, 3)), 0.0)
    assert err.value.field == "resample_s"


@pytest.mark.parametrize(
    ("t_end", "interval"), [(1e12, 1.0), (30.0, 1e-9)], ids=["endless-plan", "tiny-interval"]
)
def test_a_resampling_too_fine_for_any_mission_is_refused_not_a_memory_error(t_end, interval):
    t = np.array([0.0, 10.0, t_end])
    xyz = np.array([[0.0, 0, 0], [0, 0, 10], [5, 0, 10]])
    with pytest.raises(MissionConfigError) as info:
        resample_trajectory(t, xyz, interval)
    assert info.value.field == "resample_s" and "samples" in info.value.message
