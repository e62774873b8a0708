# The paper's 100 x 100 m city (Sec. IV and the authors' code): 9 buildings, the product
# of x-blocks {[10,20], [40,50], [70,85]} and the same y-blocks, all 40 m tall, absorbing
# 1 dB/m inside (tomographic model). Fly heights 10-70 m. Flight grid 12 x 12 x 8 over
# [0,100]^2 x [0,70]: points at x, y = 0 .. 91.67 m and z = 0 .. 61.25 m; points inside a
# footprint (inclusive) or below 10 m are disabled, leaving 789 of 1152.
# Radio: use the `paper` profile (config/radio/paper.yaml), whose noise power is the
# effective -67 dBm that reproduces the figures, not the text's -97 dBm (see that file).
name: paper_city
frame: map
region: {min: [0, 0, 0], max: [100, 100, 70]}
fly_heights: {min: 10, max: 70}
flight_grid: {counts: [12, 12, 8]}
default_absorption_db_per_m: 1.0
buildings:
  - {name: b00, min: [10, 10, 0], max: [20, 20, 40]}
  - {name: b01, min: [10, 40, 0], max: [20, 50, 40]}
  - {name: b02, min: [10, 70, 0], max: [20, 85, 40]}
  - {name: b10, min: [40, 10, 0], max: [50, 20, 40]}
  - {name: b11, min: [40, 40, 0], max: [50, 50, 40]}
  - {name: b12, min: [40, 70, 0], max: [50, 85, 40]}
  - {name: b20, min: [70, 10, 0], max: [85, 20, 40]}
  - {name: b21, min: [70, 40, 0], max: [85, 50, 40]}
  - {name: b22, min: [70, 70, 0], max: [85, 85, 40]}
no_fly_zones: []
