"""Voxel fields and their exact conversion to and from disjoint axis-aligned boxes.

The channel-map node publishes a scene as a 3-D voxel field: an origin (m), a voxel size
(m), dimensions, an absorption value per voxel (dB/m) and obstacle and no-fly masks. A
voxel field is a union of boxes, so :func:`merge_cells` greedily merges runs of equal
voxels (along x, then y, then z) into disjoint boxes; the same slab routine then serves box
scenes and voxel scenes alike, with exact chord lengths and therefore exact line integrals.

>>> import numpy as np
>>> labels = np.zeros((4, 3, 2), dtype=int); labels[1:3, :, 0] = 7
>>> merge_cells(labels, np.arange(5.0), np.arange(4.0), np.arange(3.0))
[((1.0, 0.0, 0.0), (3.0, 3.0, 1.0), 7)]
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from prfi_ros.planning.errors import InvalidMapError


@dataclass(frozen=True)
class VoxelField:
    """A regular 3-D voxel field in the scene's frame.

    ``origin`` is the minimum corner (m) of voxel (0, 0, 0), ``voxel_size`` the edge lengths
    (m) along x, y, z; ``absorption_db_per_m`` is an (nx, ny, nz) float array, ``obstacle``
    and ``no_fly`` are (nx, ny, nz) boolean arrays (obstacles block line of sight and
    flight; no-fly voxels block flight only).
    """

    origin: tuple[float, float, float]
    voxel_size: tuple[float, float, float]
    absorption_db_per_m: np.ndarray
    obstacle: np.ndarray
    no_fly: np.ndarray

    def __post_init__(self) -> None:
        origin = np.asarray(self.origin, dtype=float).reshape(-1)
        size = np.asarray(self.voxel_size, dtype=float).reshape(-1)
        if size.size == 1:
            size = np.repeat(size, 3)
        if origin.size != 3 or not np.all(np.isfinite(origin)):
            raise InvalidMapError("origin", f"origin must be 3 finite metres, got {self.origin}")
        if size.size != 3 or not np.all(np.isfinite(size)) or np.any(size <= 0):
            raise InvalidMapError(
                "voxel_size", f"voxel size must be 3 finite positive metres, got {self.voxel_size}"
            )
        absorption = np.asarray(self.absorption_db_per_m, dtype=float)
        if absorption.ndim != 3 or min(absorption.shape) < 1:
            raise InvalidMapError(
                "absorption_db_per_m",
                f"absorption must be a non-empty (nx, ny, nz) array, got shape {absorption.shape}",
            )
        if not np.all(np.isfinite(absorption)) or np.any(absorption < 0):
            raise InvalidMapError("absorption_db_per_m", "absorption must be finite and >= 0 dB/m")
        masks = {}
        for name in ("obstacle", "no_fly"):
            mask = np.asarray(getattr(self, name))
            if mask.shape != absorption.shape:
                raise InvalidMapError(
                    name, f"{name} mask has shape {mask.shape}, absorption {absorption.shape}"
                )
            masks[name] = mask.astype(bool)
        object.__setattr__(self, "origin", tuple(origin.tolist()))
        object.__setattr__(self, "voxel_size", tuple(size.tolist()))
        object.__setattr__(self, "absorption_db_per_m", absorption)
        object.__setattr__(self, "obstacle", masks["obstacle"])
        object.__setattr__(self, "no_fly", masks["no_fly"])

    @property
    def dims(self) -> tuple[int, int, int]:
        """Number of voxels along x, y and z."""
        return tuple(int(n) for n in self.absorption_db_per_m.shape)  # type: ignore[return-value]

    @property
    def upper(self) -> tuple[float, float, float]:
        """Maximum corner (m) of the field."""
        return tuple(
            o + s * n for o, s, n in zip(self.origin, self.voxel_size, self.dims, strict=True)
        )  # type: ignore[return-value]

    def edges(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Voxel boundary coordinates (m) along x, y and z (n + 1 values each)."""
        return tuple(
            o + s * np.arange(n + 1)
            for o, s, n in zip(self.origin, self.voxel_size, self.dims, strict=True)
        )  # type: ignore[return-value]


def _runs_along_first_axis(labels: np.ndarray) -> np.ndarray:
    """Runs of equal non-zero labels along axis 0: rows of (start, stop, j, k, label)."""
    nx = labels.shape[0]
    rows = np.moveaxis(labels, 0, -1).reshape(-1, nx)  # (ny*nz, nx)
    change = np.ones(rows.shape, dtype=bool)
    change[:, 1:] = rows[:, 1:] != rows[:, :-1]
    r_idx, x_start = np.nonzero(change)
    # the stop of each run is the start of the next run in the same row (or nx)
    x_stop = np.empty_like(x_start)
    x_stop[:-1] = x_start[1:]
    same_row = np.zeros(r_idx.shape, dtype=bool)
    same_row[:-1] = r_idx[1:] == r_idx[:-1]
    x_stop[~same_row] = nx
    lab = rows[r_idx, x_start]
    keep = lab != 0
    ny, nz = labels.shape[1], labels.shape[2]
    j, k = np.divmod(r_idx[keep], nz) if ny * nz else (r_idx[keep], r_idx[keep])
    return np.stack([x_start[keep], x_stop[keep], j, k, lab[keep]], axis=1)


def merge_cells(
    labels: np.ndarray, edges_x: np.ndarray, edges_y: np.ndarray, edges_z: np.ndarray
) -> list[tuple[tuple[float, float, float], tuple[float, float, float], int]]:
    """Merge the non-zero cells of an integer ``labels`` array into disjoint boxes.

    Cell (i, j, k) spans ``[edges_x[i], edges_x[i+1]] × ...``; the grid may be non-uniform.
    Runs of equal labels are merged along x, then equal runs across consecutive y, then
    equal rectangles across consecutive z. Returns ``(lo, hi, label)`` triples that cover
    exactly the non-zero cells, with no overlap.
    """
    labels = np.asarray(labels)
    if labels.ndim != 3 or labels.size == 0:
        return []
    runs = _runs_along_first_axis(labels)  # xs, xe, y, z, lab
    if runs.shape[0] == 0:
        return []
    xs, xe, y, z, lab = runs.T
    # merge along y: same (z, xs, xe, lab), consecutive y
    order = np.lexsort((y, lab, xe, xs, z))
    xs, xe, y, z, lab = xs[order], xe[order], y[order], z[order], lab[order]
    new = np.ones(xs.shape, dtype=bool)
    new[1:] = (
        (z[1:] != z[:-1])
        | (xs[1:] != xs[:-1])
        | (xe[1:] != xe[:-1])
        | (lab[1:] != lab[:-1])
        | (y[1:] != y[:-1] + 1)
    )
    starts = np.nonzero(new)[0]
    ends = np.append(starts[1:], xs.size) - 1
    r_xs, r_xe, r_z, r_lab = xs[starts], xe[starts], z[starts], lab[starts]
    r_ys, r_ye = y[starts], y[ends] + 1
    # merge along z: same (xs, xe, ys, ye, lab), consecutive z
    order = np.lexsort((r_z, r_lab, r_ye, r_ys, r_xe, r_xs))
    r_xs, r_xe, r_ys, r_ye, r_z, r_lab = (a[order] for a in (r_xs, r_xe, r_ys, r_ye, r_z, r_lab))
    new = np.ones(r_xs.shape, dtype=bool)
    new[1:] = (
        (r_xs[1:] != r_xs[:-1])
        | (r_xe[1:] != r_xe[:-1])
        | (r_ys[1:] != r_ys[:-1])
        | (r_ye[1:] != r_ye[:-1])
        | (r_lab[1:] != r_lab[:-1])
        | (r_z[1:] != r_z[:-1] + 1)
    )
    starts = np.nonzero(new)[0]
    ends = np.append(starts[1:], r_xs.size) - 1
    ex, ey, ez = (np.asarray(e, dtype=float) for e in (edges_x, edges_y, edges_z))
    out = []
    for s, e in zip(starts.tolist(), ends.tolist(), strict=True):
        lo = (float(ex[r_xs[s]]), float(ey[r_ys[s]]), float(ez[r_z[s]]))
        hi = (float(ex[r_xe[s]]), float(ey[r_ye[s]]), float(ez[r_z[e] + 1]))
        out.append((lo, hi, int(r_lab[s])))
    return out


def label_values(*fields: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Integer labels (0 where every field is 0) for the distinct value tuples of ``fields``.

    Returns ``(labels, table)`` where ``table[label - 1]`` gives the field values of a label.
    """
    stacked = np.stack([np.asarray(f, dtype=float).reshape(-1) for f in fields], axis=1)
    background = np.all(stacked == 0, axis=1)
    labels = np.zeros(stacked.shape[0], dtype=np.int64)
    if np.any(~background):
        table, inverse = np.unique(stacked[~background], axis=0, return_inverse=True)
        labels[~background] = inverse.reshape(-1) + 1
    else:
        table = np.zeros((0, stacked.shape[1]))
    return labels.reshape(np.shape(fields[0])), table
