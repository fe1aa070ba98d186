"""operator_station: the topics -> the station page; the page's buttons -> the services.

All the page's state is :class:`morphoarms_ros.station.state.StationState`; the web server
is :class:`morphoarms_ros.station.server.StationServer` (its own threads); who may press
buttons is :func:`morphoarms_ros.station.access.access_policy`. This node converts the
messages, calls the services for the buttons, and reports on /diagnostics.
"""
from __future__ import annotations

import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from morphoarms_msgs.msg import BridgeStatus, GaitStatus, GestureCommand, HandState
from morphoarms_msgs.srv import CalibrateNeutral, SetMode
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import DescribeParameters, GetParameters, SetParameters
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from rclpy.qos import qos_profile_sensor_data
from rclpy.time import Time
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger

from firmware_bridge.joints import JOINT_NAMES
from morphoarms_ros import topics
from morphoarms_ros.gestures import HANDS, GestureConfig, load_gesture_config
from morphoarms_ros.node_runtime import run_node
from morphoarms_ros.nodes.diagnostics import diagnostic_array
from morphoarms_ros.ros_params import declare_parameters
from morphoarms_ros.station.access import access_policy
from morphoarms_ros.station.params import STATION_PARAMETERS
from morphoarms_ros.station.robot_model import parse_urdf, robot_urdf
from morphoarms_ros.station.server import BadRequest, StationServer
from morphoarms_ros.thread_faults import ThreadFaults
from morphoarms_ros.station.state import StationState, gesture_view_config, yaw_of
from morphoarms_ros.vocabulary import Hand, Mode

#: The gesture node's parameters the page draws (read back while it runs).
LIVE_GESTURE_PARAMETERS = ("threshold", "release_ratio", "dominance_ratio", "hold_time", "mirror",
                           "bindings_file")
#: How often a button waiting for its service (to be discovered, to answer) looks again (s).
SERVICE_POLL_PERIOD = 0.02


def _seconds(stamp) -> float:
    return Time.from_msg(stamp).nanoseconds * 1e-9


class OperatorStation(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("operator_station", **kwargs)
        self._params = declare_parameters(self, STATION_PARAMETERS)
        p = self._params
        policy = access_policy(p["interface"], p["allow_remote"], p["token_file"], p["require_token"])
        gestures = load_gesture_config(p["gestures_file"])
        self.state = StationState(gestures)
        self._refused_messages = 0
        urdf, source = robot_urdf()
        self._model = {"robot": parse_urdf(urdf), "robot_source": source,
                       "joint_names": list(JOINT_NAMES), "gestures": gesture_view_config(gestures),
                       "scene": _scene()}
        self._calibrate = self.create_client(CalibrateNeutral, topics.CALIBRATE_NEUTRAL)
        self._set_mode = self.create_client(SetMode, topics.SET_MODE)
        self._torque = self.create_client(SetBool, topics.BRIDGE_TORQUE)
        self._stop = self.create_client(Trigger, topics.STOP)
        gait_node = "/gait_node"
        self._gait_describe = self.create_client(DescribeParameters, f"{gait_node}/describe_parameters")
        self._gait_get = self.create_client(GetParameters, f"{gait_node}/get_parameters")
        self._gait_set = self.create_client(SetParameters, f"{gait_node}/set_parameters")
        self._gait_query = None
        self._gait_query_sent = 0.0
        self.server = StationServer(
            self.state, lambda: self._model,
            {"calibrate": self._on_calibrate, "mode": self._on_mode, "torque": self._on_torque,
             "stop": self._on_stop, "gait_type": self._on_gait_type},
            policy, p["interface"], p["port"], log=lambda line: self.get_logger().info(line),
            faults=ThreadFaults("operator_station", self.get_logger().error))
        for name in ("joint_states", "joint_commands"):
            self.create_subscription(
                JointState, getattr(topics, name.upper()),
                lambda msg, name=name: self.state.on_joints(
                    name, msg.name, msg.position, msg.effort, _seconds(msg.header.stamp),
                    time.monotonic()), qos_profile_sensor_data if name == "joint_states" else 10)
        for body_source, topic in (("kinematic", topics.BODY_POSE), ("twin", topics.TWIN_BODY_POSE)):
            self.create_subscription(PoseStamped, topic,
                                     lambda msg, s=body_source: self._on_body(s, msg), 10)
        self.create_subscription(PoseStamped, topics.TWIN_BALL_POSE, self._on_ball, 10)
        for hand in HANDS:
            self.create_subscription(HandState, topics.HAND_STATE[hand],
                                     lambda msg, hand=hand: self._on_hand(hand, msg), 10)
        self.create_subscription(GaitStatus, topics.GAIT_STATUS, self._on_gait_status, 10)
        self.create_subscription(GestureCommand, topics.GESTURE_COMMANDS, self._on_gesture, 10)
        self.create_subscription(BridgeStatus, topics.BRIDGE_STATUS, self._on_bridge_status, 10)
        # The joysticks follow the gesture node's parameters when they change at run time.
        self._gesture_params = self.create_client(GetParameters, "/gesture_node/get_parameters")
        self._gesture_query = None
        self.create_timer(p["gesture_poll_period"], self._poll_gesture_parameters)
        self.create_timer(p["gesture_poll_period"], self._poll_gait_type)
        self._diagnostics = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, 10)
        self.create_timer(p["diagnostics_period"], self._publish_diagnostics)
        self.server.start()
        also = f" (also {', '.join(self.server.urls[1:])})" if len(self.server.urls) > 1 else ""
        self.get_logger().info(f"station on {self.server.url}{also} (robot drawn from {source})")
        if policy.generated:
            # Printed once to the terminal only: the ROS log files must not keep it.
            for url in self.server.urls:
                print(f"station: buttons need the token; open {url}?token={policy.token}", flush=True)
        elif policy.requires_token:
            self.get_logger().info(f"buttons need the token from {p['token_file']}")

    # -- topics -------------------------------------------------------------------
    def _on_body(self, source: str, msg: PoseStamped) -> None:
        p, q = msg.pose.position, msg.pose.orientation
        if not self.state.on_body_pose(source, (p.x, p.y, p.z), yaw_of(q.x, q.y, q.z, q.w),
                                       time.monotonic()):
            self._refused_messages += 1
            self.get_logger().warning(f"{source} body pose not finite: not drawn "
                                      f"({self._refused_messages} refused so far)", throttle_duration_sec=5.0)

    def _on_ball(self, msg: PoseStamped) -> None:
        p = msg.pose.position
        if not self.state.on_ball((p.x, p.y, p.z), time.monotonic()):
            self._refused_messages += 1
            self.get_logger().warning(f"ball pose not finite: not drawn ({self._refused_messages} "
                                      f"refused so far)", throttle_duration_sec=5.0)

    def _on_hand(self, hand: str, msg: HandState) -> None:
        d = msg.displacement
        self.state.on_hand(hand, msg.calibrated, msg.armed, msg.firing, msg.lost, (d.x, d.y, d.z),
                           msg.candidate, time.monotonic())

    def _on_gait_status(self, msg: GaitStatus) -> None:
        self.state.on_gait_status(msg.mode, msg.busy, msg.active_primitive, msg.progress,
                                  msg.last_command, msg.last_accepted, msg.last_reason,
                                  msg.commands_accepted, msg.commands_rejected, time.monotonic())

    def _on_gesture(self, msg: GestureCommand) -> None:
        hand = Hand(msg.hand).label if msg.hand in (Hand.LEFT, Hand.RIGHT) else str(msg.hand)
        self.state.on_gesture_command(hand, msg.command, msg.mode, _seconds(msg.header.stamp),
                                      time.monotonic())

    def _on_bridge_status(self, msg: BridgeStatus) -> None:
        self.state.on_bridge_status(msg.link_state, msg.port, msg.profile, msg.frames_sent,
                                    msg.frames_acknowledged, msg.replies_missing,
                                    msg.checksum_errors, msg.bytes_discarded, msg.reconnects,
                                    msg.goals_rejected, msg.last_round_trip, time.monotonic())

    def _poll_gesture_parameters(self) -> None:
        if self._gesture_query is not None or not self._gesture_params.service_is_ready():
            return
        self._gesture_query = self._gesture_params.call_async(GetParameters.Request(names=list(LIVE_GESTURE_PARAMETERS)))
        self._gesture_query.add_done_callback(self._on_gesture_parameters)

    def _on_gesture_parameters(self, future) -> None:
        self._gesture_query = None
        if future.exception() is not None or future.result() is None:
            return
        values = {name: parameter_value_to_python(value) for name, value in
                  zip(LIVE_GESTURE_PARAMETERS, future.result().values)}
        values = {k: v for k, v in values.items() if v is not None}
        try:
            config = GestureConfig.from_params(values, base=self.state.gestures)
        except (ValueError, TypeError, OSError) as exc:
            self.get_logger().warning(f"gesture_node's parameters cannot be drawn: {exc}",
                                      throttle_duration_sec=30.0)
            return
        if config == self.state.gestures and config.bindings == self.state.gestures.bindings:
            return
        # The model first, then the version the page watches: a page that fetches the model
        # in between gets the new one under the old version and simply fetches it again.
        self._model = dict(self._model, gestures=gesture_view_config(config))
        if self.state.set_gestures(config):
            self.get_logger().info(f"joysticks follow gesture_node: threshold {config.threshold:.3f} m, "
                                   f"release {config.release:.3f} m, hold {config.hold_time:.2f} s")

    def _poll_gait_type(self) -> None:
        """The gait-type choices from gait_node's parameter descriptor, and its value."""
        name = self._params["gait_type_parameter"]
        if self._gait_query is not None and time.monotonic() - self._gait_query_sent > 10.0:
            self._gait_query.cancel()  # gait_node went away mid-question: ask again later
            self._gait_query = None
        if not name or self._gait_query is not None:
            return
        self._gait_query_sent = time.monotonic()
        if not self.state.gait_types.get("choices"):
            if not self._gait_describe.service_is_ready():
                return
            self._gait_query = self._gait_describe.call_async(DescribeParameters.Request(names=[name]))
            self._gait_query.add_done_callback(self._on_gait_descriptor)
        elif self._gait_get.service_is_ready():
            self._gait_query = self._gait_get.call_async(GetParameters.Request(names=[name]))
            self._gait_query.add_done_callback(self._on_gait_value)

    def _on_gait_descriptor(self, future) -> None:
        self._gait_query = None
        if future.exception() is not None or future.result() is None or not future.result().descriptors:
            return
        constraint = future.result().descriptors[0].additional_constraints
        choices = [c.strip() for c in constraint.partition("one of:")[2].split(",") if c.strip()]
        if choices:
            self.state.set_gait_types({"parameter": self._params["gait_type_parameter"],
                                       "choices": choices, "value": None})

    def _on_gait_value(self, future) -> None:
        self._gait_query = None
        if future.exception() is not None or future.result() is None or not future.result().values:
            return
        value = parameter_value_to_python(future.result().values[0])
        if isinstance(value, str) and value != self.state.gait_types.get("value"):
            self.state.set_gait_types(dict(self.state.gait_types, value=value))

    # -- buttons (called from the server's threads) ---------------------------------
    def _call(self, client, request, what: str):
        """Call a service within service_timeout, its discovery included: a button pressed
        while the station is still discovering its node (the first seconds after start-up,
        on a loaded machine) waits for it rather than failing. On shutdown it stops waiting."""
        timeout = self._params["service_timeout"]
        deadline = time.monotonic() + timeout
        if not self._wait(client.service_is_ready, deadline):
            return None, self._gave_up(what, f"{client.srv_name} is not available after {timeout:g} s "
                                             "(is its node running?)")
        future = client.call_async(request)
        if not self._wait(future.done, deadline):
            future.cancel()
            return None, self._gave_up(what, f"no answer from {client.srv_name} within {timeout:g} s")
        if future.exception() is not None:
            return None, f"{what}: {future.exception()}"
        return future.result(), ""

    def _wait(self, condition, deadline: float) -> bool:
        """Whether ``condition()`` came true before ``deadline`` (monotonic); False at once
        when the station shuts down."""
        while not condition():
            if time.monotonic() >= deadline or not self.context.ok():
                return False
            time.sleep(SERVICE_POLL_PERIOD)
        return True

    def _gave_up(self, what: str, why: str) -> str:
        return f"{what}: {why if self.context.ok() else 'the station is shutting down'}"

    def _on_calibrate(self, body: dict) -> tuple[bool, str]:
        hands = {"left": CalibrateNeutral.Request.LEFT, "right": CalibrateNeutral.Request.RIGHT,
                 "both": CalibrateNeutral.Request.BOTH}
        hand = body.get("hand", "both")
        if not isinstance(hand, str) or hand not in hands:
            raise BadRequest(f"hand must be left, right or both, not {str(hand)[:40]!r}")
        response, error = self._call(self._calibrate, CalibrateNeutral.Request(hand=hands[hand]),
                                     "recalibrate neutral")
        return (False, error) if response is None else (response.success, response.message)

    def _on_mode(self, body: dict) -> tuple[bool, str]:
        word = body.get("mode")
        if not isinstance(word, str):
            raise BadRequest("mode must be locomotion or manipulation")
        try:
            mode = Mode.parse(word[:40])
        except ValueError as exc:
            raise BadRequest(str(exc)) from None
        if mode == Mode.TRANSITION:
            raise BadRequest("transition is not a mode one can ask for")
        response, error = self._call(self._set_mode, SetMode.Request(mode=int(mode)), "switch mode")
        return (False, error) if response is None else (response.success, response.message)

    def _on_torque(self, body: dict) -> tuple[bool, str]:
        on = body.get("on")
        if not isinstance(on, bool):
            raise BadRequest("torque needs on: true or false")
        response, error = self._call(self._torque, SetBool.Request(data=on),
                                     f"torque {'on' if on else 'off'}")
        if response is None:
            return False, error
        self.state.on_torque_request(on, response.success)
        return response.success, response.message

    def _on_stop(self, body: dict) -> tuple[bool, str]:
        response, error = self._call(self._stop, Trigger.Request(), "stop")
        return (False, error) if response is None else (response.success, response.message)

    def _on_gait_type(self, body: dict) -> tuple[bool, str]:
        """Set the gait type on gait_node through its parameter service (idle only)."""
        name = self._params["gait_type_parameter"]
        choices = self.state.gait_types.get("choices") or []
        kind = body.get("type")
        if not isinstance(kind, str):
            raise BadRequest("type must be a string")
        if not choices:
            return False, f"gait_node does not offer {name} (is it running? does it have the parameter?)"
        if kind not in choices:
            raise BadRequest(f"type must be one of {', '.join(choices)}, not {kind[:40]!r}")
        gait = self.state.snapshot(time.monotonic())["gait"]
        if gait is not None and gait["busy"]:
            return False, f"cannot change {name} while {gait['primitive'] or 'a primitive'} runs; press Stop or wait"
        request = SetParameters.Request(parameters=[ParameterMsg(
            name=name, value=ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=kind))])
        response, error = self._call(self._gait_set, request, f"gait type {kind}")
        if response is None:
            return False, error
        result = response.results[0] if response.results else None
        if result is None or not result.successful:
            return False, f"gait_node refused {name}={kind}: {result.reason if result else 'no answer'}"
        self.state.set_gait_types(dict(self.state.gait_types, value=kind))
        return True, f"{name} is now {kind}"

    # -- diagnostics ----------------------------------------------------------------
    def _publish_diagnostics(self) -> None:
        values = {"url": self.server.url, "requests_refused": self.server.requests_refused,
                  **{f"refused.{cause}": n for cause, n in sorted(self.server.refusals.items())},
                  "streams": self.server.streams, "streams_evicted": self.server.streams_evicted,
                  "connections_evicted": self.server.connections_evicted,
                  "messages_refused": self._refused_messages + self.state.joints_refused,
                  "view_only_without_token": self.server.policy.requires_token,
                  **self.server.faults.values()}
        new_faults = self.server.faults.new_since_report()
        level, message = (DiagnosticStatus.OK, f"serving {self.server.url}") if not new_faults else (
            DiagnosticStatus.ERROR, f"{new_faults} unexpected error(s) in its threads since the "
                                    f"last report (still serving): {self.server.faults.last}")
        self._diagnostics.publish(diagnostic_array(
            self.get_clock().now().to_msg(), "operator_station: page", level, message,
            "morphoarms", values))

    def close(self) -> None:
        self.server.close()


def _scene() -> dict | None:
    """The paper's task scene (box and ball start, world frame) when the twin is installed."""
    try:
        from morphoarms_ros.description import SCENES
    except ImportError:
        return None
    scene = SCENES["paper_task"]
    return {"box": {"xy": list(scene.box_xy), "inner": scene.box_inner, "height": scene.box_height},
            "ball": {"xy": list(scene.ball_xy), "radius": scene.ball_radius}}


def main(args=None) -> int:
    return run_node(lambda: OperatorStation(), args)


if __name__ == "__main__":
    sys.exit(main())
