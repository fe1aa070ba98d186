# Parameters this session was recorded with, applied over config/ by both replay modes.
gait_node:
  ros__parameters:
    arm:
      increment: 0.02
    balance:
      step_duration: 12.5
      sway: 0.04
      sway_time_factor: 1.5
      sweep_time_factor: 1.0
    body_sim:
      contact_tolerance: 0.002
    control_rate: 50.0
    duration:
      arm: 0.2
      cancel_rotation: 6.0
      gripper: 5.0
      rotation: 10.0
      step: 4.0
      switch_mode: 15.0
    frame:
      base: base_link
      odom: odom
    gait:
      type: paper
    geometry:
      body_radius: 0.15
      forearm: 0.275
      shoulder_link: 0.095
      upper_arm: 0.155
    gripper:
      closed: 0.0
      open: 1.2
    idle_publish_rate: 1.0
    lift:
      forearm: -1.5707963267948966
      upper_arm: 0.0
    manipulation:
      forearm: -1.3962634015954636
      side_angle: 0.5235987755982988
      upper_arm: 0.5235987755982988
    rotation:
      angle: 0.5235987755982988
    status_rate: 1.0
    step:
      lead_lift: 0.17453292519943295
      sweep_angle: 0.5235987755982988
      xi_formula: paper
    time_scale: 1.0
    trajectory:
      arc_height: 0.15
      clearance: 0.01
      cycle_time: 4.5
      cycles: 3
      stroke_end: 0.1
      stroke_start: 0.9
