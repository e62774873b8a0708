"""What each of the paper's figures sweeps, and the methods compared on it.

>>> FIGURES["fig4"].sweep, FIGURES["fig4"].default_points[:3]
('rate', (10.0, 30.0, 50.0))
>>> FIGURES["fig5"].default_rate_mbps, FIGURES["fig5"].point_unit
(160.0, 'm')
>>> METHOD_RELAYS["benchmark1"], METHOD_LABELS["prm"]
(1, 'PR (uniform sampling)')
>>> METHOD_PLANNER["prfi_k3"], METHOD_RELAYS["prfi_k3"], METHOD_LABELS["prfi_k3"]
('prfi', 3, 'PRFI, K = 3')
>>> " ".join(FIGURES["kfig"].default_methods)
'prfi_k1 prfi_k2 prfi_k3 prfi_k4 benchmark2_k1 benchmark2_k2 benchmark2_k3 benchmark2_k4'
"""

from __future__ import annotations

from dataclasses import dataclass

#: Methods run on every realization of Figs. 3–5, in the order of the CSV and the legends.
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

#: Planners that run with another relay count as ``<planner>_k<K>`` (K = 1 … 6).
K_PLANNERS: tuple[str, ...] = ("prfi", "prfi_plus", "benchmark2")
#: Relay counts of the ``_k<K>`` methods, and the default ones of ``kfig``.
K_RANGE: tuple[int, ...] = (1, 2, 3, 4, 5, 6)
KFIG_RELAYS: tuple[int, ...] = (1, 2, 3, 4)


def k_method(planner: str, relays: int) -> str:
    """The method name of ``planner`` flown with ``relays`` relays (``prfi_k3``)."""
    return f"{planner}_k{int(relays)}"


#: Every method name a run may ask for: the paper's, then the K variants.
ALL_METHODS: tuple[str, ...] = METHODS + tuple(k_method(p, k) for p in K_PLANNERS for k in K_RANGE)
#: The planner each method runs (``prfi_k3`` runs ``prfi``).
METHOD_PLANNER: dict[str, str] = {m: m for m in METHODS}
for _p in K_PLANNERS:
    for _k in K_RANGE:
        METHOD_PLANNER[k_method(_p, _k)] = _p
        METHOD_RELAYS[k_method(_p, _k)] = _k
        METHOD_LABELS[k_method(_p, _k)] = f"{METHOD_LABELS[_p]}, K = {_k}"


@dataclass(frozen=True)
class FigureSpec:
    """One figure: what it sweeps (``"rate"`` in Mbit/s or ``"distance"`` in m) and how.

    ``draw`` names the Monte Carlo draw (``"below_rate"`` or ``"at_distance"``);
    ``curves`` says whether the UE rate vs time of every realization is recorded;
    ``default_methods`` are run unless the run names others.
    """

    name: str
    title: str
    sweep: str
    point_unit: str
    default_points: tuple[float, ...]
    draw: str
    curves: bool
    default_rate_mbps: float | None = None
    default_methods: tuple[str, ...] = METHODS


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
    "kfig": FigureSpec(
        name="kfig",
        title="Connection time and failure probability vs the required UE rate, K relays",
        sweep="rate",
        point_unit="Mbit/s",
        default_points=_FIG4_RATES,
        draw="below_rate",
        curves=False,
        default_methods=tuple(k_method(p, k) for p in ("prfi", "benchmark2") for k in KFIG_RELAYS),
    ),
}
