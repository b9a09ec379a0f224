"""A small CDR writer: a ROS 2 message's serialized bytes from plain values and numpy arrays.

rclpy's ``Publisher.publish`` takes ``bytes`` (a serialized message, published raw), so a
message with thousands of elements (gib/markers' surface: a Point and a ColorRGBA per vertex)
can be written as a few numpy blocks instead of one Python message object per element and
rclpy's conversion of each (:mod:`gib_ros.ros.markers`).

The bytes are those of ``rclpy.serialization.serialize_message`` with rmw_fastrtps_cpp
(checked byte for byte in test/ros/test_cdr.py; its padding bytes are whatever was in the
buffer, ours are zeros): the 4-byte encapsulation header 00 01 00 00 (plain CDR, little
endian), then the fields in order, each primitive aligned to its size counted from the end
of the header; a bool is one byte; a string is a uint32 length counting its NUL, the UTF-8
bytes and the NUL; a sequence is a uint32 count and its elements (an empty one its count
alone: no alignment for an element it does not have), a nested message its fields (no
alignment of its own). rclpy's bytes of a message with an empty sequence of primitives (a
JointState's float64[]) may carry a few more after the message: its size estimate aligns
before the empty sequence and it returns that many bytes; they are not part of the message.

The schema is the installed message class's own (``get_fields_and_field_types``, read once
per type), with its defaults (e.g. a Quaternion's w = 1): no copy of a .msg to keep in step.
Values: a dict (missing fields take their defaults) or any object with the fields as
attributes (a message, e.g. a builtin_interfaces/Time), or None (all defaults). A sequence of
messages whose fields are all one float type (Point, Vector3, ColorRGBA, UVCoordinate) may
be given as a numpy array (N, fields): one block of N x fields little-endian floats.
Fixed-size arrays, bounded strings and sequences and wstring are not written (reading such a
schema raises NotImplementedError): no message gib_ros writes has them.
"""
import functools
import importlib
import operator
import struct

import numpy as np

#: The encapsulation header: representation CDR_LE (plain CDR, little endian), options 0.
ENCAPSULATION = b'\x00\x01\x00\x00'

# rosidl type name -> struct format (little endian, as the header says)
_PRIMITIVES = {'boolean': '?', 'octet': 'B', 'uint8': 'B', 'char': 'B', 'int8': 'b',
               'int16': 'h', 'uint16': 'H', 'int32': 'i', 'uint32': 'I', 'int64': 'q',
               'uint64': 'Q', 'float': 'f', 'double': 'd'}
_COUNT = struct.Struct('<I')
# struct format of a float field -> the numpy dtype of a block of them
_BLOCKS = {'<d': np.dtype('<f8'), '<f': np.dtype('<f4')}


class _Primitive:
    def __init__(self, name):
        self.struct = struct.Struct('<' + _PRIMITIVES[name])
        self.size = self.struct.size
        # an int field takes no float (2.7 is not rounded to 2), a float field an int
        self.cast = bool if name == 'boolean' else float if name in ('float', 'double') \
            else operator.index


class _Message:
    """The fields of one message type: [(name, kind, default)]."""

    def __init__(self, cls):
        default = cls()
        self.name = '%s/%s' % (cls.__module__.split('.')[0], cls.__name__)
        self.fields = [(name, _kind(spec), getattr(default, name))
                       for name, spec in cls.get_fields_and_field_types().items()]
        self.names = frozenset(name for name, _, _ in self.fields)
        # all fields one float type: a sequence of these can be one numpy block
        formats = {k.struct.format if isinstance(k, _Primitive) else None
                   for _, k, _ in self.fields}
        self.block = _BLOCKS.get(formats.pop()) if len(formats) == 1 else None
        # the bytes of a field of this type left at its default, by (offset mod 8, pad):
        # they depend on nothing else, and a Marker has six such (pose, lifetime, texture...)
        self.default_bytes = {}


class _String:
    pass


class _Sequence:
    def __init__(self, item):
        self.item = item


def _kind(spec):
    """The writer of a rosidl field type name ('int32', 'string', 'geometry_msgs/Point',
    'sequence<...>')."""
    if spec in _PRIMITIVES:
        return _Primitive(spec)
    if spec == 'string':
        return _String()
    if spec.startswith('sequence<') and spec.endswith('>') and ',' not in spec:
        return _Sequence(_kind(spec[len('sequence<'):-1]))
    if spec.count('/') == 1 and '<' not in spec and '[' not in spec:
        package, name = spec.split('/')
        return schema(getattr(importlib.import_module(package + '.msg'), name))
    raise NotImplementedError('cdr: field type %r is not supported' % spec)


@functools.lru_cache(maxsize=None)
def schema(cls):
    """The writer's view of message class ``cls`` (cached: read once per type)."""
    return _Message(cls)


class _Writer:
    def __init__(self, pad):
        self.buf = bytearray(ENCAPSULATION)
        self.pad = pad

    def align(self, size):
        k = -(len(self.buf) - len(ENCAPSULATION)) % size
        if k:
            self.buf += self.pad * k

    def primitive(self, kind, value):
        self.align(kind.size)
        self.buf += kind.struct.pack(kind.cast(value))

    def count(self, n):
        self.align(4)
        self.buf += _COUNT.pack(n)

    def string(self, value):
        data = value.encode('utf-8')
        self.count(len(data) + 1)
        self.buf += data
        self.buf += b'\x00'

    def message(self, msg, value):
        if isinstance(value, dict) and not value.keys() <= msg.names:
            raise ValueError('cdr: %s has no field %s'
                             % (msg.name, ', '.join(sorted(value.keys() - msg.names))))
        for name, kind, default in msg.fields:
            if value is None:
                v = default
            elif isinstance(value, dict):
                v = value.get(name, default)
            else:
                v = getattr(value, name)
            if v is default and isinstance(kind, _Message):
                self.default_message(kind, default)
            else:
                self.field(kind, v)

    def default_message(self, msg, default):
        key = ((len(self.buf) - len(ENCAPSULATION)) % 8, self.pad)
        data = msg.default_bytes.get(key)
        if data is None:
            start = len(self.buf)
            self.message(msg, default)
            msg.default_bytes[key] = bytes(self.buf[start:])
        else:
            self.buf += data

    def field(self, kind, value):
        if isinstance(kind, _Primitive):
            self.primitive(kind, value)
        elif isinstance(kind, _String):
            self.string(value)
        elif isinstance(kind, _Message):
            self.message(kind, value)
        else:
            self.sequence(kind.item, value)

    def sequence(self, item, values):
        if isinstance(item, _Message) and item.block is not None and \
                isinstance(values, np.ndarray):
            a = np.ascontiguousarray(values, dtype=item.block)
            if a.ndim != 2 or a.shape[1] != len(item.fields):
                raise ValueError('cdr: a %s block must be (N, %d), got shape %s'
                                 % (item.name, len(item.fields), a.shape))
            self.count(len(a))
            if len(a):
                self.align(item.block.itemsize)
                self.buf += a.tobytes()
            return
        if isinstance(item, _Primitive) and item.size == 1 and \
                isinstance(values, (bytes, bytearray)):
            self.count(len(values))
            self.buf += values
            return
        values = list(values)
        self.count(len(values))
        for v in values:
            self.field(item, v)


def serialize(cls, value, *, pad=b'\x00'):
    """The serialized bytes (header included) of a message of class ``cls`` (e.g.
    visualization_msgs.msg.MarkerArray) with the field values ``value`` (see the module
    docstring). ``pad`` is the byte the alignment padding is made of (tests fill it with
    another to tell the padding from the data)."""
    w = _Writer(pad)
    w.message(schema(cls), value)
    return bytes(w.buf)
