# Open field: 400 x 300 m of open country with a farmstead, a strip of forest and a no-fly
# zone (a hospital helipad approach, from the ground to the top of the flight region) that
# the relays must route around. Unlike the cities it is mostly line-of-sight: the limit is
# distance (100 Mbit/s needs hops of at most 180 m with the paper radio profile) and the
# no-fly zone, not buildings. The forest absorbs 0.5 dB/m but is not an obstacle: it is
# lower (15 m) than the minimum fly height (20 m). Flight grid 20 x 15 x 7 points (20 m
# horizontally, 11.4 m vertically).
name: open_field
frame: map
region: {min: [0, 0, 0], max: [400, 300, 80]}
fly_heights: {min: 20, max: 80}
flight_grid: {counts: [20, 15, 7]}
buildings:
  - {name: farmhouse, min: [60, 200, 0], max: [80, 215, 9], absorption_db_per_m: 1.0}
  - {name: barn, min: [90, 190, 0], max: [130, 210, 12], absorption_db_per_m: 1.0}
  - {name: silo, min: [135, 215, 0], max: [145, 225, 25], absorption_db_per_m: 3.0}
absorbers:
  - {name: forest, min: [260, 60, 0], max: [320, 140, 15], absorption_db_per_m: 0.5}
no_fly_zones:
  - {name: helipad_approach, min: [180, 0, 0], max: [220, 190, 80]}
