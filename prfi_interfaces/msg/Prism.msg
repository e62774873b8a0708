# A solid of a channel map given exactly (map frame, metres): a vertical prism with a polygon
# footprint (outer ring and holes) from z_min_m to z_max_m, or an axis-aligned box.
#
# Rings are stored back to back in x_m / y_m: the outer ring first, then each hole; ring_ends
# holds the end (exclusive) index of each ring, so ring i is x_m[ring_ends[i-1]:ring_ends[i]]
# (ring 0 starts at 0). Each ring has >= 3 vertices, either winding, not repeated at the end.

uint8 KIND_OBSTACLE=0       # blocks line of sight and flight; absorbs inside
uint8 KIND_ABSORBER=1       # absorbs only (e.g. foliage)
uint8 KIND_NO_FLY=2         # blocks flight only
uint8 kind

bool is_box                 # an axis-aligned box: one ring of its 4 corners; rebuilt as a box
string name
float64[] x_m               # ring vertices, x, m
float64[] y_m               # ring vertices, y, m
uint32[] ring_ends          # end index (exclusive) of each ring in x_m / y_m
float64 z_min_m             # bottom, m (map frame z)
float64 z_max_m             # top, m (map frame z)
float64 absorption_db_per_m # dB/m inside (>= 0; 0 for no-fly zones)
