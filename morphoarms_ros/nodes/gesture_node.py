"""gesture_node: hand poses + gait mode -> /gesture_commands, per-hand state, calibration.

All behaviour lives in :class:`morphoarms_ros.gestures.GestureStage` (the recogniser, the
gait mode, the stamp time base and the lost-hand tick); this node converts messages,
hands the gait mode from /gait_status to it, and applies parameter changes. The session
replay drives the same stage at the same times.
"""
from __future__ import annotations

import sys

from builtin_interfaces.msg import Time as TimeMsg
from geometry_msgs.msg import PoseStamped, Vector3
from morphoarms_msgs.msg import GaitStatus, GestureCommand, HandState
from morphoarms_msgs.srv import CalibrateNeutral
from rclpy.node import Node
from rclpy.qos import QoSProfile, qos_profile_sensor_data
from rclpy.serialization import deserialize_message

from morphoarms_ros import topics
from morphoarms_ros.gestures import (GESTURE_PARAMETERS, HANDS, STATE_PERIOD, GestureConfig,
                                     GestureRecognizer, GestureStage)
from morphoarms_ros.mocap.pose_cdr import decode_pose_stamped
from morphoarms_ros.node_runtime import run_node
from morphoarms_ros.ros_params import declare_parameters, on_parameters_changed
from morphoarms_ros.vocabulary import Hand, Mode

#: Sensor-data QoS (best effort, matches reliable publishers too) with room for bursts: at
#: a 1 kHz tracker the default depth of 5 drops samples whenever the executor stalls.
POSE_QOS = QoSProfile(**{**{k: getattr(qos_profile_sensor_data, k) for k in
                            ("reliability", "durability", "history")}, "depth": 50})
PARAMETERS = GESTURE_PARAMETERS + (STATE_PERIOD,)


class GestureNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("gesture_node", **kwargs)
        self._params = declare_parameters(self, PARAMETERS)
        self.stage = GestureStage(GestureConfig.from_params(self._params))
        self._recognizer = self.stage.recognizer
        self._mode_known = False
        self.rejected_poses = 0
        self._commands = self.create_publisher(GestureCommand, topics.GESTURE_COMMANDS, 10)
        self._states = {hand: self.create_publisher(HandState, topics.HAND_STATE[hand], 10)
                        for hand in HANDS}
        for hand in HANDS:  # as bytes: see _on_pose_bytes
            self.create_subscription(PoseStamped, topics.HAND_POSE[hand],
                                     lambda raw, hand=hand: self._on_pose_bytes(hand, raw),
                                     POSE_QOS, raw=True)
        self.create_subscription(GaitStatus, topics.GAIT_STATUS, self._on_gait_status, 10)
        self.create_service(CalibrateNeutral, topics.CALIBRATE_NEUTRAL, self._on_calibrate)
        on_parameters_changed(self, self._apply)
        self.create_timer(self._params["state_period"], self._tick)
        config = self._recognizer.config
        self.get_logger().info(
            f"gestures: threshold {config.threshold:.3f} m, hold {config.hold_time:.2f} s, "
            f"mirror {'on' if config.mirror else 'off'}; mode {self.stage.mode.label} until "
            f"{topics.GAIT_STATUS} says otherwise")

    # -- inputs ---------------------------------------------------------------------
    def _arrival(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _now(self) -> float:
        """Now on the time base of the pose stamps (see GestureStage)."""
        return self.stage.now(self._arrival())

    def _on_pose_bytes(self, hand: str, raw: bytes) -> None:
        """A pose as its CDR bytes, its fields read directly: deserialising builds six
        message objects, most of what a pose cost the node (130 us of 190 in a lockstep
        replay); any other layout is deserialised."""
        fields = decode_pose_stamped(raw)
        if fields is None:
            try:
                msg = deserialize_message(raw, PoseStamped)
            except Exception as exc:  # noqa: BLE001 - rclpy's RMWError: bytes of no PoseStamped
                self._reject(hand, f"{len(raw)} bytes that are no PoseStamped ({type(exc).__name__})")
                return
            p = msg.pose.position
            fields = (msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id,
                      (p.x, p.y, p.z))
        sec, nanosec, frame_id, position = fields
        # as a replay reads it: a stamp before 1970 is a time like any other (rclpy's Time
        # would raise), and one older than the previous pose is rejected by the recognizer
        stamp_ns = sec * 1_000_000_000 + nanosec
        before = self._recognizer.counters(hand).valid_samples
        for gesture in self.stage.on_pose(hand, self._arrival(), stamp_ns * 1e-9, position):
            out = GestureCommand(hand=int(Hand.parse(gesture.hand)), command=gesture.command,
                                 mode=int(gesture.mode),
                                 displacement=Vector3(x=gesture.displacement[0],
                                                      y=gesture.displacement[1],
                                                      z=gesture.displacement[2]))
            out.header.stamp = TimeMsg(sec=sec, nanosec=nanosec)
            out.header.frame_id = frame_id
            self._commands.publish(out)
            self.get_logger().info(f"{hand} hand: {gesture.command}"
                                   f"{' (repeat)' if gesture.repeat else ''} in {gesture.mode.label}")
        if self._recognizer.counters(hand).valid_samples == before:
            self._reject(hand, "not finite or older than the previous one")

    def _reject(self, hand: str, why: str) -> None:
        self.rejected_poses += 1
        self.get_logger().warning(f"{hand} pose rejected ({why}); {self.rejected_poses} so far",
                                  throttle_duration_sec=5.0)

    def _on_gait_status(self, msg: GaitStatus) -> None:
        try:
            mode = Mode(msg.mode)
        except ValueError:
            self.get_logger().warning(f"ignoring {topics.GAIT_STATUS} with unknown mode {msg.mode}")
            return
        if mode != self.stage.mode or not self._mode_known:
            self.get_logger().info(f"gait mode: {mode.label}")
        self.stage.mode = mode
        self._mode_known = True

    def _on_calibrate(self, request: CalibrateNeutral.Request, response: CalibrateNeutral.Response):
        if request.hand == CalibrateNeutral.Request.BOTH:
            hands = list(HANDS)
        elif request.hand in (CalibrateNeutral.Request.LEFT, CalibrateNeutral.Request.RIGHT):
            hands = [Hand(request.hand).label]
        else:
            response.success = False
            response.message = f"unknown hand {request.hand}; expected LEFT, RIGHT or BOTH"
            return response
        neutral = ((request.neutral.x, request.neutral.y, request.neutral.z)
                   if request.use_given else None)
        done = []
        try:
            results = self._recognizer.calibrate_hands(hands, self._now(), neutral).items()
        except ValueError as exc:
            response.success = False
            response.message = str(exc)
            self.get_logger().warning(f"calibration refused: {exc}")
            return response
        for hand, value in results:
            done.append(f"{hand} ({value[0]:.3f}, {value[1]:.3f}, {value[2]:.3f})")
        response.success = True
        response.message = "neutral set: " + ", ".join(done)
        self.get_logger().info(response.message)
        return response

    def _apply(self, changes: dict) -> str | None:
        try:
            config = GestureConfig.from_params(changes, base=self._recognizer.config)
        except (ValueError, TypeError, OSError) as exc:
            return str(exc)
        self._recognizer.reconfigure(config)
        self._params.update(changes)
        self.get_logger().info("gesture parameters changed: " + ", ".join(
            f"{k}={v}" for k, v in changes.items()))
        return None

    # -- outputs --------------------------------------------------------------------
    def _tick(self) -> None:
        now = self.get_clock().now()
        arrival = now.nanoseconds * 1e-9
        t = self.stage.now(arrival)
        for hand in self.stage.tick(arrival):
            self.get_logger().warning(f"{hand} hand lost: no valid pose for over "
                                      f"{self._recognizer.config.lost_timeout:.2f} s; disarmed")
        # One message per hand, made once and refilled (publish serialises it at once).
        try:
            messages = self._state_messages
        except AttributeError:
            messages = self._state_messages = {hand: HandState(hand=int(Hand.parse(hand)))
                                               for hand in HANDS}
        for hand in HANDS:
            status = self._recognizer.hand_state(hand, t)
            msg = messages[hand]
            msg.calibrated, msg.armed = status.calibrated, status.armed
            msg.firing, msg.lost = status.firing, status.lost
            d = msg.displacement
            d.x, d.y, d.z = status.displacement
            msg.candidate = status.candidate
            msg.header.stamp = now.to_msg()
            self._states[hand].publish(msg)

    @property
    def recognizer(self) -> GestureRecognizer:
        return self._recognizer

    @property
    def mode(self) -> Mode:
        """The gait mode the bindings are looked up in (from /gait_status)."""
        return self.stage.mode


def main(args=None) -> int:
    return run_node(lambda: GestureNode(), args)


if __name__ == "__main__":
    sys.exit(main())
