# State of the gait engine: published on every change and at 1 Hz.
std_msgs/Header header

uint8 LOCOMOTION=0
uint8 MANIPULATION=1
uint8 TRANSITION=2
uint8 mode

# True while a primitive runs; new commands other than cancel_rotation are then rejected.
bool busy
# Name of the running primitive (a command word), empty when idle.
string active_primitive
# Progress of the running primitive, 0..1.
float32 progress
# Planned duration of the running primitive (s, 0 when idle), and whether the servos'
# configured speed made it longer than its duration parameter asks.
float32 duration
bool stretched

# The gait type steps are planned with (gait_node's gait.type: paper, balanced, trajectory).
string gait_type

# The last command received, whether it was accepted and, if not, why.
string last_command
bool last_accepted
string last_reason

uint32 commands_accepted
uint32 commands_rejected
