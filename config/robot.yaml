# Values every node shares: the joint limits (radians, inclusive), per joint kind.
# Defaults are the paper's; the authors' code clamps the upper arm at +30 deg instead
# (upper_arm: [-1.5708, 0.5236]), a known variant.
/**:
  ros__parameters:
    joint_limits:
      shoulder: [-0.5235987755982988, 0.5235987755982988]
      upper_arm: [-1.5707963267948966, 0.7853981633974483]
      forearm: [-1.5707963267948966, 1.5707963267948966]
      gripper: [-0.2, 1.6]
