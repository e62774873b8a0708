# Parameters of relay_mission_node (the RelayMission action; see docs/INTERFACES.md).
relay_mission_node:
  ros__parameters:
    replan_on: rate           # rate | distance: replan when the relays' destination is predicted
                              # not to serve the walking UE, or whenever it moved replan_distance_m
    replan_distance_m: 5.0    # m: with distance, replan when the UE moved this far
    lookahead_s: 10.0         # s: with rate, how far ahead the UE's walk is checked
    plan_ahead_s: 30.0        # s: a replan serves the walking UE's predicted walk this long
    serve_radius_m: 0.0       # m: a UE standing still is also served on a ring this far around it
    on_cancel: hold           # hold | return: what relays in flight do when a goal is cancelled
    feedback_period_s: 0.5    # s: feedback at most this often (and at every phase change)
    service_wait_s: 10.0      # s: wait for planner_node's / waypoint_bridge_node's services
    upload_timeout_s: 120.0   # s: longest upload or start waited for
    pose_timeout_s: 2.0       # s: older relay positions are not used (the plan's are)
