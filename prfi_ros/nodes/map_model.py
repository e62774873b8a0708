"""The channel map a channel_map_node serves: a scene rasterised to voxels, plus a radio profile.

No ROS here: the node wraps this model, and tests can drive it directly. A box scene is
rasterised: the voxel field is the single source of truth once loaded; live updates (a
collapsed building) change voxels, and the planning view of the scene is rebuilt from them,
exactly as a planner rebuilds it from the published ``ChannelMap``. A scene with polygon
prisms (e.g. imported from OpenStreetMap) is an *exact* map: no voxels (they would be huge
and lossy); the solids themselves are published, and live updates change whole solids.

By default the voxel size is the largest one that puts every box face on a voxel boundary,
so the rasterisation is exact (the planner sees the same geometry as the YAML file):

>>> from prfi_ros.planning.scene_loader import load_scene
>>> aligned_voxel_size(load_scene("paper_city"))
(5.0, 5.0, 10.0)
>>> model = ChannelMapModel.load("paper_city", "paper")
>>> model.voxels.dims, len(model.scene.obstacles)
((20, 20, 7), 9)
>>> model.set_absorption((40, 40, 0), (50, 50, 40), 0.0, obstacle=False)  # collapse b11
16
>>> len(model.scene.obstacles)
8
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TypeVar

import numpy as np

from prfi_ros.planning.errors import ConfigError, InvalidArgumentError
from prfi_ros.planning.geometry import Box
from prfi_ros.planning.radio import RadioProfile, load_radio_profile
from prfi_ros.planning.scene import Scene
from prfi_ros.planning.scene_loader import load_scene
from prfi_ros.planning.voxels import VoxelField

T = TypeVar("T")

#: Resolution (m) of the automatic voxel size: box coordinates are rounded to it.
ALIGNMENT_RESOLUTION_M = 0.01

#: Default cap on the number of voxels of a published map (9 bytes each on the wire).
DEFAULT_MAX_VOXELS = 1_000_000


def has_prisms(scene: Scene) -> bool:
    """Whether any obstacle, absorber or no-fly zone of ``scene`` is not a box."""
    solids = scene.obstacles + scene.absorbers + scene.no_fly_zones
    return any(not isinstance(s, Box) for s in solids)


def aligned_voxel_size(
    scene: Scene, resolution_m: float = ALIGNMENT_RESOLUTION_M
) -> tuple[float, float, float]:
    """Largest voxel edge (m) per axis that puts every box face on a voxel boundary.

    It is the greatest common divisor of the region's extent and of every obstacle,
    absorber and no-fly face coordinate (relative to the region's minimum corner), each
    rounded to ``resolution_m``.
    """
    lo = np.asarray(scene.region_lo)
    hi = np.asarray(scene.region_hi)
    boxes = scene.obstacles + scene.absorbers + scene.no_fly_zones
    sizes = []
    for a in range(3):
        values = [hi[a] - lo[a]]
        for box in boxes:
            values += [box.lo[a] - lo[a], box.hi[a] - lo[a]]
        ticks = np.rint(np.clip(values, 0.0, None) / resolution_m).astype(np.int64)
        ticks = ticks[ticks > 0]
        sizes.append(float(np.gcd.reduce(ticks)) * resolution_m)
    return tuple(round(s, 9) for s in sizes)  # type: ignore[return-value]


def _misaligned_faces(scene: Scene, size: np.ndarray) -> int:
    lo = np.asarray(scene.region_lo)
    count = 0
    for box in scene.obstacles + scene.absorbers + scene.no_fly_zones:
        for corner in (box.lo, box.hi):
            steps = (np.asarray(corner) - lo) / size
            count += int(np.sum(np.abs(steps - np.rint(steps)) > 1e-6))
    return count


def resolve_voxel_size(
    scene: Scene, voxel_size_m: float, max_voxels: int = DEFAULT_MAX_VOXELS
) -> tuple[float, float, float]:
    """The voxel edges (m) to rasterise ``scene`` with; :class:`ConfigError` names the key.

    ``voxel_size_m`` 0 selects :func:`aligned_voxel_size`; a positive value is used on every
    axis and must divide the region's extent. The map must not exceed ``max_voxels``.
    """
    if isinstance(voxel_size_m, bool) or not np.isfinite(voxel_size_m) or voxel_size_m < 0:
        raise ConfigError("voxel_size_m", f"must be 0 (automatic) or > 0 m, got {voxel_size_m!r}")
    extent = np.asarray(scene.region_hi) - np.asarray(scene.region_lo)
    if voxel_size_m == 0:
        size = np.asarray(aligned_voxel_size(scene))
    else:
        size = np.full(3, float(voxel_size_m))
        steps = extent / size
        if np.any(np.abs(steps - np.rint(steps)) > 1e-6):
            raise ConfigError(
                "voxel_size_m",
                f"{voxel_size_m} m does not divide the region extent {tuple(extent.tolist())} m",
            )
    n = int(np.prod(np.rint(extent / size)))
    if n > max_voxels:
        raise ConfigError(
            "voxel_size_m",
            f"voxels of {tuple(size.tolist())} m give {n} voxels, more than max_voxels "
            f"({max_voxels}); choose a larger voxel_size_m",
        )
    return tuple(float(s) for s in size)  # type: ignore[return-value]


def _load_as(key: str, source: str | Path, loader: Callable[[str | Path], T]) -> T:
    """``loader(source)``; any failure (a binary file too) is a ConfigError naming ``key``.

    The message keeps the file's own key when the loader names one (``fly_heights.max``).
    """
    try:
        return loader(source)
    except ConfigError as err:
        inner = f"{err.field}: " if err.field and err.field != str(source) else ""
        raise ConfigError(key, f"{source}: {inner}{err.message}") from err
    except Exception as exc:  # unreadable, not text, ...: still a bad value of this key
        raise ConfigError(key, f"{source}: cannot be loaded: {exc}") from exc


class ChannelMapModel:
    """A voxelised (or, with prisms, exact) scene and its radio profile, with live updates.

    ``scene`` is the planning view (what a planner receiving this map plans on): rebuilt from
    the voxels, or for an exact map (``exact``) the scene itself with its updates;
    ``base_scene`` is the scene as loaded. An exact map has no ``voxels`` (None) and ignores
    ``voxel_size_m``.
    """

    def __init__(
        self,
        scene: Scene,
        radio: RadioProfile,
        voxel_size_m: float = 0.0,
        max_voxels: int = DEFAULT_MAX_VOXELS,
        source: str = "",
        radio_source: str = "",
    ) -> None:
        self.base_scene = scene
        self.radio = radio
        self.source = source
        self.radio_source = radio_source
        #: True for a scene with polygon prisms: published as its solids, without voxels
        self.exact = has_prisms(scene)
        self._scene: Scene | None = scene if self.exact else None
        self.voxel_size: tuple[float, float, float] | None = None
        self.voxels: VoxelField | None = None
        #: box faces that do not lie on a voxel boundary (0: the rasterisation is exact)
        self.misaligned_faces = 0
        if not self.exact:
            self.voxel_size = resolve_voxel_size(scene, voxel_size_m, max_voxels)
            self.voxels = scene.to_voxels(self.voxel_size)
            self.misaligned_faces = _misaligned_faces(scene, np.asarray(self.voxel_size))

    @classmethod
    def load(
        cls,
        scene_file: str | Path,
        radio_profile: str | Path,
        voxel_size_m: float = 0.0,
        max_voxels: int = DEFAULT_MAX_VOXELS,
    ) -> ChannelMapModel:
        """Load a scene YAML (or bundled name) and a radio profile; errors name the key."""
        if not str(scene_file):
            raise ConfigError("scene_file", "required: a scene YAML path or a bundled name")
        if not str(radio_profile):
            raise ConfigError("radio_profile", "required: a radio YAML path or a bundled name")
        scene = _load_as("scene_file", scene_file, load_scene)
        radio = _load_as("radio_profile", radio_profile, load_radio_profile)
        return cls(
            scene,
            radio,
            voxel_size_m,
            max_voxels,
            source=str(scene_file),
            radio_source=str(radio_profile),
        )

    @property
    def scene(self) -> Scene:
        """The scene rebuilt from the voxel field, or the exact scene (what planners see)."""
        if self._scene is None:
            assert self.voxels is not None
            base = self.base_scene
            self._scene = Scene.from_voxels(
                self.voxels,
                base.min_fly_height,
                base.max_fly_height,
                grid=base.grid,
                name=base.name,
                frame=base.frame,
                region_lo=base.region_lo,
                region_hi=base.region_hi,
                origin=base.origin,
            )
        return self._scene

    def voxel_centres(self) -> list[np.ndarray]:
        """Voxel centre coordinates (m) along x, y and z (a voxel map only)."""
        assert self.voxels is not None
        return [
            o + s * (np.arange(n) + 0.5)
            for o, s, n in zip(
                self.voxels.origin, self.voxels.voxel_size, self.voxels.dims, strict=True
            )
        ]

    def set_absorption(
        self,
        lo: Sequence[float],
        hi: Sequence[float],
        absorption_db_per_m: float,
        obstacle: bool,
    ) -> int:
        """Set every voxel whose centre lies in the closed box lo..hi (m); return the count changed.

        The voxels get ``absorption_db_per_m`` (dB/m, >= 0) and become obstacles or stop
        being obstacles. On an exact map the same applies to whole solids: every obstacle or
        absorber whose bounding box lies in lo..hi (see :meth:`_set_solids`), and the count
        is of solids. :class:`InvalidArgumentError` (field ``region`` or
        ``absorption_db_per_m``) for an empty box, one holding no voxel centre (no solid), or
        a bad value.
        """
        lo_a = np.asarray(lo, dtype=float).reshape(-1)
        hi_a = np.asarray(hi, dtype=float).reshape(-1)
        if lo_a.size != 3 or hi_a.size != 3 or not np.all(np.isfinite(np.r_[lo_a, hi_a])):
            raise InvalidArgumentError("region", "region min and max must be 3 finite metres each")
        if np.any(lo_a >= hi_a):
            raise InvalidArgumentError(
                "region", f"region is empty: min {lo_a.tolist()} must be below max {hi_a.tolist()}"
            )
        alpha = float(absorption_db_per_m)
        if not np.isfinite(alpha) or alpha < 0:
            raise InvalidArgumentError(
                "absorption_db_per_m", f"must be finite and >= 0 dB/m, got {absorption_db_per_m}"
            )
        if self.exact:
            return self._set_solids(lo_a, hi_a, alpha, obstacle)
        slices = []
        for a, centres in enumerate(self.voxel_centres()):
            idx = np.nonzero((centres >= lo_a[a]) & (centres <= hi_a[a]))[0]
            if idx.size == 0:
                raise InvalidArgumentError(
                    "region",
                    f"region {lo_a.tolist()}..{hi_a.tolist()} m holds no voxel centre of the "
                    f"map {list(self.voxels.origin)}..{list(self.voxels.upper)} m",
                )
            slices.append(slice(int(idx[0]), int(idx[-1]) + 1))
        sl = tuple(slices)
        absorption = self.voxels.absorption_db_per_m.copy()
        obstacles = self.voxels.obstacle.copy()
        changed = (absorption[sl] != alpha) | (obstacles[sl] != bool(obstacle))
        count = int(changed.sum())
        if count:
            absorption[sl] = alpha
            obstacles[sl] = bool(obstacle)
            v = self.voxels
            assert v is not None
            self.voxels = VoxelField(v.origin, v.voxel_size, absorption, obstacles, v.no_fly)
            self._scene = None
        return count

    def _set_solids(self, lo: np.ndarray, hi: np.ndarray, alpha: float, obstacle: bool) -> int:
        """Exact map: obstacles and absorbers inside lo..hi get ``alpha`` and the obstacle flag.

        A solid is inside when its bounding box lies in the closed box (so a box around a
        building selects it, not its neighbours). It moves between obstacles and absorbers
        as ``obstacle`` says and keeps its footprint. Returns how many solids changed.
        """
        scene = self.scene
        kept: dict[bool, list] = {True: [], False: []}
        selected = changed = 0
        for is_obstacle, solids in ((True, scene.obstacles), (False, scene.absorbers)):
            for solid in solids:
                inside = np.all(np.asarray(solid.lo) >= lo) and np.all(np.asarray(solid.hi) <= hi)
                if not inside:
                    kept[is_obstacle].append(solid)
                    continue
                selected += 1
                if solid.absorption_db_per_m != alpha or is_obstacle != bool(obstacle):
                    changed += 1
                    solid = dataclasses.replace(solid, absorption_db_per_m=alpha)
                kept[bool(obstacle)].append(solid)
        if not selected:
            raise InvalidArgumentError(
                "region",
                f"region {lo.tolist()}..{hi.tolist()} m holds no whole building or absorber "
                f"of the exact map {scene.name} (its box must contain the solid's bounding box)",
            )
        if changed:
            self._scene = dataclasses.replace(
                scene, obstacles=tuple(kept[True]), absorbers=tuple(kept[False])
            )
        return changed
