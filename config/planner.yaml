# Parameters of planner_node (see docs/INTERFACES.md); the paper's setup (Sec. IV).
# Zero or empty PlanRelays request fields take these values.
planner_node:
  ros__parameters:
    map_wait_s: 2.0                 # s a request waits for a first channel_map (then NO_MAP)
    frame_id: ""                    # empty: the map's frame
    planner: prfi                   # prfi | prfi_plus | prm | benchmark1 | benchmark2 | benchmark3
    relays: 2                       # K
    min_ue_rate_bps: 100.0e+6       # r_UE^min, bit/s
    cc_rate_bps: 1000.0             # r_CC, bit/s
    max_speed_mps: 2.5              # v_max, m/s
    speed_reserve_mps: 0.0          # m/s of v_max kept for catching up (PX4 timed flights: 0.25)
    time_budget_s: 30.0             # s
    seed: 1                         # 0: a fresh seed every plan
    takeoff_spacing_m: 6.0          # m; take-off ring around the BS (0 and 0 below: the paper)
    min_separation_m: 5.0           # m; every pair of relays at every time (0: none)
    n_samples: 500                  # C
    neighbours: 50                  # nearest neighbours per roadmap node
    grid_spacing_m: [0.0, 0.0, 0.0] # m; all 0: the map's flight grid (paper: 12 x 12 x 8)
    planning_channel: los           # los | tomographic
    timeout_grace_s: 1.0            # s past the budget before TIMEOUT and abandoning the plan
    max_parallel_plans: 2           # requests served at once (read-only)
