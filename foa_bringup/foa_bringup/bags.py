"""rosbag2 bag I/O: a rosbags typestore that knows the project's messages, reading any
rosbag2 bag (MCAP or sqlite3) as raw CDR, writing MCAP bags deterministically (the mcap
library writes the file, chunked with CRCs), and repairing the bag of a killed recorder.

rclpy's serializer leaves CDR padding bytes uninitialised, so equal messages can serialise to
different bytes; output bags are written through rosbags' serializer (padding zeroed), so the
same messages always give the same payloads.
"""

from __future__ import annotations

import pathlib
from dataclasses import dataclass
from typing import Iterator

from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

INTERFACE_MESSAGES = ("FoaMeasurement", "DepthReport", "AuvStateEstimate", "PlannerStatus", "SimStepAck")


def interface_msg_dir() -> pathlib.Path:
    from ament_index_python.packages import get_package_share_directory

    return pathlib.Path(get_package_share_directory("foa_interfaces")) / "msg"


def typestore():
    """ROS 2 Jazzy's types plus foa_interfaces, registered from the installed .msg text."""
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for name in INTERFACE_MESSAGES:
        text = (interface_msg_dir() / f"{name}.msg").read_text()
        types.update(get_types_from_msg(text, f"foa_interfaces/msg/{name}"))
    store.register(types)
    return store


@dataclass(frozen=True)
class BagMessage:
    topic: str
    msgtype: str
    log_time_ns: int
    raw: bytes


class BagReadError(RuntimeError):
    pass


def _mcap_files(path: pathlib.Path):
    if path.is_file() and path.suffix == ".mcap":
        return [path]
    return sorted(path.glob("*.mcap")) if path.is_dir() else []


def _scan_mcap(path: pathlib.Path, topics=None) -> Iterator[BagMessage]:
    """Read an MCAP file front to back without its index or summary (what a recorder that
    was killed leaves), as far as its records are complete."""
    from mcap.reader import NonSeekingReader

    for file in _mcap_files(path):
        with open(file, "rb") as fh:
            reader = NonSeekingReader(fh, validate_crcs=True)
            for schema, channel, message in reader.iter_messages(topics=topics, log_time_order=False):
                yield BagMessage(channel.topic, schema.name if schema else "", message.log_time, bytes(message.data))


def read_messages(path, topics=None) -> Iterator[BagMessage]:
    """Every message of the bag at `path` (in log-time order), as raw CDR.

    A truncated or damaged bag yields what can be read, then raises BagReadError saying where
    it stopped. An MCAP bag whose index or summary is missing (a killed recorder) is read by a
    front-to-back scan instead.
    """
    path = pathlib.Path(path)
    if not path.exists():
        raise BagReadError(f"no bag at {path}")
    try:
        with AnyReader([path], default_typestore=typestore()):
            pass
    except Exception as exc:
        if not _mcap_files(path):
            raise BagReadError(f"bag {path} could not be opened: {exc}") from exc
        yield from _scan_damaged(path, topics, exc)
        return
    count = 0
    try:
        with AnyReader([path], default_typestore=typestore()) as reader:
            connections = [c for c in reader.connections if topics is None or c.topic in topics]
            for connection, timestamp, raw in reader.messages(connections=connections):
                count += 1
                yield BagMessage(connection.topic, connection.msgtype, timestamp, bytes(raw))
    except BagReadError:
        raise
    except Exception as exc:  # rosbags raises several types for damaged files
        raise BagReadError(f"bag {path} could not be read past message {count}: {exc}") from exc


def _scan_damaged(path, topics, why) -> Iterator[BagMessage]:
    count = 0
    try:
        for msg in _scan_mcap(path, topics):
            count += 1
            yield msg
    except Exception as exc:
        raise BagReadError(f"bag {path} is damaged ({why}); read {count} messages before: {exc}") from exc
    raise BagReadError(f"bag {path} is damaged ({why}); read all {count} complete messages by a scan")


def bag_topics(path) -> dict:
    """{topic: message type} of a bag (by a scan for a damaged MCAP bag)."""
    path = pathlib.Path(path)
    try:
        with AnyReader([path], default_typestore=typestore()) as reader:
            return {c.topic: c.msgtype for c in reader.connections}
    except Exception:
        if not _mcap_files(path):
            raise
        topics = {}
        try:
            for msg in _scan_mcap(path):
                topics.setdefault(msg.topic, msg.msgtype)
        except Exception:
            pass
        if not topics:
            raise
        return topics


class _FlushingFile:
    """A write-only file flushed after every write: the mcap writer writes a chunk as one
    record when it is full, so each completed chunk reaches the disk at once."""

    def __init__(self, path):
        self._file = open(path, "wb")

    def write(self, data) -> int:
        n = self._file.write(data)
        self._file.flush()
        return n

    def tell(self) -> int:
        return self._file.tell()

    def flush(self) -> None:
        self._file.flush()

    def close(self) -> None:
        self._file.close()


class BagWriter:
    """An MCAP rosbag2 bag folder (PATH/PATH.mcap + metadata.yaml) written with the mcap
    library: chunked, chunk CRCs on, per-topic sequence numbers, messages serialised by rosbags
    (padding zeroed, so the same messages give the same bytes), the schemas as rosbag2 writes
    them (ros2msg with dependencies), and `custom_data` (e.g. the run's config and seed) both
    as an MCAP metadata record and in metadata.yaml. Each chunk is flushed as it is written and
    chunks are small, so a writer killed mid-run leaves every completed chunk on disk
    (`repair_bag` rewrites such a bag into a complete one).
    """

    def __init__(self, path, chunk_size: int = 256 * 1024, custom_data: dict | None = None):
        from mcap.writer import CompressionType, Writer

        self.path = pathlib.Path(path)
        if self.path.exists():
            raise FileExistsError(f"bag folder {self.path} exists already")
        self.path.mkdir(parents=True)
        self.store = typestore()
        self.file_name = f"{self.path.name}.mcap"
        self._stream = _FlushingFile(self.path / self.file_name)
        self._writer = Writer(self._stream, chunk_size=chunk_size, compression=CompressionType.NONE,
                              enable_crcs=True)
        self._writer.start(profile="ros2", library="foa_bringup")
        self._channels: dict = {}
        self._schemas: dict = {}
        self.topics: dict = {}
        self.counts: dict = {}
        self.custom_data = dict(custom_data or {})
        self._first_ns = None
        self._last_ns = None
        self.closed = False

    def write_raw_ros(self, topic: str, msgtype: str, time_ns: int, raw: bytes) -> None:
        """Write a message given as CDR from rclpy, re-serialised deterministically."""
        self.write(topic, msgtype, time_ns, self.store.deserialize_cdr(raw, msgtype))

    def write(self, topic: str, msgtype: str, time_ns: int, obj) -> None:
        if topic not in self._channels:
            if msgtype not in self._schemas:
                text, _ = self.store.generate_msgdef(msgtype, ros_version=2)
                self._schemas[msgtype] = self._writer.register_schema(msgtype, "ros2msg", text.encode())
            self._channels[topic] = self._writer.register_channel(
                topic, "cdr", self._schemas[msgtype], {"offered_qos_profiles": "[]"})
            self.topics[topic] = msgtype
            self.counts[topic] = 0
        time_ns = int(time_ns)
        self._writer.add_message(self._channels[topic], time_ns, bytes(self.store.serialize_cdr(obj, msgtype)),
                                 time_ns, sequence=self.counts[topic])
        self.counts[topic] += 1
        self._first_ns = time_ns if self._first_ns is None else min(self._first_ns, time_ns)
        self._last_ns = time_ns if self._last_ns is None else max(self._last_ns, time_ns)

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        if self.custom_data:
            self._writer.add_metadata("foa_run", {k: str(v) for k, v in self.custom_data.items()})
        self._writer.finish()
        self._stream.close()
        write_metadata_yaml(self.path, [self.file_name], self.topics, self.counts, self._first_ns or 0,
                            self._last_ns or 0, self.custom_data,
                            {t: self.store.hash_rihs01(m) for t, m in self.topics.items()})


def write_metadata_yaml(path, files, topics: dict, counts: dict, first_ns: int, last_ns: int, custom_data: dict,
                        type_hashes: dict | None = None):
    """rosbag2's metadata.yaml (version 9, storage mcap) for a bag folder, as rosbag2 itself
    writes it (QoS profiles as a list, none offered: readers use their defaults; the RIHS01
    type hash of every topic's type)."""
    import yaml

    total = int(sum(counts.values()))
    info = {
        "version": 9,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": int(last_ns - first_ns)},
        "starting_time": {"nanoseconds_since_epoch": int(first_ns)},
        "message_count": total,
        "topics_with_message_count": [
            {"topic_metadata": {"name": topic, "type": msgtype, "serialization_format": "cdr",
                                "offered_qos_profiles": [],
                                "type_description_hash": (type_hashes or {}).get(topic, "")},
             "message_count": int(counts.get(topic, 0))}
            for topic, msgtype in sorted(topics.items())],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": list(files),
        "files": [{"path": f, "starting_time": {"nanoseconds_since_epoch": int(first_ns)},
                   "duration": {"nanoseconds": int(last_ns - first_ns)}, "message_count": total} for f in files],
        "custom_data": {str(k): str(v) for k, v in custom_data.items()},
        "ros_distro": "jazzy",
    }
    text = yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False)
    (pathlib.Path(path) / "metadata.yaml").write_text(text)


def bag_custom_data(path) -> dict:
    """The custom_data of a bag's metadata.yaml ({} when absent)."""
    import yaml

    meta = pathlib.Path(path) / "metadata.yaml"
    if not meta.exists():
        return {}
    info = yaml.safe_load(meta.read_text()).get("rosbag2_bagfile_information", {})
    return dict(info.get("custom_data") or {})


@dataclass
class RepairResult:
    messages: int
    topics: dict
    error: str


def repair_bag(source, out) -> RepairResult:
    """Rewrite a damaged MCAP bag (a killed recorder: no summary, maybe a torn last chunk) into
    a complete bag folder `out`: every message of every complete chunk, in order, with the
    schemas and the run's custom data (from the source's metadata.yaml if there is one)."""
    source = pathlib.Path(source)
    if not _mcap_files(source):
        raise BagReadError(f"no MCAP file at {source}")
    writer = BagWriter(out, custom_data=bag_custom_data(source) if source.is_dir() else {})
    error = ""
    count = 0
    try:
        for msg in _scan_mcap(source):
            writer.write(msg.topic, msg.msgtype, msg.log_time_ns, writer.store.deserialize_cdr(msg.raw, msg.msgtype))
            count += 1
    except Exception as exc:   # the torn end of the file: everything before it is kept
        error = f"stopped after {count} messages: {type(exc).__name__}: {exc}"
    finally:
        writer.close()
    return RepairResult(count, dict(writer.counts), error)
