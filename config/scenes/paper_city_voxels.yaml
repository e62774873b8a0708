# The paper city as the authors' simulator sees it: their code evaluates the channel on
# 2 m voxels, so each building of paper_city.yaml becomes the union of the voxels it
# touches, about 1 m wider on every side and 40.25 m tall. Footprints: the product of the
# x-blocks {[9,21], [39,51], [69,85]} and the same y-blocks (issue 11 item 5). Everything
# else (region, fly heights 10-70 m, the 12 x 12 x 8 flight grid, 1 dB/m absorption) is
# paper_city.yaml's; the flight grid even disables the same 363 points (no grid coordinate
# lies in the 1 m margins) and h_max is the same 43.75 m, so only the channel differs:
# wider buildings block more links, which is why T_c on paper_city (exact boxes) is lower
# than the paper's curves. Use the `paper` radio profile.
name: paper_city_voxels
frame: map
region: {min: [0, 0, 0], max: [100, 100, 70]}
fly_heights: {min: 10, max: 70}
flight_grid: {counts: [12, 12, 8]}
default_absorption_db_per_m: 1.0
buildings:
  - {name: b00, min: [9, 9, 0], max: [21, 21, 40.25]}
  - {name: b01, min: [9, 39, 0], max: [21, 51, 40.25]}
  - {name: b02, min: [9, 69, 0], max: [21, 85, 40.25]}
  - {name: b10, min: [39, 9, 0], max: [51, 21, 40.25]}
  - {name: b11, min: [39, 39, 0], max: [51, 51, 40.25]}
  - {name: b12, min: [39, 69, 0], max: [51, 85, 40.25]}
  - {name: b20, min: [69, 9, 0], max: [85, 21, 40.25]}
  - {name: b21, min: [69, 39, 0], max: [85, 51, 40.25]}
  - {name: b22, min: [69, 69, 0], max: [85, 85, 40.25]}
no_fly_zones: []
