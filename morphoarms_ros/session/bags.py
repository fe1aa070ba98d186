"""Reading and writing rosbag2 bags (mcap and sqlite3) with the pure-Python ``rosbags``.

The reader copes with what real ``ros2 bag record`` produces (see
../shared/data/rosbag2_fixtures/README.md): metadata versions 4 to 9, single storage files
without metadata.yaml, a metadata.yaml whose QoS disagrees with the storage file (rosbags
then yields no messages from the folder, so the storage files are read directly), stored
definitions that are wrong or are raw .srv text (types are taken from the Jazzy typestore
plus our morphoarms_msgs first, stored definitions only for types neither knows, and a
topic whose type cannot be built is reported, never fatal).
"""
from __future__ import annotations

import contextlib
import heapq
import struct
import sys
import threading
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any, Iterable, Iterator, NamedTuple, Sequence

MSG_PACKAGE = "morphoarms_msgs"
STORAGES = ("mcap", "sqlite3")
_STORAGE_SUFFIXES = {".mcap": "mcap", ".db3": "sqlite3"}


class BagError(Exception):
    """A bag cannot be opened, read or written; the message says why, for a person."""


#: A file in a bag folder while BagWriter records into it; removed when the bag is closed
#: complete. Left behind by a recording that was killed or ran out of disk.
RECORDING_MARKER = ".morphoarms-recording"
#: metadata.yaml custom_data key saying why a bag is incomplete (a Ctrl-C, a failure).
CUT_SHORT_KEY = "morphoarms.cut_short"


def cut_short(path: str | Path) -> str | None:
    """Why the bag at ``path`` is incomplete, as a phrase, or None if nothing says so: its
    metadata.yaml marks it cut short (an interrupted or failed recording), or it has no
    metadata.yaml because its recorder never closed it (killed, disk full)."""
    path = Path(path)
    folder = path if path.is_dir() else path.parent
    meta = folder / "metadata.yaml"
    if (folder / RECORDING_MARKER).exists():
        return "its recording never finished (the recorder was killed or ran out of disk)"
    if path.is_dir() and not meta.exists():
        return None
    if meta.is_file():
        from morphoarms_ros.config import safe_load_yaml

        try:
            info = safe_load_yaml(meta.read_text())["rosbag2_bagfile_information"]
            reason = (info.get("custom_data") or {}).get(CUT_SHORT_KEY)
        except Exception:
            return None
        if reason:
            return f"its recording was cut short ({reason})"
    return None


@dataclass(frozen=True)
class TopicSummary:
    name: str
    msgtype: str
    count: int
    decodable: bool
    problem: str = ""


@dataclass(frozen=True)
class BagInfo:
    path: Path
    storage: str
    metadata_version: int | None
    start_ns: int
    end_ns: int
    message_count: int
    topics: dict[str, TopicSummary]
    notes: tuple[str, ...] = ()

    @property
    def duration_s(self) -> float:
        return max(0, self.end_ns - self.start_ns) / 1e9

    def describe(self) -> str:
        lines = [f"{self.path}: {self.storage}, metadata "
                 f"{'v' + str(self.metadata_version) if self.metadata_version else 'none'}, "
                 f"{self.message_count} messages over {self.duration_s:.3f} s"]
        for topic in sorted(self.topics.values(), key=lambda t: t.name):
            state = "" if topic.decodable else f"  (cannot decode: {topic.problem})"
            lines.append(f"  {topic.name:<40} {topic.msgtype:<45} {topic.count:>8}{state}")
        lines.extend(f"  note: {note}" for note in self.notes)
        return "\n".join(lines)


class BagMessage(NamedTuple):
    topic: str
    msgtype: str
    log_time_ns: int
    raw: bytes


def msg_definitions_dir() -> Path:
    """Folder with the .msg files of morphoarms_msgs: the repository's, else the installed."""
    repo = Path(__file__).resolve().parents[2] / MSG_PACKAGE / "msg"
    if repo.is_dir():
        return repo
    for prefix in (Path(sys.prefix),):
        installed = prefix / "share" / MSG_PACKAGE / "msg"
        if installed.is_dir():
            return installed
    try:
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory(MSG_PACKAGE)) / "msg"
    except Exception as exc:
        raise BagError(f"cannot find the {MSG_PACKAGE} .msg files: {exc}") from exc


@lru_cache(maxsize=1)
def session_typestore():
    """Jazzy's standard types plus morphoarms_msgs/msg/*, registered from the .msg text."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    types: dict[str, Any] = {}
    for path in sorted(msg_definitions_dir().glob("*.msg")):
        types.update(get_types_from_msg(path.read_text(), f"{MSG_PACKAGE}/msg/{path.stem}"))
    store.register(types)
    return store


def _types_from_stored(text: str, msgtype: str) -> dict[str, Any]:
    """Types from a stored .msg definition; a service event whose stored definition is the
    raw .srv text (what rosbag2 writes) becomes ServiceEventInfo + request[<=1] + response[<=1]."""
    from rosbags.typesys import get_types_from_msg

    package, kind, name = msgtype.split("/")
    if kind == "srv" and name.endswith("_Event") and "\n---" in "\n" + text:
        service = name[: -len("_Event")]
        request, response = ("\n" + text).split("\n---", 1)
        types = dict(get_types_from_msg(request, f"{package}/srv/{service}_Request"))
        types.update(get_types_from_msg(response.split("\n---")[0], f"{package}/srv/{service}_Response"))
        event = (f"service_msgs/ServiceEventInfo info\n"
                 f"{package}/srv/{service}_Request[<=1] request\n"
                 f"{package}/srv/{service}_Response[<=1] response\n")
        types.update(get_types_from_msg(event, msgtype))
        # get_types_from_msg files every type under <pkg>/msg/; services live in <pkg>/srv/.
        wrong, right = f"{package}/srv/msg/", f"{package}/srv/"
        return {key.replace(wrong, right): _renamed(value, wrong, right)
                for key, value in types.items()}
    return get_types_from_msg(text, msgtype)


def _renamed(value: Any, old: str, new: str) -> Any:
    if isinstance(value, str):
        return value.replace(old, new)
    if isinstance(value, tuple) and not hasattr(value, "_fields"):
        return tuple(_renamed(v, old, new) for v in value)
    if isinstance(value, list):
        return [_renamed(v, old, new) for v in value]
    return value


def _fail(path: Path, exc: BaseException) -> BagError:
    text = " ".join(str(exc).split()) or type(exc).__name__  # one line, even for YAML errors
    return BagError(f"cannot read bag {path}: {text} (is it truncated or corrupt?)")


class SessionBag:
    """An open bag: ``info``, ``messages(topics)`` in log-time order, ``decode(message)``."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if not self.path.exists():
            raise BagError(f"no bag at {self.path}")
        if self.path.is_dir() and not (self.path / "metadata.yaml").exists():
            files = sorted(p for p in self.path.iterdir() if p.suffix in _STORAGE_SUFFIXES)
            if len(files) != 1:
                found = ", ".join(p.name for p in files) or "no .mcap or .db3 file"
                raise BagError(f"{self.path} has no metadata.yaml and is not one bag "
                               f"({found}); give the storage file itself")
            self.path = files[0]
        self._readers: list[Any] = []
        self._connections: list[Any] = []
        self._types: dict[str, str] = {}  # msgtype -> problem ("" when decodable)
        self._typestore = None
        self.info: BagInfo | None = None

    def __enter__(self) -> "SessionBag":
        self.open()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # --- opening -------------------------------------------------------------------------
    def open(self) -> None:
        from rosbags.rosbag2 import Reader

        notes: list[str] = []
        version = None
        try:
            reader = Reader(self.path)
            reader.open()
        except Exception as exc:
            raise _fail(self.path, exc) from None
        self._readers = [reader]
        if self.path.is_dir():
            version = self._metadata_version()
            if reader.message_count and self._yields_nothing(reader):
                # The metadata's QoS does not match the storage file's, so rosbags filters
                # everything out; the storage files themselves hold the truth.
                notes.append("metadata.yaml disagrees with its storage file; "
                             "read the storage file(s) directly")
                self._reopen_storage_files(reader)
        else:
            notes.append("single storage file without metadata.yaml")
        self._connections = [c for r in self._readers for c in r.connections]
        self._build_types(notes)
        self.info = self._summarise(version, notes)

    def _metadata_version(self) -> int | None:
        from morphoarms_ros.config import safe_load_yaml

        try:
            meta = safe_load_yaml((self.path / "metadata.yaml").read_text())
            return int(meta["rosbag2_bagfile_information"]["version"])
        except Exception:
            return None

    @staticmethod
    def _yields_nothing(reader) -> bool:
        try:
            return next(iter(reader.messages()), None) is None
        except Exception:
            return False

    def _reopen_storage_files(self, directory_reader) -> None:
        from rosbags.rosbag2 import Reader

        files = sorted(p for p in self.path.iterdir() if p.suffix in _STORAGE_SUFFIXES)
        readers = []
        try:
            for file in files:
                file_reader = Reader(file)
                file_reader.open()
                readers.append(file_reader)
        except Exception as exc:
            for r in readers:
                r.close()
            raise _fail(self.path, exc) from None
        if readers:
            directory_reader.close()
            self._readers = readers

    def _build_types(self, notes: list[str]) -> None:
        from rosbags.interfaces import MessageDefinitionFormat

        from morphoarms_ros.session.session_topics import SESSION_TYPES

        # Building the session typestore takes about 0.3 s: a bag of the session's own
        # types (all a replay reads) is known decodable without it; the store is built
        # here only for other types, else at the first decode.
        known = set(SESSION_TYPES.values())
        store = None
        for conn in self._connections:
            if conn.msgtype in self._types:
                continue
            if conn.msgtype in known:
                self._types[conn.msgtype] = ""
                continue
            if conn.msgtype in (session_typestore() if store is None else store).fielddefs:
                self._types[conn.msgtype] = ""
                continue
            if conn.msgdef.format != MessageDefinitionFormat.MSG or not conn.msgdef.data:
                self._types[conn.msgtype] = "unknown type and no usable stored definition"
                continue
            if store is None:
                store = self._session_store()
            try:
                store.register(_types_from_stored(conn.msgdef.data, conn.msgtype))
                store.get_msgdef(conn.msgtype)
                self._types[conn.msgtype] = ""
            except Exception as exc:
                first_line = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
                self._types[conn.msgtype] = f"stored definition unusable ({first_line})"
        self._typestore = store
        bad = sorted(t for t, p in self._types.items() if p)
        if bad:
            notes.append(f"{len(bad)} type(s) cannot be decoded: {', '.join(bad)}")

    @staticmethod
    def _session_store():
        """A store of our own (stored definitions get registered on it) with the session
        types."""
        from rosbags.typesys import Stores, get_typestore

        store = get_typestore(Stores.EMPTY)
        store.register(session_typestore().fielddefs)
        return store

    def _summarise(self, version, notes) -> BagInfo:
        counts: dict[str, int] = {}
        types: dict[str, str] = {}
        for conn in self._connections:
            counts[conn.topic] = counts.get(conn.topic, 0) + conn.msgcount
            types.setdefault(conn.topic, conn.msgtype)
        topics = {name: TopicSummary(name, types[name], counts[name],
                                     not self._types[types[name]], self._types[types[name]])
                  for name in counts}
        readers = self._readers
        total = sum(r.message_count for r in readers)
        start = min((r.start_time for r in readers if r.message_count), default=0)
        end = max((r.end_time for r in readers if r.message_count), default=0)
        storage = self._storage_name()
        return BagInfo(self.path, storage, version, start, end, total, topics, tuple(notes))

    def _storage_name(self) -> str:
        if self.path.is_file():
            return _STORAGE_SUFFIXES.get(self.path.suffix, self.path.suffix)
        suffixes = {p.suffix for p in self.path.iterdir() if p.suffix in _STORAGE_SUFFIXES}
        return ",".join(sorted(_STORAGE_SUFFIXES[s] for s in suffixes)) or "unknown"

    def close(self) -> None:
        for reader in self._readers:
            try:
                reader.close()
            except Exception:
                pass
        self._readers = []

    # --- reading -------------------------------------------------------------------------
    def topics_of_type(self, msgtype: str) -> list[str]:
        assert self.info is not None
        return sorted(t.name for t in self.info.topics.values() if t.msgtype == msgtype)

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
        """Messages of ``topics`` (all when None) in log-time order (stable across files)."""
        wanted = None if topics is None else set(topics)
        streams = []  # one per storage file, each in log-time order
        for reader in self._readers:
            conns = [c for c in reader.connections if wanted is None or c.topic in wanted]
            if conns:
                streams.append(reader.messages(connections=conns))
        try:
            fast = _IndexedMcap.of(self._readers[0], wanted) if len(self._readers) == 1 else None
            if fast is not None:
                yield from fast.messages()
                return
            merged = streams[0] if len(streams) == 1 else heapq.merge(*streams, key=lambda item: item[1])
            for conn, stamp, raw in merged:
                yield BagMessage(conn.topic, conn.msgtype, stamp, raw)
        except BagError:
            raise
        except Exception as exc:
            raise _fail(self.path, exc) from None

    def log_times(self, topics: Iterable[str] | None = None) -> Iterator[int]:
        """The log times of :meth:`messages` (``topics``), in the same order: an indexed
        mcap's without making the messages."""
        fast = None
        if len(self._readers) == 1:
            fast = _IndexedMcap.of(self._readers[0], None if topics is None else set(topics))
        if fast is None:
            for message in self.messages(topics):
                yield message.log_time_ns
            return
        try:
            yield from fast.log_times()
        except Exception as exc:
            raise _fail(self.path, exc) from None

    def chunk_time_ranges(self, topics: Iterable[str] | None = None) -> list[tuple[int, int]] | None:
        """(first, last) log time of each chunk holding messages of ``topics``, in the
        order :meth:`messages` reads them, for an indexed mcap whose chunks follow each
        other in time (their index says so without reading them); None for other bags."""
        if len(self._readers) != 1:
            return None
        fast = _IndexedMcap.of(self._readers[0], None if topics is None else set(topics))
        if fast is None:
            return None
        return [(chunk.message_start_time, chunk.message_end_time) for chunk in fast.chunks]

    def can_decode(self, msgtype: str) -> bool:
        return self._types.get(msgtype, "x") == ""

    def decode(self, message: BagMessage) -> Any:
        if not self.can_decode(message.msgtype):
            raise BagError(f"{message.topic}: cannot decode {message.msgtype}: "
                           f"{self._types.get(message.msgtype, 'not in this bag')}")
        if self._typestore is None:
            self._typestore = self._session_store()
        try:
            return self._typestore.deserialize_cdr(message.raw, message.msgtype)
        except Exception as exc:
            decoded = from_fast_cdr(message.raw, message.msgtype, self._typestore)
            if decoded is not None:
                return decoded
            raise BagError(f"{message.topic}: a {message.msgtype} message at "
                           f"{message.log_time_ns} ns does not decode: {exc}") from None


_RECORD_HEAD = struct.Struct("<BQ")
_MESSAGE_HEAD = struct.Struct("<HIQQ")
_MCAP_MESSAGE = 0x05


class _IndexedMcap:
    """The messages of an indexed mcap storage whose chunks follow each other in time,
    read as rosbags reads them (same order: each chunk's messages sorted by log time, the
    chunks in file order) at a fraction of its cost: rosbags makes a BytesIO and a record
    tuple per message and merges every chunk's stream, most of what a replay spends
    reading. None (:meth:`of`) for anything else (sqlite3, unindexed, overlapping chunks,
    per-message compression): rosbags reads those."""

    def __init__(self, storage, chunks: list, channels: dict[int, tuple[str, str]]):
        self.storage, self.chunks, self.channels = storage, chunks, channels

    @classmethod
    def of(cls, reader, topics: set[str] | None) -> "_IndexedMcap | None":
        from rosbags.rosbag2.reader import DirectoryReader
        from rosbags.rosbag2.storage_mcap import McapReader

        storage = reader.storage
        if isinstance(storage, DirectoryReader):
            if storage.metadata.compression_mode == "message" or len(storage.storages) != 1:
                return None
            storage = storage.storages[0]
        if not isinstance(storage, McapReader) or not storage.chunks or storage.bio is None:
            return None
        channels = {c.id: (c.topic, c.msgtype) for c in storage.connections
                    if topics is None or c.topic in topics}
        chunks = sorted(storage.chunks, key=lambda c: c.chunk_start_offset)
        end = None
        for chunk in chunks:
            if end is not None and chunk.message_start_time < end:
                return None   # overlapping in time: rosbags merges them
            end = chunk.message_end_time if end is None else max(end, chunk.message_end_time)
        return cls(storage, [c for c in chunks if any(c.channel_count.get(i) for i in channels)],
                   channels)

    def messages(self) -> Iterator[BagMessage]:
        for chunk in self.chunks:
            yield from self._chunk(chunk, True)

    def log_times(self) -> Iterator[int]:
        """The log times of :meth:`messages`, in the same order, without the messages."""
        for chunk in self.chunks:
            yield from self._chunk(chunk, False)

    def _chunk(self, chunk, with_data: bool) -> list:
        """The chunk's messages of the channels wanted (or their log times) in log-time
        order, as rosbags sorts them."""
        from rosbags.rosbag2.storage_mcap import decompress, read_exact

        bio, channels = self.storage.bio, self.channels
        record_head, message_head = _RECORD_HEAD.unpack_from, _MESSAGE_HEAD.unpack_from
        bio.seek(chunk.chunk_start_offset + 9 + 24)
        (crc,) = struct.unpack("<I", read_exact(bio, 4))
        bio.seek(chunk.chunk_start_offset + 9 + 40 + len(chunk.compression))
        data = decompress(read_exact(bio, chunk.compressed_size), chunk.compression,
                          chunk.uncompressed_size, crc)
        found = []
        position, size = 0, len(data)
        while position < size:
            op, length = record_head(data, position)
            body = position + 9
            position = body + length
            if position > size:
                raise ValueError(f"a record at byte {body - 9} of a chunk runs past its end")
            if op == _MCAP_MESSAGE:
                if length < 22:
                    raise ValueError(f"a message record of {length} bytes (at least 22)")
                channel, _, log_time, _ = message_head(data, body)
                names = channels.get(channel)
                if names is None:
                    continue
                found.append(BagMessage(names[0], names[1], log_time, data[body + 22:position])
                             if with_data else log_time)
        found.sort(key=_log_time if with_data else None)
        return found


def _log_time(message: BagMessage) -> int:
    return message.log_time_ns


def from_fast_cdr(raw: bytes, msgtype: str, store) -> Any | None:
    """The message, if rosbags parses ``raw`` but refuses it only for the bytes left over
    that Fast CDR (rclpy, rclcpp: `ros2 bag record`, `morphoarms record`) leaves at the
    end of a message with an empty sequence of 8-byte numbers: its size estimate reserves
    alignment the empty sequence never uses (8 bytes, not zeroed, measured with rclpy
    7.1.6), e.g. a sensor_msgs/JointState without velocities. None otherwise."""
    if len(raw) < 4 or bytes(raw[:2]) != b"\x00\x01":
        return None
    try:
        msgdef = store.get_msgdef(msgtype)
        message, pos = msgdef.deserialize_cdr_le(raw[4:], 0, msgdef.cls, store)
    except Exception:
        return None
    left = len(raw) - 4 - pos
    if 0 < left <= 8 * _empty_wide_sequences(message) + 3:
        return message
    return None


def _empty_wide_sequences(message) -> int:
    count = 0
    for name in getattr(message, "__dataclass_fields__", ()):
        value = getattr(message, name)
        if hasattr(value, "__dataclass_fields__"):
            count += _empty_wide_sequences(value)
        elif getattr(value, "itemsize", 0) == 8 and getattr(value, "size", 1) == 0:
            count += 1
    return count


def read_all(path: str | Path, topics: Sequence[str] | None = None) -> tuple[BagInfo, list[tuple[BagMessage, Any]]]:
    """Every decodable message of ``topics`` with its decoded value (for small bags, tests)."""
    with SessionBag(path) as bag:
        out = [(m, bag.decode(m)) for m in bag.messages(topics) if bag.can_decode(m.msgtype)]
        return bag.info, out


# --- writing -----------------------------------------------------------------------------
@dataclass
class BagWriter:
    """Writes a rosbag2 bag (metadata v9) with our types' definitions stored.

    ``add_topic(name, msgtype, qos)`` then ``write(name, log_time_ns, raw_cdr)``, or
    ``write_message(name, log_time_ns, msg)`` for a rosbags message object. Any thread may
    call them: they take turns (a topic added while another thread writes would otherwise
    cut one record into another, and the bag would not read back).
    """

    path: Path
    storage: str = "mcap"
    version: int = 9
    _writer: Any = None
    _connections: dict[str, Any] = field(default_factory=dict)
    _failed: str = ""
    written: int = 0
    _flushed_at: float = 0.0
    _lock: Any = field(default_factory=threading.RLock, repr=False, compare=False)

    def __post_init__(self):
        from rosbags.rosbag2 import StoragePlugin, Writer

        self.path = Path(self.path)
        if self.storage not in STORAGES:
            raise BagError(f"unknown storage {self.storage!r}; choose {' or '.join(STORAGES)}")
        if self.path.exists():
            raise BagError(f"{self.path} exists already; choose a new folder for the bag")
        plugin = StoragePlugin.MCAP if self.storage == "mcap" else StoragePlugin.SQLITE3
        try:
            self._writer = Writer(self.path, version=self.version, storage_plugin=plugin)
            self._writer.open()
            (self.path / RECORDING_MARKER).write_text(
                "morphoarms is recording this bag; if this file is still here, the recording "
                "never finished\n")
        except Exception as exc:
            raise BagError(f"cannot create bag {self.path}: {exc}") from None

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def add_topic(self, topic: str, msgtype: str, qos: Sequence[Any] = ()) -> None:
        with self._lock:
            if topic in self._connections:
                return
            store = session_typestore()
            if msgtype not in store.fielddefs:
                raise BagError(f"{topic}: type {msgtype} is unknown to the session typestore")
            if self._writer is None:
                raise BagError(f"the bag {self.path} is closed; nothing more can be added")
            self._connections[topic] = self._writer.add_connection(
                topic, msgtype, typestore=store, offered_qos_profiles=list(qos))

    def has_topic(self, topic: str) -> bool:
        return topic in self._connections

    def write(self, topic: str, log_time_ns: int, raw: bytes) -> None:
        """Write one message; a failed write (a full disk) raises BagError at once, in one
        sentence, and the bag is then closed as cut short."""
        with self._lock:
            if self._writer is None:
                raise BagError(f"the bag {self.path} is closed; nothing more can be written")
            try:
                self._writer.write(self._connections[topic], int(log_time_ns), raw)
                self._flush_now_and_then()
            except OSError as exc:
                from morphoarms_ros.outputs import why_not_written

                self._failed = why_not_written(exc)
                self.close()
                raise BagError(f"cannot write to the bag {self.path} ({self._failed}); the "
                               f"recording stopped after {self.written} messages and the bag "
                               "is marked as cut short") from None
            self.written += 1

    #: At most this long (wall time) between flushes to the file: a full disk is noticed
    #: within a second, and a killed recorder loses at most that much.
    FLUSH_PERIOD = 1.0

    def _flush_now_and_then(self) -> None:
        """The mcap writer keeps up to 1 MiB in memory before it writes a chunk; close the
        chunk and flush the file once a second, so that a failing disk raises here."""
        import time

        now = time.monotonic()
        if now - self._flushed_at < self.FLUSH_PERIOD:
            return
        self._flushed_at = now
        storage = getattr(self._writer, "storage", None)
        chunk = getattr(storage, "chunk", None)
        if chunk is not None and hasattr(storage, "close_chunk") and chunk.bio.tell():
            storage.close_chunk()
        handle = getattr(storage, "bio", None)
        if handle is not None and hasattr(handle, "flush"):
            handle.flush()

    def write_message(self, topic: str, log_time_ns: int, message: Any) -> None:
        conn = self._connections[topic]
        self.write(topic, log_time_ns, session_typestore().serialize_cdr(message, conn.msgtype))

    def close(self, cut_short: str | None = None) -> None:
        """Close the bag (metadata.yaml). It is marked as cut short, in its metadata's
        custom_data, when ``cut_short`` gives a reason, when a write failed, or when an
        exception is on its way through the caller (close in a ``finally`` while a Ctrl-C or
        an error ends the recording early)."""
        with self._lock:
            self._close(cut_short)

    def _close(self, cut_short: str | None) -> None:
        if self._writer is None:
            return
        writer, self._writer = self._writer, None
        in_flight = sys.exc_info()[1]
        if cut_short is None and self._failed:
            cut_short = f"a write failed: {self._failed}"
        if cut_short is None and in_flight is not None:
            cut_short = ("interrupted by Ctrl-C" if isinstance(in_flight, KeyboardInterrupt)
                         else f"stopped by an error: {type(in_flight).__name__}")
        if cut_short:
            writer.set_custom_data(CUT_SHORT_KEY, cut_short)
        try:
            writer.close()
        except OSError as exc:       # a full disk: the marker file stays and says so
            from morphoarms_ros.outputs import why_not_written

            if self._failed or in_flight is not None:
                return
            raise BagError(f"cannot close the bag {self.path} ({why_not_written(exc)}); it "
                           "is marked as cut short") from None
        with contextlib.suppress(OSError):
            (self.path / RECORDING_MARKER).unlink()


def default_qos(reliable: bool = True, depth: int = 100, transient_local: bool = False):
    """A rosbags QoS profile as rosbag2 stores it (used for what we offered when recording)."""
    from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness,
                                    QosReliability, QosTime)

    infinite = QosTime(sec=9223372036, nsec=854775807)
    return Qos(history=QosHistory.KEEP_LAST, depth=depth,
               reliability=QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
               durability=QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE,
               deadline=infinite, lifespan=infinite, liveliness=QosLiveliness.AUTOMATIC,
               liveliness_lease_duration=infinite, avoid_ros_namespace_conventions=False)
