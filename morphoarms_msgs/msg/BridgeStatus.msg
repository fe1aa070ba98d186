# State of the serial link to the STM32; published at 1 Hz and on link changes.
std_msgs/Header header

uint8 DISCONNECTED=0
uint8 CONNECTING=1
uint8 CONNECTED=2
# Connected, but the firmware has not answered recently.
uint8 STALE=3
uint8 link_state

string port
# Wire profile: morphogear or ticks.
string profile

uint64 frames_sent
uint64 frames_acknowledged
# Replies that never came (timeout) or sequence numbers found missing.
uint64 replies_missing
uint64 checksum_errors
# Bytes the decoder discarded while looking for a frame.
uint64 bytes_discarded
uint64 reconnects
# JointState messages refused by validation (unknown joint, not finite, out of limits).
uint64 goals_rejected

# Last command -> reply round trip in seconds; negative when none measured yet.
float64 last_round_trip
