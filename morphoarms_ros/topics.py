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
ROBOT_DESCRIPTION = "/robot_description"
TF = "/tf"
TF_STATIC = "/tf_static"
SCENE_MARKERS = "/scene_markers"

SET_MODE = "/gait/set_mode"
EXECUTE = "/gait/execute"
STOP = "/gait/stop"
CALIBRATE_NEUTRAL = "/gesture/calibrate_neutral"
BRIDGE_TORQUE = "/bridge/torque"
BRIDGE_REBOOT = "/bridge/reboot"

#: The topics a session recording holds (``morphoarms record`` and the Pi's ros2 bag line):
#: the pipeline's, and what shows the robot in RViz or Foxglove.
SESSION_TOPICS = (HAND_POSE["left"], HAND_POSE["right"], GESTURE_COMMANDS, GAIT_STATUS,
                  JOINT_COMMANDS, JOINT_STATES, BODY_POSE, BRIDGE_STATUS,
                  ROBOT_DESCRIPTION, TF, TF_STATIC, SCENE_MARKERS)
