"""Pictures of a live mission: the paths the relays flew while the UE walked, and r_UE(t).

The flown paths are drawn on the top view of :mod:`~prfi_ros.viz.mission_figures` with
the UE's walk and where each replan began; the rate picture marks the requirement, the
achieved T_c and the replans.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from prfi_ros.planning.scene import Scene
from prfi_ros.planning.trajectory import Trajectory
from prfi_ros.viz.mission_figures import _save, top_view_figure


def plot_flown_top_view(
    scene: Scene,
    bs: Sequence[float],
    ue_path: np.ndarray,
    flown: Sequence[Trajectory],
    replan_points: np.ndarray,
    path: str | Path,
    title: str = "",
) -> Path:
    """Top view: buildings, BS, the UE's walk (start to end), each relay's flown path and
    the relays' positions at each replan (PNG)."""
    ue_path = np.asarray(ue_path, dtype=float).reshape(-1, 3)
    fig = top_view_figure(scene, bs, ue_path[-1], flown, title or "Flown paths (live mission)")
    ax = fig.axes[0]
    ax.plot(ue_path[:, 0], ue_path[:, 1], color="goldenrod", lw=2, ls="--", label="UE walk")
    ax.plot(ue_path[0, 0], ue_path[0, 1], "s", color="gold", mec="black", ms=8, label="UE start")
    points = np.asarray(replan_points, dtype=float).reshape(-1, 3)
    if points.size:
        ax.plot(points[:, 0], points[:, 1], "x", color="black", ms=9, mew=2, label="replans")
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0))
    return _save(fig, path)


def plot_live_rate(
    times: Sequence[float],
    rates_bps: Sequence[float],
    required_bps: float,
    replan_times: Sequence[float],
    connection_time_s: float,
    path: str | Path,
    title: str = "",
) -> Path:
    """r_UE(t) at the flown positions, the requirement, the achieved T_c and the replans."""
    fig, ax = plt.subplots(figsize=(9, 5.0))
    ax.plot(np.asarray(times), np.asarray(rates_bps) * 1e-6, color="black", lw=2, label="r_UE")
    ax.axhline(required_bps * 1e-6, color="tab:red", ls="--", label="required r_UE^min")
    for i, t in enumerate(replan_times):
        ax.axvline(t, color="tab:blue", ls=":", lw=1.2, label="replan" if i == 0 else None)
    if np.isfinite(connection_time_s):
        ax.axvline(connection_time_s, color="grey", ls="-.", label=f"T_c {connection_time_s:.1f} s")
    ax.set_xlabel("time since the start (s)")
    ax.set_ylabel("UE rate (Mbit/s)")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0))
    ax.set_title(title or "UE rate at the flown positions (tomographic channel)")
    return _save(fig, path)
