# mocap_relay_node: Vicon Tracker UDP Object Stream (and JSON lines) -> /hand/*/pose.
# Values equal morphoarms_ros.mocap.RELAY_DEFAULTS (a test checks it).
mocap_relay_node:
  ros__parameters:
    # Where to listen. Loopback by default; set the interface facing the Vicon PC to
    # receive from it (and list that PC in allowed_senders).
    interface: 127.0.0.1
    port: 51001
    # JSON-lines input for other trackers; -1 disables it, 0 picks a free port.
    json_port: -1
    left_object: left_glove
    right_object: right_glove
    # Comma-separated sender addresses accepted; empty accepts any.
    allowed_senders: ""
    # Operator axis i <- tracker axis axis_map[i] (signed), then rotate by roll, pitch, yaw
    # (deg). The MorphoArms authors' lab used [y, x, -z].
    axis_map: [x, y, z]
    rotation_rpy_deg: [0.0, 0.0, 0.0]
    max_datagram_bytes: 2048
    # receive: stamp = arrival time; frame: first arrival + frame_number / frame_rate.
    stamp_source: receive
    frame_rate: 100.0
    # Warn when a hand has had no valid pose for this long (s).
    stale_timeout: 0.5
    frame_id: operator
    # Sensor-data QoS by default; reliable for recorders that want every sample.
    qos_reliability: best_effort
    qos_depth: 5
    diagnostics_period: 1.0
