# gait_node parameters (values equal the defaults declared in morphoarms_ros/gait/config.py).
# Angles in radians, lengths in metres, durations in seconds (multiplied by time_scale).
# The joint limits come from robot.yaml (/**).
gait_node:
  ros__parameters:
    control_rate: 50.0  # Rate of /joint_commands while moving (Hz)
    idle_publish_rate: 1.0  # Rate of /joint_commands while idle (Hz); 0 publishes only once on becoming idle
    status_rate: 1.0  # Rate of /gait_status besides every change (Hz)
    time_scale: 1.0  # Multiplies every primitive duration
    # The joint speed limits come from robot.yaml's mx_speed / ax_speed (what the bridge sets).
    gait:
      type: "paper"  # paper (both side limbs together, 4 s), balanced (sway, one limb at a time) or trajectory (foot paths)
    duration:
      step: 4.0  # One step in any direction (s; paper: 4 s)
      rotation: 10.0  # Rotation in place (s; paper: 10 s)
      cancel_rotation: 6.0  # Return to stance after a cancelled rotation, all four limbs (s)
      switch_mode: 15.0  # Mode switch (s; paper: 15 s)
      gripper: 5.0  # Gripper open or close (s; paper: 5 s)
      arm: 0.2  # One manipulator increment (s; paper: instant, so only the speed limit slows it)
    geometry:
      body_radius: 0.15  # Body centre to shoulder yaw axis (m); an assumption, not in the paper
      shoulder_link: 0.095  # Shoulder link L_Sh (m)
      upper_arm: 0.155  # Upper arm L_UA (m)
      forearm: 0.275  # Forearm L_FA (m)
    step:
      sweep_angle: 0.5235987755982988  # Shoulder extreme of the supporting limbs during a step (rad)
      lead_lift: 0.17453292519943295  # Upper-arm raise of the leading and trailing limbs during the sweep (rad)
      xi_formula: "paper"  # Lift compensation: paper, corrected (authors' later code) or straight (exact chord)
    balance:  # the balanced gait only
      sway: 0.04  # Before a limb is lifted, the body moves until its centre is this far inside the triangle of the other three feet (m)
      sway_time_factor: 1.5  # A sway's share of its primitive's time, relative to its joint travel
      sweep_time_factor: 1.0  # The sweep's share of a step's time, relative to its joint travel
      step_duration: 12.5  # One step (s; replaces duration.step)
    trajectory:  # the trajectory gait only
      cycle_time: 4.5  # One foot-path cycle (s; the authors' 4 s needs 4.34 s at mx_speed 120)
      cycles: 3  # Foot-path cycles per step command
      stroke_start: 0.9  # Stroke start, share of the longest reach S in front of the upper-arm joint
      stroke_end: 0.1  # Stroke end, share of S
      clearance: 0.01  # The foot path's ground line lies this much higher than the stance foot (m)
      arc_height: 0.15  # Height of the return arc, share of the stroke's length
    rotation:
      angle: 0.5235987755982988  # Shoulder rotation of a turn in place (rad)
    lift:
      upper_arm: 0.0  # Upper arm of a lifted limb (rad)
      forearm: -1.5707963267948966  # Forearm of a lifted limb (rad)
    manipulation:
      side_angle: 0.5235987755982988  # How far the two side limbs turn forward in manipulation mode (rad)
      upper_arm: 0.5235987755982988  # Upper arm of the raised forward limb (rad)
      forearm: -1.3962634015954636  # Forearm of the raised forward limb (rad)
    gripper:
      open: 1.2  # Gripper angle when open (rad)
      closed: 0.0  # Gripper angle when closed (rad)
    arm:
      increment: 0.02  # Gripper displacement per arm command (m)
    body_sim:
      contact_tolerance: 0.002  # A foot within this height of the lowest foot is on the ground (m)
    frame:
      odom: "odom"  # Frame of /body_pose and /body_odom
      base: "base_link"  # Child frame of /body_odom
