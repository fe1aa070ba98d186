"""mocap_relay_node: a tracker (``source``) -> /hand/{left,right}/pose.

Only the inputs and the messages live here; parsing, the operator frame and every drop
rule are in :mod:`morphoarms_ros.mocap`. The UDP sources (vicon_udp, json, and json_port
beside any source) are read by a receive thread; a motioncapture backend by
:class:`~morphoarms_ros.mocap.backends.MotioncaptureLink` (a worker process and a reading
thread). Both publish as frames arrive (lowest latency); a timer warns about silent hands
and publishes diagnostics, which carry the tracker connection state.
"""
from __future__ import annotations

import selectors
import socket
import sys
import threading

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, HistoryPolicy, DurabilityPolicy
from rclpy.time import Time

from morphoarms_ros import topics
from morphoarms_ros.mocap.backends import (MOTIONCAPTURE_BACKENDS, LinkState, MotioncaptureLink,
                                           backend_options, check_motioncapture_installed,
                                           check_source)
from morphoarms_ros.mocap.relay import (RELAY_PARAMETERS, HandPose, MocapRelay,
                                        relay_config_from_params)
from morphoarms_ros.mocap.samples import TrackerFrame
from morphoarms_ros.node_runtime import run_node
from morphoarms_ros.nodes.diagnostics import diagnostic_array
from morphoarms_ros.ros_params import declare_parameters, on_parameters_changed
from morphoarms_ros.thread_faults import ThreadFaults

_RECV_BUFFER = 65536
_SOCKET_BUFFER = 1 << 20


def pose_qos(reliability: str, depth: int) -> QoSProfile:
    policies = {"best_effort": ReliabilityPolicy.BEST_EFFORT, "reliable": ReliabilityPolicy.RELIABLE}
    if reliability not in policies:
        raise ValueError(f"qos_reliability must be best_effort or reliable, not {reliability!r}")
    return QoSProfile(reliability=policies[reliability], history=HistoryPolicy.KEEP_LAST,
                      depth=depth, durability=DurabilityPolicy.VOLATILE)


class MocapRelayNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("mocap_relay_node", **kwargs)
        self._params = declare_parameters(self, RELAY_PARAMETERS)
        self._lock = threading.Lock()
        self._reported: dict[str, int] = {}
        self.source = check_source(self._params["source"])
        self._relay = MocapRelay(relay_config_from_params(self._params))
        if self.source in MOTIONCAPTURE_BACKENDS:
            check_motioncapture_installed(self.source)
            backend_options(self.source, self._params)  # refuse bad options before starting
        self._link: MotioncaptureLink | None = None
        self._link_state: LinkState | None = None
        self._frame_id = self._params["frame_id"]
        qos = pose_qos(self._params["qos_reliability"], self._params["qos_depth"])
        self._pose_publishers = {hand: self.create_publisher(PoseStamped, topics.HAND_POSE[hand], qos)
                            for hand in ("left", "right")}
        self._diagnostics = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, 10)
        self._selector = selectors.DefaultSelector()
        self._sockets: list[socket.socket] = []
        udp_source = self.source in ("vicon_udp", "json")
        try:
            #: The UDP port of the vicon_udp or json source (None for a motioncapture source).
            self.vicon_port = (self._bind(self._params["port"], json_format=self.source == "json")
                               if udp_source else None)
            self.json_port = (self._bind(self._params["json_port"], json_format=True)
                              if self._params["json_port"] >= 0 else None)
        except OSError:
            self._close_sockets()
            raise
        on_parameters_changed(self, self._apply)
        #: unexpected exceptions of the receive and tracker threads, in /diagnostics
        self.faults = ThreadFaults("mocap_relay_node", self.get_logger().error)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._receive_loop, name="mocap_rx", daemon=True)
        self._thread.start()
        self.create_timer(self._params["diagnostics_period"], self._check)
        json_text = f", JSON lines on {self.json_port}" if self.json_port is not None else ""
        objects = (f"objects {self._params['left_object']} (left), "
                   f"{self._params['right_object']} (right)")
        if udp_source:
            kind = "Vicon" if self.source == "vicon_udp" else "JSON lines"
            self.get_logger().info(f"listening for {kind} on {self._params['interface']}:"
                                   f"{self.vicon_port}{json_text}; {objects}")
        else:
            options = ", ".join(f"{k}={v}" for k, v in backend_options(self.source, self._params).items())
            self.get_logger().info(f"reading {self.source} through motioncapture ({options})"
                                   f"{json_text}; {objects}")
            self._start_link(self._params)

    def _start_link(self, params: dict) -> None:
        self._link = MotioncaptureLink(
            self.source, backend_options(self.source, params),
            lambda frame: self.faults.guard("tracker frame", self._on_frame, frame),
            self._on_link_state,
            connect_timeout=params["motioncapture.connect_timeout"],
            retry_min=params["motioncapture.retry_min"], retry_max=params["motioncapture.retry_max"])
        self._link.start()

    def _on_frame(self, frame: TrackerFrame) -> None:
        now = self.get_clock().now().nanoseconds * 1e-9
        with self._lock:
            poses = self._relay.handle_frame(frame, now)
        for pose in poses:
            self._publish(pose)

    def _on_link_state(self, state: LinkState) -> None:
        self._link_state = state
        if state.connected:
            self.get_logger().info(state.message)
        else:
            self.get_logger().warning(state.message)

    def _bind(self, port: int, json_format: bool) -> int:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        # A deeper kernel queue rides out scheduling hiccups at kHz rates (capped by rmem_max).
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, _SOCKET_BUFFER)
        try:
            sock.bind((self._params["interface"], port))
        except OSError as exc:
            sock.close()
            raise OSError(f"cannot bind {self._params['interface']}:{port}: {exc}") from exc
        sock.setblocking(False)
        self._sockets.append(sock)
        self._selector.register(sock, selectors.EVENT_READ, json_format)
        return sock.getsockname()[1]

    def _apply(self, changes: dict) -> str | None:
        params = {**self._params, **changes}
        try:
            config = relay_config_from_params(params)
            if self._link is not None:
                backend_options(self.source, params)
        except (ValueError, TypeError) as exc:
            return str(exc)
        with self._lock:
            self._relay.reconfigure(config)
        self._params = params
        if self._link is not None and any(k.startswith("motioncapture.") for k in changes):
            self._link.stop()  # new backend options: reconnect with them
            self._start_link(params)
        return None

    def _receive_loop(self) -> None:
        """Every datagram is one guarded unit of work: whatever one does, the thread goes
        on with the next (ThreadFaults counts it, /diagnostics reports it)."""
        while not self._stop.is_set():
            ready = self.faults.guard("receive", self._selector.select, 0.1)
            if ready is None:
                self._stop.wait(0.01)   # a broken selector: do not spin while it is counted
                continue
            for key, _ in ready:
                sock: socket.socket = key.fileobj  # type: ignore[assignment]
                while True:
                    try:
                        data, (address, _port) = sock.recvfrom(_RECV_BUFFER)
                    except (BlockingIOError, InterruptedError):
                        break
                    except OSError:
                        if self._stop.is_set():
                            return
                        break
                    self.faults.guard("receive", self._datagram, data, address, key.data)

    def _datagram(self, data: bytes, address: str, json_format: bool) -> None:
        now = self.get_clock().now().nanoseconds * 1e-9
        with self._lock:
            poses = self._relay.handle(data, address, now, json_format=json_format)
        for pose in poses:
            self._publish(pose)

    def _publish(self, pose: HandPose) -> None:
        msg = PoseStamped()
        msg.header.stamp = Time(nanoseconds=int(round(pose.stamp * 1e9))).to_msg()
        msg.header.frame_id = self._frame_id
        msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = pose.position
        o = msg.pose.orientation
        o.x, o.y, o.z, o.w = pose.orientation
        self._pose_publishers[pose.hand].publish(msg)

    def pose_publisher(self, hand: str):
        return self._pose_publishers[hand]

    def counters(self) -> dict[str, int]:
        with self._lock:
            return self._relay.counters.as_dict()

    def _check(self) -> None:
        now = self.get_clock().now()
        with self._lock:
            stale = self._relay.stale_hands(now.nanoseconds * 1e-9)
            counters = self._relay.counters.as_dict()
            last = {hand: self._relay.last_pose_time(hand) for hand in ("left", "right")}
        self._log_drops(counters)
        for hand in stale:
            self.get_logger().warning(
                f"no valid {hand} hand pose for over {self._relay.config.stale_timeout:.2f} s "
                f"(object {self._relay.config.objects[hand]!r}: occluded, untracked or not streamed?)")
        dropped = sum(self._relay.counters.dropped().values())
        silent = [h for h, t in last.items() if t is None
                  or now.nanoseconds * 1e-9 - t > self._relay.config.stale_timeout]
        link = self._link_state
        values: dict[str, object] = {"source": self.source}
        if self._link is not None:
            values["tracker"] = link.message if link else f"{self.source}: connecting"
            values["tracker_connects"] = link.connects if link else 0
        values.update(self.faults.values())
        new_faults = self.faults.new_since_report()
        if new_faults:
            level, message = (DiagnosticStatus.ERROR,
                              f"{new_faults} unexpected error(s) in its threads since the last "
                              f"report (still serving): {self.faults.last}")
        elif self._link is not None and not (link and link.connected):
            level, message = DiagnosticStatus.ERROR, values["tracker"]
        elif silent:
            level, message = DiagnosticStatus.WARN, f"no recent pose: {', '.join(silent)}"
        else:
            level, message = DiagnosticStatus.OK, "both hands tracked"
        self._diagnostics.publish(diagnostic_array(
            now.to_msg(), "mocap_relay_node: hands", level, str(message), "mocap",
            {**values, **counters, "dropped_total": dropped}))

    def _log_drops(self, counters: dict[str, int]) -> None:
        """One warning per period naming what was dropped since the last one, and the
        datagrams with non-zero trailing bytes (kept, but worth knowing)."""
        previous, self._reported = self._reported, counters
        watched = set(self._relay.counters.dropped()) | {"trailing_bytes"}
        dropped = {k: v - previous.get(k, 0) for k, v in counters.items()
                   if k in watched and v > previous.get(k, 0)}
        if dropped:
            self.get_logger().warning("dropped since last report: " + ", ".join(
                f"{n} {k.replace('_', ' ')}" for k, n in dropped.items()))

    def close(self) -> None:
        """Stop the receive thread and release the ports (idempotent)."""
        self._stop.set()
        if self._link is not None:
            self._link.stop()
        if self._thread.is_alive():
            self._thread.join(timeout=2)
        self._close_sockets()

    def destroy_node(self) -> None:
        """Stop the input threads first, so none publishes on a destroyed publisher."""
        self.close()
        super().destroy_node()

    def _close_sockets(self) -> None:
        for sock in self._sockets:
            self._selector.unregister(sock)
            sock.close()
        self._sockets.clear()


def main(args=None) -> int:
    return run_node(lambda: MocapRelayNode(), args)


if __name__ == "__main__":
    sys.exit(main())
