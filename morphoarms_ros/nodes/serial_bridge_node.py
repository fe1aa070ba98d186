"""serial_bridge_node: /joint_commands -> the STM32 serial link -> /joint_states.

All protocol behaviour (start-up sequence, rate limit, heartbeats, reply accounting) is in
:class:`firmware_bridge.link.BridgeCore`; the port is a :class:`firmware_bridge.transport.
Transport`. This file is the wiring: each turn reads the port, calls
:meth:`BridgeCore.step` and writes what it returns. On a real clock an I/O thread owns the
port (the executor never blocks on it) and turns on ``time.monotonic()``; with
``use_sim_time`` a ROS timer turns every 1 / write_rate of ROS time, reading without
waiting, so a replay on sim time (and the core replay, which runs the same turns) is
deterministic. A joint command is sent at once: its callback sets the goals and takes a
turn (the thread is woken on a real clock). ROS callbacks reach the core under a lock.
"""
from __future__ import annotations

import dataclasses
import sys
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger

from firmware_bridge.joints import LimitError
from firmware_bridge.link import PARAMETERS, BridgeConfig, BridgeCore
from firmware_bridge.params import JOINT_LIMIT_PARAMS
from firmware_bridge.transport import Backoff, Transport, TransportError
from morphoarms_msgs.msg import BridgeStatus
from morphoarms_ros import topics
from morphoarms_ros.description.joint_states import joint_state_values
from morphoarms_ros.node_runtime import run_node
from morphoarms_ros.thread_faults import ThreadFaults
from morphoarms_ros.nodes.diagnostics import diagnostic_array
from morphoarms_ros.ros_params import declare_parameters

#: The bridge's own parameters (config/bridge.yaml) and the shared joint limits
#: (config/robot.yaml). All fixed after start: a new port or profile means a restart.
PARAMETER_SPECS = PARAMETERS + tuple(dataclasses.replace(spec, read_only=True)
                                     for spec in JOINT_LIMIT_PARAMS)

_LEVELS = {BridgeStatus.CONNECTED: DiagnosticStatus.OK, BridgeStatus.CONNECTING: DiagnosticStatus.WARN,
           BridgeStatus.STALE: DiagnosticStatus.WARN, BridgeStatus.DISCONNECTED: DiagnosticStatus.ERROR}
_STATE_NAMES = {BridgeStatus.DISCONNECTED: "disconnected", BridgeStatus.CONNECTING: "connecting",
                BridgeStatus.CONNECTED: "connected", BridgeStatus.STALE: "stale"}


class SerialBridgeNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("serial_bridge_node", **kwargs)
        self._params = declare_parameters(self, PARAMETER_SPECS)
        self.config = BridgeConfig.from_params(self._params)
        self.profile = self.config["profile"]
        refused = never_a_port(self.config["port"])
        if refused:      # one line and exit 1, not retries for ever against a file
            raise ValueError(f"serial_bridge_node cannot start: {refused}")
        self.core = BridgeCore(self.profile, self.config)
        self.transport = Transport(self.config["port"], int(self.config["baud"]),
                                   timeout=self.config["read_timeout"])
        self._backoff = Backoff(self.config["reconnect_backoff_min"],
                                self.config["reconnect_backoff_max"])
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self.link_state = BridgeStatus.DISCONNECTED
        self._acks_at_open = 0
        self._published_version = -1
        self._last_error = ""

        self._joint_states = self.create_publisher(JointState, topics.JOINT_STATES, 10)
        # Refilled for each publish (publish serialises it at once; one thread publishes:
        # the I/O thread on a real clock, the executor's on sim time).
        self._joint_state_msg = JointState()
        self._joint_state_names: tuple[str, ...] = ()
        self._status = self.create_publisher(BridgeStatus, topics.BRIDGE_STATUS, 10)
        self._diagnostics = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, 10)
        self.create_subscription(JointState, topics.JOINT_COMMANDS, self._on_joint_command, 10)
        self.create_service(SetBool, topics.BRIDGE_TORQUE, self._on_torque)
        self.create_service(Trigger, topics.BRIDGE_REBOOT, self._on_reboot)
        self.create_timer(1.0, self._publish_status)
        self._sim_time = bool(self.get_parameter("use_sim_time").value)
        self._next_attempt = 0.0
        #: unexpected exceptions of the I/O turns (its thread, or its timer), in /diagnostics
        self.faults = ThreadFaults("serial_bridge_node", self.get_logger().error)
        self._thread = threading.Thread(target=self._io_loop, name="serial-bridge-io", daemon=True)
        if self._sim_time:
            self.create_timer(1.0 / self.config["write_rate"], self._timer_turn)
        else:
            self._thread.start()
        self.get_logger().info(f"profile {self.profile} on {self.config['port']} "
                               f"at {self.config['baud']} baud")

    # -- ROS side ---------------------------------------------------------------------------
    def _now(self) -> float:
        """The core's time: ROS time with use_sim_time, else the monotonic clock."""
        if self._sim_time:
            return self.get_clock().now().nanoseconds * 1e-9
        return time.monotonic()

    def _on_joint_command(self, msg: JointState) -> None:
        try:
            goals = goals_from_joint_state(msg)
            with self._lock:
                self.core.set_goals(goals, self._now())
        except LimitError as exc:
            self.get_logger().warning(f"joint command rejected: {exc}", throttle_duration_sec=1.0)
            return
        except ValueError as exc:
            with self._lock:
                self.core.stats.goals_rejected += 1
            self.get_logger().warning(f"joint command rejected: {exc}", throttle_duration_sec=1.0)
            return
        if self._sim_time:
            self._timer_turn()
        else:
            self.transport.wake()

    def _on_torque(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        try:
            with self._lock:
                self.core.request_torque(bool(request.data), self._now())
        except ValueError as exc:
            response.success, response.message = False, str(exc)
            return response
        self.transport.wake()
        response.success = self.transport.is_open
        response.message = (f"torque {'on' if request.data else 'off'} queued" if response.success
                            else f"queued; the port is not open ({self._last_error})")
        return response

    def _on_reboot(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        with self._lock:
            self.core.request_reboot(self._now())
        self.transport.wake()
        response.success = self.transport.is_open
        response.message = ("reboot and start-up sequence queued" if response.success
                            else f"queued; the port is not open ({self._last_error})")
        return response

    def status_message(self) -> tuple[BridgeStatus, dict]:
        with self._lock:
            stats = self.core.stats
            msg = BridgeStatus(link_state=self.link_state, port=self.config["port"],
                               profile=self.profile, frames_sent=stats.frames_sent,
                               frames_acknowledged=stats.frames_acknowledged,
                               replies_missing=stats.replies_missing,
                               checksum_errors=stats.checksum_errors,
                               bytes_discarded=stats.bytes_discarded, reconnects=stats.reconnects,
                               goals_rejected=stats.goals_rejected,
                               last_round_trip=float(stats.last_round_trip))
            extra = {"replies_late": stats.replies_late,
                     "firmware_rejected": stats.firmware_rejected,
                     "firmware_rx_errors": stats.firmware_rx_errors,
                     "watchdog_trips": stats.watchdog_trips,
                     "loads_out_of_range": stats.loads_out_of_range,
                     "servo_errors": stats.servo_errors}
        msg.header.stamp = self.get_clock().now().to_msg()
        return msg, extra

    def _publish_status(self) -> None:
        msg, extra = self.status_message()
        self._status.publish(msg)
        level = _LEVELS[msg.link_state]
        if extra["servo_errors"] and level == DiagnosticStatus.OK:
            level = DiagnosticStatus.WARN
        state = _STATE_NAMES[msg.link_state]
        values = {name: getattr(msg, name) for name in (
            "profile", "frames_sent", "frames_acknowledged", "replies_missing", "checksum_errors",
            "bytes_discarded", "reconnects", "goals_rejected", "last_round_trip")}
        values.update(extra)
        values.update(self.faults.values())
        message = state + (f" ({self._last_error})" if self._last_error and
                           msg.link_state == BridgeStatus.DISCONNECTED else "")
        new_faults = self.faults.new_since_report()
        if new_faults:
            level = DiagnosticStatus.ERROR
            message += (f"; {new_faults} unexpected error(s) in the I/O turns since the last "
                        f"report (still serving): {self.faults.last}")
        self._diagnostics.publish(diagnostic_array(msg.header.stamp, "serial_bridge_node: link",
                                                   level, message, msg.port, values))

    def _publish_joint_states(self) -> None:
        with self._lock:
            version = self.core.joint_state_version
            if version == self._published_version:
                return
            self._published_version = version
            reading = self.core.joint_reading()
        values = joint_state_values(reading)  # REP 103: rad, rad/s, N m
        msg = self._joint_state_msg
        if values.names != self._joint_state_names:
            msg.name = list(values.names)
            self._joint_state_names = values.names
        msg.position, msg.velocity, msg.effort = values.position, values.velocity, values.effort
        stamp = msg.header.stamp
        stamp.sec, stamp.nanosec = divmod(self.get_clock().now().nanoseconds, 1_000_000_000)
        self._joint_states.publish(msg)

    def _set_state(self, state: int) -> None:
        if state != self.link_state:
            self.link_state = state
            self.get_logger().info(f"link {_STATE_NAMES[state]}")
            self._publish_status()

    # -- the I/O turns ------------------------------------------------------------------------
    def _io_loop(self) -> None:
        while not self._stop.is_set():
            if not self._guarded_turn(self.config["read_timeout"]):
                break
        self.transport.close()

    def _timer_turn(self) -> None:
        if not self._stop.is_set():
            self._guarded_turn(0.0)

    def _guarded_turn(self, read_timeout: float) -> bool:
        """One turn; False when the node is shutting down."""
        try:
            self._next_attempt = self._io_turn(self._next_attempt, read_timeout)
        except TransportError as exc:
            self._last_error = str(exc)
            self.get_logger().warning(f"link lost: {exc}")
            self.transport.close()
            self._set_state(BridgeStatus.DISCONNECTED)
            self._next_attempt = self._now() + self._backoff.next_delay()
        except Exception as exc:  # noqa: BLE001 - the link must outlive any one bug
            if self._stop.is_set() or not self.context.ok():
                return False
            self.faults.record("serial I/O", exc)   # counted, in /diagnostics; goes on
            if not self._sim_time:
                self._stop.wait(0.05)
        return True

    def _io_turn(self, next_attempt: float, read_timeout: float) -> float:
        """One turn of the link; returns when the next connection attempt is due."""
        now = self._now()
        if not self.transport.is_open:
            if now < next_attempt:
                if not self._sim_time:
                    self._stop.wait(min(0.05, next_attempt - now))
            elif not self._connect():
                next_attempt = self._now() + self._backoff.next_delay()
            return next_attempt
        data = self.transport.read(read_timeout)
        now = self._now()
        with self._lock:
            out = self.core.step(now, data)
            silent = self.core.silent_for(now)
        if out:
            self.transport.write(out)  # one write: frames leave back to back
        self._publish_joint_states()
        self._update_state(silent)
        limit = self.config["stale_reconnect"]
        if limit and silent > limit:
            self.get_logger().warning(f"no reply for {silent:.1f} s: reopening the port")
            self.transport.close()
            self._set_state(BridgeStatus.DISCONNECTED)
            next_attempt = self._now() + self._backoff.next_delay()
        return next_attempt

    def _connect(self) -> bool:
        try:
            self.transport.open()
        except TransportError as exc:
            if exc.args and str(exc) != self._last_error:
                self.get_logger().warning(f"{exc}; retrying with backoff")
            self._last_error = str(exc)
            return False
        with self._lock:
            self._acks_at_open = self.core.stats.frames_acknowledged
        self._set_state(BridgeStatus.CONNECTING)
        try:
            with self._lock:
                out = self.core.startup(self._now())
            if out:
                self.transport.write(b"".join(out))
        except TransportError as exc:
            self._last_error = str(exc)
            self.transport.close()
            self._set_state(BridgeStatus.DISCONNECTED)
            return False
        self._backoff.reset()
        self._last_error = ""
        return True

    def _update_state(self, silent: float) -> None:
        if self.core.stats.frames_acknowledged == self._acks_at_open:
            state = BridgeStatus.CONNECTING
        elif silent > self.config["reply_timeout"]:
            state = BridgeStatus.STALE
        else:
            state = BridgeStatus.CONNECTED
        self._set_state(state)

    def close(self) -> None:
        """Stop the I/O thread and release the port (idempotent)."""
        if self.transport.disposed:
            return
        self._stop.set()
        self.transport.wake()
        if self._thread.is_alive():
            self._thread.join(timeout=5)
        self.transport.dispose()

    def destroy_node(self):
        if not self._stop.is_set():
            self.close()
        return super().destroy_node()


def never_a_port(port: str) -> str | None:
    """Why ``port`` can never become the STM32's port (a regular file, a folder, an unknown
    URL scheme, an empty name), or None; a device that is absent (unplugged) or not yet
    permitted is retried with backoff instead."""
    from firmware_bridge.ports import port_problem

    problem = port_problem(port)
    if problem is None or "does not exist" in problem or "permission" in problem:
        return None
    return problem


def goals_from_joint_state(msg: JointState) -> dict[str, float]:
    """{name: position} of a command; ValueError for mismatched lengths or a repeated name
    (names, finiteness and limits are checked by the core)."""
    if len(msg.name) != len(msg.position):
        raise ValueError(f"{len(msg.name)} names but {len(msg.position)} positions")
    if not msg.name:
        raise ValueError("no joints in the command")
    goals = dict(zip(msg.name, (float(p) for p in msg.position)))
    if len(goals) != len(msg.name):
        raise ValueError("a joint is named twice")
    return goals


def main(args=None) -> int:
    return run_node(lambda: SerialBridgeNode(), args)


if __name__ == "__main__":
    sys.exit(main())
