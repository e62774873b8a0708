"""Mission library: from planned trajectories to MAVLink missions on PX4 and ArduPilot (no ROS).

Typical use (what ``prfi mission upload`` and the waypoint bridge node do)::

    plan = read_plan("PLAN.json")
    missions = build_missions(plan, parse_origin("47.397742,8.545594,488"), "px4")
    uploaders = [MissionUploader("udpin:0.0.0.0:14540", 1, uav=1), ...]
    reports = [up.upload(m) for up, m in zip(uploaders, missions)]   # verified by download
    start_missions(uploaders, missions)                              # explicit, never automatic

Modules: :mod:`.plan_file` (PLAN.json), :mod:`.resample`, :mod:`.builder`, :mod:`.geodesy`,
:mod:`.profiles`, :mod:`.items`, :mod:`.replay`, :mod:`.files` (.waypoints / .plan),
:mod:`.link`, :mod:`.signing` (MAVLink 2 signing keys), :mod:`.uploader`, :mod:`.compare`,
:mod:`.start`, :mod:`.errors`, :mod:`.testing` (loopback peers for tests). pymavlink is
imported only by the modules that talk MAVLink, through :mod:`._mavlink` (which forces MAVLink 2).
"""

from prfi_ros.mission.builder import MissionOptions, build_mission, build_missions
from prfi_ros.mission.compare import Mismatch, compare_items
from prfi_ros.mission.errors import (
    LinkError,
    MissionConfigError,
    MissionError,
    MissionProtocolError,
    MissionRejectedError,
    MissionTimeoutError,
    MissionVerifyError,
    PlanFileError,
    PlanNonFiniteError,
    StartError,
)
from prfi_ros.mission.files import (
    ExportedFiles,
    export_missions,
    load_waypoints,
    qgc_plan,
    read_qgc_waypoints,
    waypoints_text,
)
from prfi_ros.mission.geodesy import Origin, enu_to_global, global_to_enu, parse_origin
from prfi_ros.mission.items import Mission, MissionItem
from prfi_ros.mission.link import Heartbeat, MavLink, parse_connection
from prfi_ros.mission.plan_file import (
    PlanDocument,
    Trajectory,
    parse_plan,
    read_plan,
    trajectory_from_arrays,
)
from prfi_ros.mission.profiles import ARDUPILOT, PROFILES, PX4, AutopilotProfile, get_profile
from prfi_ros.mission.replay import Track, max_deviation, replay_mission
from prfi_ros.mission.resample import resample_trajectory
from prfi_ros.mission.signing import SigningConfig, SigningKey, read_signing_key
from prfi_ros.mission.start import StartReport, start_missions
from prfi_ros.mission.uploader import (
    MissionUploader,
    ProtocolSettings,
    UploadReport,
    UploadStatus,
)

__all__ = [
    "ARDUPILOT",
    "PROFILES",
    "PX4",
    "AutopilotProfile",
    "ExportedFiles",
    "Heartbeat",
    "LinkError",
    "MavLink",
    "Mismatch",
    "Mission",
    "MissionConfigError",
    "MissionError",
    "MissionItem",
    "MissionOptions",
    "MissionProtocolError",
    "MissionRejectedError",
    "MissionTimeoutError",
    "MissionUploader",
    "MissionVerifyError",
    "Origin",
    "PlanDocument",
    "PlanFileError",
    "PlanNonFiniteError",
    "ProtocolSettings",
    "SigningConfig",
    "SigningKey",
    "StartError",
    "StartReport",
    "Track",
    "Trajectory",
    "UploadReport",
    "UploadStatus",
    "build_mission",
    "build_missions",
    "compare_items",
    "enu_to_global",
    "export_missions",
    "get_profile",
    "global_to_enu",
    "load_waypoints",
    "max_deviation",
    "parse_connection",
    "parse_origin",
    "parse_plan",
    "qgc_plan",
    "read_plan",
    "read_qgc_waypoints",
    "read_signing_key",
    "replay_mission",
    "resample_trajectory",
    "start_missions",
    "trajectory_from_arrays",
    "waypoints_text",
]
