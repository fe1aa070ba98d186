# A discrete command recognised from one hand's gesture.
std_msgs/Header header

uint8 LEFT=0
uint8 RIGHT=1
# Which hand made the gesture: LEFT or RIGHT.
uint8 hand

# One word of the command vocabulary: step_forward step_backward step_left step_right
# rotate_left rotate_right cancel_rotation switch_mode arm_forward arm_backward arm_left
# arm_right arm_up arm_down gripper_open gripper_close
string command

# The gait mode the bindings were looked up in (GaitStatus.LOCOMOTION or MANIPULATION).
uint8 mode

# The hand's displacement from neutral in the operator frame (m) when the command fired,
# after mirroring.
geometry_msgs/Vector3 displacement
