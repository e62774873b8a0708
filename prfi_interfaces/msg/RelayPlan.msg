# A complete relay plan, as published latched by planner_node for the waypoint bridge.
# Each path's poses are stamped with their planned arrival time: header.stamp of the path is
# the plan epoch (t = 0, all UAVs at their take-off point) and pose i arrives at header.stamp + t_i.

std_msgs/Header header          # frame_id: map frame; stamp: plan epoch
uint32 plan_id                  # increases with every successful plan of this node
uint32 map_revision             # ChannelMap.revision the plan was made on
string planner                  # planner that produced it (prfi, prm, benchmark1..3)
geometry_msgs/Point bs          # base station position, m
geometry_msgs/Point ue          # user equipment position, m
float64 min_ue_rate_bps         # required UE rate, bit/s
float64 cc_rate_bps             # command-and-control rate per UAV, bit/s
float64 max_speed_mps           # maximum UAV speed, m/s
float64 connection_time_s       # time at which the UE rate first reaches min_ue_rate_bps, s
float64 ue_rate_bps             # UE rate at the final configuration, bit/s
nav_msgs/Path[] paths           # one path per UAV, UAV-1 (next to the BS) first
uint8[] vehicles                # the bridge's vehicle (uav<k>) flying each path, UAV-1 first
                                # (PlanRelays.vehicles); empty: path k on vehicle k
bool has_geo_origin             # the map has a geodetic origin (ChannelMap.has_geo_origin)
GeoPoint geo_origin             # WGS-84 position of the map frame's origin (deg, deg, m AMSL)
