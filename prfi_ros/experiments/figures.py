"""What each of the paper's figures sweeps, and the methods compared on it.

>>> FIGURES["fig4"].sweep, FIGURES["fig4"].default_points[:3]
('rate', (10.0, 30.0, 50.0))
>>> FIGURES["fig5"].default_rate_mbps, FIGURES["fig5"].point_unit
(160.0, 'm')
>>> METHOD_RELAYS["benchmark1"], METHOD_LABELS["prm"]
(1, 'PR (uniform sampling)')
"""

from __future__ import annotations

from dataclasses import dataclass

#: Methods run on every realization, in the order of the CSV and the legends.
METHODS: tuple[str, ...] = (
    "prfi",
    "prfi_plus",
    "benchmark1",
    "benchmark2",
    "benchmark3",
    "prm",
)

#: Relays each method flies (the paper's settings).
METHOD_RELAYS: dict[str, int] = {
    "prfi": 2,
    "prfi_plus": 2,
    "benchmark1": 1,
    "benchmark2": 2,
    "benchmark3": 2,
    "prm": 2,
}

#: Legend labels.
METHOD_LABELS: dict[str, str] = {
    "prfi": "PRFI",
    "prfi_plus": "PRFI+ (refined)",
    "benchmark1": "Benchmark 1",
    "benchmark2": "Benchmark 2",
    "benchmark3": "Benchmark 3",
    "prm": "PR (uniform sampling)",
}


@dataclass(frozen=True)
class FigureSpec:
    """One figure: what it sweeps (``"rate"`` in Mbit/s or ``"distance"`` in m) and how.

    ``draw`` names the Monte Carlo draw (``"below_rate"`` or ``"at_distance"``);
    ``curves`` says whether the UE rate vs time of every realization is recorded.
    """

    name: str
    title: str
    sweep: str
    point_unit: str
    default_points: tuple[float, ...]
    draw: str
    curves: bool
    default_rate_mbps: float | None = None


#: The paper's 10 ... 210 Mbit/s in steps of 20, plus 160 (where its claim's boundary is).
_FIG4_RATES = (10.0, 30.0, 50.0, 70.0, 90.0, 110.0, 130.0, 150.0, 160.0, 170.0, 190.0, 210.0)

FIGURES: dict[str, FigureSpec] = {
    "fig3": FigureSpec(
        name="fig3",
        title="Mean UE rate vs time",
        sweep="rate",
        point_unit="Mbit/s",
        default_points=(100.0,),
        draw="below_rate",
        curves=True,
    ),
    "fig4": FigureSpec(
        name="fig4",
        title="Connection time and failure probability vs the required UE rate",
        sweep="rate",
        point_unit="Mbit/s",
        default_points=_FIG4_RATES,
        draw="below_rate",
        curves=False,
    ),
    "fig5": FigureSpec(
        name="fig5",
        title="Connection time and failure probability vs the BS–UE distance",
        sweep="distance",
        point_unit="m",
        default_points=(20.0, 25.0, 30.0, 35.0, 40.0, 45.0, 50.0),
        draw="at_distance",
        curves=False,
        default_rate_mbps=160.0,
    ),
}
