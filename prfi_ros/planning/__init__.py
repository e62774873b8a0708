"""Pure planning library: scenes, channels, relay rates, PRFI and baselines (no ROS).

Public API (stable; everything else is internal):

Scenes and maps
    :class:`Scene` (region, ``obstacles`` boxes with dB/m, ``absorbers``, ``no_fly_zones``,
    fly heights, flight-grid spec), :func:`load_scene` (YAML path or bundled name such as
    ``"paper_city"``; :class:`ConfigError` names the dotted key), :class:`Box`,
    :class:`GridSpec`, :class:`VoxelField` and ``Scene.from_voxels`` / ``Scene.to_voxels``
    (exact when box edges lie on voxel boundaries).
Radio and channels
    :class:`RadioProfile` (Hz, dBm, dB), :func:`load_radio_profile` (``"paper"``: effective
    noise -67 dBm, see ``config/radio/paper.yaml``); channels with one vectorised method
    ``capacity(p, q) -> (N,)`` bit/s for (N,3) arrays: :class:`FreeSpaceLosChannel`,
    :class:`TomographicChannel`, :func:`make_channel` ("los" / "tomographic").
Rates
    :func:`relay_rates` (eqs. 1–2, any K, vectorised over configurations),
    :func:`rates_from_capacities`, :func:`hop_thresholds`.
Grid and trajectories
    :class:`FlightGrid` (26-neighbour adjacency), :class:`Trajectory` (``times`` s,
    ``positions`` m, ``position_at(t)``), :func:`waypoint_times` (eq. 5).
Planning
    :class:`Planner` (``prepare()`` per scene, cached; ``validate(request)`` raises typed
    errors; ``plan(request) -> PlanResult`` never raises), :class:`PlanRequest`,
    :class:`PlanResult` (``to_json_dict()`` is the ``prfi plan --json`` object),
    :class:`PlannerSettings`. Planners (``PLANNER_NAMES``) and relay counts
    (``SUPPORTED_RELAYS``): prfi 1–6 (the paper's algorithm is K = 2), prfi_plus 1–6
    (PRFI refined, :mod:`prfi_ros.planning.refine`), prm 1–6,
    benchmark1 1, benchmark2 1–6, benchmark3 2.
    Take-off and separation: each relay takes off from its own point (default a ring of
    ``takeoff_spacing_m`` around the launch point, or ``PlanRequest.takeoff_points``), or
    the plan starts in the air (``start_config``); every pair keeps ``min_separation_m``
    at every time (:func:`closest_approach`, exact). :func:`paper_settings` /
    :data:`PAPER_TAKEOFF`: all at the launch point, no separation (the paper's setting,
    :class:`PlannerSettings`' default); :data:`RING_TAKEOFF`: the ring 6 m apart and 5 m
    separation that ``prfi plan`` and the planner node default to.
Evaluation
    :func:`evaluate` -> :class:`Evaluation`: r_k(t), r_UE(t) on a uniform time grid, T_c,
    and validity (eqs. 3b–3e, and the separation) under any channel.
"""

from prfi_ros.planning.baselines import benchmark_height, benchmark_trajectories
from prfi_ros.planning.channels import (
    CHANNEL_NAMES,
    Channel,
    FreeSpaceLosChannel,
    TomographicChannel,
    make_channel,
)
from prfi_ros.planning.errors import (
    ConfigError,
    ErrorCode,
    InsideObstacleError,
    InvalidArgumentError,
    InvalidMapError,
    NonFiniteInputError,
    NoValidTrajectoryError,
    OutsideRegionError,
    PlanningError,
    PlanningTimeoutError,
    PrfiError,
    SeparationViolationError,
    UnknownPlannerError,
    UnreachableRateError,
    UnsupportedRelayCountError,
)
from prfi_ros.planning.evaluation import Evaluation, evaluate
from prfi_ros.planning.geometry import Box
from prfi_ros.planning.grid import FlightGrid
from prfi_ros.planning.plan_types import (
    MAX_RELAYS,
    PAPER_TAKEOFF,
    PLANNER_NAMES,
    RING_TAKEOFF,
    SUPPORTED_RELAYS,
    PlannerSettings,
    PlanRequest,
    PlanResult,
    paper_settings,
)
from prfi_ros.planning.planner import Planner
from prfi_ros.planning.radio import RadioProfile, load_radio_profile, radio_from_mapping
from prfi_ros.planning.rates import hop_thresholds, rates_from_capacities, relay_rates
from prfi_ros.planning.scene import GridSpec, Scene
from prfi_ros.planning.scene_loader import load_scene, scene_from_mapping
from prfi_ros.planning.separation import ClosestApproach, closest_approach
from prfi_ros.planning.trajectory import Trajectory, trajectories_from_configs, waypoint_times
from prfi_ros.planning.voxels import VoxelField

__all__ = [
    "CHANNEL_NAMES",
    "MAX_RELAYS",
    "PAPER_TAKEOFF",
    "PLANNER_NAMES",
    "RING_TAKEOFF",
    "SUPPORTED_RELAYS",
    "Box",
    "Channel",
    "ClosestApproach",
    "ConfigError",
    "ErrorCode",
    "Evaluation",
    "FlightGrid",
    "FreeSpaceLosChannel",
    "GridSpec",
    "InsideObstacleError",
    "InvalidArgumentError",
    "InvalidMapError",
    "NoValidTrajectoryError",
    "NonFiniteInputError",
    "OutsideRegionError",
    "PlanRequest",
    "PlanResult",
    "Planner",
    "PlannerSettings",
    "PlanningError",
    "PlanningTimeoutError",
    "PrfiError",
    "RadioProfile",
    "Scene",
    "SeparationViolationError",
    "TomographicChannel",
    "Trajectory",
    "UnknownPlannerError",
    "UnreachableRateError",
    "UnsupportedRelayCountError",
    "VoxelField",
    "benchmark_height",
    "benchmark_trajectories",
    "closest_approach",
    "evaluate",
    "hop_thresholds",
    "load_radio_profile",
    "load_scene",
    "make_channel",
    "paper_settings",
    "radio_from_mapping",
    "rates_from_capacities",
    "relay_rates",
    "scene_from_mapping",
    "trajectories_from_configs",
    "waypoint_times",
]
