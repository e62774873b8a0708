"""Polygon prisms: exact chords, LOS, containment, swept LOS, loader errors, a clear plan.

Reference answers come from brute force: shapely's point-in-polygon (open interior) on
dense samples along each segment, independent of the convex pieces under test.
"""

import numpy as np
import pytest
import shapely

from prfi_ros.planning import Planner, PlanRequest, load_radio_profile, load_scene
from prfi_ros.planning.convex_pieces import convex_parts
from prfi_ros.planning.errors import ConfigError
from prfi_ros.planning.geometry import Box
from prfi_ros.planning.prisms import Prism
from prfi_ros.planning.scene import GridSpec, Scene

REGION = {"min": [0, 0, 0], "max": [100, 100, 60]}

#: an L (concave), a courtyard block (hole), a rotated noisy rectangle and a star
L_SHAPE = ((10, 10), (40, 10), (40, 20), (20, 20), (20, 45), (10, 45))
COURT = ((55, 10), (90, 10), (90, 40), (55, 40))
COURT_HOLE = ((65, 20), (80, 20), (80, 30), (65, 30))


def _rotated_rect(cx, cy, w, h, angle, noise_rng=None):
    pts = []
    for x, y in [(-w / 2, -h / 2), (w / 2, -h / 2), (w / 2, h / 2), (-w / 2, h / 2)]:
        pts.append((x, y))
    # extra nearly-collinear vertices along each edge, as OSM rings have
    dense = []
    for k in range(4):
        (x0, y0), (x1, y1) = pts[k], pts[(k + 1) % 4]
        for s in (0.0, 0.3, 0.7):
            dx = 0.0 if noise_rng is None else noise_rng.normal(0, 0.02)
            dense.append((x0 + s * (x1 - x0) + dx, y0 + s * (y1 - y0)))
    c, s = np.cos(angle), np.sin(angle)
    return tuple((cx + c * x - s * y, cy + s * x + c * y) for x, y in dense)


def _star(cx, cy, r0, r1, n=6):
    a = np.linspace(0, 2 * np.pi, 2 * n, endpoint=False)
    r = np.where(np.arange(2 * n) % 2 == 0, r1, r0)
    return tuple(zip((cx + r * np.cos(a)).tolist(), (cy + r * np.sin(a)).tolist(), strict=True))


def _prisms():
    rng = np.random.default_rng(3)
    return (
        Prism(L_SHAPE, 0.0, 30.0, name="L", absorption_db_per_m=1.0),
        Prism(COURT, 0.0, 25.0, holes=(COURT_HOLE,), name="court", absorption_db_per_m=2.0),
        Prism(_rotated_rect(30, 75, 30, 12, 0.5, rng), 5, 40, name="rot", absorption_db_per_m=1.5),
        Prism(_star(75, 75, 6, 15), 0.0, 35.0, name="star", absorption_db_per_m=0.5),
    )


def _scene(obstacles, **kw):
    return Scene((0, 0, 0), (100, 100, 60), 10.0, 60.0, obstacles=tuple(obstacles), **kw)


def _brute_chords(prisms, p, q, n=20000):
    """Σ alpha × chord by midpoint sampling with shapely's open point-in-polygon."""
    t = (np.arange(n) + 0.5) / n
    out = np.zeros(p.shape[0])
    for i in range(p.shape[0]):
        pts = p[i] + t[:, None] * (q[i] - p[i])
        length = np.linalg.norm(q[i] - p[i])
        for pr in prisms:
            z_lo = pr.z_lo if pr.z_lo > 0 else -1.0  # on the ground: extends below it
            inside = shapely.contains_xy(pr.polygon, pts[:, 0], pts[:, 1])
            inside &= (pts[:, 2] > z_lo) & (pts[:, 2] < pr.z_hi)
            out[i] += pr.absorption_db_per_m * inside.mean() * length
    return out


def test_convex_parts_tile_the_footprint():
    for ring, holes in [(L_SHAPE, ()), (COURT, (COURT_HOLE,)), (_star(0, 0, 5, 10), ())]:
        poly = shapely.Polygon(ring, holes)
        parts = convex_parts(poly)
        area = 0.0
        for verts, _ in parts:
            piece = shapely.Polygon(verts)
            assert piece.is_valid and abs(piece.convex_hull.area - piece.area) < 1e-9
            assert piece.exterior.is_ccw and len(verts) <= 8
            area += piece.area
        assert area == pytest.approx(poly.area)
        # every cut is owned by exactly one of its two pieces
        owned = sum(int(c.sum()) for _, c in parts)
        edges = sum(len(v) for v, _ in parts)
        boundary = len(ring) + sum(len(h) for h in holes)
        assert 2 * owned == edges - boundary


def test_chords_match_brute_force_sampling():
    rng = np.random.default_rng(0)
    prisms = _prisms()
    scene = _scene(prisms)
    n = 300
    p = rng.uniform([-5, -5, 0], [105, 105, 50], (n, 3))
    q = rng.uniform([-5, -5, 0], [105, 105, 50], (n, 3))
    q[:40, :2] = p[:40, :2]  # vertical segments
    q[40:80, 2] = p[40:80, 2]  # horizontal ones
    p[80:100] = [72.5, 25, 2]  # starting in the courtyard
    got = scene.absorption_db(p, q)
    want = _brute_chords(prisms, p, q)
    assert np.allclose(got, want, atol=0.05)
    hit = got > 0
    assert hit.sum() > 50 and (~hit).sum() > 20
    assert np.array_equal(~scene.line_of_sight(p, q), hit)
    assert np.array_equal(scene.segments_blocked_flight(p, q), hit)


def _fan_segments(rng):
    """Fans of segments: one ground point to grid columns, columns to a point, many to many."""
    xs, ys, zs = np.arange(2, 100, 7.0), np.arange(3, 100, 9.0), np.arange(0, 60, 5.0)
    cols = np.array(np.meshgrid(xs, ys, zs, indexing="ij")).reshape(3, -1).T
    src = np.array([[72.5, 25, 2], [5, 5, 0], [50, 50, 55], [15, 15, 30]])
    p = [np.broadcast_to(s, cols.shape) for s in src]
    q = [cols] * 4
    p.append(cols)  # many to one (the UE row)
    q.append(np.broadcast_to([95.0, 60.0, 1.0], cols.shape))
    pick = rng.choice(cols.shape[0], 60, replace=False)  # many to many, in fans
    p.append(np.repeat(cols[pick], cols.shape[0] // 4, axis=0))
    q.append(np.tile(cols[: cols.shape[0] // 4], (60, 1)))
    return np.concatenate(p), np.concatenate(q)


def test_fans_give_the_chords_of_single_segments(monkeypatch):
    """Segments sharing one end and the x, y of the other are searched per fan: same chords."""
    from prfi_ros.planning import convex_pieces

    prisms = _prisms()
    scene = _scene(prisms)
    pieces = scene.radio_solids.pieces
    p, q = _fan_segments(np.random.default_rng(5))
    for a, b in ((p, q), (p[:1], q[:2000]), (p[:2000], q[-1:])):
        fans = convex_pieces._vertical_fans(*np.broadcast_arrays(a, b))
        assert fans is not None  # the fan path is taken
        got = pieces.chords(a, b)
        monkeypatch.setattr(convex_pieces, "FAN_MIN_SEGMENTS", 10**12)
        want = pieces.chords(a, b)
        monkeypatch.undo()
        assert got[0].size > 1000
        assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1])
        if fans[2]:  # fans sharing q: the chord of the reversed segment (rounding differs)
            assert np.allclose(got[2], want[2], rtol=1e-12, atol=1e-12)
        else:
            assert np.array_equal(got[2], want[2])
    # and against brute force on a sample of the fans
    sel = np.random.default_rng(6).choice(p.shape[0], 150, replace=False)
    seg, piece, chord = pieces.chords(p, q)
    alpha = np.bincount(seg, weights=pieces.alpha[piece] * chord, minlength=p.shape[0])
    assert np.allclose(alpha[sel], _brute_chords(prisms, p[sel], q[sel]), atol=0.05)
    assert np.count_nonzero(alpha[sel]) > 20


def test_star_fans_and_blocked_fans_answer_as_the_index_walk(monkeypatch):
    """Fans from one point find their pieces by angle (``_star_candidates``) and
    ``blocked`` stops at the first piece hit (``_fan_blocked``): same chords, same answers
    as the grid-index walk and as single segments, for centres outside, inside a
    footprint (courtyard), on a roof, on a wall, above everything and at a column."""
    from prfi_ros.planning import convex_pieces

    pieces = _scene(_prisms()).radio_solids.pieces
    xs, ys, zs = np.arange(2, 100, 3.5), np.arange(3, 100, 4.5), np.arange(0, 60, 5.0)
    cols = np.array(np.meshgrid(xs, ys, zs, indexing="ij")).reshape(3, -1).T
    centres = [(72.5, 25, 2), (5, 5, 0), (50, 50, 55), (15, 15, 30), (10, 30, 5), (-30, -40, 0)]
    centres += [(2, 3, 0), (40, 20, 12), (75, 75, 1)]
    hits = 0
    for c in centres:
        for a, b in ((np.asarray(c, float), cols), (cols, np.asarray(c, float))):
            got = pieces.chords(a, b)
            got_blocked = pieces.blocked(a, b)
            monkeypatch.setattr(convex_pieces, "STAR_MIN_FANS", 10**12)
            want = pieces.chords(a, b)
            monkeypatch.setattr(convex_pieces, "FAN_MIN_SEGMENTS", 10**12)
            want_single = pieces.blocked(a, b)
            monkeypatch.undo()
            for x, y in zip(got, want, strict=True):
                assert np.array_equal(x, y)
            from_chords = np.zeros(cols.shape[0], dtype=bool)
            from_chords[got[0]] = True
            assert np.array_equal(got_blocked, from_chords)
            assert np.array_equal(got_blocked, want_single)
            hits += int(got_blocked.sum())
    assert hits > 1000


@pytest.mark.parametrize(
    ("p", "q", "want"),
    [
        ((0, 10, 5), (50, 10, 5), 0.0),  # along the L's south wall
        ((5, 20, 5), (50, 20, 5), 10.0),  # along the L's inner wall line: 10..20 is inside
        ((10, 5, 5), (10, 50, 5), 0.0),  # along the west wall
        ((0, 0, 5), (20, 20, 5), 10 * np.sqrt(2)),  # diagonal through the corner vertex
        ((30, 30, 5), (50, 10, 5), 0.0),  # touches the outer vertex (40, 20) only
        ((0, 30, 5), (20, 10, 5), 10 * np.sqrt(2)),  # from the vertex (10, 20) across the foot
        ((15, 15, 30), (15, 40, 30), 0.0),  # on the roof
        ((15, 15, -5), (15, 15, 50), 31.0),  # vertical: ground extension 1 m + 30 m
        ((20, 30, 0), (20, 30, 50), 0.0),  # vertical on the inner wall
        ((72, 25, 0), (72, 25, 50), 0.0),  # vertical in the courtyard
        ((60, 25, 10), (85, 25, 10), 2 * 2.0 * 5.0),  # across the courtyard: 5 m + 5 m, 2 dB/m
        ((65, 20, 10), (80, 20, 10), 0.0),  # along the hole's wall
    ],
)
def test_grazing_and_degenerate_segments(p, q, want):
    scene = _scene(_prisms()[:2])
    got = float(scene.absorption_db(np.array([p], float), np.array([q], float))[0])
    assert got == pytest.approx(want, abs=1e-9)
    assert bool(scene.line_of_sight([p], [q])[0]) == (want == 0)


def test_boxes_as_prisms_answer_like_boxes():
    # disjoint boxes with integer corners (faces on the integer segments' planes), some on
    # the ground, some floating, as in the paper city
    rng = np.random.default_rng(5)
    boxes, prisms = [], []
    for i, (x, y) in enumerate([(5, 5), (40, 8), (70, 3), (8, 40), (45, 45), (75, 50), (20, 75)]):
        w, d = rng.integers(8, 20, 2)
        z0 = 0.0 if i % 2 else float(rng.integers(1, 20))
        lo, hi = (float(x), float(y), z0), (float(x + w), float(y + d), z0 + rng.integers(5, 35))
        boxes.append(Box(lo, hi, f"b{i}", 1.0 + i % 3))
        (x0, y0, z0), (x1, y1, z1) = lo, hi
        ring = ((x0, y0), (x1, y0), (x1, y1), (x0, y1))
        prisms.append(Prism(ring, z0, z1, name=f"b{i}", absorption_db_per_m=1.0 + i % 3))
    a, b = _scene(boxes), _scene(prisms)
    assert b.solid_boxes[0].shape[0] == 0  # the prism path is used
    p = rng.integers(-5, 105, (4000, 3)).astype(float)
    q = rng.integers(-5, 105, (4000, 3)).astype(float)
    p[:, 2] = np.clip(p[:, 2], 0, 60)
    q[:, 2] = np.clip(q[:, 2], 0, 60)
    q[:500, 1] = p[:500, 1]  # on face planes often
    q[500:800, :2] = p[500:800, :2]
    assert np.allclose(a.absorption_db(p, q), b.absorption_db(p, q), atol=1e-9)
    assert np.array_equal(a.line_of_sight(p, q), b.line_of_sight(p, q))
    assert np.array_equal(a.segments_blocked_flight(p, q), b.segments_blocked_flight(p, q))
    for closed in (False, True):
        assert np.array_equal(a.in_flight_region(p, closed), b.in_flight_region(p, closed))
    assert np.array_equal(a.in_free_space(p), b.in_free_space(p))
    assert np.array_equal(a.obstacle_index(p), b.obstacle_index(p))
    p0, p1 = rng.uniform(0, 100, (300, 3)), rng.uniform(0, 100, (300, 3))
    q0, q1 = rng.uniform(0, 100, (300, 3)), rng.uniform(0, 100, (300, 3))
    assert np.array_equal(
        a.swept_line_of_sight(p0, p1, q0, q1), b.swept_line_of_sight(p0, p1, q0, q1)
    )
    assert a.smallest_feature_m == pytest.approx(b.smallest_feature_m, rel=0.02)
    # the hull test on its own, corners in any order (boxes' test as the reference)
    corners = rng.uniform(-5, 105, (3000, 4, 3))
    corners[:1000, :, 2] = rng.uniform(0, 60, (1000, 1))  # flat hulls
    corners[1000:1500, 1:] = corners[1000:1500, :1] + rng.normal(0, 3, (500, 3, 3))
    for perm in ([0, 1, 2, 3], [3, 0, 2, 1]):
        box_hit, prism_hit = (
            a.los_solids.hulls_hit(corners[:, perm]),
            b.los_solids.hulls_hit(corners[:, perm]),
        )
        assert np.array_equal(box_hit, prism_hit)
        assert 0.2 < box_hit.mean() < 0.95


def test_overlapping_prisms_absorb_once_and_shared_walls_block():
    # two overlapping squares of the same height and absorption: their union absorbs once
    a = Prism(((10, 10), (40, 10), (40, 40), (10, 40)), 0, 30, name="a", absorption_db_per_m=1)
    b = Prism(((30, 10), (60, 10), (60, 40), (30, 40)), 0, 30, name="b", absorption_db_per_m=1)
    scene = _scene([a, b])
    p, q = np.array([[0.0, 25, 10]]), np.array([[100.0, 25, 10]])
    assert scene.absorption_db(p, q)[0] == pytest.approx(50.0)
    # a taller, more absorbing block overlapping them: max absorption where they overlap
    c = Prism(((35, 20), (50, 20), (50, 30), (35, 30)), 0, 50, name="c", absorption_db_per_m=3)
    scene = _scene([a, b, c])
    assert scene.absorption_db(p, q)[0] == pytest.approx(35.0 + 15.0 * 3)
    high = np.array([[0.0, 25, 40]]), np.array([[100.0, 25, 40]])
    assert scene.absorption_db(*high)[0] == pytest.approx(15.0 * 3)
    # terraced houses: a link exactly along the shared wall is inside the union
    d = Prism(((10, 60), (30, 60), (30, 80), (10, 80)), 0, 20, name="d", absorption_db_per_m=1)
    e = Prism(((30, 60), (50, 60), (50, 80), (30, 80)), 0, 20, name="e", absorption_db_per_m=1)
    scene = _scene([d, e])
    wall = np.array([[30.0, 50, 10]]), np.array([[30.0, 90, 10]])
    assert scene.absorption_db(*wall)[0] == pytest.approx(20.0)
    assert not scene.line_of_sight(*wall)[0] and scene.segments_blocked_flight(*wall)[0]
    assert scene.obstacle_index([[30.0, 70, 5]])[0] in (0, 1)
    # a low building inside a tall one's footprint: a link along the low one's wall line,
    # above its roof, is inside the tall one
    low = Prism(((20, 68), (31, 68), (31, 82), (20, 82)), 0, 19, name="low", absorption_db_per_m=2)
    tall = Prism(
        ((18, 68), (42, 68), (42, 94), (18, 94)), 17, 24, name="tall", absorption_db_per_m=2
    )
    scene = _scene([low, tall])
    # on low's north wall: outside below tall's bottom (17 m), inside tall above it
    for z0, z1, want in [(10, 22, 2.0 * 5), (0, 50, 2.0 * 7), (5, 16, 0.0)]:
        p, q = np.array([[26.0, 82, z0]]), np.array([[26.0, 82, z1]])
        assert scene.absorption_db(p, q)[0] == pytest.approx(want), (z0, z1)
    along = np.array([[0.0, 82, 20]]), np.array([[50.0, 82, 20]])  # in tall, on low's wall line
    assert scene.absorption_db(*along)[0] == pytest.approx(2 * 24.0)
    assert not scene.line_of_sight(*along)[0]


def test_containment_conventions():
    scene = _scene(_prisms())
    pts = np.array(
        [
            [15, 15, 0],  # on the ground inside the L: inside (extends below the ground)
            [15, 15, 30],  # on the roof: open interior, outside
            [10, 30, 20],  # on the west wall
            [72, 25, 20],  # in the courtyard
            [15, 15, 20],  # inside
            [30, 15, 20],  # inside the L's foot
            [30, 30, 20],  # in the L's notch
        ],
        float,
    )
    assert scene.obstacle_index(pts).tolist() == [0, -1, -1, -1, 0, 0, -1]
    assert scene.in_free_space(pts).tolist() == [False, True, True, True, False, False, True]
    # grid points on a boundary are disabled (closed), strictly outside ones are not
    closed = scene.in_flight_region(pts, closed_obstacles=True)
    assert closed.tolist() == [False, False, False, True, False, False, True]
    assert scene.in_flight_region(pts).tolist() == [False, True, True, True, False, False, True]
    assert scene.tallest_obstacle_m == 40.0
    # the L: its arms are 10 m wide (the inscribed circle at the corner is 11.7 m), not a
    # short edge of a ring
    assert 10.0 <= scene.smallest_feature_m < 12.0


def test_swept_check_agrees_with_dense_sampling():
    rng = np.random.default_rng(1)
    scene = _scene(_prisms())
    n = 400
    p0, p1 = rng.uniform(0, 100, (n, 3)), rng.uniform(0, 100, (n, 3))
    q0 = p0 + rng.normal(0, 25, (n, 3))
    q1 = q0 + rng.normal(0, 5, (n, 3))
    p0[:, 2], q0[:, 2] = np.abs(p0[:, 2]) % 55, np.abs(q0[:, 2]) % 55
    ends = scene.line_of_sight(p0, q0) & scene.line_of_sight(p1, q1)
    clear = scene.swept_line_of_sight(p0, p1, q0, q1)
    s = np.linspace(0, 1, 401)[:, None, None]
    ps, qs = (1 - s) * p0 + s * p1, (1 - s) * q0 + s * q1
    sampled = scene.line_of_sight(ps.reshape(-1, 3), qs.reshape(-1, 3)).reshape(401, n).all(axis=0)
    assert np.all(sampled[clear & ends])  # sound
    both = ends & sampled
    assert both.sum() > 50 and clear[both].mean() > 0.9  # and not needlessly strict
    assert (ends & ~sampled).sum() > 10  # some links are blocked in between


def test_voxels_take_the_value_of_the_prism_holding_their_centre():
    prisms = _prisms()
    scene = _scene(prisms)
    vox = scene.to_voxels(2.0)
    ex, ey, ez = (e[:-1] + 1.0 for e in vox.edges())
    c = np.stack(np.meshgrid(ex, ey, ez, indexing="ij"), axis=-1).reshape(-1, 3)
    want = np.zeros(c.shape[0])
    for pr in prisms:
        inside = pr.contains(c) | (pr.contains(c + np.array([0, 0, 1e-6])) & (pr.z_lo == 0))
        want[inside] = pr.absorption_db_per_m
    assert np.array_equal(vox.absorption_db_per_m.reshape(-1), want)
    assert np.array_equal(vox.obstacle.reshape(-1), want > 0)


def _yaml(buildings=None, no_fly=None):
    data = {"region": REGION, "fly_heights": {"min": 10, "max": 60}}
    if buildings is not None:
        data["buildings"] = buildings
    if no_fly is not None:
        data["no_fly_zones"] = no_fly
    return data


SQUARE = [[10, 10], [20, 10], [20, 20], [10, 20]]


@pytest.mark.parametrize(
    ("building", "key"),
    [
        ({"footprint": [[10, 10], [20, 10]], "height": 10}, "buildings[0].footprint"),
        (
            {"footprint": [[10, 10], [20, 20], [20, 10], [10, 20]], "height": 10},
            "buildings[0].footprint",
        ),  # a bow tie
        ({"footprint": [[10, 10], [20, 10], [30, 10]], "height": 10}, "buildings[0].footprint"),
        (
            {"footprint": [[10, 10], [".nan", 10], [20, 20]], "height": 10},
            "buildings[0].footprint[1][0]",
        ),
        ({"footprint": [[10, 10], [20], [20, 20]], "height": 10}, "buildings[0].footprint[1]"),
        ({"footprint": "square", "height": 10}, "buildings[0].footprint"),
        ({"footprint": SQUARE, "height": 10, "base": 10}, "buildings[0].height"),
        ({"footprint": SQUARE, "height": 70}, "buildings[0].height"),
        ({"footprint": SQUARE, "height": 10, "base": -1}, "buildings[0].base"),
        ({"footprint": SQUARE}, "buildings[0].height"),
        ({"footprint": [[-10, 10], [20, 10], [20, 20]], "height": 10}, "buildings[0].footprint"),
        (
            {"footprint": SQUARE, "height": 10, "holes": [[[30, 30], [35, 30], [35, 35]]]},
            "buildings[0].holes[0]",
        ),
        (
            {"footprint": SQUARE, "height": 10, "holes": [[[12, 12], [14, 12]]]},
            "buildings[0].holes[0]",
        ),
        ({"footprint": SQUARE, "height": 10, "min": [0, 0, 0]}, "buildings[0].min"),
        (
            {"footprint": SQUARE, "height": 10, "absorption_db_per_m": -1},
            "buildings[0].absorption_db_per_m",
        ),
    ],
)
def test_loader_errors_name_the_key(building, key):
    with pytest.raises(ConfigError) as err:
        Scene.from_dict(_yaml([building]))
    assert err.value.field == key, err.value


def test_loader_reads_prisms_in_every_list():
    scene = Scene.from_dict(
        {
            **_yaml(
                [
                    {
                        "name": "court",
                        "footprint": [list(v) for v in COURT],
                        "height": 25,
                        "holes": [[list(v) for v in COURT_HOLE]],
                        "absorption_db_per_m": 2,
                    },
                    {"footprint": [*SQUARE, SQUARE[0]], "height": 20, "base": 5},
                    {"name": "box", "min": [30, 60, 0], "max": [40, 70, 10]},
                ],
                [{"name": "nfz", "footprint": [[60, 60], [90, 60], [75, 90]], "height": 60}],
            ),
            "origin": {"lat": 60.17, "lon": 24.94, "alt": 0.0},
            "default_absorption_db_per_m": 1.0,
        }
    )
    court, square, box = scene.obstacles
    assert isinstance(court, Prism) and court.holes and court.absorption_db_per_m == 2.0
    assert len(square.footprint) == 4 and (square.z_lo, square.z_hi) == (5.0, 20.0)
    assert square.absorption_db_per_m == 1.0 and isinstance(box, Box)
    (nfz,) = scene.no_fly_zones
    assert isinstance(nfz, Prism) and nfz.name == "nfz"
    assert not scene.in_free_space([[75, 70, 30]])[0] and scene.in_free_space([[72, 25, 5]])[0]
    with pytest.raises(ConfigError) as err:
        Scene.from_dict(
            _yaml(no_fly=[{"footprint": SQUARE, "height": 5, "absorption_db_per_m": 1}])
        )
    assert err.value.field == "no_fly_zones[0].absorption_db_per_m"


def test_helsinki_loads_as_prisms_and_absorbs_like_brute_force():
    scene = load_scene("helsinki")
    assert len(scene.obstacles) > 400 and all(isinstance(b, Prism) for b in scene.obstacles)
    assert 1.0 < scene.smallest_feature_m < 10.0
    assert scene.tallest_obstacle_m > 20
    # real OSM footprints (touching, overlapping, noisy): the field max(alpha) sampled
    rng = np.random.default_rng(3)
    n, m = 40, 10000
    p = rng.uniform([0, 0, 0], [1051, 1696, 40], (n, 3))
    q = p + rng.normal(0, 150, (n, 3))
    q[:, 2] = np.clip(q[:, 2], 0, 60)
    tree = shapely.STRtree([b.polygon for b in scene.obstacles])
    t = (np.arange(m) + 0.5) / m
    want = np.zeros(n)
    for i in range(n):
        pts = p[i] + t[:, None] * (q[i] - p[i])
        field = np.zeros(m)
        for j in tree.query(shapely.linestrings([p[i, :2], q[i, :2]])):
            b = scene.obstacles[j]
            z_lo = -1.0 if b.z_lo <= 0 else b.z_lo
            inside = shapely.contains_xy(b.polygon, pts[:, 0], pts[:, 1])
            inside &= (pts[:, 2] > z_lo) & (pts[:, 2] < b.z_hi)
            field = np.maximum(field, np.where(inside, b.absorption_db_per_m, 0.0))
        want[i] = field.mean() * np.linalg.norm(q[i] - p[i])
    assert (want > 0).sum() >= 8
    assert np.allclose(scene.absorption_db(p, q), want, atol=0.1)


def test_plan_on_a_polygon_city_stays_clear_of_every_building():
    prisms = _prisms()
    scene = _scene(prisms, grid=GridSpec(counts=(12, 12, 7)))
    radio = load_radio_profile("paper")
    planner = Planner(scene, radio)
    planner.prepare()
    built = set(vars(scene))  # the scene's solid sets and indexes, built by preparation
    res = planner.plan(PlanRequest(bs=(2, 2, 0), ue=(98, 98, 0), rate_bps=100e6, seed=3))
    assert res.ok, res.message
    assert set(vars(scene)) == built  # the first plan built none of them
    assert len(res.trajectories) == 2
    for tr in res.trajectories:
        t = np.linspace(tr.times[0], tr.times[-1], 20000)
        pos = tr.position_at(t)
        for pr in prisms:
            assert not pr.contains(pos).any(), pr.name
        assert not scene.segments_blocked_flight(pos[:-1], pos[1:]).any()


def test_overlapping_prisms_match_the_max_absorption_field():
    # a cluster of overlapping rotated blocks and Ls of different heights, bases and
    # absorption: the line integral is that of the field max(alpha of the prisms at x)
    rng = np.random.default_rng(11)
    prisms = []
    for i in range(7):
        ring = _rotated_rect(*rng.uniform(35, 65, 2), *rng.uniform(10, 35, 2), rng.uniform(0, 3))
        if i % 3 == 2:
            ring = tuple((x + 0.0, y) for x, y in L_SHAPE)
        base = 0.0 if i % 2 else float(rng.uniform(2, 15))
        prisms.append(
            Prism(
                ring,
                base,
                base + rng.uniform(10, 40),
                name=f"o{i}",
                absorption_db_per_m=float(rng.choice([0.5, 1.0, 2.0])),
            )
        )
    scene = _scene(prisms)
    n, m = 150, 8000
    p = rng.uniform([0, 0, 0], [100, 100, 55], (n, 3))
    q = rng.uniform([0, 0, 0], [100, 100, 55], (n, 3))
    q[:30, :2] = p[:30, :2]
    t = (np.arange(m) + 0.5) / m
    want = np.zeros(n)
    for i in range(n):
        pts = p[i] + t[:, None] * (q[i] - p[i])
        field = np.zeros(m)
        for pr in prisms:
            z_lo = -1.0 if pr.z_lo == 0 else pr.z_lo
            inside = shapely.contains_xy(pr.polygon, pts[:, 0], pts[:, 1])
            inside &= (pts[:, 2] > z_lo) & (pts[:, 2] < pr.z_hi)
            field = np.maximum(field, np.where(inside, pr.absorption_db_per_m, 0.0))
        want[i] = field.mean() * np.linalg.norm(q[i] - p[i])
    got = scene.absorption_db(p, q)
    assert np.allclose(got, want, atol=0.1)
    assert (want > 0).sum() > 40
    assert np.array_equal(~scene.line_of_sight(p, q), got > 0)


def test_ground_draws_keep_their_padding_from_polygon_footprints():
    from prfi_ros.experiments.draws import outside_padded_footprints

    scene = _scene(_prisms()[:1])  # the L
    # (30, 30): 10 m from the notch walls; (30, 24): 4 m from the foot; (26, 26): 6 m
    # from both walls of the notch; (45, 15): 5 m from the east wall (closed); (46, 15): 6 m
    xy = np.array([[30.0, 30.0], [30.0, 24.0], [26.0, 26.0], [45.0, 15.0], [46.0, 15.0]])
    assert outside_padded_footprints(scene, xy, 5.0).tolist() == [True, False, True, False, True]


def test_large_box_scenes_use_the_pieces_index_and_answer_as_boxes(monkeypatch):
    """More than ``BOX_INDEX_MIN_SOLIDS`` boxes go through the convex pieces (spatially
    indexed; preparation linear in the area): the same answers as the box path."""
    from benchmarks.prep_scaling import tile_scene
    from prfi_ros.planning import scene as scene_mod

    rng = np.random.default_rng(11)
    n = 4000
    p = rng.uniform([-5, -5, 0], [305, 305, 60], (n, 3))
    q = rng.uniform([-5, -5, 0], [305, 305, 60], (n, 3))
    p[:500] = (150.0, 150.0, 0.0)  # one BS to many points: the star fans
    pts = rng.uniform([-5, -5, 0], [305, 305, 60], (n, 3))

    def answers(scene):
        return [
            scene.line_of_sight(p, q),
            scene.segments_blocked_flight(p, q),
            scene.in_flight_region(pts),
            scene.in_flight_region(pts, closed_obstacles=True),
            scene.obstacle_index(pts),
        ], scene.absorption_db(p, q)

    indexed = tile_scene(3)  # 81 boxes
    assert len(indexed.obstacles) > scene_mod.BOX_INDEX_MIN_SOLIDS
    got, got_db = answers(indexed)
    assert indexed.los_solids.pieces is not None and indexed.los_solids.lo.shape[0] == 0
    monkeypatch.setattr(scene_mod, "BOX_INDEX_MIN_SOLIDS", 10**9)
    boxes = tile_scene(3)
    want, want_db = answers(boxes)
    assert boxes.los_solids.pieces is None
    for a, b in zip(got, want, strict=True):
        assert np.array_equal(a, b)
    assert 0.1 < got[0].mean() < 0.9 and np.any(got[4] >= 0)
    assert np.allclose(got_db, want_db, atol=1e-9)
