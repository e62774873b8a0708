# An axis-aligned box in the map frame (metres).
geometry_msgs/Point min   # lowest corner, m
geometry_msgs/Point max   # highest corner, m
