# Live state of one relay from its autopilot's MAVLink telemetry, published by
# waypoint_bridge_node on uav<k>/relay_state (latched) at state_rate_hz and at once when
# link_state changes.
uint8 LINK_NONE=0                 # nothing heard from the autopilot yet
uint8 LINK_OK=1                   # heartbeats arrive
uint8 LINK_LOST=2                 # no heartbeat for link_timeout_s: the relay is lost

std_msgs/Header header            # stamp: when published; frame_id: the map frame
uint8 uav                         # relay index k (1 = next to the BS)
uint8 system_id                   # MAVLink system id of its autopilot
uint8 link_state                  # one of LINK_*
float64 heartbeat_age_s           # since the last heartbeat, s (-1: never heard)
string link_message               # why there is no link, e.g. the connection error
uint8 autopilot                   # MAV_AUTOPILOT of the heartbeat (3 ArduPilot, 12 PX4)
bool armed
string mode                       # flight mode: "GUIDED", "AUTO", "AUTO.MISSION", ...
uint8 system_status               # MAV_STATE (3 standby, 4 active, ...)
int32 mission_current             # MISSION_CURRENT.seq (-1: not heard)
int32 mission_total               # MISSION_CURRENT.total (items without ArduPilot's home; -1: not heard)
int32 last_reached                # last MISSION_ITEM_REACHED.seq (-1: none)
bool position_valid               # a GLOBAL_POSITION_INT has been heard
geometry_msgs/Point position      # map frame (ENU, m) as uav<k>/pose
geometry_msgs/Vector3 velocity    # ENU, m/s
float64 position_age_s            # since the last GLOBAL_POSITION_INT, s (-1: never)
int8 gps_fix_type                 # GPS_RAW_INT.fix_type (-1: not heard; 3: 3-D fix)
float32 battery_remaining         # 0..1 (-1: unknown)
float32 battery_voltage_v         # V (NaN: unknown)
string last_statustext            # the autopilot's last STATUSTEXT
uint8 last_statustext_severity    # its MAV_SEVERITY (0 emergency .. 7 debug)
