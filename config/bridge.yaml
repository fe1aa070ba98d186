# serial_bridge_node: the link to the STM32 (see docs/bridge.md, docs/protocol.md).
# Values equal the defaults declared by the node (tests/test_bridge_config.py checks it).
# Joint limits are shared by every node: config/robot.yaml.
serial_bridge_node:
  ros__parameters:
    # morphogear: today's firmware (byte-compatible); ticks: the new protocol.
    profile: morphogear
    port: /dev/serial/by-id/usb-Silicon_Labs_CP2102_USB_to_UART_Bridge_Controller_0001-if00-port0
    baud: 921600
    write_rate: 50.0
    reply_timeout: 0.1
    stale_reconnect: 2.0
    reconnect_backoff_min: 0.1
    reconnect_backoff_max: 2.0
    read_timeout: 0.005
    morphogear:
      startup_delay: 0.5
      torque_poll_period: 1.0
      # The 16 joints in the order of the 0x03 speeds frame (the authors' order is unclear).
      speed_order: [front_shoulder, front_upper_arm, front_forearm,
                    right_shoulder, right_upper_arm, right_forearm,
                    back_shoulder, back_upper_arm, back_forearm,
                    left_shoulder, left_upper_arm, left_forearm,
                    front_gripper, right_gripper, back_gripper,
                    left_gripper]
      # Firmware slot of each limb (the authors' slots 0..3 are rf, lf, lh, rh).
      slots:
        front: 0
        right: 1
        back: 2
        left: 3
      # Servo-frame constant c per joint: shoulder c - a, upper arm c + a, forearm c - a,
      # gripper c + a (a: whole degrees). The authors' values; grippers the AX centre.
      calibration:
        front_shoulder: 246
        front_upper_arm: 181
        front_forearm: 180
        front_gripper: 150
        right_shoulder: 228
        right_upper_arm: 180
        right_forearm: 146
        right_gripper: 150
        back_shoulder: 228
        back_upper_arm: 177
        back_forearm: 180
        back_gripper: 150
        left_shoulder: 238
        left_upper_arm: 178
        left_forearm: 187
        left_gripper: 150
    ticks:
      heartbeat_period: 0.1
      watchdog_hold: 0.3
      watchdog_torque_off: 2.0
      # Per joint: Dynamixel id, model (firmware_bridge/servo_models.yaml), tick at 0 rad, sign.
      front_shoulder: {servo_id: 1, model: MX-28, zero_tick: 2048, direction: 1}
      front_upper_arm: {servo_id: 2, model: MX-106, zero_tick: 2048, direction: 1}
      front_forearm: {servo_id: 3, model: MX-64, zero_tick: 2048, direction: 1}
      front_gripper: {servo_id: 4, model: AX-12A, zero_tick: 512, direction: 1}
      right_shoulder: {servo_id: 5, model: MX-28, zero_tick: 2048, direction: 1}
      right_upper_arm: {servo_id: 6, model: MX-106, zero_tick: 2048, direction: 1}
      right_forearm: {servo_id: 7, model: MX-64, zero_tick: 2048, direction: 1}
      right_gripper: {servo_id: 8, model: AX-12A, zero_tick: 512, direction: 1}
      back_shoulder: {servo_id: 9, model: MX-28, zero_tick: 2048, direction: 1}
      back_upper_arm: {servo_id: 10, model: MX-106, zero_tick: 2048, direction: 1}
      back_forearm: {servo_id: 11, model: MX-64, zero_tick: 2048, direction: 1}
      back_gripper: {servo_id: 12, model: AX-12A, zero_tick: 512, direction: 1}
      left_shoulder: {servo_id: 13, model: MX-28, zero_tick: 2048, direction: 1}
      left_upper_arm: {servo_id: 14, model: MX-106, zero_tick: 2048, direction: 1}
      left_forearm: {servo_id: 15, model: MX-64, zero_tick: 2048, direction: 1}
      left_gripper: {servo_id: 16, model: AX-12A, zero_tick: 512, direction: 1}
