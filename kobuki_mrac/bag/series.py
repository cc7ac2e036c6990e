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
The command and odometry series of a bag: read, cleaned, on one time base.

:func:`read_series` picks the command (``geometry_msgs/msg/Twist`` or ``TwistStamped``) and
odometry (``nav_msgs/msg/Odometry``) topics (:mod:`kobuki_mrac.bag.topics`), streams them into
numpy arrays (:meth:`kobuki_mrac.bag.reader.BagSource.read_rows`; the messages are not kept),
cleans them (drops non-finite messages and exact duplicates, sorts by time) and analyses the
clock of the odometry header stamps against the bag's receive times
(:mod:`kobuki_mrac.bag.clock`).

Time bases
----------
Every time in a :class:`BagSeries` is in seconds (float64, seconds since the epoch when the bag
was recorded on wall clock; the resolution is then about 0.2 us). The *alignment base* is the
bag's receive clock (the recorder's clock), because it is the only clock both topics share:

* Commands use their receive time (``cmd_t == cmd_t_recv``), also for ``TwistStamped``: the base
  acts on a command when it receives it, and the recorder receives it at about the same time;
  a command's header stamp is only when it was built.
* Odometry uses its header stamps moved onto the receive clock by the median offset,
  ``odom_t = odom_t_header - median(odom_t_header - odom_t_recv)``, when the stamps are
  consistent with the receive clock: set (non-zero), not simulation time against a wall-clock
  recorder, no drift (|slope - 1| < 1 % over the bag) and a robust spread under 0.5 s. This
  removes the transport jitter of the receive times (the stamps are the measurement times)
  while keeping a possible clock offset (the Raspberry Pi Mouse bag: +15 s) out of the
  alignment. The median offset also holds the median transport latency of odometry, so the
  shifted times are "measured, then delivered with the median latency": a delay identified from
  them includes that latency (a few ms in the bags at hand). Otherwise (e.g. the e-puck bag,
  whose stamps are Webots simulation time that runs about 2.5 % slower than the wall-clock
  receive times) odometry uses its receive times (``odom_time_base == 'receive'``) and a
  warning says so.

The raw stamps are kept in ``*_t_recv`` and ``*_t_header`` (NaN where there is no header).
"""

from dataclasses import dataclass
import math

import numpy as np

from kobuki_mrac.bag.align import CMD_TIMEOUT
from kobuki_mrac.bag.clock import clock_offset
from kobuki_mrac.bag.clock import ClockOffset
from kobuki_mrac.bag.clock import OFFSET_FLAG
from kobuki_mrac.bag.errors import BagError
from kobuki_mrac.bag.reader import ns_to_s
from kobuki_mrac.bag.reader import open_bag
from kobuki_mrac.bag.topics import CMD_NAMES
from kobuki_mrac.bag.topics import CMD_TYPES
from kobuki_mrac.bag.topics import ODOM_NAMES
from kobuki_mrac.bag.topics import ODOM_TYPES
from kobuki_mrac.bag.topics import select_topic
from kobuki_mrac.bag.topics import TopicChoice
from kobuki_mrac.core.angles import quaternion_to_yaw

__all__ = ['BagSeries', 'TopicStats', 'read_series']


@dataclass(frozen=True)
class TopicStats:
    """
    What cleaning did to one topic, and its timing.

    Attributes
    ----------
    read : int
        Messages read in the time window.
    kept : int
        Messages in the series.
    duplicates : int
        Exact duplicates dropped (same stamp and same values; the stamp is the header stamp when
        there is one, else the receive time).
    out_of_order : int
        Messages whose time was earlier than that of a message before them in the bag.
    non_finite : int
        Messages dropped for a non-finite value.
    zero_stamps : int
        Messages with a header whose stamp is zero (unset).
    rate : float
        Mean rate over the kept series [Hz].
    median_dt : float
        Median time between kept messages [s].
    max_gap : float
        Longest time between kept messages [s].

    """

    read: int
    kept: int
    duplicates: int
    out_of_order: int
    non_finite: int
    zero_stamps: int
    rate: float
    median_dt: float
    max_gap: float


@dataclass(frozen=True, eq=False)
class BagSeries:
    """
    Command and odometry series of a bag (all times in seconds, float64).

    ``cmd_t`` and ``odom_t`` are on the common alignment base (the bag's receive clock; see the
    module notes). v is ``twist.linear.x`` [m/s], w is ``twist.angular.z`` [rad/s], yaw [rad]
    comes from the odometry quaternion.

    Attributes
    ----------
    path : str
        The bag that was read.
    bag_format : str
        ``'rosbag2'`` or ``'rosbag1'``.
    storage : str
        ``'mcap'``, ``'sqlite3'`` or ``'rosbag1'``.
    version : int or None
        rosbag2 metadata version.
    definitions : str
        Where the message definitions came from: ``'stored'``, ``'default <store>'``, or both
        separated by ``' / '`` (command / odometry) when they differ.
    start_time, duration : float
        Receive time of the first message of the bag and the bag's duration [s].
    window : tuple of float
        The receive-time window read, relative to ``start_time`` [s].
    message_counts : dict
        Topic -> message count for every topic of the bag.
    cmd_topic, odom_topic : TopicChoice
        The topics read.
    cmd_t, cmd_t_recv, cmd_t_header, cmd_v, cmd_w : numpy.ndarray
        Commands: alignment time (= receive time), receive time, header stamp (NaN for Twist),
        v, w.
    odom_t, odom_t_recv, odom_t_header, odom_x, odom_y, odom_yaw, odom_v, odom_w :
        numpy.ndarray
        Odometry: alignment time, receive time, header stamp, pose and velocities.
    odom_time_base : str
        ``'header'`` (header stamps shifted by the median offset) or ``'receive'``.
    odom_clock : ClockOffset
        Odometry header stamps against receive times.
    cmd_clock : ClockOffset or None
        The same for TwistStamped commands (None for Twist).
    cmd_stats, odom_stats : TopicStats
        Cleaning counts and timing.
    warnings : tuple of str
        Everything odd that was found, one line each.

    """

    path: str
    bag_format: str
    storage: str
    version: object
    definitions: str
    start_time: float
    duration: float
    window: tuple
    message_counts: dict
    cmd_topic: TopicChoice
    odom_topic: TopicChoice
    cmd_t: np.ndarray
    cmd_t_recv: np.ndarray
    cmd_t_header: np.ndarray
    cmd_v: np.ndarray
    cmd_w: np.ndarray
    odom_t: np.ndarray
    odom_t_recv: np.ndarray
    odom_t_header: np.ndarray
    odom_x: np.ndarray
    odom_y: np.ndarray
    odom_yaw: np.ndarray
    odom_v: np.ndarray
    odom_w: np.ndarray
    odom_time_base: str
    odom_clock: ClockOffset
    cmd_clock: object
    cmd_stats: TopicStats
    odom_stats: TopicStats
    warnings: tuple

    @property
    def topics(self):
        """Return the command and odometry topic names."""
        return {'cmd': self.cmd_topic.name, 'odom': self.odom_topic.name}


def _clean(name, t_recv, t_header, values, has_header, warnings):
    """
    Find the rows to keep: finite values, first of each group of exact duplicates.

    Parameters
    ----------
    name : str
        Topic, for warnings.
    t_recv, t_header : numpy.ndarray
        Receive times and header stamps [s] (NaN = no or zero stamp), bag order.
    values : numpy.ndarray
        (n, k) values, bag order.
    has_header : bool
        The type has a header: its stamp (where set) is the stamp compared for duplicates,
        else the receive time is.
    warnings : list
        Appended to.

    Returns
    -------
    tuple
        ``(index, duplicates, non_finite)``: indices of the kept rows in bag order and the
        numbers of dropped rows.

    """
    n = len(t_recv)
    idx = np.flatnonzero(np.all(np.isfinite(values), axis=1))
    non_finite = n - len(idx)
    if non_finite:
        warnings.append(f'{name}: dropped {non_finite} message(s) with non-finite values')
    stamp = t_recv[idx]
    if has_header:
        hdr = t_header[idx]
        stamp = np.where(np.isfinite(hdr), hdr, stamp)
    key = np.column_stack([stamp, values[idx]])
    _, first = np.unique(key, axis=0, return_index=True)
    first.sort()
    duplicates = len(idx) - len(first)
    if duplicates:
        warnings.append(f'{name}: dropped {duplicates} exact duplicate message(s) '
                        f'(same stamp and values)')
    return idx[first], duplicates, non_finite


def _order(name, t, warnings):
    """Count out-of-order times (bag order) and return the stable sort order."""
    if len(t) > 1:
        running = np.maximum.accumulate(t)
        out_of_order = int(np.count_nonzero(t[1:] < running[:-1]))
    else:
        out_of_order = 0
    if out_of_order:
        warnings.append(f'{name}: {out_of_order} message(s) out of time order (sorted)')
    return np.argsort(t, kind='stable'), out_of_order


def _timing(t):
    """Rate, median dt and largest gap of a sorted time array."""
    if len(t) < 2:
        return float('nan'), float('nan'), float('nan')
    dt = np.diff(t)
    span = t[-1] - t[0]
    rate = (len(t) - 1) / span if span > 0 else float('inf')
    return float(rate), float(np.median(dt)), float(dt.max())


def read_series(path, cmd_topic=None, odom_topic=None, start=None, end=None, progress=None):
    """
    Read the command and odometry series of a bag.

    Parameters
    ----------
    path : str or os.PathLike
        A rosbag2 folder, its ``metadata.yaml``, a ``.db3`` or ``.mcap`` file, or a ROS 1
        ``.bag`` file.
    cmd_topic, odom_topic : str, optional
        Topic names (with or without the leading slash); detected when not given: commands are
        a Twist or TwistStamped topic named ``cmd_vel``, ``commands/velocity`` or
        ``mobile_base/commands/velocity`` (in that order, with or without namespace), else the
        Twist topic with most messages; odometry is an Odometry topic named ``odom``, else the
        one with most messages.
    start, end : float, optional
        Receive-time window relative to the first message of the bag [s].
    progress : callable, optional
        Called with the fraction read (0..1).

    Returns
    -------
    BagSeries
        The cleaned series, with the topics, counts, clock analysis and warnings.

    Raises
    ------
    BagError
        Missing path, not a bag, truncated or damaged bag, empty bag, no command or odometry
        topic, named topic missing or of the wrong type, no messages in the window.

    """
    with open_bag(path) as src:
        if src.message_count == 0:
            raise BagError(f'empty bag: {path} has no messages')
        warnings = list(src.notes)
        topics = src.topics
        cmd = select_topic(topics, cmd_topic, CMD_TYPES, CMD_NAMES, 'command')
        odom = select_topic(topics, odom_topic, ODOM_TYPES, ODOM_NAMES, 'odometry')
        if cmd.name == odom.name:
            raise BagError(f'command and odometry topic are the same: {cmd.name}')
        for choice in (cmd, odom):
            if len(topics[choice.name]) > 1:
                warnings.append(f'{choice.name}: has several types '
                                f'({", ".join(sorted(topics[choice.name]))}); '
                                f'reading {choice.msgtype}')

        rel0 = 0.0 if start is None else float(start)
        rel1 = src.duration if end is None else float(end)
        if not (math.isfinite(rel0) and math.isfinite(rel1)) or rel1 < rel0 or rel0 < 0:
            raise BagError(f'bad time window: start={start}, end={end} '
                           f'(seconds from the bag start, 0 <= start <= end)')
        start_ns = src.start_ns + int(round(rel0 * 1e9))
        end_ns = src.start_ns + int(round(rel1 * 1e9))

        stamped = cmd.msgtype.endswith('TwistStamped')
        rows = src.read_rows({'cmd': (cmd.name, cmd.msgtype), 'odom': (odom.name, odom.msgtype)},
                             start_ns, end_ns, progress=progress)
        definitions = {src.definitions(cmd.name), src.definitions(odom.name)}
        definitions = (definitions.pop() if len(definitions) == 1 else
                       f'{src.definitions(cmd.name)} / {src.definitions(odom.name)}')
        info = {'path': str(path), 'bag_format': src.bag_format, 'storage': src.storage,
                'version': src.version, 'definitions': definitions,
                'start_time': src.start_time, 'duration': src.duration,
                'message_counts': src.message_counts}

    (cmd_recv, cmd_rows), (od_recv, od_rows) = rows['cmd'], rows['odom']
    for choice, recv in ((cmd, cmd_recv), (odom, od_recv)):
        if not len(recv):
            raise BagError(f'no messages on {choice.name} between {rel0:g} s and {rel1:g} s '
                           f'of the bag')

    # Commands.
    c_recv = ns_to_s(cmd_recv)
    c_hdr = cmd_rows[:, 0]  # NaN for Twist
    c_vals = cmd_rows[:, 1:]
    c_zero = int(np.count_nonzero(np.isnan(c_hdr))) if stamped else 0
    idx, c_dup, c_nonfin = _clean(cmd.name, c_recv, c_hdr, c_vals, stamped, warnings)
    if len(idx) == 0:
        raise BagError(f'no usable messages on {cmd.name} (all non-finite)')
    cmd_clock = clock_offset(c_hdr[idx], c_recv[idx]) if stamped else None
    c_t = c_recv[idx]
    order, c_ooo = _order(cmd.name, c_t, warnings)
    idx = idx[order]
    cmd_t = c_recv[idx]

    # Odometry.
    o_recv = ns_to_s(od_recv)
    o_hdr = od_rows[:, 0]
    qx, qy, qz, qw = od_rows[:, 3], od_rows[:, 4], od_rows[:, 5], od_rows[:, 6]
    qnorm = qx * qx + qy * qy + qz * qz + qw * qw
    o_vals = np.column_stack([od_rows[:, 1], od_rows[:, 2], quaternion_to_yaw(qx, qy, qz, qw),
                              od_rows[:, 7], od_rows[:, 8]])
    o_zero = int(np.count_nonzero(np.isnan(o_hdr)))
    if o_zero:
        warnings.append(f'{odom.name}: {o_zero} message(s) with a zero header stamp')
    bad_q = int(np.count_nonzero(np.isfinite(qnorm) & (np.abs(qnorm - 1.0) > 1e-3)))
    if bad_q:
        warnings.append(f'{odom.name}: {bad_q} orientation quaternion(s) not normalised '
                        f'(yaw computed anyway)')
    jdx, o_dup, o_nonfin = _clean(odom.name, o_recv, o_hdr, o_vals, True, warnings)
    if len(jdx) == 0:
        raise BagError(f'no usable messages on {odom.name} (all non-finite)')
    clock = clock_offset(o_hdr[jdx], o_recv[jdx])
    use_header = clock.consistent and clock.n == len(jdx)
    if use_header:
        o_t = o_hdr[jdx] - clock.median
        base = 'header'
    else:
        o_t = o_recv[jdx]
        base = 'receive'
    if clock.sim_time:
        warnings.append(f'{odom.name}: header stamps look like simulation time (first '
                        f'{clock.header_start:.3f} s) while receive times are wall clock '
                        f'(first {clock.receive_start:.3f} s); odometry uses receive times')
    elif clock.n and abs(clock.median) > OFFSET_FLAG:
        warnings.append(f'{odom.name}: clock offset: header stamps are {clock.median:+.3f} s '
                        f'from receive times (spread {clock.spread:.3f} s); '
                        + ('shifted onto the receive clock' if use_header
                           else 'odometry uses receive times'))
    if clock.n and not clock.sim_time and not clock.consistent:
        warnings.append(f'{odom.name}: header stamps inconsistent with receive times (drift '
                        f'{clock.drift:+.4f} s/s, spread {clock.spread:.3f} s); odometry uses '
                        f'receive times')
    order, o_ooo = _order(odom.name, o_t, warnings)
    jdx = jdx[order]
    o_t = o_t[order]

    c_rate, c_mdt, c_gap = _timing(cmd_t)
    o_rate, o_mdt, o_gap = _timing(o_t)
    if math.isfinite(c_gap) and c_gap > CMD_TIMEOUT:
        n_gaps = int(np.count_nonzero(np.diff(cmd_t) > CMD_TIMEOUT))
        warnings.append(f'{cmd.name}: {n_gaps} gap(s) longer than the {CMD_TIMEOUT} s command '
                        f'timeout (longest {c_gap:.3f} s)')
    cmd_stats = TopicStats(len(c_recv), len(idx), c_dup, c_ooo, c_nonfin, c_zero,
                           c_rate, c_mdt, c_gap)
    odom_stats = TopicStats(len(o_recv), len(jdx), o_dup, o_ooo, o_nonfin, o_zero,
                            o_rate, o_mdt, o_gap)
    return BagSeries(
        **info,
        window=(rel0, rel1),
        cmd_topic=cmd, odom_topic=odom,
        cmd_t=cmd_t, cmd_t_recv=c_recv[idx], cmd_t_header=c_hdr[idx],
        cmd_v=c_vals[idx, 0], cmd_w=c_vals[idx, 1],
        odom_t=o_t, odom_t_recv=o_recv[jdx], odom_t_header=o_hdr[jdx],
        odom_x=o_vals[jdx, 0], odom_y=o_vals[jdx, 1], odom_yaw=o_vals[jdx, 2],
        odom_v=o_vals[jdx, 3], odom_w=o_vals[jdx, 4],
        odom_time_base=base, odom_clock=clock, cmd_clock=cmd_clock,
        cmd_stats=cmd_stats, odom_stats=odom_stats, warnings=tuple(warnings),
    )
