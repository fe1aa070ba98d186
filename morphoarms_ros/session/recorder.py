"""``morphoarms record``: an rclpy node writing the session topics into a rosbag2 bag.

Like ``ros2 bag record``, it subscribes to a topic once a publisher appears, adapting its
QoS to what the publishers offer (best effort only if every publisher is best effort,
transient local only if every one is), stores the publishers' offered QoS with the topic,
and writes the raw CDR as it arrives, stamped with the node's clock (sim time under
``use_sim_time``). Closing the node closes the bag, which writes metadata.yaml.
"""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

from rclpy.node import Node
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy)

from morphoarms_ros.session.bags import BagError, BagWriter
from morphoarms_ros.session.session_topics import SESSION_TYPES, ros_message_class

DISCOVERY_PERIOD = 0.2


def _rosbags_qos(profile):
    from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness,
                                    QosReliability, QosTime)

    def duration(d) -> "QosTime":
        ns = d.nanoseconds
        return QosTime(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)

    return Qos(history=QosHistory(int(profile.history)), depth=int(profile.depth),
               reliability=QosReliability(int(profile.reliability)),
               durability=QosDurability(int(profile.durability)),
               deadline=duration(profile.deadline), lifespan=duration(profile.lifespan),
               liveliness=QosLiveliness(int(profile.liveliness)),
               liveliness_lease_duration=duration(profile.liveliness_lease_duration),
               avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions))


class SessionRecorder(Node):
    def __init__(self, out: str | Path, storage: str = "mcap",
                 topics: dict[str, str] | None = None, depth: int = 1000,
                 use_sim_time: bool = False, **node_kwargs):
        from rclpy.parameter import Parameter

        overrides = [Parameter("use_sim_time", value=True)] if use_sim_time else []
        super().__init__("morphoarms_recorder", parameter_overrides=overrides, **node_kwargs)
        self.topics = dict(SESSION_TYPES if topics is None else topics)
        self.depth = depth
        self.writer = BagWriter(Path(out), storage)
        self.counts: dict[str, int] = {}
        self._recording = {}
        self.discover()
        self._timer = self.create_timer(DISCOVERY_PERIOD, self.discover)
        self.get_logger().info(f"recording {len(self.topics)} topics into {out} ({storage})")

    def discover(self) -> None:
        """Subscribe to every session topic that has a publisher by now."""
        for topic, msgtype in self.topics.items():
            if topic in self._recording:
                continue
            publishers = [p for p in self.get_publishers_info_by_topic(topic)
                          if p.topic_type == msgtype]
            if not publishers:
                continue
            offered = [p.qos_profile for p in publishers]
            reliable = any(q.reliability == ReliabilityPolicy.RELIABLE for q in offered)
            latched = all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered)
            qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=self.depth,
                             reliability=ReliabilityPolicy.RELIABLE if reliable
                             else ReliabilityPolicy.BEST_EFFORT,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                             else DurabilityPolicy.VOLATILE)
            self.writer.add_topic(topic, msgtype, [_rosbags_qos(q) for q in offered])
            self.counts[topic] = 0
            self._recording[topic] = self.create_subscription(
                ros_message_class(msgtype), topic,
                lambda raw, topic=topic: self._write(topic, raw), qos, raw=True)
            self.get_logger().info(f"subscribed to {topic} [{msgtype}]")

    def _write(self, topic: str, raw: bytes) -> None:
        writer = self.writer
        if writer is None:
            return
        try:
            writer.write(topic, self.get_clock().now().nanoseconds, bytes(raw))
        except BagError:
            if self.writer is None:  # closed by another thread meanwhile: the recording ended
                return
            raise
        self.counts[topic] += 1

    def recorded(self) -> int:
        return sum(self.counts.values())

    def close(self) -> None:
        if self.writer is not None:
            writer, self.writer = self.writer, None
            writer.close()
            summary = ", ".join(f"{t} {n}" for t, n in sorted(self.counts.items())) or "nothing"
            self.get_logger().info(f"bag closed: {summary}")


def ros2_bag_record_line(out: str = "session", storage: str = "mcap",
                         topics: Sequence[str] | None = None) -> str:
    """The equivalent ``ros2 bag record`` command for the Pi."""
    names = " ".join(topics or SESSION_TYPES)
    return f"ros2 bag record -s {storage} -o {out} {names}"
