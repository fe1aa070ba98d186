# Gesture bindings: mode -> hand -> direction -> command word (data, not code).
# Directions are in the operator frame after mirroring (+x towards the robot, +y the
# operator's left, +z up). An unbound direction does nothing. TRANSITION (the gait is
# switching modes) binds nothing, so no gesture fires while the robot reconfigures.
# Loaded by gesture_node (parameter bindings_file) and by the session replay.
locomotion:
  right:
    "+x": step_forward
    "-x": step_backward
    "+y": step_left
    "-y": step_right
  left:
    "+y": rotate_left
    "-y": rotate_right
    "-x": cancel_rotation
    "+z": switch_mode
manipulation:
  right:
    "+x": arm_forward
    "-x": arm_backward
    "+y": arm_left
    "-y": arm_right
    "+z": arm_up
    "-z": arm_down
  left:
    "+y": gripper_open
    "-y": gripper_close
    "+z": switch_mode
transition: {}
