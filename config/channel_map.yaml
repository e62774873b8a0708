# Parameters of channel_map_node (see docs/INTERFACES.md). Used by
# launch/relay_mission.launch.py and by prfi_ros.nodes.node_set.NodeSet.
channel_map_node:
  ros__parameters:
    scene_file: paper_city          # scene YAML path or bundled name (config/scenes/)
    radio_profile: paper            # radio YAML path or bundled name (config/radio/)
    voxel_size_m: 0.0               # m; 0: largest size with every box face on a voxel boundary
    max_voxels: 1000000             # largest map published
    frame_id: ""                    # empty: the scene's frame (map)
    capacity_source: [5.0, 5.0, 0.0]  # m; capacity_map is computed from here (e.g. the BS)
    capacity_channel: tomographic   # tomographic | los
