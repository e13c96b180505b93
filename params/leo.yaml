# ROS 2 parameters for the NXROBO Leo (DESIGN.md §1). One file for `--params-file` and the ste-node loader.
collision_gate:
  ros__parameters:
    base_frame_id: "base_footprint"
    odom_frame_id: "odom"
    scan_topic: "scan"                  # sensor_msgs/LaserScan, best effort (SensorDataQoS)
    odom_topic: "odom"                  # nav_msgs/Odometry, odom -> base_footprint
    cmd_vel_in_topic: "cmd_vel_nav"     # Nav2 / local controller commands (Twist)
    teleop_topic: "cmd_vel_teleop"      # a person's commands; priority while fresh
    cmd_vel_out_topic: "cmd_vel"        # the Leo base subscribes plain Twist
    enable_stamped_cmd_vel: false       # true: TwistStamped in (cmd_vel_in_topic) and out
    enable_stamped_teleop: false        # true: TwistStamped on teleop_topic
    state_topic: "collision_gate/state"
    grid_topic: "collision_gate/grid"
    diagnostics_topic: "diagnostics"
    grid_publish_period: 1.0            # s; 0 disables
    control_period: 0.05                # s; /cmd_vel republished (zero when stopped) at 20 Hz
    source_timeout: 0.8                 # s; stale scan -> zero (Leo's shipped collision_monitor value)
    cmd_vel_timeout: 0.5                # s; stale command -> zero
    teleop_timeout: 0.5                 # s
    navigator_timeout: 0.5              # s; silent navigator -> zero (<= cmd_vel_timeout)
    require_navigator: false
    autostart: true                     # false: a managed node, unconfigured (zero) until a lifecycle manager activates it
    # Leo rectangle 0.704 x 0.540 m centred on base_footprint, [x1, y1, x2, y2, ...]
    footprint: [0.352, 0.27, -0.352, 0.27, -0.352, -0.27, 0.352, -0.27]
    footprint_padding: 0.05             # m; >= half a cell diagonal (0.0354 for 5 cm cells)
    max_velocity: [0.26, 0.0, 0.4]      # [x, y, theta] m/s, rad/s (vendor's Nav2 tuning)
    min_velocity: [-0.26, 0.0, -0.4]
    max_accel: [0.2, 0.0, 0.2]          # m/s^2, rad/s^2
    max_decel: [-0.2, 0.0, -0.2]        # braking assumed when deciding whether the robot can stop
    reaction_time: 0.1                  # s; control period + base latency
    time_before_collision: 1.0          # s; smooth slowdown band beyond the braking need
    absurd_linear_limit: 5.0            # m/s; beyond -> invalid command, zero
    absurd_angular_limit: 10.0          # rad/s
    allow_reverse_in_blind_sector: false  # the G6's rear ~148 deg is blind
    laser_frame_id: "laser_frame"
    laser_translation: [0.285, -0.002, 0.195]   # m from base_link (same x, y as base_footprint)
    laser_yaw: 0.0
    use_tf_static: true
    grid_resolution: 0.05               # m
    grid_size: 6.0                      # m
    grid_decay_time: 0.0                # s; 0 = no decay
    block_below_range_min: true         # Nav2 drops such returns
    # Nav2-style zones (optional; the footprint braking check always runs):
    # polygons: ["Stop"]
    # Stop: {type: polygon, points: "[[0.45, 0.32], [0.45, -0.32], [-0.4, -0.32], [-0.4, 0.32]]", action_type: stop, min_points: 1}
    polygons: []

# The STE-VLN navigator (nodes/navigator, README there). Nav2-style names; every key is declared
# and validated at start (an unknown key or a bad value names the parameter, file and line).
navigator:
  ros__parameters:
    base_frame_id: "base_footprint"
    odom_frame_id: "odom"
    map_frame_id: "map"                 # /goal_pose is in map once a map -> odom transform exists
    instruction_topic: "instruction"    # std_msgs/String, reliable
    color_topic: "camera/camera/color/image_raw"
    depth_topic: "camera/camera/aligned_depth_to_color/image_raw"
    camera_info_topic: "camera/camera/color/camera_info"
    use_compressed_images: false        # true: <color_topic>/compressed
    scan_topic: "scan"
    odom_topic: "odom"
    goal_pose_topic: "goal_pose"
    status_topic: "ste_vln/status"
    knowledge_topic: "ste_vln/knowledge"
    markers_topic: "ste_vln/markers"
    diagnostics_topic: "diagnostics"
    cmd_vel_topic: "cmd_vel_nav"        # copy of the intent for Nav2's collision_monitor users
    publish_cmd_vel: false
    autostart: true                     # false: a managed node, unconfigured (no instruction taken) until a lifecycle manager activates it
    action_name: "navigate_instruction"
    goal_output: "intent"               # intent: drive through collision_gate; nav2: NavigateToPose goals
    nav2_action_name: "navigate_to_pose"
    navigator_intent_service: "ste_vln/navigator/intent"   # = collision_gate's
    kg_file: "data/demo_kg/demo.kg"
    text_encoder_dir: ""                # empty: the model cache of scripts/fetch_models.sh
    policy_dir: ""                      # exported policy dir (STEM.onnx + STEM.manifest.json); empty: the knowledge-guided baseline
    # The panorama's view encoder: efficientnet-lite0 | dinov2-small | none. A KG whose video_encoder
    # differs is refused at start; one with synthetic video features (the demo KG) runs without view
    # features (fine retrieval off), and says so.
    view_encoder: "efficientnet-lite0"  # efficientnet-lite0 | dinov2-small | none; must equal the KG's video_encoder
    view_encoder_dir: ""                # empty: $STE_VIEW_MODEL_DIR/NAME or the model cache of scripts/fetch_models.sh
    baseline_stop_threshold: 0.8        # baseline STOP: cosine of the forward view to a goal seed's video feature (EfficientNet: same place 0.53-0.86, other rooms 0.18-0.45)
    baseline_stop_any_view: true        # STOP when any panorama view matches the goal; then turn to it and approach
    baseline_next_weight: 0.25          # candidate score = goal-event cosine + this * next-event cosine
    panorama_timeout: 45.0              # s: decide with the views so far when turning is blocked (next to a wall)
    goal_approach_standoff: 0.15        # m: final approach after STOP leaves this gap ahead of the footprint (0: no approach)
    goal_approach_max_distance: 3.0     # m: longest final approach
    coarse_top_k: 5
    coarse_max_depth: 8
    coarse_max_nodes: 64
    fine_top_n: 3
    goal_seeds: 2                       # the best goal-room seeds stand for the goal (STOP, final approach)
    augment_events: 2                   # the paper's best mix: 2 events + 1 scene
    augment_scenes: 1
    panorama_mode: "rotate"             # rotate | forward
    panorama_views: 12
    panorama_view_spacing: 0.5235987755982988   # rad (30 deg)
    panorama_capture_tolerance: 0.13    # rad
    forward_candidates: 7
    forward_candidate_spread: 3.0       # rad
    camera_half_fov: 0.76               # rad (D435 colour: 87 deg)
    max_vel_x: 0.26                     # m/s   (vendor's Nav2 tuning)
    max_vel_theta: 0.4                  # rad/s (0.4-0.6)
    min_vel_theta: 0.1                  # rad/s
    acc_lim_x: 0.2                      # m/s^2
    acc_lim_theta: 0.2                  # rad/s^2
    heading_gain: 1.5
    rotate_in_place_angle: 0.6          # rad
    xy_goal_tolerance: 0.15             # m
    waypoint_timeout: 30.0              # s
    min_waypoint_distance: 0.3          # m
    max_waypoint_distance: 3.0          # m
    obstacle_clearance: 0.1             # m
    robot_half_width: 0.27              # m (0.540 / 2)
    robot_front: 0.352                  # m (0.704 / 2)
    laser_x: 0.285                      # m, laser_frame in base_footprint
    laser_y: -0.002
    laser_yaw: 0.0
    max_steps: 40
    time_budget: 300.0                  # s
    control_period: 0.05                # s: intent/heartbeat at 20 Hz (gate's navigator_timeout 0.5 s)
    status_period: 1.0                  # s
    camera_timeout: 1.0                 # s
    odom_timeout: 0.5                   # s
    tf_timeout: 1.0                     # s
    tf_jump_threshold: 0.5              # m or rad
