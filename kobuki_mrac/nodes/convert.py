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
Conversions between ROS messages and the tuples of :mod:`kobuki_mrac.core`.

Times travel as integer nanoseconds (``stamp_ns``) inside the nodes so that stamps compare
exactly; seconds (float) only go into the core. Yaw is the rotation about z (REP 103); the
quaternions built here are pure yaw rotations and :func:`quaternion_to_yaw` reads the yaw of any
quaternion.
"""

import math
from typing import NamedTuple

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, Quaternion, Twist, TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry, Path
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from kobuki_mrac.app.guard import OdomFields, stamp_valid
from kobuki_mrac.app.sync import ns_to_sec, sec_to_ns
from kobuki_mrac.core import angles

__all__ = ['OdomSample', 'yaw_to_quaternion', 'quaternion_to_yaw', 'stamp_to_ns', 'ns_to_stamp',
           'set_stamp', 'ns_to_sec', 'sec_to_ns', 'odometry_message', 'set_odometry',
           'odometry_sample', 'reference_message', 'set_reference', 'twist_message',
           'twist_stamped_message', 'twist_values', 'labelled_array', 'array_labels',
           'vector3_stamped', 'set_header', 'set_twist', 'set_twist_stamped', 'set_array_data',
           'set_vector3_stamped', 'path_message', 'joint_state_message', 'all_finite',
           'diagnostic_array', 'odometry_fields', 'odom_fields', 'OdomFields', 'StampedTwist',
           'stamped_twist', 'twist_stamped_fields']


class OdomSample(NamedTuple):
    """Planar pose and velocities of an ``Odometry`` message, stamp in nanoseconds."""

    stamp_ns: int
    x: float
    y: float
    yaw: float
    v: float
    w: float


def all_finite(*values):
    """
    Tell whether every value is a finite number.

    Returns
    -------
    bool
        False when any value is nan or +-inf.

    """
    return all(math.isfinite(v) for v in values)


def yaw_to_quaternion(yaw):
    """
    Return the quaternion of a rotation by ``yaw`` about z.

    Parameters
    ----------
    yaw : float
        [rad].

    Returns
    -------
    geometry_msgs.msg.Quaternion
        ``(0, 0, sin(yaw / 2), cos(yaw / 2))``.

    """
    x, y, z, w = angles.yaw_to_quaternion(float(yaw))
    return Quaternion(x=x, y=y, z=z, w=w)


def quaternion_to_yaw(q):
    """
    Return the yaw of a quaternion (z-y-x Euler angles).

    Parameters
    ----------
    q : geometry_msgs.msg.Quaternion
        Any quaternion (not necessarily normalised: the formula is invariant to the norm, the
        same as the bag tools use).

    Returns
    -------
    float
        Yaw in [-pi, pi] [rad].

    """
    return angles.quaternion_to_yaw(q.x, q.y, q.z, q.w)


def stamp_to_ns(stamp):
    """Return a ``builtin_interfaces/Time`` as integer nanoseconds."""
    return _ns(stamp.sec, stamp.nanosec)


def _ns(sec, nanosec):
    return int(sec) * 1_000_000_000 + int(nanosec)


def ns_to_stamp(ns):
    """Return integer nanoseconds as a ``builtin_interfaces/Time``."""
    return set_stamp(Time(), ns)


def set_stamp(stamp, ns):
    """
    Set a ``builtin_interfaces/Time`` in place to integer nanoseconds (as :func:`ns_to_stamp`).

    Returns
    -------
    builtin_interfaces.msg.Time
        ``stamp``.

    """
    ns = int(ns)
    stamp.sec = ns // 1_000_000_000
    stamp.nanosec = ns % 1_000_000_000
    return stamp


def _covariance(diag):
    cov = [0.0] * 36
    for i, d in enumerate(diag):
        cov[7 * i] = float(d)
    return cov


def odometry_message(stamp_ns, frame_id, child_frame_id, x, y, yaw, v, w,
                     pose_covariance=None, twist_covariance=None):
    """
    Build a planar ``nav_msgs/Odometry``.

    Parameters
    ----------
    stamp_ns : int
        Stamp [ns].
    frame_id, child_frame_id : str
        E.g. ``odom`` and ``base_footprint``.
    x, y, yaw, v, w : float
        Pose in ``frame_id`` and velocities in ``child_frame_id`` (REP 105).
    pose_covariance, twist_covariance : sequence of float, optional
        Diagonals (6 values each), zeros when not given.

    Returns
    -------
    nav_msgs.msg.Odometry
        The message.

    """
    return set_odometry(Odometry(), stamp_ns, frame_id, child_frame_id, x, y, yaw, v, w,
                        pose_covariance, twist_covariance)


def set_odometry(msg, stamp_ns, frame_id, child_frame_id, x, y, yaw, v, w,
                 pose_covariance=None, twist_covariance=None):
    """
    Set a planar ``nav_msgs/Odometry`` in place (as :func:`odometry_message` builds it).

    The fields :func:`odometry_message` leaves at zero are left as they are; a covariance not
    given is left as it is.

    Returns
    -------
    nav_msgs.msg.Odometry
        ``msg``.

    """
    set_header(msg.header, stamp_ns, frame_id)
    msg.child_frame_id = child_frame_id
    pose = msg.pose.pose
    pose.position.x = float(x)
    pose.position.y = float(y)
    q = pose.orientation
    q.x, q.y, q.z, q.w = angles.yaw_to_quaternion(float(yaw))
    twist = msg.twist.twist
    twist.linear.x = float(v)
    twist.angular.z = float(w)
    if pose_covariance is not None:
        msg.pose.covariance = _covariance(pose_covariance)
    if twist_covariance is not None:
        msg.twist.covariance = _covariance(twist_covariance)
    return msg


def odometry_fields(msg):
    """
    Read the fields of an ``Odometry`` message that the input checks need.

    Parameters
    ----------
    msg : nav_msgs.msg.Odometry
        The message.

    Returns
    -------
    OdomFields
        Stamp validity and value, frames, planar pose and twist, the quaternion ``(x, y, z, w)``.

    """
    st = msg.header.stamp
    p = msg.pose.pose
    q = p.orientation
    t = msg.twist.twist
    return odom_fields(st.sec, st.nanosec, msg.header.frame_id, msg.child_frame_id,
                       p.position.x, p.position.y, (q.x, q.y, q.z, q.w), t.linear.x,
                       t.angular.z)


def odom_fields(sec, nanosec, frame_id, child_frame_id, x, y, quat, v, w):
    """
    Return the :class:`OdomFields` of an ``Odometry`` message's values (:func:`odometry_fields`).

    Parameters
    ----------
    sec, nanosec : int
        The header's stamp.
    frame_id, child_frame_id : str
        The frames.
    x, y : float
        ``pose.pose.position`` x and y.
    quat : tuple of float
        ``pose.pose.orientation`` ``(x, y, z, w)``.
    v, w : float
        ``twist.twist.linear.x`` and ``twist.twist.angular.z``.

    Returns
    -------
    OdomFields
        The fields.

    """
    return OdomFields(stamp_valid(sec, nanosec), _ns(sec, nanosec), frame_id,
                      child_frame_id, x, y, angles.quaternion_to_yaw(*quat), v, w, quat)


class StampedTwist(NamedTuple):
    """What the compensator reads of a ``TwistStamped`` (``u_c``)."""

    valid_stamp: bool
    stamp_ns: int
    frame_id: str
    v: float
    w: float


def stamped_twist(sec, nanosec, frame_id, v, w):
    """Return the :class:`StampedTwist` of a TwistStamped's stamp, frame, ``(v, w)``."""
    return StampedTwist(stamp_valid(sec, nanosec), _ns(sec, nanosec), frame_id, v, w)


def twist_stamped_fields(msg):
    """
    Read a ``geometry_msgs/TwistStamped``: stamp validity and value, frame, ``(v, w)``.

    Returns
    -------
    StampedTwist
        The fields.

    """
    st = msg.header.stamp
    t = msg.twist
    return stamped_twist(st.sec, st.nanosec, msg.header.frame_id, t.linear.x, t.angular.z)


def odometry_sample(msg):
    """
    Read the planar state of an ``Odometry`` message.

    Parameters
    ----------
    msg : nav_msgs.msg.Odometry
        The message.

    Returns
    -------
    OdomSample
        Stamp [ns], ``x, y, yaw, v, w`` (may be non-finite: check with :func:`all_finite`).

    """
    p = msg.pose.pose
    t = msg.twist.twist
    return OdomSample(stamp_to_ns(msg.header.stamp), p.position.x, p.position.y,
                      quaternion_to_yaw(p.orientation), t.linear.x, t.angular.z)


def reference_message(stamp_ns, frame_id, ref, child_frame_id=''):
    """
    Build the ``trajectory/reference`` message of a reference sample.

    Parameters
    ----------
    stamp_ns : int
        When the robot should be at the pose [ns].
    frame_id : str
        Frame of the pose (``odom``).
    ref : RefSample
        The sample: pose ``q_r`` and inputs ``(v_r, w_r)``.
    child_frame_id : str
        Frame of the twist (empty: the robot's own frame).

    Returns
    -------
    nav_msgs.msg.Odometry
        Pose ``q_r``, twist ``(v_r, 0, 0, 0, 0, w_r)``.

    """
    return set_reference(Odometry(), stamp_ns, frame_id, ref, child_frame_id)


def set_reference(msg, stamp_ns, frame_id, ref, child_frame_id=''):
    """
    Set a ``trajectory/reference`` message in place (as :func:`reference_message` builds it).

    Returns
    -------
    nav_msgs.msg.Odometry
        ``msg``.

    """
    return set_odometry(msg, stamp_ns, frame_id, child_frame_id, ref.x, ref.y, ref.yaw, ref.v,
                        ref.w)


def set_header(header, stamp_ns, frame_id):
    """
    Set a ``std_msgs/Header`` in place: its stamp (as :func:`ns_to_stamp`) and frame.

    Returns
    -------
    std_msgs.msg.Header
        ``header``.

    """
    set_stamp(header.stamp, stamp_ns)
    header.frame_id = frame_id
    return header


def set_twist(msg, v, w):
    """
    Set ``linear.x = v``, ``angular.z = w`` of a ``geometry_msgs/Twist`` in place.

    The other four components are left as they are (zero in a message built by
    :func:`twist_message` and only ever set here).

    Returns
    -------
    geometry_msgs.msg.Twist
        ``msg``.

    """
    msg.linear.x = float(v)
    msg.angular.z = float(w)
    return msg


def set_twist_stamped(msg, stamp_ns, frame_id, v, w):
    """
    Set a ``geometry_msgs/TwistStamped`` in place (:func:`set_header`, :func:`set_twist`).

    A node that publishes one message object again and again (``publish`` serialises at the
    call) saves building a message per period; the message published is the same as
    :func:`twist_stamped_message` builds.

    Returns
    -------
    geometry_msgs.msg.TwistStamped
        ``msg``.

    """
    set_header(msg.header, stamp_ns, frame_id)
    set_twist(msg.twist, v, w)
    return msg


def twist_message(v, w):
    """Return a ``geometry_msgs/Twist`` with ``linear.x = v``, ``angular.z = w``."""
    return set_twist(Twist(), v, w)


def twist_stamped_message(stamp_ns, frame_id, v, w):
    """Return a ``geometry_msgs/TwistStamped`` with ``linear.x = v``, ``angular.z = w``."""
    return set_twist_stamped(TwistStamped(), stamp_ns, frame_id, v, w)


def twist_values(msg):
    """
    Read ``(v, w)`` of a Twist or TwistStamped.

    Returns
    -------
    tuple of float
        ``(linear.x, angular.z)``.

    """
    t = msg.twist if isinstance(msg, TwistStamped) else msg
    return t.linear.x, t.angular.z


def labelled_array(label, names, values):
    """
    Build a labelled ``std_msgs/Float64MultiArray``.

    The layout has one dimension whose label is ``label`` followed by the element names,
    ``'theta_hat:theta1,theta2,...'``; ``size`` and ``stride`` are the number of values.

    Parameters
    ----------
    label : str
        Name of the vector.
    names : sequence of str
        One name per element.
    values : sequence of float
        The values.

    Returns
    -------
    std_msgs.msg.Float64MultiArray
        The message.

    """
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=f'{label}:{",".join(names)}', size=len(names),
                                          stride=len(names))]
    return set_array_data(msg, values)


def set_array_data(msg, values):
    """
    Set the values of a :func:`labelled_array` message in place (its layout is kept).

    Parameters
    ----------
    msg : std_msgs.msg.Float64MultiArray
        A message built by :func:`labelled_array`.
    values : sequence of float
        As many values as the layout has names.

    Returns
    -------
    std_msgs.msg.Float64MultiArray
        ``msg``.

    Raises
    ------
    ValueError
        For a number of values other than the layout's.

    """
    vals = [float(v) for v in values]
    n = msg.layout.dim[0].size
    if len(vals) != n:
        raise ValueError(f'{n} names for {len(vals)} values')
    msg.data = vals
    return msg


def array_labels(msg):
    """
    Read the element names of a :func:`labelled_array` message.

    Returns
    -------
    tuple
        ``(label, [names])``; ``('', [])`` for an unlabelled array.

    """
    if not msg.layout.dim:
        return '', []
    label, _, names = msg.layout.dim[0].label.partition(':')
    return label, [n for n in names.split(',') if n]


def vector3_stamped(stamp_ns, frame_id, x, y, z):
    """Return a ``geometry_msgs/Vector3Stamped``."""
    return set_vector3_stamped(Vector3Stamped(), stamp_ns, frame_id, x, y, z)


def set_vector3_stamped(msg, stamp_ns, frame_id, x, y, z):
    """
    Set a ``geometry_msgs/Vector3Stamped`` in place (as :func:`vector3_stamped` builds it).

    Returns
    -------
    geometry_msgs.msg.Vector3Stamped
        ``msg``.

    """
    set_header(msg.header, stamp_ns, frame_id)
    vec = msg.vector
    vec.x = float(x)
    vec.y = float(y)
    vec.z = float(z)
    return msg


def path_message(stamp_ns, frame_id, poses):
    """
    Build a ``nav_msgs/Path``.

    Parameters
    ----------
    stamp_ns : int
        Stamp of the path [ns].
    frame_id : str
        Frame of the poses.
    poses : iterable of tuple
        ``(stamp_ns, x, y, yaw)`` per pose.

    Returns
    -------
    nav_msgs.msg.Path
        The message.

    """
    msg = Path()
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.header.frame_id = frame_id
    for t_ns, x, y, yaw in poses:
        ps = PoseStamped()
        ps.header.stamp = ns_to_stamp(t_ns)
        ps.header.frame_id = frame_id
        ps.pose.position.x = float(x)
        ps.pose.position.y = float(y)
        ps.pose.orientation = yaw_to_quaternion(float(yaw))
        msg.poses.append(ps)
    return msg


def joint_state_message(stamp_ns, names, positions, velocities):
    """Return a ``sensor_msgs/JointState`` (efforts zero, as kobuki_node)."""
    msg = JointState()
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.name = list(names)
    msg.position = [float(p) for p in positions]
    msg.velocity = [float(v) for v in velocities]
    msg.effort = [0.0] * len(msg.name)
    return msg


def _diag_value(v):
    if isinstance(v, bool):
        return 'true' if v else 'false'
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (list, tuple)):
        return '[' + ', '.join(_diag_value(x) for x in v) + ']'
    return str(v)


def diagnostic_array(stamp_ns, statuses):
    """
    Build a ``diagnostic_msgs/DiagnosticArray``.

    Parameters
    ----------
    stamp_ns : int
        Stamp [ns].
    statuses : iterable of tuple
        ``(name, level, message, hardware_id, values)`` with ``level`` a
        ``DiagnosticStatus`` level byte and ``values`` a dict (floats written with ``repr``,
        so they read back exactly).

    Returns
    -------
    diagnostic_msgs.msg.DiagnosticArray
        The message.

    """
    msg = DiagnosticArray()
    msg.header.stamp = ns_to_stamp(stamp_ns)
    for name, level, message, hardware_id, values in statuses:
        st = DiagnosticStatus(level=level, name=name, message=message, hardware_id=hardware_id)
        st.values = [KeyValue(key=str(k), value=_diag_value(v)) for k, v in values.items()]
        msg.status.append(st)
    return msg
