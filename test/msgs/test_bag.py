"""vortex_msgs_py.bag and vortex-bag against independent readers: rosbags (its bundled Jazzy
typestore and AnyReader with an empty typestore), mcap_ros2, rclpy's serializer, and the chunk
indexes of the complete file for recovery."""
from __future__ import annotations

import importlib
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from rosbags.interfaces import Nodetype, QosDurability, QosHistory, QosReliability
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosidl_parser import definition as D
from mcap.reader import make_reader

from vortex_msgs_py import contract as C
from vortex_msgs_py.bag import (DEFINITION_SEPARATOR, BagError, BagWriter, info, leading_time_ns,
                                message_definition, read_messages, read_raw, recover, topic_counts)
from vortex_sim import bagtool

CONTRACT_TYPES = sorted({t.type_name for t in C.TOPICS})
JAZZY = get_typestore(Stores.ROS2_JAZZY)
NS = 1_000_000_000


# ----------------------------------------------------------------------------- message helpers
def _cls(type_name: str) -> type:
    pkg, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def _basic(typename: str, k: int):
    if typename in ("double", "float"):
        return k + 0.25             # exact in float32 too
    if typename == "boolean":
        return k % 2 == 1
    if typename.startswith("uint") or typename in ("int8", "int16", "int32", "int64"):
        return k % 100 + 1
    if typename == "octet":
        return bytes([k % 256])
    raise NotImplementedError(typename)


def _value(slot, k: int):
    if isinstance(slot, D.BasicType):
        return _basic(slot.typename, k)
    if isinstance(slot, D.AbstractString):
        return f"v{k}"
    if isinstance(slot, D.NamespacedType):
        return sample(_cls("/".join([*slot.namespaces, slot.name])), k)
    if isinstance(slot, D.Array):
        return [_value(slot.value_type, k + i) for i in range(slot.size)]
    if isinstance(slot, D.AbstractSequence):
        return [_value(slot.value_type, k + i) for i in range(k % 3 + 1)]
    raise NotImplementedError(type(slot))


def sample(cls: type, k: int):
    """An instance of ``cls`` with every field set, recursively, to values derived from ``k``."""
    msg = cls()
    for name, slot in zip(cls.get_fields_and_field_types(), cls.SLOT_TYPES):
        setattr(msg, name, _value(slot, k))
    return msg


def assert_same(expected, actual, where: str = "") -> None:
    """Field by field: ``actual`` (any decoder's object) carries the values of ``expected``."""
    for name in expected.get_fields_and_field_types():
        e, a = getattr(expected, name), getattr(actual, name)
        w = f"{where}.{name}"
        if hasattr(e, "get_fields_and_field_types"):
            assert_same(e, a, w)
        elif isinstance(e, str):
            assert a == e, w
        elif isinstance(e, bytes):          # a byte field (DiagnosticStatus.level): an int elsewhere
            assert (a if isinstance(a, bytes) else bytes([int(a)])) == e, w
        elif isinstance(e, (list, tuple)) and e and hasattr(e[0], "get_fields_and_field_types"):
            assert len(a) == len(e), w
            for i, (ei, ai) in enumerate(zip(e, a)):
                assert_same(ei, ai, f"{w}[{i}]")
        elif isinstance(e, (list, tuple)) and e and isinstance(e[0], str):
            assert list(a) == list(e), w
        else:
            if isinstance(a, (bytes, bytearray)) and not isinstance(e, (bytes, bytearray)):
                a = list(a)          # a uint8[] (MarkerArray textures) some readers give as bytes
            np.testing.assert_array_equal(np.asarray(a), np.asarray(e), err_msg=w)


def write_contract_bag(path: Path, per_topic: int = 3, **kw) -> dict[str, list]:
    """A bag with ``per_topic`` messages of every contract topic; returns the messages."""
    sent: dict[str, list] = {t.name: [] for t in C.TOPICS}
    with BagWriter(path, [(t.name, t.type_name, t.qos) for t in C.TOPICS], **kw) as w:
        k = 0
        for i in range(per_topic):
            for t in C.TOPICS:
                msg = sample(t.msg_type, k)
                w.write(t.name, serialize_message(msg), log_time_ns=(10 + k) * NS // 10)
                sent[t.name].append(msg)
                k += 1
    return sent


def _rosbags_messages(path: Path):
    with AnyReader([path], default_typestore=get_typestore(Stores.EMPTY)) as r:
        conns = {c.topic: c for c in r.connections}
        msgs = [(c.topic, t, r.deserialize(raw, c.msgtype)) for c, t, raw in r.messages()]
    return conns, msgs


# ----------------------------------------------------------------------------- definitions
@pytest.mark.parametrize("type_name", CONTRACT_TYPES)
def test_definition_parses_into_the_jazzy_types(type_name):
    parsed = get_types_from_msg(message_definition(type_name), type_name)
    assert type_name in parsed
    for name, fields in parsed.items():
        assert fields == JAZZY.fielddefs[name], name


def _closure(type_name: str) -> set[str]:
    """Message types used by ``type_name``, transitively, from rosbags' Jazzy typestore."""
    out, todo = set(), [type_name]
    while todo:
        for _fname, (kind, ref) in JAZZY.fielddefs[todo.pop()][1]:
            if kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
                kind, ref = ref[0]
            if kind == Nodetype.NAME and ref not in out:
                out.add(ref)
                todo.append(ref)
    return out


@pytest.mark.parametrize("type_name", ["nav_msgs/msg/Odometry", "nav_msgs/msg/Path",
                                       "sensor_msgs/msg/JointState"])
def test_definition_layout_is_rosbag2s(type_name):
    text = message_definition(type_name)
    sections = text.split(f"\n{DEFINITION_SEPARATOR}\n")
    pkg, _, name = type_name.split("/")
    assert sections[0] == (Path(sys.prefix) / "share" / pkg / "msg" / f"{name}.msg").read_text()
    names = []
    for s in sections[1:]:
        head, _, body = s.partition("\n")
        assert head.startswith("MSG: ")
        dep = head[len("MSG: "):]
        dpkg, _, dname = dep.split("/")
        assert body == (Path(sys.prefix) / "share" / dpkg / "msg" / f"{dname}.msg").read_text()
        names.append(dep)
    assert len(names) == len(set(names))
    assert set(names) == _closure(type_name)


def test_definition_of_an_unknown_type_is_refused():
    with pytest.raises(BagError, match="no definition file"):
        message_definition("nav_msgs/msg/NoSuchThing")
    with pytest.raises(BagError, match="not a message type name"):
        message_definition("Odometry")


# ----------------------------------------------------------------------------- write and read
def test_every_contract_topic_decodes_in_rosbags_and_mcap_ros2(tmp_path):
    path = tmp_path / "all.mcap"
    sent = write_contract_bag(path)
    conns, msgs = _rosbags_messages(path)
    assert set(conns) == {t.name for t in C.TOPICS}
    for t in C.TOPICS:
        c = conns[t.name]
        assert c.msgtype == t.type_name
        (q,) = c.ext.offered_qos_profiles
        assert q.history == QosHistory.KEEP_LAST and q.depth == t.qos.depth
        assert q.reliability == QosReliability.RELIABLE
        assert q.durability == (QosDurability.TRANSIENT_LOCAL if t.is_state
                                else QosDurability.VOLATILE)
    got: dict[str, list] = {t.name: [] for t in C.TOPICS}
    for topic, _t, m in msgs:
        got[topic].append(m)
    for topic, expected in sent.items():
        assert len(got[topic]) == len(expected)
        for e, a in zip(expected, got[topic]):
            assert_same(e, a, topic)
    got2: dict[str, list] = {t.name: [] for t in C.TOPICS}
    for topic, _t, m in read_messages(path):
        got2[topic].append(m)
    for topic, expected in sent.items():
        assert len(got2[topic]) == len(expected)
        for e, a in zip(expected, got2[topic]):
            assert_same(e, a, topic)


def test_info_counts_and_times(tmp_path):
    path = tmp_path / "i.mcap"
    topics = [(t.name, t.type_name, t.qos) for t in (C.ODOMETRY, C.CONTROL_MODE, C.FORCES)]
    with BagWriter(path, topics) as w:
        for i in range(7):
            w.write(C.ODOMETRY.name, serialize_message(sample(C.ODOMETRY.msg_type, i)),
                    log_time_ns=2 * NS + i * NS // 4)
        w.write(C.CONTROL_MODE.name, serialize_message(C.CONTROL_MODE.msg_type(data="DP")),
                log_time_ns=3 * NS)
    b = info(path)
    assert b.message_count == 8
    assert (b.start_ns, b.end_ns) == (2 * NS, 3 * NS + NS // 2)
    assert b.duration_s == pytest.approx(1.5)
    assert [(t.name, t.type_name) for t in b.topics] == [(n, ty) for n, ty, _ in topics]
    assert topic_counts(path) == {C.ODOMETRY.name: 7, C.CONTROL_MODE.name: 1, C.FORCES.name: 0}


def test_flush_period_zero_closes_a_chunk_per_message(tmp_path):
    path = tmp_path / "f.mcap"
    with BagWriter(path, [(C.CLOCK.name, C.CLOCK.type_name, C.CLOCK.qos)],
                   flush_period_s=0.0) as w:
        for i in range(5):
            w.write(C.CLOCK.name, serialize_message(sample(C.CLOCK.msg_type, i)), i)
    assert info(path).chunk_count == 5


@pytest.mark.parametrize("flush", [0.0, None])
def test_read_raw_yields_what_mcaps_reader_yields_in_its_order(tmp_path, flush):
    """read_raw parses the chunks itself; mcap's iter_messages(log_time_order=True) is the
    oracle: log times out of order, equal across topics and chunks (a chunk per message, or
    the default chunks), with and without a topic filter and a start time."""
    path = tmp_path / "o.mcap"
    rows = [(C.CLOCK.name, C.CLOCK.type_name, C.CLOCK.qos),
            (C.ODOMETRY.name, C.ODOMETRY.type_name, C.ODOMETRY.qos),
            (C.MISSION_STATE.name, C.MISSION_STATE.type_name, C.MISSION_STATE.qos)]
    rng = np.random.default_rng(3)
    kw = {} if flush is None else {"flush_period_s": flush}
    with BagWriter(path, rows, **kw) as w:
        for i in range(300):
            name, type_name, _ = rows[int(rng.integers(3))]
            t = int(rng.integers(0, 40)) * 1000          # many equal log times, not in order
            msg = sample(C.TOPICS_BY_NAME[name].msg_type, i)
            w.write(name, serialize_message(msg), t)
    for topics, start in ((None, None), ([C.ODOMETRY.name], None),
                          ([C.CLOCK.name, C.MISSION_STATE.name], 20_000), ([], None)):
        with open(path, "rb") as f:
            want = [(c.topic, s.name if s else "", m.log_time, bytes(m.data))
                    for s, c, m in make_reader(f).iter_messages(
                        topics=topics, starting_at=start, log_time_order=True)]
        got = [(n, ty, t, bytes(d)) for n, ty, t, d in read_raw(path, topics, start)]
        assert got == want, (topics, start)
        assert topics == [] or len(got) > 10


def test_leading_time_ns_reads_clock_and_header_stamps():
    clock = C.CLOCK.msg_type()
    clock.clock.sec, clock.clock.nanosec = 12, 345
    assert leading_time_ns(serialize_message(clock)) == 12 * NS + 345
    odo = sample(C.ODOMETRY.msg_type, 4)
    assert leading_time_ns(serialize_message(odo)) == (odo.header.stamp.sec * NS
                                                       + odo.header.stamp.nanosec)
    with pytest.raises(BagError):
        leading_time_ns(b"\x00\x01\x00\x00")


def test_writer_refuses_misuse(tmp_path):
    rows = [(C.CLOCK.name, C.CLOCK.type_name, C.CLOCK.qos)]
    with pytest.raises(BagError, match="given twice"):
        BagWriter(tmp_path / "d.mcap", rows * 2)
    w = BagWriter(tmp_path / "w.mcap", rows)
    with pytest.raises(BagError, match="not declared"):
        w.write("/odometry", b"", 0)
    w.close()
    with pytest.raises(BagError, match="after close"):
        w.write(C.CLOCK.name, b"", 0)


# ----------------------------------------------------------------------------- recovery
def _odometry_bag(path: Path, n: int, chunk: int):
    """n Odometry messages at log time i ns (unique) in ``chunk``-byte chunks; the messages."""
    msgs = [sample(C.ODOMETRY.msg_type, i) for i in range(n)]
    w = BagWriter(path, [(C.ODOMETRY.name, C.ODOMETRY.type_name, C.ODOMETRY.qos),
                         (C.CLOCK.name, C.CLOCK.type_name, C.CLOCK.qos)], chunk_size=chunk)
    for i, m in enumerate(msgs):
        w.write(C.ODOMETRY.name, serialize_message(m), log_time_ns=i)
    return w, msgs


@pytest.mark.parametrize("cut", [0.3, 0.55, 0.8, 0.97])
def test_recover_keeps_every_complete_chunk(tmp_path, cut):
    full = tmp_path / "full.mcap"
    w, msgs = _odometry_bag(full, 120, chunk=4096)
    w.close()
    with open(full, "rb") as f:
        chunks = list(make_reader(f).get_summary().chunk_indexes)
    data = full.read_bytes()
    n_cut = int(len(data) * cut)
    killed = tmp_path / "killed.mcap"
    killed.write_bytes(data[:n_cut])
    complete = [c for c in chunks if c.chunk_start_offset + c.chunk_length <= n_cut]
    expected = 1 + max(c.message_end_time for c in complete)   # log time i = message i
    out = tmp_path / "rec.mcap"
    counts = recover(killed, out)
    assert counts == {C.ODOMETRY.name: expected, C.CLOCK.name: 0}
    conns, got = _rosbags_messages(out)
    assert set(conns) == {C.ODOMETRY.name, C.CLOCK.name}
    assert conns[C.ODOMETRY.name].ext.offered_qos_profiles[0].depth == C.ODOMETRY.qos.depth
    assert [t for _, t, _ in got] == list(range(expected))
    for e, (_, _, a) in zip(msgs, got):
        assert_same(e, a)


def test_chunks_reach_the_disk_before_close(tmp_path):
    """What a SIGKILL leaves: the file of a writer that was never closed."""
    path = tmp_path / "open.mcap"
    w, _ = _odometry_bag(path, 60, chunk=4096)
    snapshot = tmp_path / "snapshot.mcap"
    shutil.copyfile(path, snapshot)
    counts = recover(snapshot, tmp_path / "rec.mcap")
    assert 0 < counts[C.ODOMETRY.name] < 60
    w.close()
    assert topic_counts(path)[C.ODOMETRY.name] == 60


def test_recover_and_info_refuse_bad_files(tmp_path):
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    text = tmp_path / "text.mcap"
    text.write_text("not a bag\n" * 10)
    full = tmp_path / "full.mcap"
    w, _ = _odometry_bag(full, 3, chunk=4096)
    w.close()
    header_only = tmp_path / "header.mcap"
    header_only.write_bytes(full.read_bytes()[:40])
    out = tmp_path / "out.mcap"
    out.write_bytes(b"kept")
    cases = [(tmp_path / "missing.mcap", "no such file"), (empty, "empty file"),
             (text, "not an MCAP file"), (header_only, "no complete chunk")]
    for src, why in cases:
        with pytest.raises(BagError, match=why):
            recover(src, out)
    assert out.read_bytes() == b"kept"                 # a failed recovery replaces nothing
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith("out")) == ["out.mcap"]
    with pytest.raises(BagError, match="must not be the input"):
        recover(full, full)
    for src, why in cases[:3] + [(header_only, "not finalised")]:
        with pytest.raises(BagError, match=why):
            info(src)


# ----------------------------------------------------------------------------- vortex-bag
def test_bagtool_info_and_recover(tmp_path, capsys):
    full = tmp_path / "full.mcap"
    write_contract_bag(full, per_topic=2)
    assert bagtool.main(["info", str(full)]) == 0
    out = capsys.readouterr().out
    for t in C.TOPICS:
        row = next(line for line in out.splitlines() if line.startswith(t.name + " "))
        assert row.split()[1:3] == [t.type_name, "2"]
    killed = tmp_path / "killed.mcap"
    killed.write_bytes(full.read_bytes()[:-30])
    assert bagtool.main(["recover", str(killed), str(tmp_path / "rec.mcap")]) == 0
    assert f"recovered {2 * len(C.TOPICS)} messages" in capsys.readouterr().out
    assert topic_counts(tmp_path / "rec.mcap") == {t.name: 2 for t in C.TOPICS}


def test_a_closed_pipe_ends_the_tool_quietly(tmp_path):
    # `vortex-bag info FILE | head` used to end in "vortex-bag: error: [Errno 32] Broken pipe"
    import subprocess
    full = tmp_path / "full.mcap"
    write_contract_bag(full, per_topic=2)
    tool = Path(sys.executable).with_name("vortex-bag")
    p = subprocess.Popen([str(tool), "info", str(full)], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE)
    p.stdout.close()                            # the reader is gone before the first line
    err = p.stderr.read().decode()
    assert p.wait(timeout=60) == 1
    assert err == "", err


@pytest.mark.parametrize("argv, why", [
    ([], "required"),
    (["info"], "required"),
    (["info", "/nonexistent/x.mcap"], "no such file"),
    (["recover", "/nonexistent/x.mcap", "/tmp/never.mcap"], "no such file"),
    (["frobnicate", "x"], "invalid choice"),
])
def test_bagtool_mistakes_are_one_line(argv, why, capsys):
    assert bagtool.main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("vortex-bag: error: ") and why in err


def _damage(data: bytes, offset: int, n: int = 16) -> bytes:
    return data[:offset] + bytes(b ^ 0xFF for b in data[offset:offset + n]) + data[offset + n:]


@pytest.mark.parametrize("where", ["body", "length"])
def test_recover_skips_a_damaged_chunk_and_keeps_every_intact_one_after_it(tmp_path, where):
    """A finalised bag with one chunk damaged in the middle (issue 9, item 13): before, recovery
    stopped at it and silently dropped the intact chunks after it."""
    full = tmp_path / "full.mcap"
    w, msgs = _odometry_bag(full, 200, chunk=4096)
    w.close()
    with open(full, "rb") as f:
        chunks = sorted(make_reader(f).get_summary().chunk_indexes,
                        key=lambda c: c.chunk_start_offset)
    assert len(chunks) >= 5
    bad = chunks[len(chunks) // 2]
    # the chunk's compressed records, or its length field (then the next chunk must be found)
    offset = bad.chunk_start_offset + (bad.chunk_length // 2 if where == "body" else 1)
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(_damage(full.read_bytes(), offset, 16 if where == "body" else 8))
    out = tmp_path / "rec.mcap"
    rec = recover(damaged, out)
    lost = set(range(bad.message_start_time, bad.message_end_time + 1))
    kept = [i for i in range(len(msgs)) if i not in lost]
    assert rec == {C.ODOMETRY.name: len(kept), C.CLOCK.name: 0}
    assert len(rec.skipped) >= 1 and any(str(bad.chunk_start_offset) in s for s in rec.skipped)
    _, got = _rosbags_messages(out)
    assert [t for _, t, _ in got] == kept                 # every intact chunk, both sides
    for (_, t, a) in got:
        assert_same(msgs[t], a)


def test_a_damaged_finalised_bag_is_one_line_for_the_tools(tmp_path, capsys):
    from vortex_sim import replay
    full = tmp_path / "full.mcap"
    w, _ = _odometry_bag(full, 200, chunk=4096)
    w.close()
    with open(full, "rb") as f:
        c = sorted(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)[2]
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(_damage(full.read_bytes(), c.chunk_start_offset + c.chunk_length // 2))
    with pytest.raises(BagError, match="damaged.mcap.*vortex-bag recover"):
        list(read_raw(damaged))
    assert replay.main([str(damaged), "--wait", "0"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "damaged.mcap" in err, err
    assert bagtool.main(["recover", str(damaged), str(tmp_path / "rec.mcap")]) == 0
    out = capsys.readouterr().out
    assert "recovered" in out and "skipped" in out, out


def _damage_one_chunk(src: Path, dst: Path, how: str) -> int:
    """A copy of the bag ``src`` with its footer and summary intact and one chunk's data
    damaged (``crc``: one byte of the compressed data flipped; ``length``: the chunk record's
    length field changed): the offset of that chunk."""
    with open(src, "rb") as f:
        chunks = list(make_reader(f).get_summary().chunk_indexes)
    c = chunks[len(chunks) // 2]
    data = bytearray(src.read_bytes())
    if how == "crc":
        k = c.chunk_start_offset + c.chunk_length - 20       # inside the records
        data[k] ^= 0xFF
    else:
        length = int.from_bytes(data[c.chunk_start_offset + 1:c.chunk_start_offset + 9], "little")
        data[c.chunk_start_offset + 1:c.chunk_start_offset + 9] = (length - 7).to_bytes(8, "little")
    dst.write_bytes(bytes(data))
    return c.chunk_start_offset


@pytest.mark.parametrize("how, words", [("crc", "Error"), ("length", "its record says opcode "
                                                                    "0x06 of")])
def test_info_says_what_is_damaged_in_a_bag_with_an_intact_footer(tmp_path, capsys, how, words):
    """Issue 21, item 7: a bag whose footer and summary are intact but one of whose chunks is
    damaged was reported fine by info (it read the summary only)."""
    full = tmp_path / "full.mcap"
    w, _ = _odometry_bag(full, 120, chunk=4096)
    w.close()
    assert info(full).message_count == 120
    bad = tmp_path / "bad.mcap"
    off = _damage_one_chunk(full, bad, how)
    with pytest.raises(BagError, match=rf"damaged: 1 of \d+ chunks: the chunk at offset "
                       rf"{off}.*{words}.*vortex-bag recover") as exc:
        info(bad)
    assert "\n" not in str(exc.value)
    assert bagtool.main(["info", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"chunk at offset {off}" in err[0], err
