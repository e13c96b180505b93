# Status of the STE-VLN navigator, published on /ste_vln/status on every state change
# and periodically while an instruction is active.

# Navigator states: values of `state`.
uint8 IDLE=0        # no instruction; waiting on /instruction
uint8 RETRIEVING=1  # retrieving event knowledge for the instruction from the KG
uint8 NAVIGATING=2  # running the policy and driving toward `goal`
uint8 ARRIVED=3     # the policy chose STOP: the instruction is done
uint8 STOPPED=4     # halted before arriving (cancelled, or blocked by the collision gate)
uint8 FAILED=5      # gave up; `message` says why
uint8 OBSERVING=6   # capturing the panorama (rotating in place, or one forward view)
uint8 DECIDING=7    # fine retrieval, instruction augmentation and the policy step
uint8 MOVING=8      # driving to `goal`, the waypoint of the last decision

# stamp: when this status was produced; frame_id: unused (see goal.header).
std_msgs/Header header

# One of the state constants above.
uint8 state

# The natural-language instruction being executed (empty when IDLE).
string instruction

# Policy decision step, 0-based, since the instruction was received.
uint32 step

# Step budget: the navigator gives up (FAILED) after this many steps; 0 means no limit.
uint32 max_steps

# The waypoint the navigator is currently driving to (also published on /goal_pose).
# An all-zero pose with an empty frame_id when there is none yet.
geometry_msgs/PoseStamped goal

# Straight-line distance from the robot to `goal` [m]; NaN when unknown.
float64 distance_to_goal

# Human-readable detail: why the state changed, why it failed, what was retrieved.
string message
