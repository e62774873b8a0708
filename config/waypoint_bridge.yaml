# Parameters of waypoint_bridge_node (see docs/INTERFACES.md).
waypoint_bridge_node:
  ros__parameters:
    origin: "47.397742,8.545594,488.0"  # WGS-84 LAT,LON,ALT (deg, deg, m AMSL) of the map origin
    origin_from_plan: true              # a plan whose map has a geodetic origin is placed there
    autopilot: px4                      # px4 | ardupilot
    connections: ["", ""]               # pymavlink connection per UAV, UAV-1 first; "" = export only
    system_ids: [1, 2]                  # MAVLink system id per UAV
    resample_interval_s: 0.0            # s; 0 = corner waypoints only
    takeoff_alt_m: 5.0                  # m, safe take-off height (relays hold there until released)
    auto_upload: false                  # upload each new plan at once (never starts the missions)
    timed: false                        # start_missions flies the plan on its clock (GUIDED / OFFBOARD, 20 Hz; missions as the fallback)
    export_wait_s: 5.0                  # s: export_missions waits this long for a plan_id not received yet
    frame_id: map
    connect_timeout_s: 10.0             # s: wait for a vehicle that is not up yet
    signing_key_file: ""                # MAVLink 2 signing key file; "" = unsigned (see docs/MISSION.md)
    require_signed: true                # with a key: drop unsigned messages from the vehicles
    telemetry: true                     # publish uav<k>/pose, uav<k>/fix, uav<k>/relay_state from each connection
    link_timeout_s: 3.0                 # s without a heartbeat: the relay is reported lost
    telemetry_rate_hz: 5.0              # Hz: GLOBAL_POSITION_INT rate asked of each autopilot
    state_rate_hz: 2.0                  # Hz: uav<k>/relay_state rate (link changes at once)
