# Upload state of one relay's mission, published by waypoint_bridge_node.
uint8 STATE_IDLE=0              # no mission built yet
uint8 STATE_READY=1             # mission built from the latest plan, not uploaded
uint8 STATE_UPLOADING=2
uint8 STATE_UPLOADED=3          # uploaded and verified by download
uint8 STATE_FAILED=4            # last upload or start failed; last_good_plan_id is still on the vehicle
uint8 STATE_STARTED=5           # mission started

std_msgs/Header header
uint8 uav                       # relay index k (1 = next to the BS)
uint8 system_id                 # MAVLink system id of the autopilot
string connection               # pymavlink connection string
uint8 state                     # one of STATE_*
uint32 plan_id                  # plan the built mission comes from
uint32 last_good_plan_id        # plan of the last mission verified on the vehicle (0: none)
uint16 item_count               # mission items of the built mission
string message                  # human-readable detail, e.g. the MAV_MISSION_RESULT of a failure
