"""rosbag2 bag I/O: a rosbags typestore that knows the project's messages, reading any
rosbag2 bag (MCAP or sqlite3) as raw CDR, writing MCAP bags deterministically (the mcap
library writes the file, chunked with CRCs), and repairing the bag of a killed recorder.

Damaged MCAP files (a killed recorder's torn end, a chunk with a bad CRC anywhere in the file)
are read by `scan_mcap`, which keeps every intact chunk and says what it skipped.

rclpy's serializer leaves CDR padding bytes uninitialised, so equal messages can serialise to
different bytes; output bags are written through rosbags' serializer (padding zeroed), so the
same messages always give the same payloads.
"""

from __future__ import annotations

import pathlib
import struct
import zlib
from dataclasses import dataclass, field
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


def locate_bag(path) -> pathlib.Path:
    """The bag that `path` names: a bag folder or a .mcap/.db3 file as it is, a `foa run`
    folder's bag/ (so `foa info RUN` means `foa info RUN/bag`), or a `foa replay` output
    folder's estimates/. BagReadError, saying what the path is, for a missing path or a folder
    that holds no bag."""
    path = pathlib.Path(path)
    if not path.exists():
        raise BagReadError(f"bag {path}: no such file or folder")

    def holds_bag(folder):
        return (folder / "metadata.yaml").exists() or any(folder.glob("*.mcap")) or any(folder.glob("*.db3"))

    if path.is_file() or holds_bag(path):
        return path
    for inner in ("bag", "estimates"):
        if (path / inner).is_dir() and holds_bag(path / inner):
            return path / inner
    raise BagReadError(f"{path} is a folder without a rosbag2 bag in it (no metadata.yaml, .mcap or .db3 "
                       "file, no foa run bag/ folder and no foa replay estimates/ folder)")


def read_messages(path, topics=None) -> Iterator[BagMessage]:
    """Every message of the bag at `path` (in log-time order), as raw CDR.

    An MCAP bag that rosbags cannot read (a killed recorder's bag without index or summary, a
    damaged chunk) is read by a scan instead (`scan_mcap`): every intact chunk is kept; if
    anything was skipped, BagReadError is raised after the last message, saying what.
    """
    path = pathlib.Path(path)
    if not path.exists():
        raise BagReadError(f"no bag at {path}")
    if _mcap_files(path):
        try:
            with AnyReader([path], default_typestore=typestore()) as reader:
                connections = [c for c in reader.connections if topics is None or c.topic in topics]
                # (rosbags reads an empty connection list as "all of them")
                messages = [BagMessage(c.topic, c.msgtype, t, bytes(raw))
                            for c, t, raw in reader.messages(connections=connections)] if connections else []
        except Exception as exc:   # rosbags raises several types for damaged files
            why = (f"{type(exc).__name__}: {exc}" if not path.is_dir() or (path / "metadata.yaml").exists()
                   else "no metadata.yaml: its recorder did not finish")
        else:
            yield from messages
            return
        messages, _, report = scan_bag(path, topics)
        yield from messages
        if report:
            raise BagReadError(f"bag {path} is damaged ({why}); a scan read {len(messages)} messages: "
                               + "; ".join(report))
        return
    count = 0
    try:
        with AnyReader([path], default_typestore=typestore()) as reader:
            connections = [c for c in reader.connections if topics is None or c.topic in topics]
            for connection, timestamp, raw in (reader.messages(connections=connections) if connections else ()):
                count += 1
                yield BagMessage(connection.topic, connection.msgtype, timestamp, bytes(raw))
    except Exception as exc:
        raise BagReadError(f"bag {path} could not be read past message {count}: {exc}") from exc


class RecordedMessages:
    """(topic, log_time_ns, message object) of every message of a closed bag (or of `topics`),
    read again at every iteration and deserialised one at a time (the raw bytes of a pass are
    read at once: ~13 MB an hour of a default run): what `foa run` hands its post-run hooks
    instead of keeping every message of the run as an object (a 4-hour run held ~0.8 GB)."""

    def __init__(self, path, topics=None):
        self.path, self.topics = pathlib.Path(path), topics

    def __iter__(self):
        store = typestore()
        for m in read_messages(self.path, self.topics):
            yield m.topic, m.log_time_ns, store.deserialize_cdr(m.raw, m.msgtype)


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
        for file in _mcap_files(path):
            scan = scan_mcap(file, with_messages=False)
            for topic, sid in scan.channels.values():
                topics.setdefault(topic, scan.schemas.get(sid, ("",))[0])
        if not topics:
            raise
        return topics


# ---- a resilient MCAP scan: every intact chunk, damaged ones skipped and counted ------------
MCAP_MAGIC = b"\x89MCAP0\r\n"
_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK, _OP_METADATA = 0x03, 0x04, 0x05, 0x06, 0x0C
_KNOWN_OPS = set(range(0x01, 0x10))


class NotMcapError(BagReadError):
    """The file does not start with the MCAP magic: not an MCAP file at all."""


class _Damaged(Exception):
    pass


def _string(buf, off):
    (n,) = struct.unpack_from("<I", buf, off)
    if off + 4 + n > len(buf):
        raise _Damaged("a string runs past its record")
    return bytes(buf[off + 4:off + 4 + n]).decode("utf-8"), off + 4 + n


def _string_map(buf, off):
    (n,) = struct.unpack_from("<I", buf, off)
    end = off + 4 + n
    if end > len(buf):
        raise _Damaged("a map runs past its record")
    off += 4
    out = {}
    while off < end:
        key, off = _string(buf, off)
        out[key], off = _string(buf, off)
    return out


@dataclass
class McapScan:
    """What a scan of one MCAP file found. messages: (channel id, log time, data) in file
    order; damaged: a description of each skipped chunk or region; torn: the file ends inside
    a record (a writer killed mid-write)."""
    schemas: dict = field(default_factory=dict)       # id -> (name, encoding, data)
    channels: dict = field(default_factory=dict)      # id -> (topic, schema id)
    messages: list = field(default_factory=list)
    metadata: dict = field(default_factory=dict)      # name -> {key: value}
    damaged: list = field(default_factory=list)
    torn: bool = False
    chunks_ok: int = 0

    def orphans(self) -> int:
        """Messages whose channel definition was lost (it was in a damaged chunk)."""
        return sum(1 for m in self.messages if m[0] not in self.channels)


def _parse_records(buf, scan: McapScan, with_messages: bool) -> None:
    """Schema, Channel, Message and Metadata records of buf (a chunk's payload) into scan."""
    off, end = 0, len(buf)
    while off < end:
        if off + 9 > end:
            raise _Damaged("a record header is cut short")
        op = buf[off]
        (length,) = struct.unpack_from("<Q", buf, off + 1)
        if op not in _KNOWN_OPS or off + 9 + length > end:
            raise _Damaged(f"bad record (opcode 0x{op:02x})")
        _parse_record(op, memoryview(buf)[off + 9:off + 9 + length], scan, with_messages)
        off += 9 + length


def _parse_record(op, rec, scan: McapScan, with_messages: bool) -> None:
    if op == _OP_SCHEMA:
        (sid,) = struct.unpack_from("<H", rec, 0)
        name, o = _string(rec, 2)
        encoding, o = _string(rec, o)
        (n,) = struct.unpack_from("<I", rec, o)
        scan.schemas[sid] = (name, encoding, bytes(rec[o + 4:o + 4 + n]))
    elif op == _OP_CHANNEL:
        cid, sid = struct.unpack_from("<HH", rec, 0)
        topic, _ = _string(rec, 4)
        scan.channels[cid] = (topic, sid)
    elif op == _OP_MESSAGE and with_messages:
        cid, _, log_time, _ = struct.unpack_from("<HIQQ", rec, 0)
        scan.messages.append((cid, log_time, bytes(rec[22:])))
    elif op == _OP_METADATA:
        name, o = _string(rec, 0)
        scan.metadata[name] = _string_map(rec, o)


def _read_chunk(data, off, length, with_messages, require_crc=False) -> McapScan:
    """The records of the chunk record at `off`, checked (CRC where written, sizes, parse).
    require_crc: refuse a chunk without a CRC (a resync candidate: bytes inside a damaged chunk
    can look like a chunk header; only a matching CRC tells a real chunk from them)."""
    rec = memoryview(data)[off + 9:off + 9 + length]
    _, _, usize, crc = struct.unpack_from("<QQQI", rec, 0)
    if require_crc and not crc:
        raise _Damaged("no CRC: not trusted as a resync point")
    compression, o = _string(rec, 28)
    (n,) = struct.unpack_from("<Q", rec, o)
    if o + 8 + n > len(rec):
        raise _Damaged("the chunk's payload runs past the chunk")
    payload = bytes(rec[o + 8:o + 8 + n])
    if compression == "lz4":
        import lz4.frame

        payload = lz4.frame.decompress(payload)
    elif compression == "zstd":
        import zstandard

        payload = zstandard.ZstdDecompressor().decompress(payload, max_output_size=usize)
    elif compression:
        raise _Damaged(f"unknown chunk compression {compression!r}")
    if len(payload) != usize:
        raise _Damaged("chunk size mismatch")
    if crc and zlib.crc32(payload) != crc:
        raise _Damaged("chunk CRC mismatch")
    part = McapScan()
    _parse_records(payload, part, with_messages)
    return part


_ERRORS = (_Damaged, struct.error, UnicodeDecodeError, RuntimeError, ValueError, MemoryError)


def scan_mcap(path, with_messages: bool = True) -> McapScan:
    """Scan an MCAP file front to back without its index or summary: every record of every
    intact chunk (CRC checked where one was written); a damaged chunk is skipped by its length,
    or, if the length itself is damaged, by searching for the next intact chunk; the schemas
    and channels of the summary section are read too. NotMcapError if the file is not MCAP."""
    with open(path, "rb") as fh:
        data = fh.read()
    if not data.startswith(MCAP_MAGIC):
        raise NotMcapError(f"{path} is not an MCAP file (it does not start with the MCAP magic)")
    scan = McapScan()
    size = len(data)

    def take(part: McapScan):
        scan.schemas.update(part.schemas)
        scan.channels.update(part.channels)
        scan.messages += part.messages
        scan.metadata.update(part.metadata)

    def next_intact_chunk(start):
        pos = start
        while True:
            pos = data.find(bytes([_OP_CHUNK]), pos + 1)
            if pos < 0 or pos + 9 > size:
                return None, None
            (length,) = struct.unpack_from("<Q", data, pos + 1)
            if length < 40 or pos + 9 + length > size:
                continue
            try:
                return pos, _read_chunk(data, pos, length, with_messages, require_crc=True)
            except _ERRORS:
                continue

    off = len(MCAP_MAGIC)
    while off < size:
        if data[off:] == MCAP_MAGIC:            # the closing magic after the footer
            break
        op = data[off]
        length = struct.unpack_from("<Q", data, off + 1)[0] if off + 9 <= size else None
        if op in _KNOWN_OPS and (length is None or off + 9 + length > size) and \
                next_intact_chunk(off)[0] is None:
            scan.torn = True                     # the last record was being written when killed
            break
        if op not in _KNOWN_OPS or length is None or off + 9 + length > size:
            nxt, part = next_intact_chunk(off)
            if nxt is None:
                scan.damaged.append(f"unreadable data from offset {off} to the end of the file")
                break
            scan.damaged.append(f"unreadable data at offsets {off}..{nxt}")
            take(part)
            scan.chunks_ok += 1
            off = nxt + 9 + struct.unpack_from("<Q", data, nxt + 1)[0]
            continue
        try:
            if op == _OP_CHUNK:
                take(_read_chunk(data, off, length, with_messages))
                scan.chunks_ok += 1
            else:
                _parse_record(op, memoryview(data)[off + 9:off + 9 + length], scan, with_messages)
        except _ERRORS as exc:
            scan.damaged.append(f"{'chunk' if op == _OP_CHUNK else 'record'} at offset {off} skipped ({exc})")
        off += 9 + length
    return scan


def scan_bag(path, topics=None):
    """(BagMessages in log-time order, the MCAP 'foa_run' metadata, a damage report: one line
    per problem) of every MCAP file of a bag folder, or of one .mcap file, by scan_mcap."""
    path = pathlib.Path(path)
    out, custom, report = [], {}, []
    for file in _mcap_files(path):
        scan = scan_mcap(file)
        custom.update(scan.metadata.get("foa_run", {}))
        for cid, log_time, raw in scan.messages:
            channel = scan.channels.get(cid)
            if channel is None or (topics is not None and channel[0] not in topics):
                continue
            schema = scan.schemas.get(channel[1])
            out.append(BagMessage(channel[0], schema[0] if schema else "", log_time, raw))
        report += [f"{file.name}: {d}" for d in scan.damaged]
        if scan.torn:
            report.append(f"{file.name}: ends inside a record (a writer killed mid-write): that record is lost")
        if scan.orphans():
            report.append(f"{file.name}: {scan.orphans()} messages dropped: their channel was defined in a damaged chunk")
    out.sort(key=lambda m: m.log_time_ns)
    return out, custom, report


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
    as an MCAP metadata record (the first record after the header) and in metadata.yaml. Each chunk is flushed as it is written and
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
        if custom_data:
            # First in the file, before any chunk: a recorder killed at any point leaves it.
            self._writer.add_metadata("foa_run", {k: str(v) for k, v in custom_data.items()})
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


def run_config_digest(custom_data: dict):
    """sha256 (16 hex digits) of the run config a bag's custom data carries (foa_run_config, read
    as YAML: runconfig.digest, so copies that reformat it keep it), None without one."""
    import hashlib

    import yaml

    from foa_bringup import runconfig

    text = custom_data.get("foa_run_config")
    if not text:
        return None
    try:
        return runconfig.digest(yaml.safe_load(text))
    except yaml.YAMLError:
        return hashlib.sha256(str(text).encode()).hexdigest()[:16]


def bag_custom_data(path) -> dict:
    """The custom data (run config, seed) of a bag: a bag folder's metadata.yaml, else the
    'foa_run' metadata record of its MCAP file (written first in the file, so a killed
    recorder's bag has it too); for a .mcap file, the metadata.yaml beside it if that lists
    the file, else its record. {} when there is none."""
    import yaml

    path = pathlib.Path(path)
    folder = path if path.is_dir() else path.parent
    meta = folder / "metadata.yaml"
    if meta.exists():
        try:
            info = yaml.safe_load(meta.read_text()).get("rosbag2_bagfile_information", {})
        except Exception:
            info = {}
        if path.is_dir() or path.name in (info.get("relative_file_paths") or []):
            if info.get("custom_data"):
                return dict(info["custom_data"])
    for file in _mcap_files(path):
        record = _mcap_metadata(file).get("foa_run")
        if record:
            return dict(record)
    return {}


def _mcap_metadata(file) -> dict:
    """{name: {key: value}} of an MCAP file's metadata records (by its summary, else a scan)."""
    try:
        from mcap.reader import make_reader

        with open(file, "rb") as fh:
            return {m.name: dict(m.metadata) for m in make_reader(fh).iter_metadata()}
    except Exception:
        try:
            return scan_mcap(file, with_messages=False).metadata
        except Exception:
            return {}


@dataclass
class RepairResult:
    messages: int
    topics: dict
    error: str                   # '' or what was lost, one line per problem joined with '; '
    damaged: list = field(default_factory=list)
    chunks_kept: int = 0


def repair_bag(source, out) -> RepairResult:
    """Rewrite a damaged MCAP bag (a killed recorder: no summary, maybe a torn last chunk; a
    chunk damaged anywhere) into a complete bag folder `out`: every message of every intact
    chunk, in log-time order, with the run's custom data (metadata.yaml, else the MCAP
    metadata record). NotMcapError if the source is not MCAP."""
    source = pathlib.Path(source)
    files = [source] if source.is_file() else _mcap_files(source)
    if not files:
        raise BagReadError(f"no MCAP file at {source}")
    scans = [scan_mcap(file) for file in files]          # NotMcapError before anything is written
    messages, custom, report = scan_bag(source) if source.is_dir() or source.suffix == ".mcap" else \
        _scan_one(source, scans[0])
    custom = {**custom, **bag_custom_data(source)}
    writer = BagWriter(out, custom_data=custom)
    unknown = {}
    try:
        for msg in messages:
            try:
                obj = writer.store.deserialize_cdr(msg.raw, msg.msgtype)
            except Exception:
                unknown[msg.msgtype] = unknown.get(msg.msgtype, 0) + 1
                continue
            writer.write(msg.topic, msg.msgtype, msg.log_time_ns, obj)
    finally:
        writer.close()
    report += [f"{n} messages of type {t or '(no schema)'} could not be decoded and were dropped"
               for t, n in unknown.items()]
    return RepairResult(sum(writer.counts.values()), dict(writer.counts), "; ".join(report),
                        [d for scan in scans for d in scan.damaged], sum(scan.chunks_ok for scan in scans))


def _scan_one(file, scan):
    """scan_bag's answer for one MCAP file of any name."""
    out = []
    for cid, log_time, raw in scan.messages:
        channel = scan.channels.get(cid)
        if channel is not None:
            schema = scan.schemas.get(channel[1])
            out.append(BagMessage(channel[0], schema[0] if schema else "", log_time, raw))
    out.sort(key=lambda m: m.log_time_ns)
    report = list(scan.damaged) + (["ends inside a record (a writer killed mid-write)"] if scan.torn else [])
    return out, scan.metadata.get("foa_run", {}), report
