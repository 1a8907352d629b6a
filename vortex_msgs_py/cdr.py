"""Raw CDR codecs of the hot topics: decoders that read the serialized bytes with ``struct`` and
template encoders that pack new numbers into a message serialized once (see the notes below).

The slow, field-by-field conversions they are checked against live in :mod:`.convert`.
"""
from __future__ import annotations

import functools
import struct
from typing import Sequence

import numpy as np
from geometry_msgs.msg import PoseStamped
from sensor_msgs.msg import JointState
from rclpy.serialization import deserialize_message, serialize_message

from .contract import DEFAULT_FRAMES, Frames
from .convert import (CONTROL_STATE_NAMES, NS, REFERENCE_NAMES, MessageError, OdometryState,
                      _check_odometry, _finite, check_reference_values, control_state_msg,
                      euler_from_quaternion, forces_msg, odometry_msg, quaternion_from_euler,
                      reference_from_msg, reference_msg, reference_pose_msg, wrench_msg)


# ----------------------------------------------------------------------------- raw CDR fast paths
# rclpy's deserialisation of an Odometry turns its two 36-element covariances into numpy arrays,
# about ten times the cost of reading the fields (bench/README.md), and the SIL runs three such
# decodes per step. The hot messages are therefore also read and written as CDR bytes here (subscriptions with
# raw=True, publish(bytes)). Layout: XCDR1 little endian, 4-byte encapsulation header, strings as
# uint32 length (with the NUL) + bytes + NUL, fields aligned to their size relative to the end
# of the encapsulation header. test_convert.py checks every function against rclpy's own
# serialize_message / deserialize_message.
_CDR_HEADER = b"\x00\x01\x00\x00"
_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")


def _cdr_string(buf, off: int) -> tuple[str, int]:
    """(string, offset after it) of a CDR string at ``off`` (relative to the whole buffer)."""
    off += (-(off - 4)) % 4
    (n,) = _U32.unpack_from(buf, off)
    off += 4
    if n == 0 or off + n > len(buf):
        raise MessageError("malformed CDR string")
    return bytes(buf[off:off + n - 1]).decode("utf-8", "replace"), off + n


def _align(off: int, size: int) -> int:
    return off + (-(off - 4)) % size


_ODOM = struct.Struct("<85d")   # pose 3 + quaternion 4 + covariance 36, twist 6 + covariance 36


@functools.lru_cache(maxsize=8)
def _odometry_prefix(frames: Frames = DEFAULT_FRAMES) -> tuple[bytes, int]:
    """The CDR of the two frame ids from offset 12, padding zeroed (the encoder writes exactly
    this), and the offset of the first float64 after them."""
    out = bytearray()
    for name in (frames.world, frames.body):
        out += b"\0" * ((-len(out)) % 4)
        raw = name.encode() + b"\0"
        out += _U32.pack(len(raw)) + raw
    return bytes(out), _align(12 + len(out), 8)


def odometry_from_cdr(buf, *, frames: Frames = DEFAULT_FRAMES) -> OdometryState:
    """:func:`odometry_from_msg` of a serialized nav_msgs/Odometry (bytes)."""
    prefix, fixed_off = _odometry_prefix(frames)
    try:
        if bytes(buf[:2]) != _CDR_HEADER[:2]:
            raise MessageError("odometry: not little-endian CDR")
        sec, nsec = _STAMP.unpack_from(buf, 4)
        if buf[12:12 + len(prefix)] == prefix:      # the expected frames: fixed layout
            off = fixed_off
        else:
            frame, off = _cdr_string(buf, 12)
            child, off = _cdr_string(buf, off)
            if frame != frames.world or child != frames.body:
                raise MessageError(f"odometry: frames must be {frames.world}/{frames.body}, got "
                                   f"'{frame}'/'{child}'")
            off = _align(off, 8)
        v = _ODOM.unpack_from(buf, off)
    except struct.error:
        raise MessageError("odometry: truncated message") from None
    vals = v[0:7] + v[43:49]
    _check_odometry(vals)
    phi, theta, psi = euler_from_quaternion(*v[3:7])
    return OdometryState(sec * NS + nsec, np.array([v[0], v[1], v[2], phi, theta, psi]),
                         np.array(v[43:49]))


class OdometryEncoder:
    """Serialized nav_msgs/Odometry in odom/base_link, equal to
    ``serialize_message(odometry_msg(...))`` but many times faster (a template with the
    numbers packed in)."""

    def __init__(self, frames: Frames = DEFAULT_FRAMES) -> None:
        tmpl = bytearray(serialize_message(odometry_msg(0, np.zeros(6), np.zeros(6),
                                                        frames=frames)))
        prefix, off = _odometry_prefix(frames)
        tmpl[12:12 + len(prefix)] = prefix     # zeroed padding: the fast path
        self._off = off
        self._tmpl = tmpl
        self._pose = struct.Struct("<7d")
        self._twist = struct.Struct("<6d")

    def encode(self, t_ns: int, eta: Sequence[float], nu: Sequence[float]) -> bytes:
        x, y, z, phi, theta, psi = (float(a) for a in eta)
        b = self._tmpl
        sec, nsec = divmod(int(t_ns), NS)
        _STAMP.pack_into(b, 4, sec, nsec)
        self._pose.pack_into(b, self._off, x, y, z, *quaternion_from_euler(phi, theta, psi))
        self._twist.pack_into(b, self._off + 43 * 8, *(float(a) for a in nu))
        return bytes(b)


class _ReferenceLayout:
    """Where the names of a /guidance/reference message are, and which of their bytes are not
    padding (CDR padding is left uninitialised by the serializer, so it is not compared)."""

    def __init__(self, frames: Frames = DEFAULT_FRAMES) -> None:
        self.frame = frames.world
        data = serialize_message(reference_msg(0, [0.0] * len(REFERENCE_NAMES), frames=frames))
        _, off = _cdr_string(data, 12)
        self.start = _align(off, 4)
        mask = []
        o = self.start + 4
        for _ in REFERENCE_NAMES:
            a = _align(o, 4)
            mask += [False] * (a - o)
            _, o = _cdr_string(data, a)
            mask += [True] * (o - a)
        self.end = _align(o, 4)
        mask += [False] * (self.end - o)
        self.mask = np.array(mask)
        self.expected = np.frombuffer(data, np.uint8, count=self.end - self.start - 4,
                                      offset=self.start + 4)[self.mask]
        self.count = struct.pack("<I", len(REFERENCE_NAMES))
        self.raw = bytes(data[self.start:self.end + 4])   # names as our encoder writes them

    def names_match(self, buf) -> bool:
        if bytes(buf[self.start:self.end + 4]) == self.raw:        # fast path, same padding
            return True
        names = np.frombuffer(buf, np.uint8, count=self.end - self.start - 4,
                              offset=self.start + 4)
        return (bytes(buf[self.start:self.start + 4]) == self.count
                and np.array_equal(names[self.mask], self.expected)
                and bytes(buf[self.end:self.end + 4]) == self.count)


_reference_layout = functools.lru_cache(maxsize=8)(_ReferenceLayout)


def reference_from_cdr(buf, *, frames: Frames = DEFAULT_FRAMES,
                       legacy: bool = False) -> tuple[int, np.ndarray]:
    """:func:`reference_from_msg` of a serialized /guidance/reference JointState (bytes);
    ``legacy`` as there (a bag's reference with the state after it: decoded the slow way)."""
    lay = _reference_layout(frames)
    n = len(REFERENCE_NAMES)
    try:
        sec, nsec = _STAMP.unpack_from(buf, 4)
        frame, off = _cdr_string(buf, 12)
        if frame != frames.world:
            raise MessageError(f"reference: frame must be {frames.world}, got '{frame}'")
        if _align(off, 4) != lay.start or not lay.names_match(buf):
            if legacy:
                return _legacy_reference(buf, frames)
            raise MessageError("reference: names do not match the contract")
        values = struct.unpack_from(f"<{n}d", buf, _align(lay.end + 4, 8))
    except (struct.error, ValueError) as exc:
        if isinstance(exc, MessageError):
            raise
        raise MessageError("reference: truncated message") from None
    check_reference_values(values)
    return sec * NS + nsec, np.array(values)


def _legacy_reference(buf, frames: Frames) -> tuple[int, np.ndarray]:
    try:
        m = deserialize_message(bytes(buf), JointState)
    except Exception:                     # rclpy's deserializer raises its own error types
        raise MessageError("reference: not a sensor_msgs/JointState") from None
    return reference_from_msg(m, frames=frames, legacy=True)


_WRENCH = struct.Struct("<6d")


def wrench_from_cdr(buf, *, frames: Frames = DEFAULT_FRAMES) -> tuple[int, np.ndarray]:
    """:func:`wrench_from_msg` of a serialized WrenchStamped (bytes)."""
    try:
        sec, nsec = _STAMP.unpack_from(buf, 4)
        frame, off = _cdr_string(buf, 12)
        tau = _WRENCH.unpack_from(buf, _align(off, 8))
    except struct.error:
        raise MessageError("wrench: truncated message") from None
    if frame != frames.body:
        raise MessageError(f"wrench: frame must be {frames.body}, got '{frame}'")
    _finite(tau, "wrench")
    return sec * NS + nsec, np.array(tau)


def forces_from_cdr(buf, count: int) -> np.ndarray:
    """:func:`forces_from_msg` of a serialized Float64MultiArray (bytes)."""
    try:
        (ndim,) = _U32.unpack_from(buf, 4)
        off = 8
        for _ in range(ndim):
            _, off = _cdr_string(buf, off)
            off = _align(off, 4) + 8                   # size, stride
        off += 4                                       # data_offset
        (n,) = _U32.unpack_from(buf, off)
        if n != count:
            raise MessageError(f"thruster forces: expected {count} values, got {n}")
        f = struct.unpack_from(f"<{n}d", buf, _align(off + 4, 8))
    except struct.error:
        raise MessageError("thruster forces: truncated message") from None
    _finite(f, "thruster forces")
    return np.array(f)


def exact_serialize(msg) -> bytes:
    """``serialize_message(msg)`` without trailing bytes past its last field.

    rclpy (Fast CDR) sizes the buffer of a JointState with empty velocity and effort 8 bytes
    too long; rosbags, the independent reader the bags are checked with, refuses a message with
    more than 3 trailing bytes. The shortest prefix that still deserialises to ``msg`` is the
    message itself (found by bisection; for templates and rare messages only).
    """
    data = serialize_message(msg)
    kind = type(msg)

    def whole(n: int) -> bool:
        try:
            return deserialize_message(data[:n], kind) == msg
        except Exception:  # noqa: BLE001 - rclpy raises assorted errors for a cut buffer
            return False
    lo, hi = 4, len(data)          # whole(hi) holds
    while lo < hi:
        mid = (lo + hi) // 2
        if whole(mid):
            hi = mid
        else:
            lo = mid + 1
    return data[:hi]


class TemplateEncoder:
    """Serialized messages of one fixed layout (same strings, same sequence lengths) with new
    numbers: the message is serialized once with sentinel values, their offsets found, and
    each :meth:`encode` packs the stamp and the values into a copy. Equal, field by field, to
    serializing the message built the slow way (test_convert.py checks it).

    ``build(t_ns, values)`` must place ``values`` unchanged and in order into consecutive
    float64 fields; ``stamped``: the message starts with a std_msgs/Header.
    """

    def __init__(self, build, n: int, stamped: bool = True) -> None:
        sentinels = [struct.unpack("<d", b"VtxS" + struct.pack("<I", 0x100 + i))[0]
                     for i in range(n)]
        data = bytearray(exact_serialize(build(0, sentinels)))
        first = data.find(struct.pack("<d", sentinels[0]))
        if first < 0 or any(data[first + 8 * i:first + 8 * i + 8] != struct.pack("<d", x)
                            for i, x in enumerate(sentinels)):
            raise ValueError("TemplateEncoder: the values are not consecutive float64 fields")
        self._tmpl, self._off, self._stamped = data, first, stamped
        self._pack = struct.Struct(f"<{n}d")

    def encode(self, t_ns: int, values: Sequence[float]) -> bytes:
        b = self._tmpl
        if self._stamped:
            sec, nsec = divmod(int(t_ns), NS)
            _STAMP.pack_into(b, 4, sec, nsec)
        self._pack.pack_into(b, self._off, *values)
        return bytes(b)


def _pose_fields(t_ns: int, v: Sequence[float], frames: Frames = DEFAULT_FRAMES) -> PoseStamped:
    m = reference_pose_msg(t_ns, v[0], v[1], v[2], 0.0, frames=frames)
    o = m.pose.orientation
    o.x, o.y, o.z, o.w = v[3], v[4], v[5], v[6]
    return m


def reference_encoder(frames: Frames = DEFAULT_FRAMES) -> TemplateEncoder:
    """Fast :func:`reference_msg` (values in :data:`REFERENCE_NAMES` order)."""
    return TemplateEncoder(lambda t, v: reference_msg(t, v, frames=frames), len(REFERENCE_NAMES))


def reference_pose_encoder(frames: Frames = DEFAULT_FRAMES):
    """Fast :func:`reference_pose_msg`: ``encode(t_ns, x, y, z, psi)``."""
    enc = TemplateEncoder(lambda t, v: _pose_fields(t, v, frames), 7)

    def encode(t_ns: int, x: float, y: float, z: float, psi: float) -> bytes:
        _, _, qz, qw = quaternion_from_euler(0.0, 0.0, psi)
        return enc.encode(t_ns, (x, y, z, 0.0, 0.0, qz, qw))
    return encode


def wrench_encoder(frames: Frames = DEFAULT_FRAMES) -> TemplateEncoder:
    """Fast :func:`wrench_msg` (tau = [X, Y, Z, K, M, N])."""
    return TemplateEncoder(lambda t, v: wrench_msg(t, v, frames=frames), 6)


def control_state_encoder() -> TemplateEncoder:
    """Fast :func:`control_state_msg`."""
    return TemplateEncoder(control_state_msg, len(CONTROL_STATE_NAMES))


def forces_encoder(count: int) -> TemplateEncoder:
    """Fast :func:`forces_msg` of ``count`` thrusters (``encode(0, f)``; no stamp)."""
    return TemplateEncoder(lambda _t, f: forces_msg(f), count, stamped=False)
