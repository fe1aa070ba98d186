# Per-hand state of the gesture recogniser, for an operator display.
std_msgs/Header header

uint8 LEFT=0
uint8 RIGHT=1
uint8 hand

bool calibrated
# Ready to fire: the hand has returned near neutral since the last command.
bool armed
# Held beyond the threshold along one dominant axis (the hold timer is running or fired).
bool firing
# No valid sample for lost_timeout.
bool lost

# Displacement from neutral in the operator frame after mirroring (m).
geometry_msgs/Vector3 displacement
# The command the current excursion points at (empty if none).
string candidate
