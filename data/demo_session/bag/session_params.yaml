# Parameters this session was recorded with, applied over config/ by both replay modes.
gait_node:
  ros__parameters:
    time_scale: 0.5
