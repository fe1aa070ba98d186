# gesture_node: the virtual joystick per hand (see docs/gestures.md).
# Values equal the defaults of morphoarms_ros.gestures.GestureConfig (a test checks it).
gesture_node:
  ros__parameters:
    # Reach along one axis that selects a direction (m); long on purpose (the paper),
    # "for an experienced operator this parameter can be reduced".
    threshold: 0.15
    # Re-arm once back within release_ratio * threshold of neutral.
    release_ratio: 0.5
    # The selected axis must be this many times larger than each of the other two.
    dominance_ratio: 2.0
    hold_time: 0.15
    # Arm commands repeat while the hand is held out; 0 disables.
    arm_repeat_period: 0.5
    # The operator sits opposite the robot: y is negated before binding.
    mirror: true
    calibration_time: 1.0
    lost_timeout: 0.5
    neutral:
      # true: use the neutrals below instead of calibrating from the first samples.
      from_config: false
      left: [0.0, 0.0, 0.0]
      right: [0.0, 0.0, 0.0]
    bindings_file: bindings.yaml
