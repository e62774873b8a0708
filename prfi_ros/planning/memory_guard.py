"""Memory estimates checked before large allocations: refuse with INVALID_CONFIG, not MemoryError.

The planner allocates in proportion to the flight grid (its points, 26-neighbour adjacency
and the per-plan sets) and, per plan, to UAV-1's extended graph. Before either is built
its size is estimated from counts alone, and a :class:`~prfi_ros.planning.errors.ConfigError`
naming the parameter at fault and the estimate is raised when it exceeds the limit
(``PlannerSettings.memory_limit_mb``; by default half the machine's physical memory).

>>> need = grid_bytes(n_all=1152, n_upper=936, cache_mb=256.0, dense_max_points=2000)
>>> round(need / 1e6)
217
>>> try:
...     check_memory("flight_grid", 3e9, "632,039 points", limit_bytes=2e9)
... except ConfigError as err:
...     print(err.field, "|", err.message)
flight_grid | 632,039 points need about 3.0 GB; the limit is 2.0 GB (memory_limit_mb)
"""

from __future__ import annotations

import os

from prfi_ros.planning.errors import ConfigError

#: Peak bytes per enabled grid point: points, index, 26-neighbour adjacency (and its
#: construction), KD-tree, and a plan's BS/UE rows, sets and sparse adjacency. Measured
#: about 2.0 kB per point at the peak of the grid's construction (benchmarks/prep_scaling.py);
#: rounded up.
BYTES_PER_POINT = 3000.0

#: Bytes per point of the full index grid (enabled or not) while the grid is laid out.
BYTES_PER_GRID_SLOT = 100.0

#: Interpreter, numpy, scipy and the scene: what a planner process holds anyway.
BASE_BYTES = 200e6

#: Bytes per edge of UAV-1's extended graph (index arrays, weights, lazy-search state, CSR).
BYTES_PER_EXTENDED_EDGE = 120.0


def physical_memory_bytes() -> float:
    """Physical memory of this machine (bytes), or 8 GB if the OS does not say."""
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return 8e9


def memory_limit_bytes(limit_mb: float | None) -> float:
    """The limit (bytes): ``limit_mb`` MB if given, else half the physical memory."""
    if limit_mb is None:
        return 0.5 * physical_memory_bytes()
    return float(limit_mb) * 1e6


def _gb(n_bytes: float) -> str:
    return f"{n_bytes / 1e9:.1f} GB" if n_bytes >= 1e9 else f"{n_bytes / 1e6:.0f} MB"


def check_memory(field: str, need_bytes: float, what: str, limit_bytes: float) -> None:
    """Raise ConfigError on ``field`` if ``what`` needs more than ``limit_bytes``."""
    if need_bytes > limit_bytes:
        raise ConfigError(
            field,
            f"{what} need about {_gb(need_bytes)}; the limit is {_gb(limit_bytes)} "
            "(memory_limit_mb)",
        )


def grid_bytes(n_all: int, n_upper: int, cache_mb: float, dense_max_points: int) -> float:
    """Peak bytes of preparing and planning on a grid of ``n_all`` slots, ``n_upper`` enabled.

    ``n_upper`` may be an upper bound (e.g. the points between the fly heights); the row
    cache is counted at its bound and a dense grid at its N × N matrix.
    """
    dense = 8.0 * n_upper * n_upper if n_upper <= dense_max_points else 0.0
    return (
        BASE_BYTES
        + BYTES_PER_GRID_SLOT * n_all
        + BYTES_PER_POINT * n_upper
        + min(cache_mb * 1e6, 8.0 * n_upper * n_upper)
        + dense
    )
