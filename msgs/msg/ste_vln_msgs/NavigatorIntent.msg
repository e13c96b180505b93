# One navigator intent sample as the collision gate received it over iceoryx2, or the loss of
# its sender; the gate publishes each on /collision_gate/navigator_intent so that a recorded bag
# replays exactly what the gate saw live.

# Values of `kind`.
uint8 VELOCITY=0   # the navigator wants (linear_x, angular_z)
uint8 HEARTBEAT=1  # alive, no motion of its own
uint8 LOST=2       # the sender died or left (judged by the gate's receiver)

# stamp: the sender's stamp (informational; the gate times samples by arrival).
builtin_interfaces/Time stamp

# One of the kind constants above.
uint8 kind

# m/s forward and rad/s counter-clockwise (zero unless VELOCITY).
float64 linear_x
float64 angular_z

# The sender's sequence number (0 for LOST).
uint64 seq
