"""Sessions: recording, replaying (deterministic core mode and through the real nodes),
golden comparison, the paper's task metrics and the session picture. Importing this
package does not import rclpy; only ``ros_replay`` and ``recorder`` need it."""
