"""MCAP bags in the rosbag2 layout: message definitions, writing serialized messages, reading,
summaries, and recovery of a file whose writer was killed.

Pure format and file I/O: no node, no executor. The recorder and ``vortex-replay`` build on it.
The layout is the one ``mcap_ros2``, ``rosbags``' ``AnyReader`` and
``rosbags.rosbag2.Reader`` all read (docs/design.md, "rclpy and Fast DDS"): profile ``ros2``, schema encoding ``ros2msg``
with the complete definition, message encoding ``cdr``, the publisher QoS as rosbag2's YAML
text in each channel's ``offered_qos_profiles``.
"""
from __future__ import annotations

import functools
import heapq
import importlib.util
import io
import mmap
import os
import re
import struct
import sys
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Container, Iterable, Iterator, Mapping, Sequence

from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Header, Message, Schema
from mcap.stream_reader import StreamReader, breakup_chunk, get_chunk_data_stream
import mcap.writer as _mcap_writer
from mcap.writer import CompressionType, Writer

#: Chunk size of the recorder [bytes] (uncompressed). After a SIGKILL everything after the last
#: complete chunk is lost, so small chunks lose less of a short run than the 1 MiB default.
DEFAULT_CHUNK_SIZE = 32 * 1024
#: The separator rosbag2 writes between the definitions of a ``ros2msg`` schema.
DEFINITION_SEPARATOR = "=" * 80
#: Field types that are not messages (``string<=N`` and arrays are reduced to these first).
PRIMITIVE_TYPES = frozenset({"bool", "byte", "char", "float32", "float64", "int8", "uint8",
                             "int16", "uint16", "int32", "uint32", "int64", "uint64", "string",
                             "wstring"})
#: rmw's "infinite" duration as rosbag2 writes it: {sec: 9223372036, nsec: 854775807}.
_INFINITE_NS = 2**63 - 1
_MAGIC = b"\x89MCAP0\r\n"


class BagError(ValueError):
    """A bag could not be read, written or recovered; the message names the file and why."""


# --------------------------------------------------------------------------- definitions
def _split_type_name(type_name: str) -> tuple[str, str]:
    """``pkg/msg/Name`` or ``pkg/Name`` -> (pkg, Name); BagError for anything else."""
    parts = type_name.split("/")
    if len(parts) == 3 and parts[1] == "msg" and all(parts):
        return parts[0], parts[2]
    if len(parts) == 2 and all(parts):
        return parts[0], parts[1]
    raise BagError(f"'{type_name}' is not a message type name (expected pkg/msg/Name)")


def _share_dirs(pkg: str) -> list[Path]:
    """Candidate ``share/<pkg>`` directories: the ament index, the interpreter prefix (a venv),
    and the prefix above the package's Python module (a ROS install or an overlay)."""
    dirs: list[Path] = []
    if os.environ.get("AMENT_PREFIX_PATH"):
        try:
            from ament_index_python.packages import get_package_share_directory
            dirs.append(Path(get_package_share_directory(pkg)))
        except Exception:       # not indexed there (PackageNotFoundError) or no ament_index
            pass
    dirs.append(Path(sys.prefix) / "share" / pkg)
    try:
        spec = importlib.util.find_spec(pkg)
    except (ImportError, ValueError):
        spec = None
    if spec is not None and spec.origin:
        for parent in Path(spec.origin).resolve().parents:
            dirs.append(parent / "share" / pkg)
    return dirs


@functools.lru_cache(maxsize=None)
def _msg_text(pkg: str, name: str) -> str:
    """The text of ``<share>/<pkg>/msg/<name>.msg`` as it is on disk."""
    for d in _share_dirs(pkg):
        f = d / "msg" / f"{name}.msg"
        if f.is_file():
            return f.read_text(encoding="utf-8")
    raise BagError(f"no definition file {pkg}/msg/{name}.msg in any share directory "
                   f"(looked in {sys.prefix}/share, the ament index and above the '{pkg}' "
                   "Python package)")


def _dependencies(text: str, pkg: str) -> list[tuple[str, str]]:
    """Message types of the fields of a .msg text, as (pkg, Name), sorted like rosbag2's
    ``std::set`` of ``pkg/Name`` strings."""
    deps: set[tuple[str, str]] = set()
    for line in text.splitlines():
        fields = line.split("#", 1)[0].split()
        if len(fields) < 2:
            continue
        typ = re.sub(r"\[[^\]]*\]$", "", fields[0]).split("<=", 1)[0]
        if typ in PRIMITIVE_TYPES:
            continue
        deps.add(_split_type_name(typ) if "/" in typ else (pkg, typ))
    return sorted(deps, key=lambda d: f"{d[0]}/{d[1]}")


@functools.lru_cache(maxsize=None)
def message_definition(type_name: str) -> str:
    """The complete ``ros2msg`` definition of ``type_name`` (``pkg/msg/Name``).

    As rosbag2's ``LocalMessageDefinitionSource`` builds it: the top-level ``.msg`` text, then
    every dependency once, depth first in sorted order, each preceded by ``\\n``, a line of 80
    ``=`` and ``MSG: pkg/msg/Name``. (rosbag2 spells the dependency the way the field does,
    usually ``pkg/Name``; its specification, ``mcap_ros2`` and ``rosbags`` use or accept the full
    ``pkg/msg/Name`` written here.) BagError if a ``.msg`` file is not found.
    """
    root = _split_type_name(type_name)
    seen: set[tuple[str, str]] = set()

    def expand(pkg: str, name: str, depth: int) -> str:
        if depth > 50:
            raise BagError(f"definition of {type_name} nests deeper than 50 levels")
        text = _msg_text(pkg, name)
        out = text
        for dep in _dependencies(text, pkg):
            if dep not in seen:
                seen.add(dep)
                out += (f"\n{DEFINITION_SEPARATOR}\nMSG: {dep[0]}/msg/{dep[1]}\n"
                        + expand(*dep, depth + 1))
        return out
    return expand(*root, 0)


def leading_time_ns(cdr: bytes) -> int:
    """The ``builtin_interfaces/Time`` a message begins with (``Clock.clock``, a header's
    stamp) [ns], read from its CDR bytes (4-byte encapsulation header, then int32 sec, uint32
    nanosec). BagError if the bytes are too short."""
    if len(cdr) < 12:
        raise BagError(f"{len(cdr)} bytes are too short for a time stamp")
    endian = "<" if cdr[1] & 1 else ">"     # representation id: odd = little endian
    sec, nanosec = struct.unpack_from(endian + "iI", cdr, 4)
    return sec * 10**9 + nanosec


# --------------------------------------------------------------------------- QoS metadata
def _duration_yaml(ns: int, indent: str) -> str:
    sec, nsec = divmod(ns, 10**9)
    return f"{indent}  sec: {sec}\n{indent}  nsec: {nsec}\n"


def qos_yaml(qos: Any) -> str:
    """``offered_qos_profiles`` text of one offered profile, as rosbag2 (bag version 9, Jazzy)
    dumps it: a YAML sequence of one mapping, policies as rmw's lower-case names, durations as
    {sec, nsec}; an unset (zero) duration is written as rmw's infinite duration, which is what
    the graph reports for such a publisher."""
    def name(policy: Any) -> str:
        return policy.name.lower()

    def ns(duration: Any) -> int:
        v = duration.nanoseconds
        return _INFINITE_NS if v == 0 else v
    return ("- history: " + name(qos.history) + "\n"
            f"  depth: {qos.depth}\n"
            f"  reliability: {name(qos.reliability)}\n"
            f"  durability: {name(qos.durability)}\n"
            "  deadline:\n" + _duration_yaml(ns(qos.deadline), "  ")
            + "  lifespan:\n" + _duration_yaml(ns(qos.lifespan), "  ")
            + f"  liveliness: {name(qos.liveliness)}\n"
            "  liveliness_lease_duration:\n"
            + _duration_yaml(ns(qos.liveliness_lease_duration), "  ")
            + "  avoid_ros_namespace_conventions: "
            + ("true" if qos.avoid_ros_namespace_conventions else "false"))


# --------------------------------------------------------------------------- writing
class _UnbufferedFile:
    """A file the MCAP writer hands every record to the kernel at once: no user-space buffer
    keeps a finished chunk from the disk when the process is SIGKILLed."""

    def __init__(self, path: Path) -> None:
        self._f = open(path, "wb", buffering=0)

    def write(self, data: bytes) -> int:
        view = memoryview(data)
        while view:
            n = self._f.write(view)
            view = view[n:]
        return len(data)

    def tell(self) -> int:
        return self._f.tell()

    def flush(self) -> None:
        pass

    def close(self) -> None:
        self._f.close()

    def __enter__(self) -> "_UnbufferedFile":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _compression() -> CompressionType:
    """zstd chunks (what rosbag2 writes by default) when ``zstandard`` is installed."""
    return (CompressionType.ZSTD if importlib.util.find_spec("zstandard") is not None
            else CompressionType.NONE)


class _FastMessage(Message):
    """mcap's Message with a ``write`` that packs the record in one call: the library's own
    writes six fields one struct.pack each (a quarter of the recorder's time per message).
    The bytes are the same (test_bag.py reads the files back with three readers)."""

    _HEAD = struct.Struct("<BQHIQQ")   # opcode, record length, channel, sequence, log, publish

    def write(self, stream) -> None:
        buf = stream._buffer
        buf.write(self._HEAD.pack(0x05, 22 + len(self.data), self.channel_id, self.sequence,
                                  self.log_time, self.publish_time))
        buf.write(self.data)


class _FastWriter(Writer):
    """mcap's Writer whose messages are :class:`_FastMessage`."""

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int,
                    sequence: int = 0) -> None:
        saved, _mcap_writer.Message = _mcap_writer.Message, _FastMessage   # (mcap pinned 1.6.0)
        try:
            super().add_message(channel_id, log_time, data, publish_time, sequence)
        finally:
            _mcap_writer.Message = saved


class BagWriter:
    """Write serialized (CDR) messages to an MCAP file in the rosbag2 layout.

    path : the ``.mcap`` file (overwritten); topics : (name, type_name, qos_profile) rows, one
    channel each, all registered up front so that they are in the first chunk (and survive a
    SIGKILL with it); chunk_size : uncompressed bytes per chunk; flush_period_s : a chunk is
    also closed by the first write that finds it this old [s, wall] (None: only when full; 0:
    one chunk per message), bounding what a SIGKILL loses at a slow message rate;
    channel_names : the name in the file of a topic of ``topics`` (default: the same), e.g. its
    full name under the recorder's namespace while the writer is called with the contract's.

    ``counts`` holds the messages written per topic. Use as a context manager or call
    :meth:`close`; without it the file has no summary (see :func:`recover`).
    """

    def __init__(self, path: str | os.PathLike, topics: Sequence[tuple[str, str, Any]],
                 chunk_size: int = DEFAULT_CHUNK_SIZE,
                 flush_period_s: float | None = None,
                 channel_names: Mapping[str, str] | None = None) -> None:
        if chunk_size < 1:
            raise BagError(f"chunk size must be positive, got {chunk_size}")
        names = [t[0] for t in topics]
        if len(set(names)) != len(names):
            raise BagError(f"topics given twice: {sorted(n for n in set(names) if names.count(n) > 1)}")
        self.path = Path(path)
        definitions = {type_name: message_definition(type_name) for _, type_name, _ in topics}
        self._file = _UnbufferedFile(self.path)
        self._writer = _FastWriter(self._file, chunk_size=chunk_size, compression=_compression())
        self._writer.start(profile="ros2", library="vortex_msgs_py.bag")
        schema_ids = {type_name: self._writer.register_schema(type_name, "ros2msg",
                                                              text.encode())
                      for type_name, text in definitions.items()}
        self._channels: dict[str, int] = {}
        for name, type_name, qos in topics:
            self._channels[name] = self._writer.register_channel(
                (channel_names or {}).get(name, name), "cdr", schema_ids[type_name],
                metadata={"offered_qos_profiles": qos_yaml(qos)})
        self.counts: Counter[str] = Counter({n: 0 for n in names})
        self._flush_period_s = flush_period_s
        self._chunk_opened: float | None = None
        self.closed = False

    def write(self, topic: str, data: bytes, log_time_ns: int,
              publish_time_ns: int | None = None) -> None:
        """Append one serialized message of ``topic`` (publish time defaults to the log time)."""
        if self.closed:
            raise BagError(f"{self.path}: write after close")
        try:
            channel = self._channels[topic]
        except KeyError:
            raise BagError(f"topic '{topic}' was not declared to the writer (it has: "
                           f"{', '.join(self._channels)})") from None
        self._writer.add_message(channel, log_time=log_time_ns, data=bytes(data),
                                 publish_time=log_time_ns if publish_time_ns is None
                                 else publish_time_ns, sequence=self.counts[topic])
        self.counts[topic] += 1
        if self._flush_period_s is not None:
            now = time.monotonic()
            if self._chunk_opened is None:      # this message opened a chunk
                self._chunk_opened = now
            if now - self._chunk_opened >= self._flush_period_s:
                self._writer.flush()
                self._chunk_opened = None

    @property
    def total(self) -> int:
        """Messages written so far, all topics."""
        return sum(self.counts.values())

    def close(self) -> None:
        """Write the last chunk, the indexes and the summary; the file is then complete."""
        if self.closed:
            return
        self.closed = True
        try:
            self._writer.finish()
        finally:
            self._file.close()

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# --------------------------------------------------------------------------- reading
def _check_file(path: str | os.PathLike) -> Path:
    """``path`` if it is a non-empty file starting with the MCAP magic, else BagError."""
    p = Path(path)
    if not p.exists():
        raise BagError(f"{p}: no such file")
    if not p.is_file():
        raise BagError(f"{p}: not a file")
    size = p.stat().st_size
    if size == 0:
        raise BagError(f"{p}: empty file")
    with open(p, "rb") as f:
        head = f.read(len(_MAGIC))
    if head != _MAGIC:
        raise BagError(f"{p}: not an MCAP file")
    return p


def _has_footer(p: Path) -> bool:
    with open(p, "rb") as f:
        f.seek(0, os.SEEK_END)
        if f.tell() < 2 * len(_MAGIC):
            return False
        f.seek(-len(_MAGIC), os.SEEK_END)
        return f.read(len(_MAGIC)) == _MAGIC


def _open_complete(path: str | os.PathLike) -> Path:
    p = _check_file(path)
    if not _has_footer(p):
        raise BagError(f"{p}: the file is not finalised (its writer was killed?); "
                       "repair it with 'vortex-bag recover'")
    return p


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a bag: name, ``pkg/msg/Name``, number of messages, QoS YAML text."""

    name: str
    type_name: str
    count: int
    qos_yaml: str


@dataclass(frozen=True)
class BagInfo:
    """Summary of a finalised bag; times in ns of the log clock (sim time in SIL)."""

    path: Path
    topics: tuple[TopicInfo, ...]
    message_count: int
    start_ns: int
    end_ns: int
    chunk_count: int

    @property
    def duration_s(self) -> float:
        """Log time from the first to the last message [s]."""
        return (self.end_ns - self.start_ns) * 1e-9 if self.message_count else 0.0

    @property
    def topic_names(self) -> tuple[str, ...]:
        return tuple(t.name for t in self.topics)


def info(path: str | os.PathLike) -> BagInfo:
    """Topics, types, counts, start, end and duration of a finalised bag (from its summary),
    after checking every chunk the summary lists (record, length, CRC): a damaged one is a
    :class:`BagError` saying which and what."""
    p = _open_complete(path)
    try:
        with open(p, "rb") as f:
            summary = make_reader(f).get_summary()
    except Exception as exc:  # noqa: BLE001 - whatever a damaged summary makes mcap raise
        raise BagError(f"{p}: unreadable MCAP summary ({type(exc).__name__}: "
                       f"{' '.join(str(exc).split())[:160]})") from None
    if summary is None or summary.statistics is None:
        raise BagError(f"{p}: the MCAP file has no summary statistics")
    stats = summary.statistics
    per_topic: dict[str, list] = {}
    for cid, ch in summary.channels.items():
        schema = summary.schemas.get(ch.schema_id)
        row = per_topic.setdefault(ch.topic, [schema.name if schema else "", 0,
                                              ch.metadata.get("offered_qos_profiles", "")])
        row[1] += stats.channel_message_counts.get(cid, 0)
    damage = _chunk_damage(p, summary.chunk_indexes)
    if damage:
        more = f" (and {len(damage) - 1} more)" if len(damage) > 1 else ""
        raise BagError(f"{p}: damaged: {len(damage)} of {len(summary.chunk_indexes)} chunks: "
                       f"{damage[0]}{more}; 'vortex-bag recover' keeps every intact chunk")
    topics = tuple(TopicInfo(name, t, n, q) for name, (t, n, q) in per_topic.items())
    return BagInfo(p, topics, stats.message_count, stats.message_start_time,
                   stats.message_end_time, stats.chunk_count)


def _chunk_damage(p: Path, chunk_indexes) -> list[str]:
    """What is wrong with the chunks the summary of ``p`` lists, one line each: a chunk beyond
    the end of the file, a record that is not the chunk the index says (opcode, length), a
    chunk whose content does not decompress or whose CRC does not match. (A footer and a
    summary can be intact while the data before them is not.)"""
    out: list[str] = []
    with open(p, "rb") as f:
        size = os.fstat(f.fileno()).st_size
        for ci in chunk_indexes:
            off, n = ci.chunk_start_offset, ci.chunk_length
            where = f"the chunk at offset {off}"
            if off + n > size or n < _RECORD_HEAD.size:
                out.append(f"{where} ({n} bytes) goes beyond the end of the file ({size} bytes)")
                continue
            f.seek(off)
            data = f.read(n)
            opcode, length = _RECORD_HEAD.unpack_from(data, 0)
            if opcode != _OP_CHUNK or _RECORD_HEAD.size + length != n:
                out.append(f"{where}: its record says opcode 0x{opcode:02x} of {length} bytes, "
                           f"the summary's index a chunk (0x{_OP_CHUNK:02x}) of "
                           f"{n - _RECORD_HEAD.size}")
                continue
            try:
                record = next(StreamReader(io.BytesIO(data), skip_magic=True,
                                           emit_chunks=True).records)
                breakup_chunk(record, validate_crc=True)
            except Exception as exc:  # noqa: BLE001 - a bad CRC, bad compression, garbage
                out.append(f"{where} ({length} bytes): {type(exc).__name__}: "
                           f"{' '.join(str(exc).split())[:120]}")
    return out


def topic_counts(path: str | os.PathLike) -> dict[str, int]:
    """Messages per topic of a finalised bag (topics with no message included, as 0)."""
    return {t.name: t.count for t in info(path).topics}


def _damaged(p: Path, exc: BaseException) -> BagError:
    detail = " ".join(str(exc).split())[:160] or type(exc).__name__
    return BagError(f"{p}: damaged MCAP data ({type(exc).__name__}: {detail}); "
                    "'vortex-bag recover' keeps every intact chunk")


def read_raw(path: str | os.PathLike, topics: Iterable[str] | None = None,
             start_ns: int | None = None) -> Iterator[tuple[str, str, int, bytes]]:
    """(topic, type_name, log_time_ns, cdr_bytes) of a finalised bag in log-time order,
    optionally only ``topics`` and from ``start_ns`` on.

    The order is mcap's ``iter_messages(log_time_order=True)``: by log time, then by the
    chunk's offset in the file, then by place in the chunk. A bag with chunk indexes (every bag
    :class:`BagWriter` writes) is read by :func:`indexed_messages`, which parses the chunks'
    message records directly (mcap's reader parses every field of every record in Python: a
    full mission's bag took 2.7 s, against 0.5 s); one without goes through mcap's reader."""
    p = _open_complete(path)
    with open(p, "rb") as f:
        try:
            yield from file_messages(f, None if topics is None else list(topics), start_ns)
        except Exception as exc:  # noqa: BLE001 - McapError, struct, EOF, zstd/lz4 errors
            raise _damaged(p, exc) from None


def file_messages(f, topics: Container[str] | None, start_ns: int | None = None
                  ) -> Iterator[tuple[str, str, int, bytes]]:
    """:func:`read_raw`'s messages of the open MCAP file ``f`` (``topics``: anything ``in``
    answers for a topic name; None: all), raising what the file or mcap raises: the chunks
    parsed directly when the summary indexes them (:func:`indexed_messages`), else mcap's
    reader."""
    reader = make_reader(f)
    summary = reader.get_summary()
    if summary is not None and summary.chunk_indexes:
        yield from indexed_messages(f, summary, topics, start_ns)
        return
    for schema, channel, message in reader.iter_messages(
            topics=topics, start_time=start_ns, log_time_order=True):
        yield (channel.topic, schema.name if schema else "", message.log_time, message.data)


#: A message record's fixed fields (mcap specification, "Message"): channel id, sequence,
#: log time, publish time; and a chunk record's (its "Chunk"): message start and end time,
#: uncompressed size and CRC, the compression's length.
_MESSAGE_FIELDS = struct.Struct("<HIQQ")
_CHUNK_FIELDS = struct.Struct("<QQQII")
_U64 = struct.Struct("<Q")
_OP_MESSAGE = 0x05


def _decompressed(compression: bytes, data: bytes, size: int, start: int, end: int,
                  crc: int) -> bytes:
    """A chunk's records, decompressed by mcap (zstd, lz4 or none)."""
    chunk = Chunk(compression=compression.decode(), data=data, message_start_time=start,
                  message_end_time=end, uncompressed_crc=crc, uncompressed_size=size)
    stream, n = get_chunk_data_stream(chunk)
    return stream.read(n)


def indexed_messages(f, summary, topics: Container[str] | None, start_ns: int | None
                     ) -> Iterator[tuple[str, str, int, bytes]]:
    """(topic, type_name, log_time_ns, cdr_bytes) of the messages on ``topics`` (anything
    ``in`` answers for a topic name; None: all) from ``start_ns`` on, of the open MCAP file
    ``f`` whose ``summary`` (mcap's) indexes its chunks, in :func:`read_raw`'s order: one heap
    of chunks (keyed by their first log time and offset) and of the messages of the chunks
    read (keyed by log time, their chunk's offset and their place in it), as mcap's reader
    orders them."""
    channels = summary.channels
    wanted = None if topics is None else {i for i, c in channels.items() if c.topic in topics}
    names = {}
    for i, c in channels.items():
        schema = summary.schemas.get(c.schema_id) if c.schema_id else None
        names[i] = (c.topic, schema.name if schema is not None else "")
    heap: list = []
    for ci in summary.chunk_indexes:
        if wanted is not None and ci.message_index_offsets and \
                not wanted.intersection(ci.message_index_offsets):
            continue
        if start_ns is not None and ci.message_end_time < start_ns:
            continue
        heap.append((ci.message_start_time, ci.chunk_start_offset, -1, ci))
    heapq.heapify(heap)
    while heap:
        log, offset, k, item = heapq.heappop(heap)
        if k >= 0:
            yield (*names[item[0]], log, item[1])
            continue
        f.seek(offset + 9)
        buf = f.read(item.chunk_length - 9)
        start, end, size, crc, n = _CHUNK_FIELDS.unpack_from(buf, 0)
        compression = bytes(buf[32:32 + n])
        (length,) = _U64.unpack_from(buf, 32 + n)
        data = _decompressed(compression, buf[40 + n:40 + n + length], size, start, end, crc)
        pos, index, size = 0, 0, len(data)
        while pos < size:
            op = data[pos]
            (length,) = _U64.unpack_from(data, pos + 1)
            body = pos + 9
            if op == _OP_MESSAGE:
                ch, _seq, t, _pub = _MESSAGE_FIELDS.unpack_from(data, body)
                if (wanted is None or ch in wanted) and (start_ns is None or t >= start_ns):
                    heapq.heappush(heap, (t, offset, index, (ch, data[body + 22:body + length])))
            pos = body + length
            index += 1


def read_messages(path: str | os.PathLike, topics: Iterable[str] | None = None
                  ) -> Iterator[tuple[str, int, Any]]:
    """(topic, log_time_ns, message) of a finalised bag in log-time order, decoded by
    ``mcap_ros2`` from the definitions stored in the bag (attribute access like rclpy
    messages; not rclpy classes)."""
    from mcap_ros2.decoder import DecoderFactory
    p = _open_complete(path)
    with open(p, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        try:
            for _schema, channel, message, decoded in reader.iter_decoded_messages(
                    topics=None if topics is None else list(topics), log_time_order=True):
                yield channel.topic, message.log_time, decoded
        except Exception as exc:  # noqa: BLE001 - McapError, struct, EOF, zstd/lz4 errors
            raise _damaged(p, exc) from None


# --------------------------------------------------------------------------- recovery
#: MCAP opcodes (mcap specification, "Records").
_OP_DATA_END, _OP_CHUNK, _OP_FOOTER = 0x0F, 0x06, 0x02
_RECORD_HEAD = struct.Struct("<BQ")            # opcode, length of the record's content
_COMPRESSIONS = (b"", b"zstd", b"lz4")


class Recovery(dict):
    """What :func:`recover` kept: messages per topic (the dict), and ``skipped``: one line per
    damaged or truncated part of the input that was left out."""

    def __init__(self, counts: dict[str, int], skipped: Sequence[str]) -> None:
        super().__init__(counts)
        self.skipped = list(skipped)


def _plausible_chunk(buf, off: int, size: int) -> bool:
    """Whether a chunk record could start at ``off``: its length fits the file and its
    compression field is one MCAP knows (to find the next chunk after damaged bytes)."""
    if off + 9 + 8 * 3 + 4 + 4 > size or buf[off] != _OP_CHUNK:
        return False
    (length,) = struct.unpack_from("<Q", buf, off + 1)
    if off + 9 + length > size or length < 8 * 3 + 4 + 4 + 8:
        return False
    (n,) = struct.unpack_from("<I", buf, off + 9 + 28)
    return n <= 4 and bytes(buf[off + 9 + 32:off + 9 + 32 + n]) in _COMPRESSIONS


def _records(buf, size: int, skipped: list[str]):
    """Each record of an MCAP file (``buf`` after the magic) as mcap objects, chunks broken up
    with their CRCs checked. A damaged record is reported in ``skipped`` and passed over: by
    its length when that fits the file, else to the next place a chunk can start."""
    off = len(_MAGIC)
    while off < size:
        if off + 9 > size:
            skipped.append(f"{size - off} bytes at the end (a record cut short: the writer "
                           "was killed)")
            return
        opcode, length = _RECORD_HEAD.unpack_from(buf, off)
        end = off + 9 + length
        if opcode == 0 or end > size:
            nxt = next((o for o in range(off + 1, size - 9) if _plausible_chunk(buf, o, size)),
                       None)
            if nxt is None:
                skipped.append(f"{size - off} bytes from offset {off} (a record cut short or "
                               "damaged, no complete chunk after it)")
                return
            skipped.append(f"{nxt - off} damaged bytes at offset {off}")
            off = nxt
            continue
        if opcode == _OP_FOOTER:
            return
        try:
            record = next(StreamReader(io.BytesIO(bytes(buf[off:end])), skip_magic=True,
                                       emit_chunks=True).records)
            inner = breakup_chunk(record, validate_crc=True) if isinstance(record, Chunk) \
                else [record]
        except Exception as exc:  # noqa: BLE001 - a bad CRC, bad compression, garbage fields
            what = "chunk" if opcode == _OP_CHUNK else f"record (opcode 0x{opcode:02x})"
            skipped.append(f"{what} at offset {off} ({length} bytes): {type(exc).__name__}: "
                           f"{' '.join(str(exc).split())[:120]}")
        else:
            yield from inner
        off = end


def recover(src: str | os.PathLike, dst: str | os.PathLike) -> Recovery:
    """Rewrite every intact chunk of ``src`` (a bag whose writer was killed, no footer, or a
    damaged one) into a valid, finalised bag ``dst``; returns the messages kept per topic and
    what was skipped (:class:`Recovery`).

    Reads the records in order; a chunk counts only when it is complete and its CRC matches. A
    damaged chunk is skipped (and reported) and reading goes on after it, so every intact
    chunk after it is kept too; schemas and channels are taken from wherever they are intact
    (a finalised file repeats them in its summary). Message times are kept. ``dst`` is replaced
    only when the rewrite succeeded. BagError for a missing, empty or non-MCAP file, when
    nothing complete is left, or if ``dst`` is ``src``.
    """
    s = _check_file(src)
    d = Path(dst)
    if d.exists() and d.resolve() == s.resolve():
        raise BagError(f"{d}: the output must not be the input")
    part = d.with_name(d.name + ".part")
    counts: Counter[str] = Counter()
    skipped: list[str] = []
    orphans = 0
    try:
        with open(s, "rb") as f:
            size = os.fstat(f.fileno()).st_size
            buf = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
        try:
            # pass 1: the header, schemas and channels, wherever they are intact
            header: Header | None = None
            schemas: dict[int, Schema] = {}
            channels: dict[int, Channel] = {}
            for r in _records(buf, size, skipped):
                if isinstance(r, Header) and header is None:
                    header = r
                elif isinstance(r, Schema):
                    schemas.setdefault(r.id, r)
                elif isinstance(r, Channel):
                    channels.setdefault(r.id, r)
            usable = {i: c for i, c in channels.items() if not c.schema_id or c.schema_id in schemas}
            if header is None or not usable:
                raise BagError(f"{s}: no complete chunk to recover (the writer was stopped "
                               "before its first chunk was written"
                               f"{'; ' + skipped[-1] if skipped else ''})")
            # pass 2: every message of an intact chunk
            with open(part, "wb") as out:
                writer = Writer(out, chunk_size=DEFAULT_CHUNK_SIZE, compression=_compression())
                writer.start(profile=header.profile, library="vortex_msgs_py.bag recover")
                sid = {i: writer.register_schema(sc.name, sc.encoding, sc.data)
                       for i, sc in schemas.items()}
                cid = {i: writer.register_channel(c.topic, c.message_encoding,
                                                  sid.get(c.schema_id, 0), dict(c.metadata))
                       for i, c in usable.items()}
                for c in usable.values():
                    counts[c.topic] += 0
                for r in _records(buf, size, []):
                    if isinstance(r, Message):
                        if r.channel_id in cid:
                            writer.add_message(cid[r.channel_id], log_time=r.log_time,
                                               data=r.data, publish_time=r.publish_time,
                                               sequence=r.sequence)
                            counts[usable[r.channel_id].topic] += 1
                        else:
                            orphans += 1
                writer.finish()
        finally:
            buf.close()
        os.replace(part, d)
    finally:
        part.unlink(missing_ok=True)
    if orphans:
        skipped.append(f"{orphans} messages of channels whose definition was lost")
    return Recovery(dict(counts), skipped)
