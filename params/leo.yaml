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
