"""Monte Carlo draws of the BS and UE positions, as the paper's experiments make them.

Both points lie on the ground (z at the bottom of the region), inside the region and
outside every building footprint padded by ``padding_m`` (5 m in the paper).

* :func:`draw_below_rate` (Figs. 3 and 4): BS and UE uniform; the pair is redrawn until the
  direct BS–UE capacity on ``channel`` is below the required rate, so the relays are needed.
* :func:`draw_at_distance` (Fig. 5): the BS uniform, the UE uniform on the circle of the
  given radius around it (redrawn on the circle until it is inside the region and outside
  the padded footprints); the pair is redrawn while BS and UE are in line of sight
  (no absorption along the link).
* :func:`draw_ground_points`: ``n`` points uniform on the same padded ground, with no
  condition on the link (e.g. to place a BS and a UE on any scene).

Candidates are proposed in batches and the first acceptable one is taken, so a draw
depends only on the generator's state:

>>> import numpy as np
>>> from prfi_ros.planning import TomographicChannel, load_radio_profile, load_scene
>>> channel = TomographicChannel(load_scene("paper_city"), load_radio_profile("paper"))
>>> d = draw_below_rate(np.random.default_rng(7), channel, rate_bps=100e6)
>>> bool(d.direct_rate_bps < 100e6), float(d.bs[2]), float(d.ue[2])
(True, 0.0, 0.0)
>>> d = draw_at_distance(np.random.default_rng(7), channel, distance_m=30.0)
>>> round(float(np.linalg.norm(d.ue - d.bs)), 9), bool(d.absorption_db > 0)
(30.0, True)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import shapely

from prfi_ros.planning import Channel, InvalidArgumentError, Scene
from prfi_ros.planning.prisms import Prism

#: Padding (m) around building footprints where no BS or UE is drawn (the paper's 5 m).
DEFAULT_PADDING_M = 5.0

#: Candidates proposed per batch.
BATCH = 256

#: Batches tried before a draw gives up (the condition is then essentially unsatisfiable).
MAX_BATCHES = 400

#: Angles tried on the circle around one BS before that BS is rejected (Fig. 5 draws).
CIRCLE_TRIES = 64


@dataclass(frozen=True)
class Draw:
    """One Monte Carlo realization: BS and UE positions (m) and their direct link."""

    bs: np.ndarray
    ue: np.ndarray
    direct_rate_bps: float
    absorption_db: float
    batches: int

    @property
    def distance_m(self) -> float:
        """BS–UE distance (m)."""
        return float(np.linalg.norm(self.ue - self.bs))


def outside_padded_footprints(scene: Scene, xy: np.ndarray, padding_m: float) -> np.ndarray:
    """Whether each (N,2) ground point is outside every obstacle footprint grown by padding.

    A point on the padded boundary counts as inside (closed padded boxes; a polygon
    footprint is grown by the padding in every direction).
    """
    xy = np.atleast_2d(np.asarray(xy, dtype=float))
    ok = np.ones(xy.shape[0], dtype=bool)
    pts = None
    for box in scene.obstacles:
        if isinstance(box, Prism):
            pts = shapely.points(xy) if pts is None else pts
            ok &= ~shapely.dwithin(box.polygon, pts, padding_m)
            continue
        inside = (
            (xy[:, 0] >= box.lo[0] - padding_m)
            & (xy[:, 0] <= box.hi[0] + padding_m)
            & (xy[:, 1] >= box.lo[1] - padding_m)
            & (xy[:, 1] <= box.hi[1] + padding_m)
        )
        ok &= ~inside
    return ok


def _in_region_xy(scene: Scene, xy: np.ndarray) -> np.ndarray:
    lo, hi = scene.region_lo, scene.region_hi
    return (xy[:, 0] >= lo[0]) & (xy[:, 0] <= hi[0]) & (xy[:, 1] >= lo[1]) & (xy[:, 1] <= hi[1])


def _ground(scene: Scene, xy: np.ndarray) -> np.ndarray:
    return np.column_stack([xy, np.full(xy.shape[0], scene.region_lo[2])])


def _uniform_ground_points(
    rng: np.random.Generator, scene: Scene, n: int, padding_m: float
) -> np.ndarray:
    """(n, 2) uniform candidates on the region's footprint, NaN where they hit a padding."""
    lo, hi = scene.region_lo, scene.region_hi
    xy = rng.uniform((lo[0], lo[1]), (hi[0], hi[1]), size=(n, 2))
    xy[~outside_padded_footprints(scene, xy, padding_m)] = np.nan
    return xy


def draw_ground_points(
    rng: np.random.Generator,
    scene: Scene,
    n: int,
    padding_m: float = DEFAULT_PADDING_M,
) -> np.ndarray:
    """``n`` ground points (an (n, 3) array, m) uniform on the region's footprint.

    They lie outside every obstacle footprint padded by ``padding_m`` (as the BS and UE
    of :func:`draw_below_rate`), at z at the bottom of the region. Candidates are proposed
    in batches of :data:`BATCH` and kept in order; the draw fails with
    :class:`InvalidArgumentError` on ``padding_m`` when :data:`MAX_BATCHES` batches leave
    fewer than ``n`` points (the padded buildings cover the ground).

    >>> import numpy as np
    >>> from prfi_ros.planning import load_scene
    >>> scene = load_scene("paper_city")
    >>> p = draw_ground_points(np.random.default_rng(0), scene, 4)
    >>> p.shape, bool(np.all(p[:, 2] == 0.0))
    ((4, 3), True)
    >>> bool(outside_padded_footprints(scene, p[:, :2], 5.0).all())
    True
    """
    padding_m = _check_padding(padding_m)
    if int(n) != n or n < 0:
        raise InvalidArgumentError("n", f"the number of points must be an integer >= 0, got {n}")
    n = int(n)
    kept: list[np.ndarray] = []
    have = 0
    for _ in range(MAX_BATCHES):
        if have >= n:
            break
        xy = _uniform_ground_points(rng, scene, BATCH, padding_m)
        xy = xy[~np.isnan(xy[:, 0])][: n - have]
        kept.append(xy)
        have += xy.shape[0]
    if have < n:
        raise InvalidArgumentError(
            "padding_m",
            f"only {have} of {n} ground points outside the buildings padded by {padding_m:g} m "
            f"in {MAX_BATCHES * BATCH} candidates",
        )
    return _ground(scene, np.concatenate(kept) if kept else np.empty((0, 2)))


def _first(
    propose: Callable[[], tuple[np.ndarray, np.ndarray, np.ndarray]], what: str, field: str
) -> tuple[np.ndarray, np.ndarray, int]:
    """Run ``propose`` (-> bs, ue, accepted mask) until some candidate is accepted."""
    for batch in range(1, MAX_BATCHES + 1):
        bs, ue, ok = propose()
        if np.any(ok):
            i = int(np.argmax(ok))
            return bs[i], ue[i], batch
    raise InvalidArgumentError(
        field, f"no {what} found in {MAX_BATCHES * BATCH} candidate BS–UE pairs"
    )


def _check_padding(padding_m: float) -> float:
    padding_m = float(padding_m)
    if not np.isfinite(padding_m) or padding_m < 0:
        raise InvalidArgumentError("padding_m", f"padding must be >= 0 m, got {padding_m}")
    return padding_m


def draw_below_rate(
    rng: np.random.Generator,
    channel: Channel,
    rate_bps: float,
    padding_m: float = DEFAULT_PADDING_M,
) -> Draw:
    """BS and UE uniform on the ground with direct capacity on ``channel`` below ``rate_bps``."""
    scene = channel.scene
    padding_m = _check_padding(padding_m)
    if not np.isfinite(rate_bps) or rate_bps <= 0:
        raise InvalidArgumentError("rate_bps", f"rate must be > 0 bit/s, got {rate_bps}")

    def propose() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        bs_xy = _uniform_ground_points(rng, scene, BATCH, padding_m)
        ue_xy = _uniform_ground_points(rng, scene, BATCH, padding_m)
        ok = ~np.isnan(bs_xy[:, 0]) & ~np.isnan(ue_xy[:, 0])
        bs, ue = _ground(scene, bs_xy), _ground(scene, ue_xy)
        cap = np.full(BATCH, np.inf)
        if np.any(ok):
            cap[ok] = channel.capacity(bs[ok], ue[ok])
        return bs, ue, ok & (cap < rate_bps)

    bs, ue, batches = _first(
        propose, f"pair with direct capacity below {rate_bps:.4g} bit/s", "rate_bps"
    )
    return _finish(channel, bs, ue, batches)


def draw_at_distance(
    rng: np.random.Generator,
    channel: Channel,
    distance_m: float,
    padding_m: float = DEFAULT_PADDING_M,
) -> Draw:
    """BS uniform on the ground, UE on the circle of radius ``distance_m``, not in LOS."""
    scene = channel.scene
    padding_m = _check_padding(padding_m)
    if not np.isfinite(distance_m) or distance_m <= 0:
        raise InvalidArgumentError("distance_m", f"distance must be > 0 m, got {distance_m}")
    from prfi_ros.planning import TomographicChannel

    tomo = TomographicChannel(scene, channel.radio)

    def propose() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        bs_xy = _uniform_ground_points(rng, scene, BATCH, padding_m)
        theta = rng.uniform(0.0, 2.0 * np.pi, size=(BATCH, CIRCLE_TRIES))
        ue_all = bs_xy[:, None, :] + distance_m * np.stack([np.cos(theta), np.sin(theta)], -1)
        flat = ue_all.reshape(-1, 2)
        good = np.zeros(flat.shape[0], dtype=bool)
        finite = ~np.isnan(flat[:, 0])
        good[finite] = _in_region_xy(scene, flat[finite]) & outside_padded_footprints(
            scene, flat[finite], padding_m
        )
        good = good.reshape(BATCH, CIRCLE_TRIES)
        has = good.any(axis=1)
        ue_xy = ue_all[np.arange(BATCH), np.argmax(good, axis=1)]
        bs, ue = _ground(scene, np.nan_to_num(bs_xy)), _ground(scene, ue_xy)
        absorbed = np.zeros(BATCH)
        if np.any(has):
            absorbed[has] = tomo.absorption_db(bs[has], ue[has])
        return bs, ue, has & (absorbed > 0)

    bs, ue, batches = _first(
        propose, f"non-LOS pair {distance_m:g} m apart outside the padded buildings", "distance_m"
    )
    return _finish(channel, bs, ue, batches)


def _finish(channel: Channel, bs: np.ndarray, ue: np.ndarray, batches: int) -> Draw:
    from prfi_ros.planning import TomographicChannel

    tomo = TomographicChannel(channel.scene, channel.radio)
    return Draw(
        bs=np.asarray(bs, dtype=float).copy(),
        ue=np.asarray(ue, dtype=float).copy(),
        direct_rate_bps=float(channel.capacity(bs, ue)[0]),
        absorption_db=float(tomo.absorption_db(bs, ue)[0]),
        batches=batches,
    )
