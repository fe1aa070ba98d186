"""Bag reading and writing: every real rosbag2 fixture opens, our bags read back (in rosbags
and in rclpy), and broken bags give a clear BagError."""
from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import pytest
import yaml

from morphoarms_ros.session.bags import (BagError, BagWriter, SessionBag, default_qos,
                                         session_typestore)

FIXTURES = "rosbag2_fixtures"
# (path inside the fixtures folder, messages it holds, topics it must decode completely)
FIXTURE_BAGS = [
    ("talker_mcap", 20, {"/topic": 10, "/rosout": 10}),
    ("talker_mcap/talker.mcap", 20, {"/topic": 10, "/rosout": 10}),
    ("talker_sqlite3", 20, {"/topic": 10, "/rosout": 10}),
    ("talker_sqlite3/talker.db3", 20, {"/topic": 10, "/rosout": 10}),
    ("services_mcap_v8", 10, {"/test_topic1": 1, "/test_service1/_service_event": 4}),
    ("services_sqlite3_v8", 10, {"/test_topic1": 1, "/test_topic2": 1}),
    ("cpp_bags/only_topics.mcap", 7, {"/parameter_events": 7}),
    ("cpp_bags/topics_and_services.mcap", 13, {"/add_two_ints/_service_event": 6}),
    ("cpp_bags/topics_and_services.db3", 13, {"/parameter_events": 7}),
]


def _gesture(hand=1, command="step_forward", sec=3):
    store = session_typestore()
    T = store.types
    return T["morphoarms_msgs/msg/GestureCommand"](
        header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=7),
                                        frame_id="operator"),
        hand=hand, command=command, mode=0,
        displacement=T["geometry_msgs/msg/Vector3"](x=0.25, y=-0.01, z=0.0))


@pytest.mark.parametrize("relative, total, decodable", FIXTURE_BAGS,
                         ids=[f[0] for f in FIXTURE_BAGS])
def test_every_fixture_bag_opens_and_decodes_what_it_can(shared_data, relative, total, decodable):
    path = shared_data / FIXTURES / relative
    with SessionBag(path) as bag:
        assert bag.info.message_count == total
        seen: dict[str, int] = {}
        undecodable = 0
        for message in bag.messages():
            if bag.can_decode(message.msgtype):
                bag.decode(message)
                seen[message.topic] = seen.get(message.topic, 0) + 1
            else:
                undecodable += 1
        assert sum(seen.values()) + undecodable == total
        for topic, count in decodable.items():
            assert seen.get(topic) == count, bag.info.describe()
        text = bag.info.describe()
        assert str(path) in text and "messages" in text


def test_talker_metadata_qos_quirk_is_worked_around(shared_data):
    with SessionBag(shared_data / FIXTURES / "talker_mcap") as bag:
        assert bag.info.metadata_version == 4
        assert any("disagrees" in note for note in bag.info.notes)
        strings = [bag.decode(m).data for m in bag.messages(["/topic"])]
    assert strings == [f"Hello, world! {i}" for i in range(10)]


def test_service_event_from_raw_srv_definition_decodes_its_values(shared_data):
    with SessionBag(shared_data / FIXTURES / "cpp_bags" / "topics_and_services.mcap") as bag:
        events = [bag.decode(m) for m in bag.messages(["/add_two_ints/_service_event"])]
    requests = [e.request[0] for e in events if e.request]
    assert requests and all(isinstance(r.a, int) and isinstance(r.b, int) for r in requests)


def test_sqlite_service_events_without_definition_are_reported_not_fatal(shared_data):
    with SessionBag(shared_data / FIXTURES / "services_sqlite3_v8") as bag:
        topic = bag.info.topics["/test_service1/_service_event"]
        assert not topic.decodable and topic.problem
        assert "cannot decode" in bag.info.describe()
        message = next(bag.messages([topic.name]))
        with pytest.raises(BagError, match="cannot decode"):
            bag.decode(message)


def test_folder_of_several_single_file_bags_names_them(shared_data):
    with pytest.raises(BagError, match="only_topics.mcap"):
        SessionBag(shared_data / FIXTURES / "cpp_bags")


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_written_bag_reads_back_with_definitions_and_qos(tmp_path, storage):
    bag_path = tmp_path / "bag"
    with BagWriter(bag_path, storage) as writer:
        writer.add_topic("/gesture_commands", "morphoarms_msgs/msg/GestureCommand",
                         [default_qos(depth=10)])
        for i in range(5):
            writer.write_message("/gesture_commands", 1_000_000_000 + i, _gesture(sec=i))
    metadata = yaml.safe_load((bag_path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert metadata["version"] == 9
    topic = metadata["topics_with_message_count"][0]["topic_metadata"]
    assert topic["offered_qos_profiles"][0]["depth"] == 10
    shipped = Path(sys.prefix) / "share/morphoarms_msgs/msg/GestureCommand.json"
    if shipped.exists():  # the RIHS01 hash equals the one rosidl generated for our .msg
        hashes = json.loads(shipped.read_text())["type_hashes"]
        assert topic["type_description_hash"] == hashes[0]["hash_string"]
    with SessionBag(bag_path) as bag:
        decoded = [bag.decode(m) for m in bag.messages()]
        assert bag.info.storage == storage
    assert [d.header.stamp.sec for d in decoded] == [0, 1, 2, 3, 4]
    assert decoded[0].command == "step_forward" and decoded[0].displacement.x == 0.25


def test_gesture_command_written_by_rosbags_reads_in_rclpy(tmp_path):
    from rclpy import serialization
    from morphoarms_msgs.msg import GestureCommand

    bag_path = tmp_path / "bag"
    with BagWriter(bag_path) as writer:
        writer.add_topic("/gesture_commands", "morphoarms_msgs/msg/GestureCommand")
        writer.write_message("/gesture_commands", 5, _gesture(hand=0, command="switch_mode"))
    with SessionBag(bag_path) as bag:
        raw = next(bag.messages()).raw
    message = serialization.deserialize_message(raw, GestureCommand)
    assert (message.hand, message.command, message.header.stamp.sec) == (0, "switch_mode", 3)
    assert message.header.frame_id == "operator"


@pytest.mark.parametrize("version", [5, 6, 7])
def test_metadata_versions_between_the_fixtures_open(tmp_path, version):
    bag_path = tmp_path / "bag"
    with BagWriter(bag_path, "sqlite3", version=8) as writer:
        writer.add_topic("/gesture_commands", "morphoarms_msgs/msg/GestureCommand")
        writer.write_message("/gesture_commands", 5, _gesture())
    meta_path = bag_path / "metadata.yaml"
    document = yaml.safe_load(meta_path.read_text())
    info = document["rosbag2_bagfile_information"]
    info["version"] = version
    for topic in info["topics_with_message_count"]:
        topic["topic_metadata"].pop("type_description_hash", None)  # a v8 field
    if version < 6:
        info.pop("custom_data", None)
        info.pop("ros_distro", None)
    meta_path.write_text(yaml.safe_dump(document))
    with SessionBag(bag_path) as bag:
        assert bag.info.metadata_version == version
        assert [bag.decode(m).command for m in bag.messages()] == ["step_forward"]


def test_missing_bag_is_a_clear_error(tmp_path):
    with pytest.raises(BagError, match="no bag at"):
        SessionBag(tmp_path / "nothing")


def _small_bag(tmp_path, storage="mcap", count=200) -> Path:
    bag_path = tmp_path / f"bag_{storage}"
    with BagWriter(bag_path, storage) as writer:
        writer.add_topic("/gesture_commands", "morphoarms_msgs/msg/GestureCommand")
        for i in range(count):
            writer.write_message("/gesture_commands", 1000 + i, _gesture(sec=i))
    return bag_path


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_truncated_bag_is_a_clear_error(tmp_path, storage):
    bag_path = _small_bag(tmp_path, storage)
    storage_file = next(p for p in bag_path.iterdir() if p.suffix in (".mcap", ".db3"))
    data = storage_file.read_bytes()
    storage_file.write_bytes(data[: len(data) // 3])
    with pytest.raises(BagError, match="cannot read bag"):
        with SessionBag(bag_path) as bag:
            for message in bag.messages():
                bag.decode(message)


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_corrupt_bag_is_a_clear_error(tmp_path, storage):
    bag_path = _small_bag(tmp_path, storage)
    storage_file = next(p for p in bag_path.iterdir() if p.suffix in (".mcap", ".db3"))
    data = bytearray(storage_file.read_bytes())
    data[0:64] = b"\xff" * 64
    storage_file.write_bytes(bytes(data))
    with pytest.raises(BagError, match="cannot read bag"):
        with SessionBag(bag_path) as bag:
            for message in bag.messages():
                bag.decode(message)


def test_corrupt_metadata_is_a_clear_error(tmp_path):
    bag_path = _small_bag(tmp_path)
    (bag_path / "metadata.yaml").write_text("rosbag2_bagfile_information: [unclosed\n")
    with pytest.raises(BagError, match="cannot read bag"):
        SessionBag(bag_path).open()


def test_writer_refuses_an_existing_folder_and_unknown_types(tmp_path):
    bag_path = _small_bag(tmp_path)
    with pytest.raises(BagError, match="exists already"):
        BagWriter(bag_path)
    with BagWriter(tmp_path / "other") as writer:
        with pytest.raises(BagError, match="unknown to the session typestore"):
            writer.add_topic("/x", "nobody/msg/Nothing")
    shutil.rmtree(tmp_path / "other")


@pytest.mark.parametrize("relative", [f[0] for f in FIXTURE_BAGS])
def test_replay_of_a_fixture_names_what_is_missing_and_what_is_there(shared_data, relative,
                                                                    capsys):
    from morphoarms_ros.cli import main as morphoarms

    path = shared_data / FIXTURES / relative
    assert morphoarms(["replay", str(path), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "no hand pose topics" in err and "what the bag holds" in err
    assert "Traceback" not in err
    with SessionBag(path) as bag:
        for topic in bag.info.topics:
            assert topic in err


def test_progress_bar_draws_only_on_a_terminal():
    import io

    from morphoarms_ros.session.progress import ProgressBar

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    pipe, tty = io.StringIO(), Terminal()
    for stream in (pipe, tty):
        bar = ProgressBar(10.0, stream=stream, min_interval=0.0)
        bar.update(5.0, "half")
        bar.update(10.0)
        bar.close()
    assert pipe.getvalue() == ""
    assert "50.0%" in tty.getvalue() and "100.0%" in tty.getvalue() and "#" * 30 in tty.getvalue()


def test_joint_states_serialized_by_rclpy_decode(tmp_path):
    """Fast CDR (rclpy, so `morphoarms record` and `ros2 bag record`) aligns after the
    length of an empty sequence of doubles; rosbags alone refuses such a JointState."""
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    written = [JointState(name=["a", "b"], position=[0.5, -0.25]),
               JointState(name=["front_shoulder"], position=[0.5], effort=[3.0]),
               JointState(name=["x"], position=[1.0], velocity=[2.0], effort=[3.0])]
    written[0].header.stamp.sec, written[0].header.frame_id = 7, "odom"
    out = tmp_path / "rec"
    with BagWriter(out) as writer:
        writer.add_topic("/joint_commands", "sensor_msgs/msg/JointState", [default_qos()])
        for index, msg in enumerate(written):
            writer.write("/joint_commands", index + 1, serialize_message(msg))
    with SessionBag(out) as bag:
        decoded = [bag.decode(m) for m in bag.messages(["/joint_commands"])]
    for got, sent in zip(decoded, written):
        assert list(got.name) == list(sent.name)
        for field in ("position", "velocity", "effort"):
            assert list(getattr(got, field)) == list(getattr(sent, field))
    assert (decoded[0].header.stamp.sec, decoded[0].header.frame_id) == (7, "odom")
    # A truncated one, or one with more left over than Fast CDR leaves, is still refused.
    from morphoarms_ros.session.bags import from_fast_cdr, session_typestore

    store, kind = session_typestore(), "sensor_msgs/msg/JointState"
    raw = serialize_message(written[0])
    assert from_fast_cdr(raw, kind, store) is not None
    assert from_fast_cdr(raw[:-16], kind, store) is None
    assert from_fast_cdr(raw + b"\x00" * 24, kind, store) is None


DEMO_BAG = Path(__file__).resolve().parent.parent / "data" / "demo_session" / "bag"


@pytest.mark.parametrize("relative", [f[0] for f in FIXTURE_BAGS] + ["demo"])
def test_the_fast_mcap_reading_yields_what_rosbags_yields(shared_data, relative, monkeypatch):
    """An indexed mcap whose chunks follow in time is read past rosbags' message records
    (session/bags.py _IndexedMcap): the same messages in the same order, every topic, and
    the same log times when only those are read (the clock check)."""
    from morphoarms_ros.session import bags

    path = DEMO_BAG if relative == "demo" else shared_data / FIXTURES / relative
    with SessionBag(path) as bag:
        fast = bags._IndexedMcap.of(bag._readers[0], None)
        read = list(bag.messages())
        hands = list(bag.messages(["/hand/left/pose"]))
        assert list(bag.log_times()) == [m.log_time_ns for m in read]
        assert list(bag.log_times(["/hand/left/pose"])) == [m.log_time_ns for m in hands]
        monkeypatch.setattr(bags._IndexedMcap, "of", classmethod(lambda cls, reader, topics: None))
        assert read == list(bag.messages())
        assert hands == list(bag.messages(["/hand/left/pose"]))
    if relative == "demo":
        assert fast is not None and len(read) > 9000 and hands


def test_a_chunk_cut_short_is_a_clear_error_on_the_fast_path(tmp_path):
    bag_path = tmp_path / "bag"
    shutil.copytree(DEMO_BAG, bag_path)
    storage_file = next(bag_path.glob("*.mcap"))
    data = bytearray(storage_file.read_bytes())
    with SessionBag(bag_path) as bag:
        from morphoarms_ros.session.bags import _IndexedMcap

        chunk = _IndexedMcap.of(bag._readers[0], None).chunks[0]
    assert chunk.compression == ""      # the record lengths are in the file as they are
    # the first record of the first chunk claims more bytes than the chunk holds (and the
    # chunk's CRC, 0, is not checked)
    data[chunk.chunk_start_offset + 9 + 24:chunk.chunk_start_offset + 9 + 28] = bytes(4)
    start = chunk.chunk_start_offset + 9 + 40 + len(chunk.compression)
    data[start + 1:start + 9] = (10**9).to_bytes(8, "little")
    storage_file.write_bytes(bytes(data))
    with pytest.raises(BagError, match="cannot read bag .*runs past its end"):
        with SessionBag(bag_path) as bag:
            list(bag.messages())


def test_a_topic_added_while_another_thread_writes_leaves_a_whole_bag(tmp_path):
    """The recorder of a realtime replay writes from the executor's thread while the
    driver's thread adds the topics it discovers: the writer takes one at a time, and the
    bag reads back whole with the mcap library (no record cut into another)."""
    import glob
    import threading

    from mcap.reader import make_reader

    from morphoarms_ros.session.session_topics import POSE

    writer = BagWriter(tmp_path / "bag", "mcap")
    writer.add_topic("/writing", POSE, [default_qos()])
    raw = bytes(range(64)) * 4
    done = threading.Event()
    written = [0]

    def write_steadily():
        while not done.is_set():
            writer.write("/writing", written[0], raw)
            written[0] += 1

    thread = threading.Thread(target=write_steadily)
    thread.start()
    try:
        for index in range(200):
            writer.add_topic(f"/added_{index}", POSE, [default_qos()])
            writer.write(f"/added_{index}", written[0], raw)
    finally:
        done.set()
        thread.join()
    writer.close()
    [path] = glob.glob(str(tmp_path / "bag" / "*.mcap"))
    counts: dict[str, int] = {}
    with open(path, "rb") as stream:
        for _, channel, _ in make_reader(stream).iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    assert counts.pop("/writing") == written[0]
    assert counts == {f"/added_{index}": 1 for index in range(200)}
