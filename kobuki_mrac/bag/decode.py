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
The few numbers the bag tools need from a message, read straight from its serialized bytes.

Reading a command or odometry series needs the header stamp, the planar pose and the two
velocities of each message, not the whole message (an Odometry holds two 36-element
covariances). For the standard layouts of ``geometry_msgs/msg/Twist``, ``TwistStamped`` and
``nav_msgs/msg/Odometry`` the fields are unpacked at their offsets in the CDR (ROS 2, little
endian) or ROS 1 serialization, which is several times faster than deserializing the message;
a connection whose stored definition has another layout, and a big-endian CDR message, go
through the rosbags deserializer instead. Both give the same row (the tests check it on every
message of the recorded bags):

* commands: ``(stamp, v, w)`` with ``stamp`` the header stamp [s] (NaN for ``Twist`` and
  for a zero stamp), ``v = twist.linear.x``, ``w = twist.angular.z``;
* odometry: ``(stamp, x, y, qx, qy, qz, qw, v, w)``: header stamp, position x and y, the
  orientation quaternion and the twist's ``linear.x`` and ``angular.z``.
"""

import functools
import struct

from rosbags.interfaces import Nodetype
from rosbags.typesys import get_typestore
from rosbags.typesys import Stores

__all__ = ['row_decoder', 'ROW_WIDTH', 'message_row', 'norm_type']

TWIST = 'geometry_msgs/msg/Twist'
TWIST_STAMPED = 'geometry_msgs/msg/TwistStamped'
ODOMETRY = 'nav_msgs/msg/Odometry'
#: Numbers in the row of each message type.
ROW_WIDTH = {TWIST: 3, TWIST_STAMPED: 3, ODOMETRY: 9}

_NAN = float('nan')
_CDR_HEAD = struct.Struct('<iII')   # ROS 2 stamp sec, nanosec, frame_id length (at byte 4)
_ROS1_HEAD = struct.Struct('<III')  # ROS 1 stamp sec, nsec, frame_id length (after seq)
_U32 = struct.Struct('<I')
_POSE = struct.Struct('<7d')        # position x, y, z, orientation x, y, z, w
_TWIST = struct.Struct('<6d')       # linear x, y, z, angular x, y, z
_POSE_TO_TWIST = 7 * 8 + 36 * 8     # the pose and its covariance


def norm_type(msgtype):
    """Return a message type name in ROS 2 form (``pkg/msg/Name``)."""
    parts = msgtype.split('/')
    if len(parts) == 2:
        return f'{parts[0]}/msg/{parts[1]}'
    return msgtype


def _stamp(sec, nsec):
    return _NAN if sec == 0 and nsec == 0 else sec + nsec * 1e-9


def _cdr_twist(raw):
    tw = _TWIST.unpack_from(raw, 4)
    return _NAN, tw[0], tw[5]


def _cdr_twist_stamped(raw):
    sec, nsec, n = _CDR_HEAD.unpack_from(raw, 4)
    tw = _TWIST.unpack_from(raw, 4 + ((12 + n + 7) & ~7))
    return _stamp(sec, nsec), tw[0], tw[5]


def _cdr_odometry(raw):
    sec, nsec, n = _CDR_HEAD.unpack_from(raw, 4)
    at = (12 + n + 3) & ~3  # child_frame_id, 4-aligned (offsets count from byte 4)
    (n,) = _U32.unpack_from(raw, 4 + at)
    at = (at + 4 + n + 7) & ~7
    x, y, _, qx, qy, qz, qw = _POSE.unpack_from(raw, 4 + at)
    tw = _TWIST.unpack_from(raw, 4 + at + _POSE_TO_TWIST)
    return _stamp(sec, nsec), x, y, qx, qy, qz, qw, tw[0], tw[5]


def _ros1_twist(raw):
    tw = _TWIST.unpack_from(raw, 0)
    return _NAN, tw[0], tw[5]


def _ros1_twist_stamped(raw):
    sec, nsec, n = _ROS1_HEAD.unpack_from(raw, 4)
    tw = _TWIST.unpack_from(raw, 16 + n)
    return _stamp(sec, nsec), tw[0], tw[5]


def _ros1_odometry(raw):
    sec, nsec, n = _ROS1_HEAD.unpack_from(raw, 4)
    at = 16 + n
    (n,) = _U32.unpack_from(raw, at)
    at += 4 + n
    x, y, _, qx, qy, qz, qw = _POSE.unpack_from(raw, at)
    tw = _TWIST.unpack_from(raw, at + _POSE_TO_TWIST)
    return _stamp(sec, nsec), x, y, qx, qy, qz, qw, tw[0], tw[5]


_FAST = {
    'cdr': {TWIST: _cdr_twist, TWIST_STAMPED: _cdr_twist_stamped, ODOMETRY: _cdr_odometry},
    'ros1': {TWIST: _ros1_twist, TWIST_STAMPED: _ros1_twist_stamped, ODOMETRY: _ros1_odometry},
}


def message_row(msg, msgtype):
    """
    Return the row of a deserialized message (see the module notes).

    Parameters
    ----------
    msg : object
        A deserialized Twist, TwistStamped or Odometry message.
    msgtype : str
        Its type (ROS 2 form).

    Returns
    -------
    tuple of float
        The row.

    """
    if msgtype == TWIST:
        return _NAN, msg.linear.x, msg.angular.z
    st = msg.header.stamp
    stamp = _stamp(st.sec, st.nanosec)
    if msgtype == TWIST_STAMPED:
        return stamp, msg.twist.linear.x, msg.twist.angular.z
    pose = msg.pose.pose
    q = pose.orientation
    tw = msg.twist.twist
    return (stamp, pose.position.x, pose.position.y, q.x, q.y, q.z, q.w, tw.linear.x,
            tw.angular.z)


def _layout(store, msgtype):
    """Flatten a type into its fields in serialization order: (path, kind, description)."""
    out = []

    def walk(name, prefix):
        for field, (kind, desc) in store.fielddefs[name][1]:
            if kind == Nodetype.NAME:
                walk(desc, f'{prefix}{field}.')
            else:
                out.append((prefix + field, int(kind), repr(desc)))
    walk(msgtype, '')
    return tuple(out)


@functools.lru_cache(maxsize=None)
def _standard_layout(ros1, msgtype):
    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_JAZZY)
    return _layout(store, msgtype)


def row_decoder(store, msgtype, ros1):
    """
    Return a function from a message's serialized bytes to its row.

    Parameters
    ----------
    store : rosbags.typesys.store.Typestore
        The typestore of the connection (its stored definitions or the default one).
    msgtype : str
        The type as the connection names it: Twist, TwistStamped or Odometry.
    ros1 : bool
        ROS 1 serialization (else CDR).

    Returns
    -------
    callable
        ``decode(raw) -> tuple of float``; it raises :class:`struct.error` (or what rosbags
        raises) on a message that is too short or malformed.

    """
    kind = norm_type(msgtype)
    if ros1:
        def slow(raw):
            return message_row(store.deserialize_ros1(raw, msgtype), kind)
    else:
        def slow(raw):
            return message_row(store.deserialize_cdr(raw, msgtype), kind)
    try:
        standard = _layout(store, msgtype) == _standard_layout(ros1, kind)
    except KeyError:  # the stored definitions lack a nested type: rosbags will say so
        standard = False
    if not standard:
        return slow
    fast = _FAST['ros1' if ros1 else 'cdr'][kind]
    if ros1:
        return fast

    def cdr(raw):
        # byte 1 of the encapsulation header: 1 = little endian, 0 = big endian
        return fast(raw) if len(raw) > 1 and raw[1] == 1 else slow(raw)
    return cdr
