# operator_station: the page on http://127.0.0.1:8080 (see docs/station.md).
# Values equal morphoarms_ros.station.params.STATION_PARAMETERS (a test checks it).
operator_station:
  ros__parameters:
    # Loopback by default. Another interface needs allow_remote: true, and then every
    # button needs the token (printed once at start, or token_file with mode 0600).
    interface: 127.0.0.1
    port: 8080
    allow_remote: false
    token_file: ""
    require_token: false
    # Threshold, release circle, hold time, mirroring and bindings come from here.
    gestures_file: gestures.yaml
    # ... and then follow gesture_node's parameters while it runs (read back this often, s).
    gesture_poll_period: 2.0
    # The gait-type switch sets this gait_node parameter (choices from its descriptor).
    gait_type_parameter: gait.type
    service_timeout: 5.0
    diagnostics_period: 1.0
