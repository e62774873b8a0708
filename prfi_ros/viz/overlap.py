"""Curves that coincide, and legends that stay off the data (matplotlib helpers).

Two curves that lie on each other hide the one drawn first (r_1 under r_2 in the demo's
rates, the benchmarks' zero failure probability in Fig. 5). The figures therefore

- draw each curve of a set a little thinner, with its own dashes (and markers where there
  are markers, hollow and a little smaller each), so one on top of another leaves the one
  below visible around it;
- name the curves that coincide everywhere in a note (:func:`coincidence_note`);
- put the legend outside the axes (:func:`legend_below`), where it cannot cover data.

>>> x = np.arange(5.0)
>>> coinciding_groups({"a": (x, x), "b": (x, x * 1.001), "c": (x, x + 3)})
[['a', 'b']]
"""

from __future__ import annotations

import textwrap
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

#: Line styles in draw order: a curve drawn over another one shows the one below.
DASHES: tuple[Any, ...] = ("-", (0, (5, 2)), (0, (1, 1.5)), (0, (6, 2, 1, 2)), (0, (2, 3)))


def style_of(index: int, count: int, base_width: float = 1.6) -> dict[str, Any]:
    """Line width and dashes of the ``index``-th of ``count`` curves (first drawn widest)."""
    width = base_width * (1.0 + 0.9 * (count - 1 - index) / max(count - 1, 1))
    return {"linewidth": width, "linestyle": DASHES[index % len(DASHES)]}


def marker_size(index: int, count: int, base: float = 5.0) -> float:
    """Marker size of the ``index``-th of ``count`` curves: first drawn largest, so hollow
    markers at the same point nest instead of hiding each other."""
    return base * (1.0 + 0.7 * (count - 1 - index) / max(count - 1, 1))


def _same(
    a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray], rtol: float, atol: float
) -> bool:
    (xa, ya), (xb, yb) = (tuple(np.asarray(v, dtype=float) for v in c) for c in (a, b))
    if xa.size == 0 or xb.size == 0:
        return False
    lo, hi = max(xa.min(), xb.min()), min(xa.max(), xb.max())
    if lo > hi:
        return False
    x = np.union1d(xa[(xa >= lo) & (xa <= hi)], xb[(xb >= lo) & (xb <= hi)])
    with np.errstate(invalid="ignore"):
        ia, ib = np.interp(x, xa, ya), np.interp(x, xb, yb)
        finite = np.isfinite(ia) & np.isfinite(ib)
        equal = (ia == ib) | (np.isnan(ia) & np.isnan(ib))  # inf == inf, NaN with NaN
    if not np.all(finite | equal):
        return False
    values = np.abs(np.r_[ia[finite], ib[finite]])
    scale = float(values.max()) if values.size else 0.0
    return bool(np.all(np.abs(ia[finite] - ib[finite]) <= atol + rtol * scale))


def coinciding_groups(
    curves: Mapping[str, tuple[Sequence[float], Sequence[float]]],
    rtol: float = 0.01,
    atol: float = 0.0,
) -> list[list[str]]:
    """Groups (2 or more, in the given order) of curves within ``rtol`` of the largest value
    (plus ``atol``) of each other wherever both are defined."""
    names = list(curves)
    groups: list[list[str]] = []
    placed: set[str] = set()
    for i, a in enumerate(names):
        if a in placed:
            continue
        group = [a] + [
            b
            for b in names[i + 1 :]
            if b not in placed and _same(curves[a], curves[b], rtol, atol)  # type: ignore[arg-type]
        ]
        if len(group) > 1:
            groups.append(group)
            placed.update(group)
    return groups


def coincidence_note(groups: Sequence[Sequence[str]], where: str = "", width: int = 70) -> str:
    """``"r_1 and r_2 coincide (one drawn over the other)"``, a group a line (wrapped).

    >>> coincidence_note([["PRFI", "Benchmark 3", "PR"]], " at every point")
    'PRFI, Benchmark 3 and PR coincide at every point'
    """
    lines = []
    for group in groups:
        names = ", ".join(group[:-1]) + f" and {group[-1]}"
        lines += textwrap.wrap(f"{names} coincide{where}", width)
    return "\n".join(lines)


def legend_below(ax: Any, ncol: int = 4, offset: float = 0.14, **kwargs: Any) -> Any:
    """The legend under ``ax`` (``offset``: axes heights below it, clear of the x label),
    outside the axes (save with ``bbox_inches="tight"``)."""
    return ax.legend(
        loc="upper center",
        bbox_to_anchor=(0.5, -offset),
        ncol=ncol,
        frameon=False,
        **kwargs,
    )


def legend_overlaps_axes(fig: Any) -> list[str]:
    """Titles of the axes of ``fig`` that a legend of the figure overlaps (for tests)."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    legends = [leg for ax in fig.axes if (leg := ax.get_legend()) is not None]
    legends += list(fig.legends)
    hit = []
    for ax in fig.axes:
        box = ax.get_window_extent(renderer)
        for leg in legends:
            if leg.get_window_extent(renderer).overlaps(box):
                hit.append(ax.get_title() or ax.get_label() or "axes")
    return hit
