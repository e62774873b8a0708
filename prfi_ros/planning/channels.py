"""Channel models c(q, q'), vectorised over arrays of point pairs (bit/s).

* :class:`FreeSpaceLosChannel`: free-space capacity when the segment crosses no obstacle
  and no absorbing region, 0 otherwise (what PRFI assumes in the paper). It is never above
  the tomographic capacity, so a plan valid on it is valid on the tomographic channel.
* :class:`TomographicChannel`: free-space loss plus the exact line integral of the
  absorption field (dB/m) along the segment (what the paper evaluates with).

Both take (N,3) arrays (a (3,) point broadcasts) and return an (N,) array:

>>> from prfi_ros.planning.scene import Scene
>>> from prfi_ros.planning.radio import RadioProfile
>>> scene = Scene.from_dict({"region": {"min": [0, 0, 0], "max": [100, 100, 70]},
...     "fly_heights": {"min": 10, "max": 70},
...     "buildings": [{"min": [40, 0, 0], "max": [50, 100, 40], "absorption_db_per_m": 1.0}]})
>>> radio = RadioProfile(6e9, 20e6, 17.0, 12.0, 12.0, -67.0)
>>> p, q = [[0.0, 50.0, 20.0]], [[100.0, 50.0, 20.0]]
>>> float(FreeSpaceLosChannel(scene, radio).capacity(p, q)[0])
0.0
>>> tomo = TomographicChannel(scene, radio)
>>> round(float(tomo.absorption_db(p, q)[0]), 9)
10.0
>>> round(float(tomo.capacity(p, q)[0]) / 1e6, 1)  # 20 dB at 100 m, minus 10 dB
69.1
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from prfi_ros.planning.errors import InvalidArgumentError
from prfi_ros.planning.radio import RadioProfile
from prfi_ros.planning.scene import Scene

#: Names accepted by :func:`make_channel`.
CHANNEL_NAMES = ("los", "tomographic")


@runtime_checkable
class Channel(Protocol):
    """A capacity model: ``capacity(p, q)`` in bit/s for (N,3) arrays of endpoints."""

    name: str
    scene: Scene
    radio: RadioProfile

    def capacity(self, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Capacity (bit/s) of each link p[i]–q[i]."""
        ...


def _pairs(p: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    p = np.atleast_2d(np.asarray(p, dtype=float))
    q = np.atleast_2d(np.asarray(q, dtype=float))
    return np.broadcast_arrays(p, q)


class FreeSpaceLosChannel:
    """Free-space capacity if the link has line of sight (crosses no obstacle), else 0."""

    name = "los"

    def __init__(self, scene: Scene, radio: RadioProfile) -> None:
        self.scene = scene
        self.radio = radio

    def line_of_sight(self, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Whether each segment p[i]–q[i] avoids every obstacle and absorber interior."""
        p, q = _pairs(p, q)
        return self.scene.line_of_sight(p, q)

    def capacity(self, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Capacity (bit/s): free space with line of sight, 0 without."""
        p, q = _pairs(p, q)
        c = self.radio.capacity_bps(np.linalg.norm(q - p, axis=1))
        return np.where(self.line_of_sight(p, q), c, 0.0)


class TomographicChannel:
    """Free-space loss plus the line integral of absorption (dB/m) along the link."""

    name = "tomographic"

    def __init__(self, scene: Scene, radio: RadioProfile) -> None:
        self.scene = scene
        self.radio = radio

    def absorption_db(self, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Total absorption (dB) along each segment: Σ_solids dB/m × chord length (m)."""
        p, q = _pairs(p, q)
        return self.scene.absorption_db(p, q)

    def capacity(self, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Capacity (bit/s) with free-space loss and absorption."""
        p, q = _pairs(p, q)
        d = np.linalg.norm(q - p, axis=1)
        return self.radio.capacity_bps(d, self.absorption_db(p, q))


def make_channel(name: str, scene: Scene, radio: RadioProfile) -> Channel:
    """The channel called ``name`` (``"los"`` or ``"tomographic"``) on ``scene``."""
    if name == "los":
        return FreeSpaceLosChannel(scene, radio)
    if name == "tomographic":
        return TomographicChannel(scene, radio)
    raise InvalidArgumentError("channel", f"unknown channel {name!r}; use one of {CHANNEL_NAMES}")
