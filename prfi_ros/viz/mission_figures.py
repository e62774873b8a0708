"""Pictures of one relay mission: a 3-D view, a top view, and rates against time.

Pure matplotlib on the Agg backend (no screen needed); inputs are the planning library's
scene, trajectories and evaluation, so a researcher can draw any plan without ROS. Boxes are
drawn as boxes; polygon prisms (e.g. buildings imported from OpenStreetMap) as their
extruded footprints (walls and roof, holes kept) in 3-D and as filled footprints from above.
Legends sit outside the axes (they never cover data); hop rates that coincide are drawn
with their own widths and dashes and named in a note (:mod:`prfi_ros.viz.overlap`).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import PathPatch, Rectangle
from matplotlib.path import Path as MplPath
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from prfi_ros.planning import Evaluation, Scene, Trajectory
from prfi_ros.planning.geometry import Box
from prfi_ros.viz.overlap import coincidence_note, coinciding_groups, legend_below, style_of
from prfi_ros.viz.prism_mesh import footprint_rings, solid_footprint, solid_triangles

#: Above this many solids the top view labels no heights (they would cover the map).
MAX_HEIGHT_LABELS = 40

#: One colour per UAV (UAV-1 first), then repeating.
UAV_COLOURS = ("tab:green", "tab:orange", "tab:purple", "tab:brown", "tab:pink", "tab:cyan")


def _colour(k: int) -> str:
    return UAV_COLOURS[k % len(UAV_COLOURS)]


def _box_faces(lo: Sequence[float], hi: Sequence[float]) -> list[list[tuple[float, ...]]]:
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    corners = [(x, y, z) for z in (z0, z1) for y in (y0, y1) for x in (x0, x1)]
    faces = ((0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5))
    return [[corners[i] for i in face] for face in faces]


def _boxes(solids: Sequence) -> list[Box]:
    return [s for s in solids if isinstance(s, Box)]


def _prisms(solids: Sequence) -> list:
    """The solids that are polygon prisms (not boxes)."""
    return [s for s in solids if not isinstance(s, Box)]


def _prism_mesh(scene: Scene, solids: Sequence) -> np.ndarray:
    """Triangles (T, 3, 3) m of the prisms among ``solids``, clipped to the region's z."""
    meshes = [solid_triangles(s) for s in _prisms(solids)]
    if not meshes:
        return np.zeros((0, 3, 3))
    mesh = np.concatenate(meshes)
    mesh[:, :, 2] = np.clip(mesh[:, :, 2], scene.region_lo[2], scene.region_hi[2])
    return mesh


def _footprint_patch(solid: object, **style: object) -> PathPatch:
    """A filled footprint with its holes (top view)."""
    vertices, codes = [], []
    for ring in footprint_rings(solid_footprint(solid)):
        vertices += [*ring.tolist(), ring[0].tolist()]
        codes += [MplPath.MOVETO] + [MplPath.LINETO] * (len(ring) - 1) + [MplPath.CLOSEPOLY]
    return PathPatch(MplPath(vertices, codes), **style)


def _ground_clip(scene: Scene, lo: Sequence[float], hi: Sequence[float]) -> tuple[list, list]:
    """Box corners clipped to the region (obstacles may extend below the ground)."""
    rlo, rhi = scene.region_lo, scene.region_hi
    return (
        [max(a, r) for a, r in zip(lo, rlo, strict=True)],
        [min(b, r) for b, r in zip(hi, rhi, strict=True)],
    )


def plot_3d_view(
    scene: Scene,
    bs: Sequence[float],
    ue: Sequence[float],
    trajectories: Sequence[Trajectory],
    path: str | Path,
    title: str = "",
) -> Path:
    """Save a 3-D view of buildings, no-fly zones, BS, UE and every UAV's trajectory (PNG)."""
    return _save(view_3d_figure(scene, bs, ue, trajectories, title), path)


def view_3d_figure(
    scene: Scene,
    bs: Sequence[float],
    ue: Sequence[float],
    trajectories: Sequence[Trajectory],
    title: str = "",
) -> plt.Figure:
    """The figure :func:`plot_3d_view` saves."""
    fig = plt.figure(figsize=(9, 7.5))
    ax = fig.add_subplot(projection="3d")
    for box in _boxes(scene.obstacles):
        lo, hi = _ground_clip(scene, box.lo, box.hi)
        ax.add_collection3d(
            Poly3DCollection(
                _box_faces(lo, hi), facecolor="tab:red", edgecolor="darkred", alpha=0.25
            )
        )
    for box in _boxes(scene.no_fly_zones):
        lo, hi = _ground_clip(scene, box.lo, box.hi)
        ax.add_collection3d(
            Poly3DCollection(_box_faces(lo, hi), facecolor="tab:blue", edgecolor="navy", alpha=0.1)
        )
    for solids, face, edge, alpha in (
        (scene.obstacles, "tab:red", "darkred", 0.35),
        (scene.no_fly_zones, "tab:blue", "navy", 0.1),
    ):
        mesh = _prism_mesh(scene, solids)
        if len(mesh):
            ax.add_collection3d(
                Poly3DCollection(mesh, facecolor=face, edgecolor=edge, linewidths=0.1, alpha=alpha)
            )
    extent = np.asarray(scene.region_hi) - np.asarray(scene.region_lo)
    if max(extent[:2]) > 4 * extent[2]:  # a district: keep x and y true to scale
        ax.set_box_aspect((extent[0], extent[1], max(extent[2], 0.25 * max(extent[:2]))))
    for k, traj in enumerate(trajectories):
        p = np.asarray(traj.positions)
        ax.plot(p[:, 0], p[:, 1], p[:, 2], color=_colour(k), lw=2, label=f"UAV-{k + 1}")
        ax.scatter(*p[-1], color=_colour(k), s=50, marker="o", edgecolor="black")
    ax.scatter(*bs, color="black", marker="^", s=90, label="BS")
    ax.scatter(*ue, color="gold", marker="*", s=200, edgecolor="black", label="UE")
    ax.set_xlim(scene.region_lo[0], scene.region_hi[0])
    ax.set_ylim(scene.region_lo[1], scene.region_hi[1])
    ax.set_zlim(scene.region_lo[2], scene.region_hi[2])
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    ax.set_zlabel("z up (m)")
    ax.view_init(elev=28, azim=-60)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 0.95))  # beside the axes, off the data
    ax.set_title(title or f"Relay trajectories: {scene.name}")
    _attribute(fig, scene)
    return fig


def plot_top_view(
    scene: Scene,
    bs: Sequence[float],
    ue: Sequence[float],
    trajectories: Sequence[Trajectory],
    path: str | Path,
    title: str = "",
) -> Path:
    """Save a top view (x-y) with buildings, no-fly zones, BS, UE and trajectories (PNG)."""
    return _save(top_view_figure(scene, bs, ue, trajectories, title), path)


def top_view_figure(
    scene: Scene,
    bs: Sequence[float],
    ue: Sequence[float],
    trajectories: Sequence[Trajectory],
    title: str = "",
) -> plt.Figure:
    """The figure :func:`plot_top_view` saves."""
    fig, ax = plt.subplots(figsize=(7.5, 7.5))
    label = len(scene.obstacles) <= MAX_HEIGHT_LABELS
    for box in _boxes(scene.obstacles):
        lo, hi = _ground_clip(scene, box.lo, box.hi)
        ax.add_patch(
            Rectangle(
                (lo[0], lo[1]), hi[0] - lo[0], hi[1] - lo[1], fc="tab:red", ec="darkred", alpha=0.3
            )
        )
        if label:
            x, y = (lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2
            ax.text(x, y, f"{hi[2]:.0f} m", ha="center", fontsize=7)
    for solid in _prisms(scene.obstacles):
        ax.add_patch(_footprint_patch(solid, fc="tab:red", ec="darkred", alpha=0.3, lw=0.5))
        if label:
            at = solid_footprint(solid).representative_point()
            ax.text(at.x, at.y, f"{solid.hi[2]:.0f} m", ha="center", fontsize=7)
    for solid in _prisms(scene.no_fly_zones):
        ax.add_patch(
            _footprint_patch(solid, fc="tab:blue", ec="navy", alpha=0.15, hatch="//", lw=0.5)
        )
    for box in _boxes(scene.no_fly_zones):
        lo, hi = _ground_clip(scene, box.lo, box.hi)
        ax.add_patch(
            Rectangle(
                (lo[0], lo[1]),
                hi[0] - lo[0],
                hi[1] - lo[1],
                fc="tab:blue",
                ec="navy",
                alpha=0.15,
                hatch="//",
            )
        )
    for k, traj in enumerate(trajectories):
        p = np.asarray(traj.positions)
        ax.plot(p[:, 0], p[:, 1], color=_colour(k), lw=2, label=f"UAV-{k + 1}")
        ax.plot(p[-1, 0], p[-1, 1], "o", color=_colour(k), mec="black", ms=8)
    ax.plot(bs[0], bs[1], "^", color="black", ms=11, label="BS")
    ax.plot(ue[0], ue[1], "*", color="gold", mec="black", ms=16, label="UE")
    ax.set_xlim(scene.region_lo[0], scene.region_hi[0])
    ax.set_ylim(scene.region_lo[1], scene.region_hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0))  # beside the axes, off the data
    heights = " (labels: building heights)" if label else ""
    ax.set_title(title or f"Top view: {scene.name}{heights}")
    _attribute(fig, scene)
    return fig


def rates_figure(evaluation: Evaluation, rate_bps: float, title: str = "") -> plt.Figure:
    """The UE rate and each hop's rate r_k(t) against time, the required rate marked.

    Hop rates are drawn first-widest with their own dashes, so one lying on another (the
    demo's r_1 and r_2, both hops of the same length) stays visible; a note names them.
    """
    fig, ax = plt.subplots(figsize=(9, 5.4))
    t = evaluation.times
    mbps = 1e-6
    hops = evaluation.relay_rates_bps.shape[1]
    curves = {f"r_{k + 1}": (t, evaluation.relay_rates_bps[:, k] * mbps) for k in range(hops)}
    for k, (label, (_, rate)) in enumerate(curves.items()):
        ax.plot(t, rate, color=_colour(k), label=label, **style_of(k, hops, base_width=1.5))
    ax.plot(t, evaluation.ue_rate_bps * mbps, color="black", lw=2.5, label="r_UE")
    ax.axhline(rate_bps * mbps, color="tab:red", ls="--", label="required r_UE^min")
    if np.isfinite(evaluation.connection_time_s):
        ax.axvline(evaluation.connection_time_s, color="grey", ls=":")
        ax.annotate(
            f"T_c = {evaluation.connection_time_s:.1f} s",
            (evaluation.connection_time_s, rate_bps * mbps),
            textcoords="offset points",
            xytext=(6, 8),
        )
    note = coincidence_note(coinciding_groups(curves, rtol=0.02), " (one drawn over the other)")
    if note:
        ax.text(0.99, 0.98, note, transform=ax.transAxes, ha="right", va="top", fontsize=8)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("rate (Mbit/s)")
    ax.set_ylim(bottom=0, top=ax.get_ylim()[1] * (1.12 if note else 1.0))
    ax.grid(alpha=0.3)
    legend_below(ax, ncol=hops + 2)
    ax.set_title(title or "Rates along the trajectory (tomographic channel)")
    return fig


def plot_rates(
    evaluation: Evaluation,
    rate_bps: float,
    path: str | Path,
    title: str = "",
) -> Path:
    """Save :func:`rates_figure` as a PNG."""
    return _save(rates_figure(evaluation, rate_bps, title), path)


def _attribute(fig: plt.Figure, scene: Scene) -> None:
    """Credit the map data where the scene came from OpenStreetMap (ODbL)."""
    if "OpenStreetMap" in scene.description:
        fig.text(
            0.99,
            0.01,
            "Map data © OpenStreetMap contributors (ODbL)",
            ha="right",
            fontsize=7,
            color="0.3",
        )


def _save(fig: plt.Figure, path: str | Path) -> Path:
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out, dpi=110, bbox_inches="tight")  # keeps the legends outside the axes
    plt.close(fig)
    return out
