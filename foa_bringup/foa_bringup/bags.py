"""rosbag2 bag I/O with rosbags: a typestore that knows the project's messages, reading any
rosbag2 bag (MCAP or sqlite3) as raw CDR, and writing MCAP bags deterministically.

rclpy's serializer leaves CDR padding bytes uninitialised, so equal messages can serialise to
different bytes; output bags are written through rosbags' serializer (padding zeroed), so the
same messages always give the same payloads.
"""

from __future__ import annotations

import pathlib
from dataclasses import dataclass
from typing import Iterator

from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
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


class BagWriter:
    """An MCAP rosbag2 bag (with metadata.yaml) written through rosbags' CDR serializer."""

    def __init__(self, path):
        self.path = pathlib.Path(path)
        self.store = typestore()
        self._writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._connections = {}
        self.counts = {}

    def write_raw_ros(self, topic: str, msgtype: str, time_ns: int, raw: bytes) -> None:
        """Write a message given as CDR from rclpy, re-serialised deterministically."""
        obj = self.store.deserialize_cdr(raw, msgtype)
        self.write(topic, msgtype, time_ns, obj)

    def write(self, topic: str, msgtype: str, time_ns: int, obj) -> None:
        if topic not in self._connections:
            self._connections[topic] = self._writer.add_connection(topic, msgtype, typestore=self.store)
        self._writer.write(self._connections[topic], int(time_ns), self.store.serialize_cdr(obj, msgtype))
        self.counts[topic] = self.counts.get(topic, 0) + 1

    def close(self) -> None:
        self._writer.close()
