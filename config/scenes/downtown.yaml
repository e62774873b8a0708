# Downtown: a denser, taller city of 320 x 320 m (unlike the paper's 100 x 100 m, 40 m
# city). 6 x 6 blocks on a 50 m pitch: 30 x 30 m towers separated by 20 m streets, heights
# 30-95 m in a fixed pattern; concrete-and-glass towers absorb 2 dB/m (tomographic model).
# UAVs fly between 15 and 110 m; the flight grid is 14 x 14 x 9 points (22.9 x 22.9 x
# 13.3 m). With the paper radio profile, a 100 Mbit/s link needs hops of at most 180 m in
# free space, so crossing town takes both relays and, often, climbing over the towers.
name: downtown
frame: map
region: {min: [0, 0, 0], max: [320, 320, 120]}
fly_heights: {min: 15, max: 110}
flight_grid: {counts: [14, 14, 9]}
default_absorption_db_per_m: 2.0
buildings:
  - {name: t00, min: [15, 15, 0], max: [45, 45, 30]}
  - {name: t01, min: [15, 65, 0], max: [45, 95, 60]}
  - {name: t02, min: [15, 115, 0], max: [45, 145, 40]}
  - {name: t03, min: [15, 165, 0], max: [45, 195, 45]}
  - {name: t04, min: [15, 215, 0], max: [45, 245, 50]}
  - {name: t05, min: [15, 265, 0], max: [45, 295, 55]}
  - {name: t10, min: [65, 15, 0], max: [95, 45, 45]}
  - {name: t11, min: [65, 65, 0], max: [95, 95, 50]}
  - {name: t12, min: [65, 115, 0], max: [95, 145, 55]}
  - {name: t13, min: [65, 165, 0], max: [95, 195, 70]}
  - {name: t14, min: [65, 215, 0], max: [95, 245, 65]}
  - {name: t15, min: [65, 265, 0], max: [95, 295, 95]}
  - {name: t20, min: [115, 15, 0], max: [145, 45, 70]}
  - {name: t21, min: [115, 65, 0], max: [145, 95, 65]}
  - {name: t22, min: [115, 115, 0], max: [145, 145, 95]}
  - {name: t23, min: [115, 165, 0], max: [145, 195, 85]}
  - {name: t24, min: [115, 215, 0], max: [145, 245, 80]}
  - {name: t25, min: [115, 265, 0], max: [145, 295, 35]}
  - {name: t30, min: [165, 15, 0], max: [195, 45, 85]}
  - {name: t31, min: [165, 65, 0], max: [195, 95, 80]}
  - {name: t32, min: [165, 115, 0], max: [195, 145, 35]}
  - {name: t33, min: [165, 165, 0], max: [195, 195, 30]}
  - {name: t34, min: [165, 215, 0], max: [195, 245, 60]}
  - {name: t35, min: [165, 265, 0], max: [195, 295, 40]}
  - {name: t40, min: [215, 15, 0], max: [245, 45, 30]}
  - {name: t41, min: [215, 65, 0], max: [245, 95, 60]}
  - {name: t42, min: [215, 115, 0], max: [245, 145, 40]}
  - {name: t43, min: [215, 165, 0], max: [245, 195, 45]}
  - {name: t44, min: [215, 215, 0], max: [245, 245, 50]}
  - {name: t45, min: [215, 265, 0], max: [245, 295, 55]}
  - {name: t50, min: [265, 15, 0], max: [295, 45, 45]}
  - {name: t51, min: [265, 65, 0], max: [295, 95, 50]}
  - {name: t52, min: [265, 115, 0], max: [295, 145, 55]}
  - {name: t53, min: [265, 165, 0], max: [295, 195, 70]}
  - {name: t54, min: [265, 215, 0], max: [295, 245, 65]}
  - {name: t55, min: [265, 265, 0], max: [295, 295, 95]}
no_fly_zones: []
