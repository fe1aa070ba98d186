# twin_node parameters (values equal the defaults declared in morphoarms_ros/twin/serve.py).
# The servo calibration is the bridge's (bridge.yaml), as if the robot were calibrated
# correctly.
twin_node:
  ros__parameters:
    profile: "morphogear"  # Wire profile the simulated STM32 speaks
    link: ""  # Stable symlink to the pty (empty: print the pty's own path)
    scene: "paper_task"  # Task scene around the robot ('none': a bare floor)
    timestep: 0.001  # Physics time step (s)
    publish_rate: 30.0  # Rate of /twin/body_pose, /twin/ball_pose, /twin/joint_torques (Hz)
    frame_id: "world"  # Frame of the twin's poses (x east, y north, z up)
