"""gait_node: commands in (/gesture_commands, the Execute action, SetMode), joint goals out.

All behaviour is in :class:`morphoarms_ros.gait.GaitEngine`, driven by this node's clock
(ROS time, so ``use_sim_time`` works); the node converts messages and publishes:
/joint_commands (all 16 joints) at control_rate while moving and at idle_publish_rate
when idle (once on becoming idle if that is 0), /gait_status on every change and at
status_rate, the simulated /body_pose and /body_odom with the joint commands, and
/diagnostics with the status.
"""
from __future__ import annotations

import dataclasses

import math
import sys

from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from morphoarms_msgs.action import Execute
from morphoarms_msgs.msg import GaitStatus, GestureCommand
from morphoarms_msgs.srv import SetMode
from nav_msgs.msg import Odometry
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.node import Node
from rclpy.task import Future
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from firmware_bridge.joints import JOINT_KINDS, JOINT_NAMES
from firmware_bridge.params import JOINT_LIMIT_PARAMS, SERVO_SPEED_PARAMS
from morphoarms_ros import topics
from morphoarms_ros.body_sim import BodyPose
from morphoarms_ros.gait import GAIT_PARAMETERS, GaitConfig, GaitEngine
from morphoarms_ros.gait.engine import GaitLoop, GaitOutputs, stamp_parts
from morphoarms_ros.node_runtime import run_node
from morphoarms_ros.nodes.diagnostics import diagnostic_array
from morphoarms_ros.ros_params import declare_parameters, on_parameters_changed
from morphoarms_ros.vocabulary import ROTATE_COMMANDS, Mode

#: Parameters that need new timers or a new simulator: changed only by a restart, so they
#: are declared read-only (``ros2 param describe`` says so; a set is refused by rclpy).
_RESTART_ONLY = {"control_rate", "status_rate", "geometry.body_radius", "geometry.shoulder_link",
                 "geometry.upper_arm", "geometry.forearm", "body_sim.contact_tolerance",
                 "frame.odom", "frame.base"} | {f"joint_limits.{k}" for k in JOINT_KINDS}
PARAMETERS = tuple(dataclasses.replace(spec, read_only=True) if spec.name in _RESTART_ONLY else spec
                   for spec in GAIT_PARAMETERS + JOINT_LIMIT_PARAMS + SERVO_SPEED_PARAMS)


def _quaternion_z(yaw: float) -> tuple[float, float]:
    return math.sin(yaw / 2), math.cos(yaw / 2)


class GaitNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("gait_node", **kwargs)
        self._params = declare_parameters(self, PARAMETERS)
        config = GaitConfig.from_params(self._params)
        self.loop = GaitLoop(config)
        self._last_t = None
        self._last_tick = None
        self._last_pose: BodyPose | None = None
        # Execute goals being run, by (primitive, t_start): (goal handle, outcome future).
        self._goals: dict[tuple[str, float], tuple[object, Future]] = {}
        self.late_ticks = 0

        self._joint_pub = self.create_publisher(JointState, topics.JOINT_COMMANDS, 10)
        self._status_pub = self.create_publisher(GaitStatus, topics.GAIT_STATUS, 10)
        self._pose_pub = self.create_publisher(PoseStamped, topics.BODY_POSE, 10)
        self._odom_pub = self.create_publisher(Odometry, topics.BODY_ODOM, 10)
        self._diag_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, 10)
        self.create_subscription(GestureCommand, topics.GESTURE_COMMANDS, self._on_gesture, 10)
        self.create_service(SetMode, topics.SET_MODE, self._on_set_mode)
        self.create_service(Trigger, topics.STOP, self._on_stop)
        self._action = ActionServer(self, Execute, topics.EXECUTE, execute_callback=self._execute,
                                    goal_callback=lambda goal: GoalResponse.ACCEPT,
                                    cancel_callback=self._on_cancel)
        on_parameters_changed(self, self._apply)
        self.create_timer(self.loop.control_period, self._tick)
        self.create_timer(self.loop.status_period, self._periodic_status)
        self._publish(self._now(), self.loop.start(self._now()))
        self.get_logger().info(
            f"gait: {config.gait_type} gait, {self.engine.mode.label} mode, control "
            f"{self._params['control_rate']:.0f} Hz, xi formula {config['step.xi_formula']}, "
            f"time scale {config['time_scale']:g}, joint speed limits "
            + ", ".join(f"{k} {v:.2f}" for k, v in config.speed_limits.items()) + " rad/s")

    # -- time -------------------------------------------------------------------------
    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    @staticmethod
    def _stamp(t: float) -> TimeMsg:
        sec, nanosec = stamp_parts(t)
        return TimeMsg(sec=sec, nanosec=nanosec)

    def _time_went_back(self, t: float) -> bool:
        """True (and the tick skipped) while ROS time is behind the engine's time: a
        restarted simulation or a looping bag. An idle engine restarts from its pose."""
        if self._last_t is None or t >= self._last_t:
            self._last_t = t
            return False
        if not self.engine.busy(self._last_t):
            self.get_logger().warning(f"ROS time went back from {self._last_t:.3f} s to {t:.3f} s; "
                                      "restarting the gait engine from its current pose")
            self.loop.restart(self._last_t)
            self._last_t = t
            return False
        return True

    # -- inputs -----------------------------------------------------------------------
    def _on_gesture(self, msg: GestureCommand) -> None:
        self._run(msg.command, "gesture")

    def _run(self, word: str, source: str, goal_handle=None):
        """Hand ``word`` to the engine; an accepted Execute goal waits on the returned future."""
        t = self._now()
        result, outputs = self.loop.command(word, t)
        future = None
        if result.accepted:
            self.get_logger().info(f"{source}: {word} accepted, runs until {result.t_end:.2f} s")
            if goal_handle is not None:
                future = Future()
                self._goals[(word, result.t_start)] = (goal_handle, future)
        else:
            self.get_logger().warning(f"{source}: {word!r} rejected: {result.reason}")
        self._publish(t, outputs)  # also resolves a goal whose primitive had nothing to do
        return result, future

    def _on_set_mode(self, request: SetMode.Request, response: SetMode.Response):
        t = self._now()
        if request.mode not in (SetMode.Request.LOCOMOTION, SetMode.Request.MANIPULATION):
            response.success = False
            response.message = f"unknown mode {request.mode}"
        else:
            result, outputs = self.loop.set_mode(Mode(request.mode), t)
            response.success = result.accepted
            response.message = result.reason or f"switching to {Mode(request.mode).label} mode"
            if not result.accepted:
                self.get_logger().warning(f"set_mode: rejected: {result.reason}")
            self._publish(t, outputs)
        response.mode = int(self.engine.mode)
        return response

    def _on_stop(self, request: Trigger.Request, response: Trigger.Response):
        """Stop: the running primitive ends where it is and that pose is held."""
        t = self._now()
        result, outputs = self.loop.stop(t)
        response.success, response.message = result.accepted, result.reason
        if result.primitive:
            self.get_logger().warning(f"stop: {result.reason} at {t:.2f} s")
        self._publish(t, outputs)  # ends an Execute goal of the stopped primitive
        return response

    def _on_cancel(self, goal_handle) -> CancelResponse:
        """A running rotation can be cancelled (it runs cancel_rotation); nothing else."""
        active = self.engine.active_trajectory()
        if active and active[0].name in ROTATE_COMMANDS:
            entry = self._goals.get((active[0].name, active[1]))
            if entry is not None and entry[0] is goal_handle:
                self._run("cancel_rotation", "action cancel")
                return CancelResponse.ACCEPT
        return CancelResponse.REJECT

    async def _execute(self, goal_handle):
        result, future = self._run(goal_handle.request.command, "action", goal_handle)
        response = Execute.Result(accepted=result.accepted, finished=False, reason=result.reason)
        if not result.accepted:
            goal_handle.abort()
            return response
        outcome = await future
        if outcome == "finished":
            response.finished = True
            goal_handle.succeed()
        else:
            response.reason = "cancelled: cancel_rotation or stop took over"
            if goal_handle.is_cancel_requested:
                goal_handle.canceled()
            else:
                goal_handle.abort()
        return response

    def _apply(self, changes: dict) -> str | None:
        params = dict(self._params)
        params.update(changes)
        try:
            config = GaitConfig.from_params(params)
        except ValueError as exc:
            return str(exc)
        old_type = self.engine.config.gait_type
        reason = self.engine.reconfigure(config, self._now())
        if reason is None:
            self._params = params
            if config.gait_type != old_type:
                self.get_logger().info(f"gait type {old_type} -> {config.gait_type}"
                                       + (", returning to stance first" if self.engine.busy(self._now())
                                          else ""))
        return reason

    # -- outputs ----------------------------------------------------------------------
    @property
    def engine(self) -> GaitEngine:
        return self.loop.engine

    def _tick(self) -> None:
        t = self._now()
        if self._time_went_back(t):
            return
        period = self.loop.control_period
        if self._last_tick is not None and t - self._last_tick > 1.5 * period:
            self.late_ticks += 1
        self._last_tick = t
        self._publish(t, self.loop.tick(t))

    def _publish(self, t: float, outputs: GaitOutputs) -> None:
        """Publish what the loop decided; resolve finished action goals; feedback."""
        if outputs.joints is not None:
            self._publish_joints(t, outputs.joints, outputs.body)
        for event in outputs.events:
            if event.kind == "started":
                active = self.engine.active_trajectory()
                if active is not None and active[0].stretched:
                    self.get_logger().info(
                        f"{event.primitive} takes {active[0].duration:.2f} s instead of "
                        f"{active[0].requested:.2f} s: the servos' configured speed")
                continue
            entry = self._goals.pop((event.primitive, event.t_start), None)
            if entry is not None and not entry[1].done():
                entry[1].set_result(event.kind)
        if outputs.status is not None:
            self._publish_status(t, outputs.status)
        status = outputs.status or self.engine.status(t)
        if status.busy:
            active = self.engine.active_trajectory()
            entry = self._goals.get((active[0].name, active[1]))
            if entry is not None:
                entry[0].publish_feedback(Execute.Feedback(primitive=status.active_primitive,
                                                           progress=float(status.progress)))

    def _periodic_status(self) -> None:
        t = self._now()
        if self._time_went_back(t):
            return
        status = self.loop.periodic_status(t)
        self._publish_status(t, status)
        # A refused command is the operator's business, not a fault: the level stays OK.
        level = DiagnosticStatus.OK
        message = f"{status.mode.label}, {'running ' + status.active_primitive if status.busy else 'idle'}"
        if status.last_command and not status.last_accepted:
            message += f"; last command {status.last_command} rejected: {status.last_reason}"
        values = {"gait_type": status.gait_type, "mode": status.mode.label, "busy": status.busy,
                  "commands_accepted": status.commands_accepted,
                  "commands_rejected": status.commands_rejected,
                  "late_ticks": self.late_ticks}
        self._diag_pub.publish(diagnostic_array(self._stamp(t), "gait_node: gait engine", level,
                                                message, "morphoarms", values))

    def _publish_status(self, t: float, status) -> None:
        msg = GaitStatus(mode=int(status.mode), busy=status.busy,
                         active_primitive=status.active_primitive, progress=float(status.progress),
                         duration=float(status.duration), stretched=bool(status.stretched),
                         gait_type=status.gait_type,
                         last_command=status.last_command, last_accepted=status.last_accepted,
                         last_reason=status.last_reason,
                         commands_accepted=status.commands_accepted,
                         commands_rejected=status.commands_rejected)
        msg.header.stamp = self._stamp(t)
        self._status_pub.publish(msg)

    def _publish_joints(self, t: float, joints: dict[str, float], pose: BodyPose) -> None:
        # The three messages are made once and refilled (publish serialises them at once):
        # making them was most of what a published sample cost the node.
        try:
            msg, pose_msg, odom = self._joint_messages
        except AttributeError:
            msg, pose_msg, odom = self._joint_messages = (
                JointState(name=list(JOINT_NAMES)), PoseStamped(), Odometry())
        stamp = self._stamp(t)
        msg.position = [joints[n] for n in JOINT_NAMES]
        msg.header.stamp = stamp
        self._joint_pub.publish(msg)
        qz, qw = _quaternion_z(pose.yaw)
        pose_msg.header.stamp = stamp
        pose_msg.header.frame_id = self._params["frame.odom"]
        pose_msg.pose.position.x, pose_msg.pose.position.y, pose_msg.pose.position.z = pose.x, pose.y, pose.z
        pose_msg.pose.orientation.z, pose_msg.pose.orientation.w = qz, qw
        self._pose_pub.publish(pose_msg)
        odom.header = pose_msg.header
        odom.child_frame_id = self._params["frame.base"]
        odom.pose.pose = pose_msg.pose
        last = self._last_pose
        twist = odom.twist.twist
        if last is not None and t > last.t:
            dt = t - last.t
            c, s = math.cos(pose.yaw), math.sin(pose.yaw)
            vx, vy = (pose.x - last.x) / dt, (pose.y - last.y) / dt
            twist.linear.x = c * vx + s * vy
            twist.linear.y = -s * vx + c * vy
            twist.angular.z = math.atan2(math.sin(pose.yaw - last.yaw),
                                         math.cos(pose.yaw - last.yaw)) / dt
        else:
            twist.linear.x = twist.linear.y = twist.angular.z = 0.0
        self._odom_pub.publish(odom)
        self._last_pose = pose


def main(args=None) -> int:
    return run_node(lambda: GaitNode(), args)


if __name__ == "__main__":
    sys.exit(main())
