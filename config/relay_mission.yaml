# Parameters of relay_mission_node (the RelayMission action; see docs/INTERFACES.md).
relay_mission_node:
  ros__parameters:
    replan_distance_m: 5.0    # m: replan when the UE moved this far (a goal's value overrides it)
    on_cancel: hold           # hold | return: what relays in flight do when a goal is cancelled
    feedback_period_s: 0.5    # s: feedback at most this often (and at every phase change)
    service_wait_s: 10.0      # s: wait for planner_node's / waypoint_bridge_node's services
    upload_timeout_s: 120.0   # s: longest upload or start waited for
    pose_timeout_s: 2.0       # s: older relay positions are not used (the plan's are)
