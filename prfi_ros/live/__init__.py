"""Live relay missions (no ROS): the mission's phases, the UE rate predicted at the relays'
current positions, the achieved connection time and the replanning triggers.

:mod:`.phases` (the phase machine of a RelayMission goal), :mod:`.prediction` (rates at
reported or planned positions, achieved T_c), :mod:`.triggers` (UE moved, new map
revision, relay lost). ``prfi_ros.nodes.relay_mission_node`` is the ROS adapter.
"""

from prfi_ros.live.phases import Phase, PhaseError, PhaseMachine
from prfi_ros.live.prediction import ConnectionClock, RatePredictor, planned_positions
from prfi_ros.live.triggers import ReplanTriggers

__all__ = [
    "ConnectionClock",
    "Phase",
    "PhaseError",
    "PhaseMachine",
    "RatePredictor",
    "ReplanTriggers",
    "planned_positions",
]
