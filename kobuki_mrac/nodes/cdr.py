# Copyright 2026 The kobuki_mrac authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
The fields of serialized messages, read without building the Python message; and written.

rclpy builds a Python message for every message taken: an ``Odometry`` costs about 70 us (the
generated classes build every nested message twice, the default and the one converted), a
``TwistStamped`` about 35 us, where the fields the nodes read are a few numbers. A node
subscribes ``raw`` (the serialized bytes) and reads them here: little-endian plain CDR (the
encapsulation ``00 01``, what rmw_fastrtps_cpp and rmw_cyclonedds_cpp send on x86 and ARM)
with ASCII frame names is read directly (about 2 us); anything else (another encoding, a
non-ASCII or irregular string, a short buffer) is deserialized by rclpy and read from the
message, so the fields are the same either way (``test_nodes_units`` checks it).

The other way, a node publishes the serialized bytes of its outgoing messages (``publish``
takes bytes): rclpy converts a ``TwistStamped`` to C and serializes it for about 10 us, where
packing its few fields here takes about 1 us (:class:`CdrWriter`); for an ``Odometry`` (the
fake base's odometry and ground truth, the generator's reference) setting the Python message
and publishing it cost about 50 us more than packing it (2 us) and publishing the bytes. The
bytes are those ``serialize_message`` gives, alignment padding zeroed (rclpy leaves whatever
was in its buffer there; no reader looks at it). Each writer checks itself once against rclpy
(same length, reads back as the same message) and otherwise, or for anything it does not
write directly (a frame that is not plain ASCII, a value ``struct`` does not pack), returns
the Python message, set as before: the message published is the same either way.
"""

import struct

from geometry_msgs.msg import Twist, TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Float64MultiArray

from kobuki_mrac.core.angles import yaw_to_quaternion

from kobuki_mrac.nodes.convert import (labelled_array, odom_fields, odometry_fields,
                                       set_array_data, set_odometry, set_stamp, set_twist,
                                       set_twist_stamped, set_vector3_stamped, stamp_to_ns,
                                       stamped_twist, twist_stamped_fields, twist_values)

__all__ = ['odometry_fields_cdr', 'stamped_twist_fields_cdr', 'twist_values_cdr',
           'vector3_stamped_values_cdr', 'array_data_cdr', 'RawReader', 'odometry_reader',
           'stamped_twist_reader', 'twist_reader', 'vector3_stamped_reader', 'array_reader',
           'vector3_stamped_values', 'array_data', 'CdrWriter', 'twist_writer',
           'twist_stamped_writer', 'vector3_stamped_writer', 'array_writer', 'clock_writer',
           'odometry_writer']

_LITTLE_ENDIAN_CDR = b'\x00\x01'  # the encapsulation kind (then two bytes of options)
_HEADER = struct.Struct('<iII')  # stamp sec, nanosec, length of frame_id (with its NUL)
_LENGTH = struct.Struct('<I')
_POSE = struct.Struct('<7d')  # position x y z, orientation x y z w
_TWIST = struct.Struct('<6d')  # linear x y z, angular x y z
_VECTOR3 = struct.Struct('<3d')
_SIZE_STRIDE = struct.Struct('<II')  # a MultiArrayDimension's size and stride
_COVARIANCE = 36 * 8
_COVARIANCE_VALUES = struct.Struct('<36d')
_ZERO_COVARIANCE = bytes(_COVARIANCE)
_DIAGONAL = struct.Struct('<6d')
_PAYLOAD = 4  # CDR aligns relative to the payload, after the encapsulation header
_ENCAPSULATION = b'\x00\x01\x00\x00'  # little-endian plain CDR, no options
_STAMP = struct.Struct('<iI')
_NS = 1_000_000_000


def _string(data, o, n):
    """
    Read the CDR string of ``n`` bytes (its NUL included) at ``o``.

    Returns
    -------
    tuple
        ``(text, offset after it)``, or None when it is not plain ASCII ended by its only NUL
        (rclpy's reading of such strings is left to rclpy).

    """
    end = o + n
    raw = data[o:end - 1]
    if n < 1 or end > len(data) or data[end - 1] != 0 or 0 in raw or not raw.isascii():
        return None
    return raw.decode('ascii'), end


def _header(data):
    """Read ``(sec, nanosec, frame_id, offset after it)``, None when not readable here."""
    if data[:2] != _LITTLE_ENDIAN_CDR:
        return None
    sec, nanosec, n = _HEADER.unpack_from(data, _PAYLOAD)
    frame = _string(data, _PAYLOAD + _HEADER.size, n)
    if frame is None:
        return None
    return (sec, nanosec) + frame


def _align(o, size):
    return o + (-(o - _PAYLOAD) & (size - 1))


def odometry_fields_cdr(data):
    """
    Read :func:`kobuki_mrac.nodes.convert.odometry_fields` of a serialized ``Odometry``.

    Parameters
    ----------
    data : bytes
        The serialized message (a ``raw`` subscription's).

    Returns
    -------
    OdomFields or None
        None when the bytes are not little-endian plain CDR with ASCII frames: deserialize.

    """
    try:
        head = _header(data)
        if head is None:
            return None
        sec, nanosec, frame, o = head
        o = _align(o, 4)
        (n,) = _LENGTH.unpack_from(data, o)
        child = _string(data, o + 4, n)
        if child is None:
            return None
        child, o = child
        o = _align(o, 8)
        x, y, _, qx, qy, qz, qw = _POSE.unpack_from(data, o)
        o += _POSE.size + _COVARIANCE
        v, _, _, _, _, w = _TWIST.unpack_from(data, o)
        if o + _TWIST.size + _COVARIANCE > len(data):
            return None
    except struct.error:  # a short buffer
        return None
    return odom_fields(sec, nanosec, frame, child, x, y, (qx, qy, qz, qw), v, w)


def stamped_twist_fields_cdr(data):
    """
    Read :func:`kobuki_mrac.nodes.convert.twist_stamped_fields` of a serialized TwistStamped.

    Returns
    -------
    StampedTwist or None
        None when the bytes are not little-endian plain CDR with an ASCII frame: deserialize.

    """
    try:
        head = _header(data)
        if head is None:
            return None
        sec, nanosec, frame, o = head
        v, _, _, _, _, w = _TWIST.unpack_from(data, _align(o, 8))
    except struct.error:
        return None
    return stamped_twist(sec, nanosec, frame, v, w)


def twist_values_cdr(data):
    """
    Read :func:`kobuki_mrac.nodes.convert.twist_values` of a serialized ``Twist``.

    Returns
    -------
    tuple or None
        ``(linear.x, angular.z)``; None when the bytes are not little-endian plain CDR.

    """
    if data[:2] != _LITTLE_ENDIAN_CDR:
        return None
    try:
        v, _, _, _, _, w = _TWIST.unpack_from(data, _PAYLOAD)
    except struct.error:
        return None
    return v, w


def vector3_stamped_values_cdr(data):
    """
    Read :func:`vector3_stamped_values` of a serialized ``Vector3Stamped``.

    Returns
    -------
    tuple or None
        ``(stamp [ns], x, y, z)``; None when the bytes are not little-endian plain CDR with an
        ASCII frame: deserialize.

    """
    try:
        head = _header(data)
        if head is None:
            return None
        sec, nanosec, _, o = head
        x, y, z = _VECTOR3.unpack_from(data, _align(o, 8))
    except struct.error:
        return None
    return sec * 1_000_000_000 + nanosec, x, y, z


def vector3_stamped_values(msg):
    """Return ``(stamp [ns], vector.x, vector.y, vector.z)`` of a ``Vector3Stamped``."""
    v = msg.vector
    return stamp_to_ns(msg.header.stamp), v.x, v.y, v.z


def array_data_cdr(data):
    """
    Read :func:`array_data` of a serialized ``Float64MultiArray``.

    The layout is stepped over (each label by its length, which must end with a NUL and hold
    no other).

    Returns
    -------
    tuple or None
        The values of ``data``; None when the bytes are not little-endian plain CDR or do not
        hold the whole message: deserialize.

    """
    if data[:2] != _LITTLE_ENDIAN_CDR:
        return None
    try:
        (dims,) = _LENGTH.unpack_from(data, _PAYLOAD)
        o = _PAYLOAD + 4
        for _ in range(dims):
            (n,) = _LENGTH.unpack_from(data, o)
            end = o + 4 + n
            if n < 1 or end > len(data) or data.find(b'\x00', o + 4, end) != end - 1:
                return None
            o = _align(end, 4) + _SIZE_STRIDE.size
        o = _align(o, 4) + 4  # data_offset
        (n,) = _LENGTH.unpack_from(data, o)
        o = _align(o + 4, 8) if n else o + 4
        if o + 8 * n > len(data):
            return None
        return struct.unpack_from(f'<{n}d', data, o)
    except struct.error:
        return None


def array_data(msg):
    """Return the values of a ``Float64MultiArray`` (``data``) as a tuple."""
    return tuple(msg.data)


class RawReader:
    """
    Read the fields of a serialized message: directly when possible, else through rclpy.

    Parameters
    ----------
    msg_type : type
        The message class (to deserialize what is not read directly).
    read_cdr : callable
        Bytes -> fields, or None when it cannot read them.
    read_msg : callable
        Message -> the same fields.

    """

    def __init__(self, msg_type, read_cdr, read_msg):
        self.msg_type = msg_type
        self._read_cdr = read_cdr
        self._read_msg = read_msg
        self.deserialized = 0  # messages that went through rclpy

    def __call__(self, data):
        """Return the fields of ``data`` (bytes; a message, as a direct call may pass, is read)."""
        if data.__class__ is not bytes:
            return self._read_msg(data)
        fields = self._read_cdr(data)
        if fields is None:
            self.deserialized += 1
            fields = self._read_msg(deserialize_message(data, self.msg_type))
        return fields


def odometry_reader():
    """Return the :class:`RawReader` of ``Odometry`` -> :class:`OdomFields`."""
    return RawReader(Odometry, odometry_fields_cdr, odometry_fields)


def stamped_twist_reader():
    """Return the :class:`RawReader` of ``TwistStamped`` -> :class:`.convert.StampedTwist`."""
    return RawReader(TwistStamped, stamped_twist_fields_cdr, twist_stamped_fields)


def twist_reader():
    """Return the :class:`RawReader` of ``Twist`` -> ``(linear.x, angular.z)``."""
    return RawReader(Twist, twist_values_cdr, twist_values)


def vector3_stamped_reader():
    """Return the :class:`RawReader` of ``Vector3Stamped`` -> ``(stamp [ns], x, y, z)``."""
    return RawReader(Vector3Stamped, vector3_stamped_values_cdr, vector3_stamped_values)


def array_reader():
    """Return the :class:`RawReader` of ``Float64MultiArray`` -> its values (a tuple)."""
    return RawReader(Float64MultiArray, array_data_cdr, array_data)


# ---------------------------------------------------------------------- writers


def _pad(n, size):
    """Return the zero bytes that align payload offset ``n`` to ``size``."""
    return bytes(-n & (size - 1))


def _text_cdr(text):
    """Return a CDR string (length, text, NUL); None when it is not plain ASCII text."""
    if text.__class__ is not str or not text.isascii() or '\x00' in text:
        return None
    return _LENGTH.pack(len(text) + 1) + text.encode('ascii') + b'\x00'


def _header_cdr(frame):
    """
    Return a header's ``frame_id`` as CDR (length, text, NUL), zero-padded to the next 8 bytes.

    None for a frame not written here (not plain ASCII text).
    """
    text = _text_cdr(frame)
    if text is None:
        return None
    return text + _pad(_STAMP.size + len(text), 8)


class CdrWriter:
    """
    The serialized bytes of one outgoing message type, packed directly (see the module notes).

    Parameters
    ----------
    pack : callable
        ``pack(*args)`` -> the serialized bytes, or None when it does not write these values.
    fill : callable
        ``fill(*args)`` -> the Python message set to the same values (rclpy serializes it).
    checks : sequence of tuple
        Arguments to check ``pack`` against ``fill`` with, once, here.

    Attributes
    ----------
    raw : bool
        True when the check passed: :meth:`__call__` returns bytes where ``pack`` writes them.
    fallbacks : int
        Messages returned as Python messages (not written directly) since the start.

    """

    def __init__(self, pack, fill, checks):
        self._pack = pack
        self._fill = fill
        self.fallbacks = 0
        self.raw = all(self._agrees(args) for args in checks)

    def _agrees(self, args):
        try:
            data = self._pack(*args)
        except (struct.error, TypeError, ValueError, OverflowError):
            return False
        msg = self._fill(*args)
        return (data is not None and len(data) == len(serialize_message(msg))
                and data[:4] == _ENCAPSULATION and deserialize_message(data, type(msg)) == msg)

    def __call__(self, *args):
        """Return what to publish: the serialized bytes, or the Python message."""
        if self.raw:
            try:
                data = self._pack(*args)
            except (struct.error, TypeError, ValueError, OverflowError):
                data = None
            if data is not None:
                return data
        self.fallbacks += 1
        return self._fill(*args)


def twist_writer():
    """
    Return the :class:`CdrWriter` ``(v, w)`` -> a ``Twist`` (as :func:`.convert.set_twist`).

    The four other components are zero, as in the message the node sets again and again.
    """
    msg = Twist()

    def pack(v, w):
        return _ENCAPSULATION + _TWIST.pack(v, 0.0, 0.0, 0.0, 0.0, w)

    return CdrWriter(pack, lambda v, w: set_twist(msg, v, w), [(0.25, -1.5), (0.0, 0.0)])


class _Stamped:
    """Pack a header, then fixed 8-byte values; the last frame's bytes kept."""

    def __init__(self, values):
        self._values = values
        self._frame = None
        self._frame_cdr = None

    def __call__(self, stamp_ns, frame, *values):
        if frame != self._frame:
            head = _header_cdr(frame)
            if head is None:
                return None
            self._frame, self._frame_cdr = frame, head
        sec, nanosec = divmod(int(stamp_ns), _NS)
        return (_ENCAPSULATION + _STAMP.pack(sec, nanosec) + self._frame_cdr
                + self._values.pack(*values))


def twist_stamped_writer():
    """
    Return the :class:`CdrWriter` ``(stamp_ns, frame, v, w)`` -> a ``TwistStamped``.

    As :func:`.convert.set_twist_stamped` sets it (the four other components zero).
    """
    msg = TwistStamped()
    head = _Stamped(_TWIST)

    def pack(stamp_ns, frame, v, w):
        return head(stamp_ns, frame, v, 0.0, 0.0, 0.0, 0.0, w)

    def fill(stamp_ns, frame, v, w):
        return set_twist_stamped(msg, stamp_ns, frame, v, w)

    return CdrWriter(pack, fill, [(1_700_000_000_123_456_789, 'base_footprint', 0.25, -1.5),
                                  (0, 'map', 0.0, 0.0), (20_000_000, '', 1.0, 2.0)])


def vector3_stamped_writer():
    """
    Return the :class:`CdrWriter` ``(stamp_ns, frame, x, y, z)`` -> a ``Vector3Stamped``.

    As :func:`.convert.set_vector3_stamped` sets it.
    """
    msg = Vector3Stamped()
    pack = _Stamped(_VECTOR3)

    def fill(stamp_ns, frame, x, y, z):
        return set_vector3_stamped(msg, stamp_ns, frame, x, y, z)

    return CdrWriter(pack, fill, [(1_700_000_000_123_456_789, 'base_footprint', 0.25, -1.5, 3.0),
                                  (0, 'map', 0.0, 0.0, 0.0)])


def array_writer(label, names):
    """
    Return the :class:`CdrWriter` ``(values)`` -> a :func:`.convert.labelled_array` message.

    As :func:`.convert.set_array_data` sets it: the layout (one dimension, ``label:names``) is
    packed once, the values per message.

    Parameters
    ----------
    label : str
        Name of the vector.
    names : sequence of str
        One name per element.

    """
    n = len(names)
    msg = labelled_array(label, names, [0.0] * n)
    text = msg.layout.dim[0].label.encode('utf-8')
    body = (_LENGTH.pack(1) + _LENGTH.pack(len(text) + 1) + text + b'\x00')
    body += _pad(len(body), 4)
    body += _SIZE_STRIDE.pack(n, n) + _LENGTH.pack(msg.layout.data_offset) + _LENGTH.pack(n)
    prefix = _ENCAPSULATION + body + _pad(len(body), 8)  # aligned even when empty
    values = struct.Struct(f'<{n}d')

    def pack(data):
        return prefix + values.pack(*data)

    return CdrWriter(pack, lambda data: set_array_data(msg, data),
                     [([0.5 + i for i in range(n)],), ([0.0] * n,)])


def clock_writer():
    """
    Return the :class:`CdrWriter` ``(stamp_ns)`` -> a ``rosgraph_msgs/Clock``.

    As :func:`.convert.set_stamp` sets its ``clock``.
    """
    msg = ClockMsg()

    def pack(stamp_ns):
        return _ENCAPSULATION + _STAMP.pack(*divmod(int(stamp_ns), _NS))

    def fill(stamp_ns):
        set_stamp(msg.clock, stamp_ns)
        return msg

    return CdrWriter(pack, fill, [(1_700_000_000_123_456_789,), (0,), (20_000_000,)])


class _Odometry:
    """
    Pack a planar ``Odometry``: the last frames' and covariances' bytes kept.

    A covariance diagonal not given is zero (the writer's message never has another).
    """

    def __init__(self):
        self._frames = None
        self._frames_cdr = None
        self._covariances = [(None, _ZERO_COVARIANCE), (None, _ZERO_COVARIANCE)]

    def _frames_bytes(self, frame, child):
        """Return both frames as CDR, aligned for the pose that follows; None: not written."""
        if (frame, child) != self._frames:
            head, tail = _text_cdr(frame), _text_cdr(child)
            if head is None or tail is None:
                return None
            body = head + _pad(_STAMP.size + len(head), 4) + tail
            self._frames = (frame, child)
            self._frames_cdr = body + _pad(_STAMP.size + len(body), 8)
        return self._frames_cdr

    def _covariance(self, i, diag):
        """Return the 36 values of a diagonal covariance as CDR (the last one's kept)."""
        if diag is None:
            return _ZERO_COVARIANCE
        key = _DIAGONAL.pack(*diag)  # the bits: -0.0 and nan compare as they are
        last, data = self._covariances[i]
        if key != last:
            full = [0.0] * 36
            full[::7] = struct.unpack('<6d', key)
            data = _COVARIANCE_VALUES.pack(*full)
            self._covariances[i] = (key, data)
        return data

    def __call__(self, stamp_ns, frame, child, x, y, yaw, v, w, pose_covariance=None,
                 twist_covariance=None):
        frames = self._frames_bytes(frame, child)
        if frames is None:
            return None
        return b''.join((_ENCAPSULATION, _STAMP.pack(*divmod(int(stamp_ns), _NS)), frames,
                         _POSE.pack(x, y, 0.0, *yaw_to_quaternion(float(yaw))),
                         self._covariance(0, pose_covariance),
                         _TWIST.pack(v, 0.0, 0.0, 0.0, 0.0, w),
                         self._covariance(1, twist_covariance)))


def odometry_writer():
    """
    Return the :class:`CdrWriter` of planar ``Odometry`` (as :func:`.convert.set_odometry`).

    Its arguments are those of :func:`.convert.odometry_message`: ``(stamp_ns, frame_id,
    child_frame_id, x, y, yaw, v, w, pose_covariance=None, twist_covariance=None)``; a
    covariance not given is zero (set so on the message too). The fake base's ``odom`` and
    ``ground_truth`` and the generator's reference (``child_frame_id`` empty) are written so.
    """
    msg = Odometry()
    zero = (0.0,) * 6

    def fill(stamp_ns, frame, child, x, y, yaw, v, w, pose_covariance=None,
             twist_covariance=None):
        return set_odometry(msg, stamp_ns, frame, child, x, y, yaw, v, w,
                            zero if pose_covariance is None else pose_covariance,
                            zero if twist_covariance is None else twist_covariance)

    cov = ((1e-3, 1e-3, 1e6, 1e6, 1e6, 0.05), (1e-4, 1e-4, 1e6, 1e6, 1e6, -0.0))
    return CdrWriter(_Odometry(), fill, [
        (1_700_000_000_123_456_789, 'map', 'base_footprint', 0.25, -1.5, 3.0, 0.1, -0.2) + cov,
        (0, 'map', '', 1.0, 2.0, -0.5, 0.0, 0.0), (20_000_000, '', 'a', 0.0, 0.0, 0.0, 1.0, 2.0),
        (40_000_000, 'abc', 'abcdefg', -1.0, 3.0, 1.0, -1.0, 0.5, cov[1], None)])
