"""Mission pictures of a polygon-prism scene: footprints (holes open) and extruded prisms drawn."""

from __future__ import annotations

import matplotlib.image as mpimg
import numpy as np

from prfi_ros.planning import Trajectory
from prfi_ros.planning.scene_loader import scene_from_mapping
from prfi_ros.viz.mission_figures import plot_3d_view, plot_top_view

SCENE = {
    "name": "yard",
    "description": "map data © OpenStreetMap contributors",
    "region": {"min": [0, 0, 0], "max": [100, 100, 70]},
    "fly_heights": {"min": 10, "max": 70},
    "buildings": [
        {
            "name": "block",
            "footprint": [[20, 20], [80, 20], [80, 80], [20, 80]],
            "holes": [[[40, 40], [40, 60], [60, 60], [60, 40]]],
            "height": 30,
        }
    ],
}


def _pixel(image: np.ndarray, ax_box, x: float, y: float) -> np.ndarray:
    """The RGB of data point (x, y) on a top view whose axes span [0, 100]² in ``ax_box``."""
    (x0, y0), (x1, y1) = ax_box
    h = image.shape[0]
    col = int(x0 + (x1 - x0) * x / 100.0)
    row = int(h - (y0 + (y1 - y0) * y / 100.0))
    return image[row, col, :3]


def test_top_view_fills_the_footprint_and_leaves_the_courtyard_open(tmp_path):
    scene = scene_from_mapping(SCENE)
    traj = [Trajectory(times=np.array([0.0, 10.0]), positions=np.array([[5, 5, 0], [5, 95, 40]]))]
    path = plot_top_view(scene, (5, 5, 0), (95, 95, 0), traj, tmp_path / "top.png", "t")
    image = mpimg.imread(path)
    box = _axes_box(image)
    wall, yard = _pixel(image, box, 30, 30), _pixel(image, box, 50, 50)
    assert wall[0] > wall[2] + 0.1, wall  # reddish: the building
    assert np.all(yard > 0.9), yard  # white: the courtyard is open
    assert plot_3d_view(scene, (5, 5, 0), (95, 95, 0), traj, tmp_path / "3d.png").stat().st_size


def _axes_box(image: np.ndarray) -> tuple[tuple[int, int], tuple[int, int]]:
    """Pixel corners of the axes frame (the dark square border) of a top view."""
    dark = np.all(image[:, :, :3] < 0.2, axis=2)
    rows = np.nonzero(dark.sum(axis=1) > image.shape[1] * 0.4)[0]
    cols = np.nonzero(dark.sum(axis=0) > image.shape[0] * 0.4)[0]
    h = image.shape[0]
    return (int(cols.min()), int(h - rows.max())), (int(cols.max()), int(h - rows.min()))
