"""The slab routine: exact chords, open boxes, and the per-box fast paths agree with it."""

import numpy as np
import pytest

from prfi_ros.planning.geometry import (
    segment_box_chords,
    segment_line_integral,
    segments_blocked,
)
from prfi_ros.planning.swept import hulls_hit_boxes, swept_links_clear

LO = np.array([[10.0, 10.0, 0.0]])
HI = np.array([[20.0, 20.0, 40.0]])


@pytest.mark.parametrize(
    ("p", "q", "chord"),
    [
        ((0, 15, 5), (30, 15, 5), 10.0),  # straight through
        ((15, 15, 5), (15, 15, 50), 35.0),  # starts inside, leaves through the roof
        ((0, 0, 5), (30, 30, 5), 10 * np.sqrt(2)),  # diagonal
        ((0, 10, 5), (30, 10, 5), 0.0),  # along a face: open box, no chord
        ((0, 0, 5), (20, 20, 45), None),  # computed by hand below
        ((0, 30, 5), (30, 30, 5), 0.0),  # misses
        ((5, 5, 40), (25, 25, 40), 0.0),  # on the roof plane
    ],
)
def test_chords_by_hand(p, q, chord):
    c = float(segment_box_chords(np.array([p], float), np.array([q], float), LO, HI)[0, 0])
    if chord is None:
        # x = y = 20 t, z = 5 + 40 t: inside for t in [0.5, 0.875] (z < 40), length 0.375·|d|
        chord = 0.375 * np.linalg.norm(np.subtract(q, p))
    assert c == pytest.approx(chord)


def test_fast_paths_equal_the_dense_routine():
    rng = np.random.default_rng(0)
    lo = rng.uniform(0, 50, (15, 3))
    hi = lo + rng.uniform(1, 30, (15, 3))
    p = rng.uniform(-10, 90, (5000, 3)).round(0)
    q = rng.uniform(-10, 90, (5000, 3)).round(0)
    q[:800, 0] = p[:800, 0]  # axis-parallel cases, some on face planes
    p[800:900, 0] = q[800:900, 0] = lo[0, 0]
    vals = rng.uniform(0, 3, 15)
    dense = segment_box_chords(p, q, lo, hi)
    assert np.allclose(dense @ vals, segment_line_integral(p, q, lo, hi, vals), atol=1e-9)
    assert np.array_equal((dense > 0).any(axis=1), segments_blocked(p, q, lo, hi))


def test_swept_link_check_is_sound_against_dense_sampling():
    rng = np.random.default_rng(1)
    lo = np.array([[40.0, 40.0, 0.0], [10.0, 60.0, 0.0]])
    hi = np.array([[50.0, 50.0, 40.0], [25.0, 70.0, 30.0]])
    n = 400
    p0, p1 = rng.uniform(0, 100, (n, 3)), rng.uniform(0, 100, (n, 3))
    q0, q1 = rng.uniform(0, 100, (n, 3)), rng.uniform(0, 100, (n, 3))
    ends_clear = ~segments_blocked(p0, q0, lo, hi) & ~segments_blocked(p1, q1, lo, hi)
    clear = swept_links_clear(p0, p1, q0, q1, lo, hi)
    s = np.linspace(0, 1, 401)[:, None, None]
    ps, qs = (1 - s) * p0 + s * p1, (1 - s) * q0 + s * q1
    sampled_clear = ~segments_blocked(ps.reshape(-1, 3), qs.reshape(-1, 3), lo, hi).reshape(
        401, n
    ).any(axis=0)
    # sound: whatever the check calls clear is clear at every sampled instant
    assert np.all(sampled_clear[clear & ends_clear])
    # and not needlessly strict: most sampled-clear links are proved clear
    both = ends_clear & sampled_clear
    assert clear[both].mean() > 0.9


def test_hull_test_handles_degenerate_hulls():
    corners = np.array(
        [
            [[0, 15, 5], [0, 15, 5], [30, 15, 5], [30, 15, 5]],  # a segment through the box
            [[0, 30, 5], [0, 30, 5], [30, 30, 5], [30, 30, 5]],  # a segment past it
            [[15, 15, 60], [15, 15, 60], [15, 15, 60], [15, 15, 60]],  # a point above it
        ],
        dtype=float,
    )
    assert hulls_hit_boxes(corners, LO, HI).tolist() == [True, False, False]
