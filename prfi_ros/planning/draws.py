"""Random BS/UE draws as in the paper's experiments (see FIELD-NOTES: the paper's setup).

>>> import numpy as np
>>> from prfi_ros.planning.scene_loader import load_scene
>>> scene = load_scene("paper_city")
>>> p = random_ground_points(scene, np.random.default_rng(0), 4, pad_m=5.0)
>>> p.shape, bool(np.all(p[:, 2] == 0.0))
((4, 3), True)
"""

from __future__ import annotations

import numpy as np

from prfi_ros.planning.channels import Channel
from prfi_ros.planning.errors import InvalidArgumentError
from prfi_ros.planning.geometry import boxes_to_arrays, points_in_boxes, segments_blocked
from prfi_ros.planning.scene import Scene


def random_ground_points(
    scene: Scene, rng: np.random.Generator, n: int, pad_m: float = 5.0, max_rounds: int = 1000
) -> np.ndarray:
    """``n`` points uniform on the ground, outside every obstacle footprint padded by ``pad_m``."""
    lo, hi = boxes_to_arrays(scene.obstacles)
    lo2 = lo[:, :2] - pad_m
    hi2 = hi[:, :2] + pad_m
    z = scene.region_lo[2]
    out: list[np.ndarray] = []
    need = n
    for _ in range(max_rounds):
        if need <= 0:
            break
        xy = rng.uniform(scene.region_lo[:2], scene.region_hi[:2], size=(2 * need + 8, 2))
        if lo.shape[0]:
            bad = points_in_boxes(
                np.c_[xy, np.zeros(len(xy))],
                np.c_[lo2, np.full(len(lo2), -1.0)],
                np.c_[hi2, np.full(len(hi2), 1.0)],
                closed=True,
            ).any(axis=1)
            xy = xy[~bad]
        take = xy[:need]
        out.append(np.c_[take, np.full(len(take), z)])
        need -= len(take)
    if need > 0:
        raise InvalidArgumentError("pad_m", "the padded buildings leave no room on the ground")
    return np.vstack(out)


def draw_bs_ue(
    scene: Scene,
    channel: Channel,
    rate_bps: float,
    rng: np.random.Generator,
    pad_m: float = 5.0,
    max_rounds: int = 10_000,
) -> tuple[np.ndarray, np.ndarray]:
    """The paper's Fig. 4 draw: BS and UE on the padded ground, redrawn while c(BS, UE) >= rate."""
    for _ in range(max_rounds):
        bs, ue = random_ground_points(scene, rng, 2, pad_m)
        if float(channel.capacity(bs, ue)[0]) < rate_bps:
            return bs, ue
    raise InvalidArgumentError("rate_bps", "every BS/UE pair already meets the rate directly")


def draw_bs_ue_at_distance(
    scene: Scene,
    channel: Channel,
    distance_m: float,
    rng: np.random.Generator,
    pad_m: float = 5.0,
    max_rounds: int = 10_000,
) -> tuple[np.ndarray, np.ndarray]:
    """The paper's Fig. 5 draw: BS on the padded ground, UE on the circle of ``distance_m``.

    The UE must be inside the region and outside the padded buildings; the pair is redrawn
    while BS and UE have line of sight on ``channel`` (a :class:`FreeSpaceLosChannel`)
    or, for another channel, while its capacity is positive without absorption.
    """
    lo, hi = boxes_to_arrays(scene.obstacles)
    for _ in range(max_rounds):
        bs = random_ground_points(scene, rng, 1, pad_m)[0]
        angle = rng.uniform(0.0, 2.0 * np.pi)
        ue = bs + distance_m * np.array([np.cos(angle), np.sin(angle), 0.0])
        if not scene.in_region(ue)[0]:
            continue
        if lo.shape[0]:
            padded = points_in_boxes(
                ue[None, :],
                np.c_[lo[:, :2] - pad_m, np.full(len(lo), -1.0)],
                np.c_[hi[:, :2] + pad_m, np.full(len(hi), 1.0)],
                closed=True,
            )
            if padded.any():
                continue
        if hasattr(channel, "line_of_sight"):
            in_los = bool(channel.line_of_sight(bs, ue)[0])
        else:
            in_los = not bool(np.any(segments_blocked(bs, ue, *scene.los_block_arrays)))
        if not in_los:
            return bs, ue
    raise InvalidArgumentError("distance_m", f"no BS/UE pair {distance_m} m apart without LOS")
