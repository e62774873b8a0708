# Everything a planner needs to evaluate the capacity c(q, q') between any two points:
# the region, the flying limits, a 3-D absorption field on a regular voxel grid, which
# voxels are obstacles or no-fly, and the link budget. Published latched by channel_map_node.
#
# Two kinds of map. A voxel map (box scenes): the voxel fields below describe every solid,
# and `solids` is empty. An exact map (scenes with polygon footprints, e.g. imported from
# OpenStreetMap): dims is (0, 0, 0), the voxel arrays are empty, and `solids` lists every
# obstacle, absorber and no-fly zone exactly; planners rebuild the scene from them.
#
# Voxel (ix, iy, iz) covers [origin + i * voxel_size, origin + (i + 1) * voxel_size) on each
# axis. Arrays are flattened in C order over (ix, iy, iz): index = (ix * ny + iy) * nz + iz.

std_msgs/Header header          # frame_id: the map frame (ENU, metres); stamp: publication time
uint32 revision                 # increases by one with every change of the map
string scene_name               # name of the loaded scene

geometry_msgs/Point region_min  # lowest corner of the region of interest, m
geometry_msgs/Point region_max  # highest corner of the region of interest, m
float64 min_fly_height_m        # lowest allowed UAV altitude, m (z in the map frame)
float64 max_fly_height_m        # highest allowed UAV altitude, m (z in the map frame)

# The scene's flight grid: points at region_min + i * step for i = 0 .. count - 1.
# Exactly one of the two is set: counts (step = region extent / count) or spacing (m).
uint32[3] flight_grid_counts    # grid points along x, y, z (0, 0, 0 when spacing is given)
float64[3] flight_grid_spacing_m  # grid step along x, y, z, m (0, 0, 0 when counts are given)

geometry_msgs/Point origin      # corner of voxel (0, 0, 0), m
float64[3] voxel_size_m         # voxel edge lengths along x, y, z, m
uint32[3] dims                  # number of voxels along x, y, z (nx, ny, nz)
float64[] absorption_db_per_m   # nx*ny*nz absorption values, dB/m (>= 0; 0 in free air)

uint8 FLAG_OBSTACLE=1           # the voxel is inside a building or other obstacle
uint8 FLAG_NO_FLY=2             # UAVs must not enter the voxel
uint8[] cell_flags              # nx*ny*nz bit sets of the FLAG_* constants

Box[] no_fly_zones              # the no-fly boxes as configured (also marked in cell_flags)
Prism[] solids                  # exact map: every obstacle, absorber and no-fly zone
RadioProfile radio              # link budget

bool has_geo_origin             # whether the scene has a geodetic origin (geo_origin below)
GeoPoint geo_origin             # WGS-84 of the map frame's (0, 0, 0): deg, deg, m AMSL
