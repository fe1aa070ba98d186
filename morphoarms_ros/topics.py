"""Default names of the pipeline's topics, services and actions (all remappable)."""
HAND_POSE = {"left": "/hand/left/pose", "right": "/hand/right/pose"}
HAND_STATE = {"left": "/hand/left/state", "right": "/hand/right/state"}
GESTURE_COMMANDS = "/gesture_commands"
GAIT_STATUS = "/gait_status"
JOINT_COMMANDS = "/joint_commands"
JOINT_STATES = "/joint_states"
BODY_POSE = "/body_pose"
BODY_ODOM = "/body_odom"
BRIDGE_STATUS = "/bridge_status"
DIAGNOSTICS = "/diagnostics"
CLOCK = "/clock"
TWIN_BODY_POSE = "/twin/body_pose"
TWIN_BALL_POSE = "/twin/ball_pose"
TWIN_JOINT_TORQUES = "/twin/joint_torques"

SET_MODE = "/gait/set_mode"
EXECUTE = "/gait/execute"
STOP = "/gait/stop"
CALIBRATE_NEUTRAL = "/gesture/calibrate_neutral"
BRIDGE_TORQUE = "/bridge/torque"
BRIDGE_REBOOT = "/bridge/reboot"

#: The topics a session recording holds (``morphoarms record`` and the Pi's ros2 bag line).
SESSION_TOPICS = (HAND_POSE["left"], HAND_POSE["right"], GESTURE_COMMANDS, GAIT_STATUS,
                  JOINT_COMMANDS, JOINT_STATES, BODY_POSE, BRIDGE_STATUS)
