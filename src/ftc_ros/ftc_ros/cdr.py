"""CDR encoding and decoding of the graph's fixed-rate message types, without rclpy.

The graph's nodes subscribe with ``raw=True`` and publish serialized bytes: rclpy's own
conversion builds every field of a message as a Python object, on each take and each
publish, and that is a large share of a 1 kHz tick (BENCHMARKS.md, section 6).  These
functions read and write exactly what the middleware carries: the 4-byte encapsulation
header, then plain CDR (OMG DDS-XTypes 1.3, section 7.4.1, "XCDR version 1"), every
primitive aligned to its size from the start of the payload, sequences and strings as a
``uint32`` count first, strings with their terminating NUL.

The decoders return light, read-only views with the field names of the ROS messages
(``header.stamp.sec``, ``name``, ``position``, ``data``, ...), so the same validation
(:func:`ftc_ros.validation.joint_vector`) serves them and real messages.  Anything that is not
a well-formed message of the type raises :class:`ftc_ros.validation.BadMessage` with reason
``malformed``.  Padding and trailing bytes are not checked, as rclpy's own deserializer
does not check them (publishers leave padding uninitialised, and rclpy's
``serialize_message`` appends bytes after the message).

Checked against rclpy's and rosbags' serializers in ``test/ros/test_cdr.py``.
"""

from __future__ import annotations

import struct
from functools import lru_cache
from typing import NamedTuple

from ftc_ros.validation import BadMessage, canonical

#: Encapsulation identifiers (first two bytes, big-endian): plain CDR, big or little endian.
CDR_BE, CDR_LE = b"\x00\x00", b"\x00\x01"
_ORDER = {CDR_BE: ">", CDR_LE: "<"}
_HEADER = 4  # encapsulation header; alignment counts from its end


class Time(NamedTuple):
    """builtin_interfaces/Time."""

    sec: int
    nanosec: int


class Header(NamedTuple):
    """std_msgs/Header."""

    stamp: Time
    frame_id: str


class JointStateView(NamedTuple):
    """sensor_msgs/JointState, decoded."""

    header: Header
    name: tuple
    position: tuple
    velocity: tuple
    effort: tuple


class Float64MultiArrayView(NamedTuple):
    """std_msgs/Float64MultiArray, decoded (the layout is read and checked, not kept)."""

    data: tuple


class ClockView(NamedTuple):
    """rosgraph_msgs/Clock, decoded."""

    clock: Time


def _malformed(detail: str):

    return BadMessage("malformed", detail)


class _Reader:
    """Sequential reads from one serialized message, with bounds and alignment."""

    __slots__ = ("data", "order", "pos")

    def __init__(self, data: bytes, what: str):
        if len(data) < _HEADER:
            raise _malformed(f"{what}: {len(data)} bytes, shorter than the CDR header")
        order = _ORDER.get(bytes(data[:2]))
        if order is None:
            raise _malformed(f"{what}: encapsulation {bytes(data[:2]).hex()} is not plain CDR")
        self.data, self.order, self.pos = data, order, _HEADER

    def _take(self, fmt: str, size: int, align: int, what: str):
        pos = self.pos + (-(self.pos - _HEADER) % align)
        end = pos + size
        if end > len(self.data):
            raise _malformed(f"{what} ends at byte {end}, after the message's {len(self.data)}")
        self.pos = end
        return struct.unpack_from(self.order + fmt, self.data, pos)

    def u32(self, what: str) -> int:
        return self._take("I", 4, 4, what)[0]

    def time(self, what: str) -> Time:
        return Time(*self._take("iI", 8, 4, what))

    def string(self, what: str) -> str:
        n = self.u32(what)
        if n == 0:
            raise _malformed(f"{what}: string of length 0 (no terminating NUL)")
        (raw,) = self._take(f"{n}s", n, 1, what)
        if raw[-1] != 0:
            raise _malformed(f"{what}: string not NUL-terminated")
        try:
            return raw[:-1].decode("utf-8")
        except UnicodeDecodeError as err:
            raise _malformed(f"{what}: {err}") from None

    def doubles(self, what: str) -> tuple:
        n = self.u32(what)
        if n > (len(self.data) - self.pos) // 8:  # before allocating anything
            raise _malformed(f"{what}: {n} doubles announced, the message is shorter")
        return self._take(f"{n}d", 8 * n, 8, what) if n else ()

    def count(self, what: str, min_size: int) -> int:
        n = self.u32(what)
        if n * min_size > len(self.data) - self.pos:
            raise _malformed(f"{what}: {n} elements announced, the message is shorter")
        return n


#: The names block (count and strings) last decoded after an empty frame_id, and its
#: names: a graph's JointStates all name the same joints, and reading three strings is
#: most of the cost of decoding one (7 µs without this cache, 3 µs with it, here).
_names_seen: tuple = (b"", ())
_EMPTY_FRAME_ID = b"\x01\x00\x00\x00\x00"  # length 1, then the NUL (little endian)


#: Fast path of :func:`decode_joint_state`: per message length, the layouts seen (at most
#: ``_FAST_PER_LENGTH`` each, ``_FAST_LENGTHS`` lengths): the constant bytes from the end of
#: the stamp to the end of the names (frame_id and names), the Struct of the whole message
#: from the stamp on, the three sequence counts, the frame_id and the names.  A graph's
#: topics send the same layout every tick, so one slice comparison and one ``unpack_from``
#: decode a message; anything else (other names, lengths or counts, big endian, a layout
#: not seen yet) takes the full decoder, which adds its layout to the table.
_fast_layouts: dict = {}
_FAST_LENGTHS, _FAST_PER_LENGTH = 64, 8


def forget_layouts() -> None:
    """Empty the decoders' caches (:data:`_fast_layouts`, :data:`_names_seen`): what
    :func:`ftc_ros.validation.joint_names` does when a node registers new names."""
    global _names_seen
    _fast_layouts.clear()
    _names_seen = (b"", ())


def decode_joint_state(data: bytes) -> JointStateView:
    """A serialized sensor_msgs/JointState (as a ``raw=True`` subscription gets it)."""
    layouts = _fast_layouts.get(len(data))
    if layouts is not None and data[:2] == CDR_LE:
        for end, middle, whole, (n1, n2, n3), frame_id, names in layouts:
            if data[12:end] == middle:
                v = whole.unpack_from(data, 4)
                a = 3 + n1
                b = a + 1 + n2
                if v[2] == n1 and v[a] == n2 and v[b] == n3:
                    return JointStateView(
                        Header(Time(v[0], v[1]), frame_id),
                        names,
                        v[3:a],
                        v[a + 1 : b],
                        v[b + 1 :],
                    )
    return _decode_joint_state_full(data)


def _remember_layout(data, end: int, counts: tuple, frame_id: str, names: tuple) -> None:
    """Add the layout of a little-endian JointState just decoded to :data:`_fast_layouts`."""
    layouts = _fast_layouts.get(len(data))
    if layouts is None:
        if len(_fast_layouts) >= _FAST_LENGTHS:
            return
        layouts = _fast_layouts[len(data)] = []
    if len(layouts) >= _FAST_PER_LENGTH:
        return
    fmt, pos = f"<iI{end - 12}x", end
    for n in counts:
        pad = -pos % 4
        fmt += "x" * pad + "I"
        pos += pad + 4
        if n:
            pad = -(pos - _HEADER) % 8
            fmt += "x" * pad + f"{n}d"
            pos += pad + 8 * n
    if pos > len(data):
        return
    names = canonical(names)  # one object: validation.joint_vector knows it by identity
    layouts.append((end, bytes(data[12:end]), struct.Struct(fmt), counts, frame_id, names))


def _decode_joint_state_full(data: bytes) -> JointStateView:
    """:func:`decode_joint_state` without its fast path: every field read and checked."""
    global _names_seen
    r = _Reader(data, "JointState")
    stamp = r.time("header.stamp")
    block, names = _names_seen
    if (
        r.order == "<"
        and block
        and data[12:17] == _EMPTY_FRAME_ID
        and data[20 : 20 + len(block)] == block
    ):
        frame_id, r.pos = "", 20 + len(block)
    else:
        frame_id = r.string("header.frame_id")
        start = r.pos + (-(r.pos - _HEADER) % 4)
        names = tuple(r.string("name[]") for _ in range(r.count("name", 5)))
        if r.order == "<" and frame_id == "" and start == 20:
            _names_seen = (bytes(data[start : r.pos]), names)
    if r.order == "<":
        end = r.pos
        (position, velocity, effort), r.pos = _doubles_le(data, r.pos, 3, "JointState")
        _remember_layout(data, end, (len(position), len(velocity), len(effort)), frame_id, names)
        names = canonical(names)
    else:
        position, velocity, effort = (r.doubles(f) for f in ("position", "velocity", "effort"))
    return JointStateView(Header(stamp, frame_id), names, position, velocity, effort)


_U32_LE = struct.Struct("<I")


@lru_cache(maxsize=16)
def _doubles_struct(n: int) -> struct.Struct:
    return struct.Struct(f"<{n}d")


def _doubles_le(data: bytes, pos: int, k: int, what: str):
    """``k`` little-endian double sequences from payload position ``pos``: (list, new pos).

    :meth:`_Reader.doubles` inlined: three of them are half the cost of a JointState.
    """
    out, size = [], len(data)
    for _ in range(k):
        pos += -pos % 4  # the header is 4 bytes: same alignment
        if pos + 4 > size:
            raise _malformed(f"{what}: a sequence count ends after the message")
        (n,) = _U32_LE.unpack_from(data, pos)
        pos += 4
        if n:
            pos += -(pos - _HEADER) % 8
            end = pos + 8 * n
            if end > size:
                raise _malformed(f"{what}: {n} doubles announced, the message is shorter")
            out.append(_doubles_struct(n).unpack_from(data, pos))
            pos = end
        else:
            out.append(())
    return out, pos


def decode_float64_multi_array(data: bytes) -> Float64MultiArrayView:
    """A serialized std_msgs/Float64MultiArray."""
    if data[:2] == CDR_LE and data[4:8] == b"\0\0\0\0" and len(data) >= 12:
        # no dimensions (what every node here sends): data_offset, then the data
        (values,), _ = _doubles_le(data, 12, 1, "Float64MultiArray")
        return Float64MultiArrayView(values)
    r = _Reader(data, "Float64MultiArray")
    for _ in range(r.count("layout.dim", 13)):
        r.string("layout.dim[].label")
        r.u32("layout.dim[].size")
        r.u32("layout.dim[].stride")
    r.u32("layout.data_offset")
    if r.order == "<":
        (values,), r.pos = _doubles_le(data, r.pos, 1, "Float64MultiArray")
    else:
        values = r.doubles("data")
    return Float64MultiArrayView(values)


def decode_clock(data: bytes) -> ClockView:
    """A serialized rosgraph_msgs/Clock."""
    r = _Reader(data, "Clock")
    clock = r.time("clock")
    return ClockView(clock)


# --- encoding (little endian, as every publisher on this machine) -----------------------
def _string(s: str, pos: int) -> tuple[bytes, int]:
    """``s`` as CDR at payload offset ``pos`` (aligned to 4 first): (bytes, new offset)."""
    raw = s.encode("utf-8") + b"\0"
    pad = -pos % 4
    return b"\0" * pad + struct.pack("<I", len(raw)) + raw, pos + pad + 4 + len(raw)


@lru_cache(maxsize=64)
def _joint_state_layout(names: tuple, frame_id: str, counts: tuple):
    """(bytes between the stamp and the first count, Struct of the three sequences)."""
    middle, pos = _string(frame_id, 8)
    pad = -pos % 4
    middle += b"\0" * pad + struct.pack("<I", len(names))
    pos += pad + 4
    for n in names:
        blob, pos = _string(n, pos)
        middle += blob
    fmt = "<"
    for n in counts:
        pad = -pos % 4
        fmt += "x" * pad + "I"
        pos += pad + 4
        if n:
            pad = -pos % 8
            fmt += "x" * pad + f"{n}d"
            pos += pad + 8 * n
    return middle, struct.Struct(fmt)


_STAMP = struct.Struct("<iI")


@lru_cache(maxsize=64)
def _joint_state_struct(names: tuple, frame_id: str, counts: tuple):
    """(constant bytes after the stamp, Struct of the whole message): one ``pack`` call."""
    middle, tail = _joint_state_layout(names, frame_id, counts)
    return middle, struct.Struct(f"<4siI{len(middle)}s" + tail.format[1:])


_ENCAPSULATION = CDR_LE + b"\0\0"


def encode_joint_state(
    stamp_ns: int, names, position=(), velocity=(), effort=(), frame_id: str = ""
) -> bytes:
    """sensor_msgs/JointState, serialized: ``stamp_ns`` integer nanoseconds."""
    n1, n2, n3 = len(position), len(velocity), len(effort)
    middle, whole = _joint_state_struct(
        names if type(names) is tuple else tuple(names), frame_id, (n1, n2, n3)
    )
    sec, nanosec = divmod(stamp_ns, 1_000_000_000)
    return whole.pack(
        _ENCAPSULATION, sec, nanosec, middle, n1, *position, n2, *velocity, n3, *effort
    )


@lru_cache(maxsize=8)
def _array_struct(n: int) -> struct.Struct:
    # dim count 0, data_offset 0, data count at payload offset 8, doubles aligned to 8
    return struct.Struct("<4sIII" + ("4x" + f"{n}d" if n else ""))


def encode_float64_multi_array(values) -> bytes:
    """std_msgs/Float64MultiArray with an empty layout, serialized."""
    n = len(values)
    return _array_struct(n).pack(_ENCAPSULATION, 0, 0, n, *values)


def encode_clock(stamp_ns: int) -> bytes:
    """rosgraph_msgs/Clock, serialized."""
    return CDR_LE + b"\0\0" + _STAMP.pack(*divmod(stamp_ns, 1_000_000_000))
