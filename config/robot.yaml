# Values every node shares: the joint limits (radians, inclusive), per joint kind, and the
# servos' Moving Speed the bridge sets at start-up, which caps every gait plan.
# Defaults are the paper's; the authors' code clamps the upper arm at +30 deg instead
# (upper_arm: [-1.5708, 0.5236]), a known variant.
/**:
  ros__parameters:
    joint_limits:
      shoulder: [-0.5235987755982988, 0.5235987755982988]
      upper_arm: [-1.5707963267948966, 0.7853981633974483]
      forearm: [-1.5707963267948966, 1.5707963267948966]
      gripper: [-0.2, 1.6]
    mx_speed: 120  # MX Moving Speed (0.114 rpm units): 1.43 rad/s for every limb joint
    ax_speed: 0  # AX Moving Speed (0.111 rpm units; 0 = maximum): the grippers' no-load speed
