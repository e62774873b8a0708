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
from prfi_ros.planning.geometry import boxes_to_arrays, points_in_boxes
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
