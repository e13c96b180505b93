# State of the collision gate, published on /collision_gate/state with every gated command
# and at the fail-safe rate while stopped.

# Gate actions: values of `action`.
uint8 NONE=0      # command passed through unchanged
uint8 STOP=1      # zero velocity: an obstacle is in the stop zone or contact cannot be avoided
uint8 SLOWDOWN=2  # command scaled down inside a slowdown zone
uint8 LIMIT=3     # command clamped to a speed or acceleration limit
uint8 APPROACH=4  # command scaled so the robot stops time_before_collision ahead of contact
uint8 FAULT=5     # fail-safe zero: stale or missing input, invalid command, dead navigator, ...

# stamp: time of the gated command (bag time in replay); frame_id: the base frame the
# zones, the obstacle point and the velocities are expressed in (e.g. base_link).
std_msgs/Header header

# One of the action constants above.
uint8 action

# Why: human-readable, e.g. "scan stale: 0.92 s > source_timeout 0.8 s" (empty for NONE).
string reason

# Predicted time until contact at the commanded velocity [s]; inf when none is predicted.
float64 time_to_collision

# Distance from the footprint to the nearest obstacle point [m]; inf when no point is seen.
float64 nearest_obstacle_distance

# The nearest obstacle point in header.frame_id [m]; all zero when there is none.
geometry_msgs/Point nearest_obstacle

# The velocity command received (from the navigator or teleop) and the one sent to /cmd_vel.
geometry_msgs/Twist cmd_vel_in
geometry_msgs/Twist cmd_vel_out

# Name of the zone (polygon) that decided `action`, e.g. "stop_zone"; empty for NONE.
string polygon

# Input sources and the age of their newest data at `header.stamp` [s]; parallel arrays,
# e.g. ["scan", "cmd_vel", "navigator"]; inf when a source has sent nothing yet.
string[] source_names
float64[] source_ages
