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
Write rosbag2 bags (MCAP storage, metadata version 9) with ``rosbags``.

The layout is the one ``ros2 bag record -s mcap -o <name>`` makes in Jazzy: a folder ``<name>``
holding ``metadata.yaml`` and ``<name>_0.mcap``, with the message definitions stored in the MCAP
schema records and the RIHS01 type hashes in the metadata. rosbags' writer names the storage
file after its folder, so :class:`BagRecorder` writes into ``<parent>/.<name>.partial-XXXX/
<name>_0/`` and, on a clean close, renames that folder to ``<parent>/<name>``; after a failure
the partial folder is removed and nothing is left behind.

Messages are the Python message classes of a rosbags typestore (ROS 2 Jazzy by default); the
``make_*`` helpers build the ones this package records from numbers.
"""

import functools
import math
import os
from pathlib import Path
import shutil
import tempfile

import numpy as np
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer
from rosbags.rosbag2 import WriterError
from rosbags.serde import SerdeError
from rosbags.typesys import get_typestore
from rosbags.typesys import Stores

from kobuki_mrac.bag.errors import BagError
from kobuki_mrac.core.angles import yaw_to_quaternion

__all__ = [
    'BagRecorder', 'make_time', 'make_header', 'make_twist', 'make_twist_stamped',
    'make_quaternion', 'make_odometry', 'write_series_bag', 'default_typestore',
    'DEFAULT_T0_NS',
]

#: Wall-clock origin used by :func:`write_series_bag` for t = 0 (2023-11-14T22:13:20Z) [ns].
DEFAULT_T0_NS = 1_700_000_000 * 1_000_000_000

_CMD_TYPES = ('geometry_msgs/msg/Twist', 'geometry_msgs/msg/TwistStamped')
_NS = 1_000_000_000


@functools.lru_cache(maxsize=None)
def _store(name):
    """Return a cached typestore (read-only use)."""
    return get_typestore(name)


def default_typestore():
    """Return the (cached) ROS 2 Jazzy typestore the helpers use."""
    return _store(Stores.ROS2_JAZZY)


def _time_ns(t_ns, typestore):
    """builtin_interfaces/msg/Time from integer nanoseconds."""
    sec, nsec = divmod(int(t_ns), _NS)
    return typestore.types['builtin_interfaces/msg/Time'](sec=sec, nanosec=nsec)


def _s_to_ns(t):
    """Round seconds to integer nanoseconds."""
    t = float(t)
    if not math.isfinite(t):
        raise BagError(f'time must be finite, not {t!r}')
    return int(round(t * 1e9))


def make_time(t, typestore=None):
    """
    Build a ``builtin_interfaces/msg/Time``.

    Parameters
    ----------
    t : float
        Time [s] (rounded to the nanosecond).
    typestore : rosbags.typesys.store.Typestore, optional
        Defaults to ROS 2 Jazzy.

    Returns
    -------
    builtin_interfaces__msg__Time

    """
    return _time_ns(_s_to_ns(t), typestore or default_typestore())


def _header_ns(t_ns, frame, typestore):
    return typestore.types['std_msgs/msg/Header'](stamp=_time_ns(t_ns, typestore),
                                                  frame_id=str(frame))


def _stamp(t, stamp_ns):
    """Stamp in integer ns: ``stamp_ns`` when given, else ``t`` [s] rounded."""
    if stamp_ns is not None:
        return int(stamp_ns)
    if t is None:
        raise BagError('give a stamp: t [s] or stamp_ns [ns]')
    return _s_to_ns(t)


def make_header(t, frame='', typestore=None, *, stamp_ns=None):
    """
    Build a ``std_msgs/msg/Header``.

    Parameters
    ----------
    t : float or None
        Stamp [s] (rounded to the nanosecond).
    frame : str
        ``frame_id``.
    typestore : rosbags.typesys.store.Typestore, optional
        Defaults to ROS 2 Jazzy.
    stamp_ns : int, optional
        Exact stamp [ns]; overrides ``t`` (float seconds since the epoch carry only about
        0.2 us).

    Returns
    -------
    std_msgs__msg__Header

    """
    return _header_ns(_stamp(t, stamp_ns), frame, typestore or default_typestore())


def _vector3(ts, x=0.0, y=0.0, z=0.0):
    return ts.types['geometry_msgs/msg/Vector3'](x=float(x), y=float(y), z=float(z))


def make_twist(v, w, typestore=None):
    """
    Build a ``geometry_msgs/msg/Twist`` with ``linear.x = v`` and ``angular.z = w``.

    Parameters
    ----------
    v : float
        Linear velocity [m/s].
    w : float
        Angular velocity [rad/s].
    typestore : rosbags.typesys.store.Typestore, optional
        Defaults to ROS 2 Jazzy.

    Returns
    -------
    geometry_msgs__msg__Twist

    """
    ts = typestore or default_typestore()
    return ts.types['geometry_msgs/msg/Twist'](linear=_vector3(ts, x=v),
                                               angular=_vector3(ts, z=w))


def _twist_stamped_ns(t_ns, v, w, frame, ts):
    return ts.types['geometry_msgs/msg/TwistStamped'](header=_header_ns(t_ns, frame, ts),
                                                      twist=make_twist(v, w, ts))


def make_twist_stamped(t, v, w, frame='base_footprint', typestore=None, *, stamp_ns=None):
    """
    Build a ``geometry_msgs/msg/TwistStamped``.

    Parameters
    ----------
    t : float or None
        Header stamp [s].
    v, w : float
        Linear [m/s] and angular [rad/s] velocity.
    frame : str
        Header ``frame_id``.
    typestore : rosbags.typesys.store.Typestore, optional
        Defaults to ROS 2 Jazzy.
    stamp_ns : int, optional
        Exact header stamp [ns]; overrides ``t``.

    Returns
    -------
    geometry_msgs__msg__TwistStamped

    """
    return _twist_stamped_ns(_stamp(t, stamp_ns), v, w, frame,
                             typestore or default_typestore())


def make_quaternion(yaw, typestore=None):
    """
    Build a ``geometry_msgs/msg/Quaternion`` for a rotation by ``yaw`` about z.

    Parameters
    ----------
    yaw : float
        Heading [rad].
    typestore : rosbags.typesys.store.Typestore, optional
        Defaults to ROS 2 Jazzy.

    Returns
    -------
    geometry_msgs__msg__Quaternion

    """
    ts = typestore or default_typestore()
    x, y, z, w = yaw_to_quaternion(float(yaw))
    return ts.types['geometry_msgs/msg/Quaternion'](x=x, y=y, z=z, w=w)


def _odometry_ns(t_ns, x, y, yaw, v, w, frame, child, ts):
    pose = ts.types['geometry_msgs/msg/Pose'](
        position=ts.types['geometry_msgs/msg/Point'](x=float(x), y=float(y), z=0.0),
        orientation=make_quaternion(yaw, ts))
    return ts.types['nav_msgs/msg/Odometry'](
        header=_header_ns(t_ns, frame, ts),
        child_frame_id=str(child),
        pose=ts.types['geometry_msgs/msg/PoseWithCovariance'](
            pose=pose, covariance=np.zeros(36, dtype=np.float64)),
        twist=ts.types['geometry_msgs/msg/TwistWithCovariance'](
            twist=make_twist(v, w, ts), covariance=np.zeros(36, dtype=np.float64)),
    )


def make_odometry(t, x, y, yaw, v, w, frame='odom', child='base_footprint', typestore=None, *,
                  stamp_ns=None):
    """
    Build a planar ``nav_msgs/msg/Odometry`` (zero covariances).

    Parameters
    ----------
    t : float or None
        Header stamp [s].
    x, y : float
        Position in ``frame`` [m].
    yaw : float
        Heading [rad].
    v, w : float
        Linear [m/s] and angular [rad/s] velocity in ``child``.
    frame, child : str
        ``header.frame_id`` and ``child_frame_id``.
    typestore : rosbags.typesys.store.Typestore, optional
        Defaults to ROS 2 Jazzy.
    stamp_ns : int, optional
        Exact header stamp [ns]; overrides ``t``.

    Returns
    -------
    nav_msgs__msg__Odometry

    """
    return _odometry_ns(_stamp(t, stamp_ns), x, y, yaw, v, w, frame, child,
                        typestore or default_typestore())


def _twist_finite(msg, msgtype):
    """Say whether a Twist or TwistStamped message has only finite values."""
    tw = msg.twist if msgtype.endswith('TwistStamped') else msg
    return all(math.isfinite(getattr(vec, k)) for vec in (tw.linear, tw.angular)
               for k in 'xyz')


class BagRecorder:
    """
    Write a rosbag2 bag (MCAP, metadata version 9, definitions stored); all or nothing.

    Use as a context manager::

        with BagRecorder('run1') as rec:
            rec.add_topic('/cmd_vel', 'geometry_msgs/msg/Twist')
            rec.write('/cmd_vel', t_ns, make_twist(0.2, 0.0))

    On a clean exit the bag appears at ``path``; when the block raises, nothing is left.
    Commands (Twist, TwistStamped) with a non-finite value are refused.
    """

    def __init__(self, path, typestore=None):
        """
        Prepare a recorder; nothing is written before :meth:`start`.

        Parameters
        ----------
        path : str or os.PathLike
            The bag folder to create; it must not exist, its parent must.
        typestore : rosbags.typesys.store.Typestore, optional
            Message definitions; defaults to ROS 2 Jazzy.

        Raises
        ------
        BagError
            The target exists or its parent folder does not.

        """
        self.path = Path(path)
        self.typestore = typestore or default_typestore()
        self._check_target()
        self._tmp = None
        self._writer = None
        self._conns = {}
        self.counts = {}
        self.closed = False

    def _check_target(self):
        if self.path.exists() or self.path.is_symlink():
            raise BagError(f'bag target exists, not overwriting: {self.path}')
        if not self.path.parent.is_dir():
            raise BagError(f'bag target folder does not exist: {self.path.parent}')

    def start(self):
        """
        Create the partial folder and start the MCAP file.

        Raises
        ------
        BagError
            Already opened, or the target appeared meanwhile.

        """
        if self._writer is not None or self.closed:
            raise BagError(f'bag recorder for {self.path} was already opened')
        self._check_target()
        self._tmp = Path(tempfile.mkdtemp(prefix=f'.{self.path.name}.partial-',
                                          dir=self.path.parent))
        try:
            inner = self._tmp / f'{self.path.name}_0'
            self._writer = Writer(inner, version=9, storage_plugin=StoragePlugin.MCAP)
            self._writer.open()
        except (WriterError, OSError) as err:
            self._cleanup()
            raise BagError(f'cannot create bag {self.path}: {err}') from None
        return self

    def _require_open(self):
        if self._writer is None:
            raise BagError(f'bag recorder for {self.path} is not open')

    def add_topic(self, name, msgtype, qos=()):
        """
        Register a topic.

        Parameters
        ----------
        name : str
            Topic name; a leading slash is added when missing.
        msgtype : str
            Message type in the typestore, e.g. ``'nav_msgs/msg/Odometry'``.
        qos : sequence of rosbags.interfaces.Qos
            Offered QoS profiles to store (default none).

        Returns
        -------
        str
            The topic name as stored.

        Raises
        ------
        BagError
            Not open, unknown type, or the topic exists already.

        """
        self._require_open()
        topic = '/' + str(name).lstrip('/')
        if topic in self._conns:
            raise BagError(f'topic {topic} was already added')
        if msgtype not in self.typestore.types:
            raise BagError(f'unknown message type {msgtype!r} for topic {topic}')
        try:
            conn = self._writer.add_connection(topic, msgtype, typestore=self.typestore,
                                               offered_qos_profiles=list(qos))
        except (WriterError, KeyError, ValueError) as err:
            raise BagError(f'cannot add topic {topic}: {err}') from None
        self._conns[topic] = conn
        self.counts[topic] = 0
        return topic

    def _connection(self, topic, t_ns):
        """Return the stored name and connection of a topic, checking the log time."""
        self._require_open()
        topic = '/' + str(topic).lstrip('/')
        conn = self._conns.get(topic)
        if conn is None:
            raise BagError(f'topic {topic} was not added to the bag')
        if isinstance(t_ns, float) or not 0 <= int(t_ns) < 2**63:
            raise BagError(f'time must be integer nanoseconds in [0, 2**63), not {t_ns!r}')
        return topic, conn

    def write(self, topic, t_ns, msg):
        """
        Write one message.

        Parameters
        ----------
        topic : str
            A topic added with :meth:`add_topic` (leading slash optional).
        t_ns : int
            Receive (log) time [ns], >= 0.
        msg : object
            A message of the topic's type from the recorder's typestore.

        Raises
        ------
        BagError
            Unknown topic, bad time, wrong message type, non-finite command, or it cannot be
            serialized.

        """
        topic, conn = self._connection(topic, t_ns)
        msgtype = getattr(msg, '__msgtype__', None)
        if msgtype != conn.msgtype:
            raise BagError(f'topic {topic} takes {conn.msgtype}, not {msgtype}')
        if msgtype in _CMD_TYPES and not _twist_finite(msg, msgtype):
            raise BagError(f'refusing to write a non-finite command on {topic}')
        try:
            data = self.typestore.serialize_cdr(msg, msgtype)
            self._writer.write(conn, int(t_ns), data)
        except (SerdeError, WriterError, ValueError, TypeError, AttributeError) as err:
            raise BagError(f'cannot write a {msgtype} message on {topic}: {err}') from None
        self.counts[topic] += 1

    def write_raw(self, topic, t_ns, data):
        """
        Write one message already serialized as CDR (e.g. by ``rclpy.serialization``).

        Parameters
        ----------
        topic : str
            A topic added with :meth:`add_topic` (leading slash optional).
        t_ns : int
            Receive (log) time [ns], >= 0.
        data : bytes
            The CDR bytes, encapsulation header included.

        Raises
        ------
        BagError
            Unknown topic, bad time, or the write failed.

        """
        topic, conn = self._connection(topic, t_ns)
        try:
            self._writer.write(conn, int(t_ns), bytes(data))
        except (WriterError, ValueError, TypeError) as err:
            raise BagError(f'cannot write on {topic}: {err}') from None
        self.counts[topic] += 1

    def close(self):
        """
        Finish the bag and move it into place.

        Returns
        -------
        pathlib.Path
            The bag folder.

        Raises
        ------
        BagError
            Not open, or finishing failed (then nothing is left behind).

        """
        self._require_open()
        writer, self._writer = self._writer, None
        try:
            writer.close()
            if self.path.exists() or self.path.is_symlink():
                raise BagError(f'bag target appeared while recording, not overwriting: '
                               f'{self.path}')
            os.rename(self._tmp / f'{self.path.name}_0', self.path)
        except (WriterError, OSError) as err:
            self._cleanup()
            raise BagError(f'cannot finish bag {self.path}: {err}') from None
        except BagError:
            self._cleanup()
            raise
        self._cleanup()
        self.closed = True
        return self.path

    def abort(self):
        """Drop everything written so far (idempotent)."""
        writer, self._writer = self._writer, None
        if writer is not None:
            try:
                writer.abort()
            except (WriterError, OSError):
                pass
        self._cleanup()
        self.closed = True

    def _cleanup(self):
        if self._tmp is not None:
            shutil.rmtree(self._tmp, ignore_errors=True)
            self._tmp = None

    def __enter__(self):
        """Open the recorder."""
        if self._writer is None:
            self.start()
        return self

    def __exit__(self, exc_type, exc, tb):
        """Close on success, abort on an exception."""
        if exc_type is None:
            self.close()
        else:
            self.abort()
        return False


def _as_array(name, a, n=None):
    arr = np.asarray(a, dtype=np.float64).reshape(-1)
    if n is not None and len(arr) != n:
        raise BagError(f'{name} has {len(arr)} samples, expected {n}')
    if not np.all(np.isfinite(arr)):
        raise BagError(f'{name} has non-finite values')
    return arr


def write_series_bag(path, t, x, y, yaw, v, w, v_cmd, w_cmd, *, cmd_t=None,
                     t0_ns=DEFAULT_T0_NS, header_offset=0.0, cmd_topic='/cmd_vel',
                     odom_topic='/odom', stamped=False, frame='odom', child='base_footprint',
                     typestore=None):
    """
    Write a bag with commands (Twist) and odometry (Odometry) from arrays.

    Parameters
    ----------
    path : str or os.PathLike
        Bag folder to create (must not exist).
    t : array_like
        Odometry times [s] relative to ``t0_ns``; used as receive (log) times.
    x, y, yaw, v, w : array_like
        Odometry pose [m, m, rad] and velocities [m/s, rad/s], one per ``t``.
    v_cmd, w_cmd : array_like
        Commands, one per ``cmd_t`` (or per ``t`` when ``cmd_t`` is None).
    cmd_t : array_like, optional
        Command receive times [s] relative to ``t0_ns``; default ``t``.
    t0_ns : int
        Time origin [ns]; default :data:`DEFAULT_T0_NS` (wall clock, 2023-11-14).
    header_offset : float
        Added to the odometry header stamps against their receive times [s], to mimic a
        robot clock offset.
    cmd_topic, odom_topic : str
        Topic names.
    stamped : bool
        Write commands as TwistStamped (header stamp = receive time) instead of Twist.
    frame, child : str
        Odometry frames.
    typestore : rosbags.typesys.store.Typestore, optional
        Defaults to ROS 2 Jazzy.

    Returns
    -------
    pathlib.Path
        The bag folder.

    Raises
    ------
    BagError
        Bad arrays (length, non-finite), existing target or a write failure; no partial bag is
        left behind.

    """
    ts = typestore or default_typestore()
    t = _as_array('t', t)
    n = len(t)
    x, y, yaw, v, w = (_as_array(k, a, n) for k, a in
                       (('x', x), ('y', y), ('yaw', yaw), ('v', v), ('w', w)))
    c_t = t if cmd_t is None else _as_array('cmd_t', cmd_t)
    v_cmd = _as_array('v_cmd', v_cmd, len(c_t))
    w_cmd = _as_array('w_cmd', w_cmd, len(c_t))
    t0_ns = int(t0_ns)
    o_ns = t0_ns + np.round(t * 1e9).astype(np.int64)
    c_ns = t0_ns + np.round(c_t * 1e9).astype(np.int64)
    h_ns = o_ns + _s_to_ns(header_offset)
    if min(o_ns.min(initial=0), c_ns.min(initial=0), h_ns.min(initial=0)) < 0:
        raise BagError('times before the epoch: increase t0_ns')
    cmd_type = _CMD_TYPES[1] if stamped else _CMD_TYPES[0]
    # Messages in receive-time order, commands first at equal times.
    events = sorted([(int(c_ns[i]), 0, i) for i in range(len(c_ns))]
                    + [(int(o_ns[i]), 1, i) for i in range(n)])
    with BagRecorder(path, typestore=ts) as rec:
        ctopic = rec.add_topic(cmd_topic, cmd_type)
        otopic = rec.add_topic(odom_topic, 'nav_msgs/msg/Odometry')
        for t_ns, kind, i in events:
            if kind == 0:
                if stamped:
                    msg = _twist_stamped_ns(t_ns, v_cmd[i], w_cmd[i], child, ts)
                else:
                    msg = make_twist(v_cmd[i], w_cmd[i], ts)
                rec.write(ctopic, t_ns, msg)
            else:
                msg = _odometry_ns(int(h_ns[i]), x[i], y[i], yaw[i], v[i], w[i], frame,
                                   child, ts)
                rec.write(otopic, t_ns, msg)
    return rec.path
