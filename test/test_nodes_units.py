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
Unit tests of the node helpers that need no middleware: stamp matching, conversions, parameters.

The message conversions and the parameter tables import ROS message packages, so those tests
carry the ``ros`` mark (skipped without rclpy); the stamp matching is pure Python.
"""

import math
from types import SimpleNamespace

import pytest

from kobuki_mrac.app import sync
from kobuki_mrac.core.trajectory import Lemniscate


def _grid(traj, n, period_ns=20_000_000):
    buf = sync.ReferenceBuffer(capacity=1000)
    for k in range(n):
        r = traj.sample(k * period_ns * 1e-9)
        buf.add(k * period_ns, (r.x, r.y, r.yaw, r.v, r.w))
    return buf


def test_reference_exact_sample_and_central_difference():
    traj = Lemniscate()
    buf = _grid(traj, 50)
    status, ref = buf.lookup(10 * 20_000_000)
    exact = traj.sample(0.2)
    assert status == sync.EXACT
    assert tuple(ref[1:6]) == tuple(exact[1:6])  # x, y, yaw, v, w
    # central difference over +-20 ms: O(h^2) error on a smooth trajectory
    assert ref.dv == pytest.approx(exact.dv, abs=1e-3)
    assert ref.xdd == pytest.approx(exact.xdd, abs=1e-3)
    assert ref.ydd == pytest.approx(exact.ydd, abs=1e-3)


def test_simulator_reference_is_what_the_node_derives_from_the_samples():
    """The simulator's StreamedReference gives the node's lookup, every field, at every stamp."""
    from kobuki_mrac.core.trajectory import StreamedReference
    traj = Lemniscate()
    buf = _grid(traj, 60)
    streamed = StreamedReference(traj, 0.02)
    worst = 0.0
    for k in range(59):  # the last sample has no successor: the node waits
        status, ref = buf.lookup(k * 20_000_000)
        assert status == sync.EXACT
        sim = streamed.sample(k * 0.02)
        worst = max(worst, max(abs(a - b) for a, b in zip(ref, sim)))
    # the first stamp has no predecessor: a forward difference in both
    assert streamed.sample(0.0).dv == pytest.approx(
        (traj.sample(0.02).v - traj.sample(0.0).v) / 0.02, rel=1e-12)
    # rounding only (sample times k * 20 ms via ns against k * 0.02 s): measured 1.4e-15;
    # asserted 1e-13 (the analytic dv_r the simulator used before differs by up to 8e-6)
    assert worst <= 1e-13, worst


def test_reference_interpolation_wait_stale_before():
    traj = Lemniscate()
    buf = _grid(traj, 50)
    status, ref = buf.lookup(10 * 20_000_000 + 5_000_000)
    a, b = traj.sample(0.2), traj.sample(0.22)
    assert status == sync.INTERPOLATED
    assert ref.x == pytest.approx(a.x + 0.25 * (b.x - a.x), rel=1e-12)
    assert min(a.v, b.v) <= ref.v <= max(a.v, b.v)
    # the newest sample is not after the query: wait for the next one
    assert buf.lookup(49 * 20_000_000)[0] == sync.WAIT
    assert buf.lookup(60 * 20_000_000, timeout_ns=100_000_000)[0] == sync.STALE
    assert sync.ReferenceBuffer().lookup(0) == (sync.EMPTY, None)
    status, ref = buf.lookup(-5)
    first = traj.sample(0.0)
    assert status == sync.BEFORE and (ref.x, ref.v, ref.dv) == (first.x, first.v, 0.0)


def test_reference_yaw_interpolates_along_the_short_arc():
    buf = sync.ReferenceBuffer()
    buf.add(0, (0.0, 0.0, math.pi - 0.1, 0.0, 0.0))
    buf.add(10, (0.0, 0.0, -math.pi + 0.1, 0.0, 0.0))
    _, ref = buf.lookup(5)
    assert abs(abs(ref.yaw) - math.pi) < 1e-9


def test_stamped_buffer_restarts_when_time_goes_back():
    buf = sync.StampedBuffer(capacity=3)
    for s in (10, 20, 30, 40):
        buf.add(s, s)
    assert len(buf) == 3 and buf.oldest_stamp == 20
    assert buf.get(30) == 30 and buf.get(35) is None
    assert buf.at_or_before(35) == (30, 30)
    assert buf.add(30, 'again') is False and buf.get(30) == 'again'
    assert buf.add(5, 5) is True and len(buf) == 1


@pytest.mark.ros
def test_yaw_quaternion_round_trip():
    from kobuki_mrac.nodes.convert import quaternion_to_yaw, yaw_to_quaternion
    for yaw in (-3.0, -1.0, 0.0, 0.5, 3.1):
        assert quaternion_to_yaw(yaw_to_quaternion(yaw)) == pytest.approx(yaw, abs=1e-15)


@pytest.mark.ros
def test_stamps_and_labelled_arrays():
    from kobuki_mrac.nodes.convert import (array_labels, labelled_array, ns_to_stamp,
                                           stamp_to_ns)
    for ns in (0, 1, 999_999_999, 1_000_000_000, 1_797_033_831_906_454_480):
        assert stamp_to_ns(ns_to_stamp(ns)) == ns
    msg = labelled_array('theta_hat', ['theta1', 'theta2'], [0.25, 1.0])
    assert array_labels(msg) == ('theta_hat', ['theta1', 'theta2'])
    assert list(msg.data) == [0.25, 1.0]
    with pytest.raises(ValueError):
        labelled_array('x', ['a'], [1.0, 2.0])


@pytest.mark.ros
def test_messages_set_in_place_are_the_ones_built():
    # the nodes publish one message object per publisher, its fields set again each period:
    # after any earlier values it must be, and go out as, a freshly built message
    import numpy as np
    from builtin_interfaces.msg import Time
    from geometry_msgs.msg import Twist, TwistStamped, Vector3Stamped
    from nav_msgs.msg import Odometry
    from rclpy.serialization import deserialize_message, serialize_message
    from std_msgs.msg import Header

    from kobuki_mrac.nodes import convert as c
    names = ('a', 'b', 'c')
    reused = {'stamp': Time(), 'header': Header(), 'twist': Twist(), 'stamped': TwistStamped(),
              'vector': Vector3Stamped(), 'odom': Odometry(), 'ref': Odometry(),
              'array': c.labelled_array('x', names, [0.0] * 3)}
    cov = ([0.1, 0.2, 1e6, 1e6, 1e6, 0.3], [0.4, 1e6, 1e6, 1e6, 1e6, 0.5])
    cases = [(1_797_033_831_906_454_480, 'base_footprint', 0.25, -1.5, 3.0),
             (999_999_999, 'b', np.float64(-0.7), np.float64(2.5), np.float64(-3.1)),
             (0, '', 0.0, -0.0, 1e-300)]
    for ns, frame, a, b, yaw in cases:
        ref = SimpleNamespace(x=a, y=b, yaw=yaw, v=b, w=a)  # what a RefSample has
        pairs = [
            (c.set_stamp(reused['stamp'], ns), c.ns_to_stamp(ns)),
            (c.set_header(reused['header'], ns, frame),
             Header(stamp=c.ns_to_stamp(ns), frame_id=frame)),
            (c.set_twist(reused['twist'], a, b), c.twist_message(a, b)),
            (c.set_twist_stamped(reused['stamped'], ns, frame, a, b),
             c.twist_stamped_message(ns, frame, a, b)),
            (c.set_vector3_stamped(reused['vector'], ns, frame, a, b, yaw),
             c.vector3_stamped(ns, frame, a, b, yaw)),
            (c.set_odometry(reused['odom'], ns, 'odom', frame, a, b, yaw, b, a, *cov),
             c.odometry_message(ns, 'odom', frame, a, b, yaw, b, a, *cov)),
            (c.set_reference(reused['ref'], ns, 'odom', ref),
             c.reference_message(ns, 'odom', ref)),
            (c.set_array_data(reused['array'], (a, b, yaw)),
             c.labelled_array('x', names, (a, b, yaw)))]
        for got, built in pairs:  # repr: every field, floats exactly (-0.0, nan), types
            assert repr(got) == repr(built)
            # and so on the wire (bytes compared through rclpy: the CDR padding is not set)
            back = deserialize_message(serialize_message(got), type(built))
            assert repr(back) == repr(deserialize_message(serialize_message(built), type(built)))
    with pytest.raises(ValueError, match='3 names for 2 values'):
        c.set_array_data(reused['array'], [1.0, 2.0])


@pytest.mark.ros
def test_serialized_odometry_and_commands_read_as_the_messages():
    # the nodes subscribe raw and read the CDR bytes (cdr.py): every field as rclpy's message
    # gives it, the odd cases (non-ASCII frames, other encodings, short buffers) through rclpy
    from geometry_msgs.msg import TwistStamped
    from rclpy.serialization import serialize_message

    from kobuki_mrac.nodes import cdr
    from kobuki_mrac.nodes import convert as c
    nan, inf = float('nan'), float('inf')
    frames = ['odom', '', 'base_footprint', 'x' * 301, 'od\u00f6m']
    values = [(0.25, -1.5, 3.0, 0.1, -0.2), (nan, inf, -1.0, -0.0, 1e300),
              (-5e-324, 2.0, -3.1, nan, 0.0)]
    stamps = [(1_797_033_831, 906_454_480), (0, 0), (-1, 5), (3, 1_000_000_000),
              (2_147_483_647, 4_294_967_295)]
    odom, twist, bare = cdr.odometry_reader(), cdr.stamped_twist_reader(), cdr.twist_reader()
    n = n_odd = 0
    for i, frame in enumerate(frames):
        for j, (x, y, yaw, v, w) in enumerate(values):
            for k, (sec, nanosec) in enumerate(stamps):
                child = frames[(i + j + k) % len(frames)]
                m = c.odometry_message(0, frame, child, x, y, yaw, v, w,
                                       [0.1 * k] * 6, [0.2 * j] * 6)
                m.header.stamp.sec, m.header.stamp.nanosec = sec, nanosec
                m.pose.pose.orientation.x = (0.0, nan, -inf)[j]  # not a pure yaw, not unit
                m.pose.pose.position.z = m.twist.twist.linear.y = 7.0  # not read
                u = c.twist_stamped_message(0, frame, v, w)
                u.header.stamp.sec, u.header.stamp.nanosec = sec, nanosec
                assert repr(odom(serialize_message(m))) == repr(c.odometry_fields(m))
                assert repr(twist(serialize_message(u))) == repr(c.twist_stamped_fields(u))
                assert repr(bare(serialize_message(u.twist))) == repr(c.twist_values(u.twist))
                n += 1
                n_odd += not (frame.isascii() and child.isascii())
    # the direct reading is the one used for ASCII frames; rclpy only for the others
    assert odom.deserialized == n_odd and 0 < n_odd < n
    assert twist.deserialized == len(values) * len(stamps)
    assert bare.deserialized == 0
    data = serialize_message(c.odometry_message(5, 'odom', 'base', 1.0, 2.0, 0.5, 0.1, 0.2))
    assert cdr.odometry_fields_cdr(data) == c.odometry_fields(
        c.odometry_message(5, 'odom', 'base', 1.0, 2.0, 0.5, 0.1, 0.2))
    for bad in (b'\x00\x00' + data[2:], data[:-1], data[:40], b''):  # big endian, short
        assert cdr.odometry_fields_cdr(bad) is None
    # a NUL inside a string (no ROS writer sends one): rclpy's reading, up to the NUL
    nul = data.replace(b'odom\x00', b'o\x00om\x00')
    assert nul != data and cdr.odometry_fields_cdr(nul) is None
    assert odom(nul).frame_id == 'o'
    data = serialize_message(TwistStamped())
    assert cdr.stamped_twist_fields_cdr(b'\x00\x07' + data[2:]) is None  # XCDR2
    assert cdr.stamped_twist_fields_cdr(data[:-1]) is None
    data = serialize_message(c.twist_message(0.5, -0.25))
    assert cdr.twist_values_cdr(data) == (0.5, -0.25)
    assert cdr.twist_values_cdr(data[:-1]) is None
    assert cdr.twist_values_cdr(b'\x00\x00' + data[2:]) is None


@pytest.mark.ros
def test_serialized_vectors_and_arrays_read_as_the_messages():
    # the trace recorder subscribes raw: the tracking error and the arrays as rclpy's message
    # gives them, other encodings and short buffers through rclpy
    import struct

    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    from kobuki_mrac.nodes import cdr
    from kobuki_mrac.nodes import convert as c
    nan, inf = float('nan'), float('inf')
    frames = ['map', '', 'x' * 301, 'm\u00e4p']
    stamps = [(1_797_033_831, 906_454_480), (0, 0), (-1, 5), (2_147_483_647, 4_294_967_295)]
    vectors = [(0.25, -1.5, 3.0), (nan, inf, -0.0), (-5e-324, 1e300, -inf)]
    vec, arr = cdr.vector3_stamped_reader(), cdr.array_reader()
    n_odd = 0
    for frame in frames:
        for sec, nanosec in stamps:
            for xyz in vectors:
                m = c.vector3_stamped(0, frame, *xyz)
                m.header.stamp.sec, m.header.stamp.nanosec = sec, nanosec
                assert repr(vec(serialize_message(m))) == repr(cdr.vector3_stamped_values(m))
                assert repr(vec(m)) == repr(cdr.vector3_stamped_values(m))  # a direct call
                n_odd += not frame.isascii()
    assert vec.deserialized == n_odd > 0
    labels = ['', 'theta_hat:a,b,c', 'x' * 301, 'th\u00eata']
    for i, label in enumerate(labels):
        for values in ([], [1.5], [nan, -inf, 0.1, -0.0, 5e-324], [0.1 * k for k in range(15)]):
            m = c.labelled_array(label, [f'n{k}' for k in range(len(values))], values)
            m.layout.data_offset = i
            for extra in range(i):  # more dimensions, odd lengths (the alignment)
                m.layout.dim.append(MultiArrayDimension(label='d' * extra, size=extra,
                                                        stride=7))
            got = arr(serialize_message(m))
            assert repr(got) == repr(cdr.array_data(m)) == repr(tuple(values))
            assert repr(arr(m)) == repr(got)
    assert arr.deserialized == 0  # the labels are stepped over, never decoded
    data = serialize_message(Float64MultiArray(data=[1.0, 2.0]))
    assert cdr.array_data_cdr(data) == (1.0, 2.0)
    for bad in (b'\x00\x00' + data[2:], data[:-1], data[:8], b''):  # big endian, short
        assert cdr.array_data_cdr(bad) is None
    big = b'\x00\x00\x00\x00' + struct.pack('>III4x2d', 0, 0, 2, 1.0, 2.0)  # big endian
    assert cdr.array_data_cdr(big) is None
    assert arr(big) == (1.0, 2.0) and arr.deserialized == 1
    data = serialize_message(c.vector3_stamped(5, 'map', 1.0, 2.0, 3.0))
    assert cdr.vector3_stamped_values_cdr(data) == (5, 1.0, 2.0, 3.0)
    for bad in (b'\x00\x07' + data[2:], data[:-1], data[:12], b''):  # XCDR2, short
        assert cdr.vector3_stamped_values_cdr(bad) is None


@pytest.mark.ros
def test_writers_pack_the_messages_the_nodes_set():
    # the nodes publish the serialized bytes (cdr.CdrWriter): the length rclpy serializes and
    # the same message read back, every value; what is not packed goes out as the message
    from geometry_msgs.msg import Twist, TwistStamped, Vector3Stamped
    from rclpy.serialization import deserialize_message, serialize_message
    from std_msgs.msg import Float64MultiArray

    from kobuki_mrac.nodes import cdr
    from kobuki_mrac.nodes import convert as c
    nan, inf = float('nan'), float('inf')
    stamps = [1_797_033_831_906_454_480, 0, 20_000_000, -1, 2_147_483_647_999_999_999]
    values = [(0.25, -1.5, 3.0), (nan, inf, -0.0), (-5e-324, 1e300, -inf), (1, 2, 3)]
    writers = (cdr.twist_stamped_writer(), cdr.vector3_stamped_writer(), cdr.twist_writer())
    assert all(w.raw for w in writers)
    stamped, vector, bare = writers

    def same(data, msg):
        assert data.__class__ is bytes
        assert len(data) == len(serialize_message(msg))
        assert repr(deserialize_message(data, type(msg))) == repr(msg)

    for frame in ('base_footprint', '', 'a', 'ab', 'abc', 'abcd', 'x' * 301):
        for ns in stamps:
            for x, y, z in values:
                same(stamped(ns, frame, x, z), c.twist_stamped_message(ns, frame, x, z))
                same(vector(ns, frame, x, y, z), c.vector3_stamped(ns, frame, x, y, z))
    for x, _, z in values:
        same(bare(x, z), c.twist_message(x, z))
    assert stamped.fallbacks == vector.fallbacks == bare.fallbacks == 0
    for frame in ('m\u00e4p', 'a\x00b'):  # not plain ASCII: the message, set as before
        m = stamped(5, frame, 1.0, 2.0)
        assert isinstance(m, TwistStamped) and m == c.twist_stamped_message(5, frame, 1.0, 2.0)
        m = vector(5, frame, 1.0, 2.0, 3.0)
        assert isinstance(m, Vector3Stamped) and m == c.vector3_stamped(5, frame, 1.0, 2.0, 3.0)
    assert stamped.fallbacks == vector.fallbacks == 2
    far = stamped(2 ** 31 * 1_000_000_000, 'odom', 0.0, 0.0)  # beyond int32 seconds
    assert isinstance(far, TwistStamped) and far.header.stamp.sec == 2 ** 31  # as it was
    assert isinstance(bare('1.5', 0.0), Twist)  # what struct does not pack, as the message did
    for label, names in (('theta_hat', [f'theta{k}' for k in range(1, 7)]),
                         ('status', ['saturated', 'adapting', 'frozen', 'excitation_v',
                                     'excitation_w']), ('x', ['a']), ('e', []), ('ab', ['c'] * 3)):
        arr = cdr.array_writer(label, names)
        assert arr.raw
        for vals in ([0.5 * k for k in range(len(names))], [nan] * len(names),
                     [-0.0, inf, 5e-324, 1.0, 2.0, 3.0, 4.0, 5.0][:len(names)]):
            same(arr(vals), c.labelled_array(label, names, vals))
        with pytest.raises(ValueError):  # as set_array_data
            arr([0.0] * (len(names) + 1))
    assert isinstance(cdr.array_writer('x', ['a'])(['2']), Float64MultiArray)


@pytest.mark.ros
def test_odometry_and_clock_writers_pack_the_messages_the_nodes_set():
    # the fake base's odom, ground truth and /clock and the generator's reference go out as
    # packed bytes: the length rclpy serializes and the same message read back, every value
    from nav_msgs.msg import Odometry
    from rclpy.serialization import deserialize_message, serialize_message
    from rosgraph_msgs.msg import Clock

    from kobuki_mrac.nodes import cdr
    from kobuki_mrac.nodes import convert as c
    nan, inf = float('nan'), float('inf')
    stamps = [1_797_033_831_906_454_480, 0, 20_000_000, -1, 2_147_483_647_999_999_999]
    values = [(0.25, -1.5, 3.0, 0.1, -0.2), (nan, inf, -0.0, -inf, 1e300),
              (-5e-324, 2.0, -3.1, nan, 0.0), (1, 2, 3, 4, 5)]
    covariances = [None, (0.001, 0.001, 1e6, 1e6, 1e6, 0.05), (-0.0, nan, inf, 1, 2, 3),
                   (0.0, nan, inf, 1, 2, 3), [1e-9] * 6]
    odom, clock = cdr.odometry_writer(), cdr.clock_writer()
    assert odom.raw and clock.raw

    def same(data, msg):
        assert data.__class__ is bytes
        assert len(data) == len(serialize_message(msg))
        assert repr(deserialize_message(data, type(msg))) == repr(msg)

    frames = ['odom', '', 'a', 'ab', 'abc', 'abcd', 'base_footprint', 'x' * 301]
    n = 0
    for i, frame in enumerate(frames):
        for j, child in enumerate(frames):
            for k, ns in enumerate(stamps):
                x, y, yaw, v, w = values[(i + j + k) % len(values)]
                # the covariances change from one message to the next (the kept bytes follow)
                pose = covariances[(i + k) % len(covariances)]
                twist = covariances[(j + 2 * k) % len(covariances)]
                same(odom(ns, frame, child, x, y, yaw, v, w, pose, twist),
                     c.odometry_message(ns, frame, child, x, y, yaw, v, w, pose, twist))
                n += 1
    assert n > 300 and odom.fallbacks == 0
    ref = c.OdomSample(0, 1.0, -2.0, 0.5, 0.3, -0.1)  # the generator's: no child frame
    same(odom(5, 'odom', '', ref.x, ref.y, ref.yaw, ref.v, ref.w),
         c.reference_message(5, 'odom', ref))
    for ns in stamps:
        same(clock(ns), Clock(clock=c.ns_to_stamp(ns)))
    assert clock.fallbacks == 0
    # not plain ASCII, beyond int32 seconds, not packed by struct: the message, set as before
    for frame, child in (('m\u00e4p', 'base'), ('odom', 'a\x00b')):
        m = odom(5, frame, child, 1.0, 2.0, 0.5, 0.1, 0.2, covariances[1])
        assert isinstance(m, Odometry)
        assert m == c.odometry_message(5, frame, child, 1.0, 2.0, 0.5, 0.1, 0.2,
                                       covariances[1], [0.0] * 6)
    far = odom(2 ** 31 * 1_000_000_000, 'odom', 'base', 0.0, 0.0, 0.0, 0.0, 0.0)
    assert isinstance(far, Odometry) and far.header.stamp.sec == 2 ** 31
    assert isinstance(odom(5, 'odom', 'base', '1.5', 0.0, 0.0, 0.0, 0.0), Odometry)
    assert odom.fallbacks == 4
    far = clock(2 ** 31 * 1_000_000_000)
    assert isinstance(far, Clock) and far.clock.sec == 2 ** 31 and clock.fallbacks == 1


def test_timeline_pause_resume_is_continuous():
    from kobuki_mrac.app.schedule import Timeline
    period = 20_000_000
    tl = Timeline(0, -1.0, True, period)
    assert tl.tau(50 * period) == -1.0 + 50 * 0.02
    tl.set_running(False, 100 * period)
    assert tl.tau(150 * period) == pytest.approx(1.0)
    tl.set_running(True, 200 * period)
    assert tl.tau(200 * period) == pytest.approx(1.0)
    assert tl.tau(210 * period) == pytest.approx(1.2)


def _values(specs, scenario_values):
    vals = {s.name: s.default for s in specs}
    vals.update({k: v for k, v in scenario_values.items() if k in vals})
    return vals


@pytest.mark.ros
def test_parameter_builders_follow_the_scenario_and_reject_bad_values():
    from kobuki_mrac.core.base import BaseEffects
    from kobuki_mrac.core.scenarios import get_scenario
    from kobuki_mrac.nodes import params
    from kobuki_mrac.presets import scenario_parameters
    p = scenario_parameters(get_scenario('paper-circle'))
    kind = p['trajectory_generator']['trajectory']
    vals = _values(params.trajectory_specs(kind), p['trajectory_generator'])
    vals['trajectory'] = kind
    cfg = params.build_trajectory(vals)
    assert cfg.kind == 'circle' and cfg.trajectory.radius == 2.0
    vals = _values(params.mrac_specs(), p['mrac_compensator'])
    cfg = params.build_mrac(vals)
    assert math.isinf(cfg.limits.v_max)  # the paper's scenario runs without limits
    assert cfg.gains.b_m_eff == cfg.gains.a_m  # [0, 0] means b_m = a_m
    vals['mrac.a_m'] = [20.0, -1.0]
    with pytest.raises(ValueError, match='a_m'):
        params.build_mrac(vals)
    p = scenario_parameters(get_scenario('kobuki-payload'), effects=BaseEffects.kobuki())
    vals = _values(params.fake_specs(), p['fake_kobuki'])
    cfg = params.build_fake(vals)
    assert len(cfg.schedule) == 1 and cfg.effects.encoders and cfg.effects.command_delay == 1
    vals['theta'] = [0.25, 0.25, 0.0, -1.0, 0.0, 1.0]
    with pytest.raises(ValueError, match='theta4'):
        params.build_fake(vals)
    p = scenario_parameters(get_scenario('paper-disturbance'))
    cfg = params.build_fake(_values(params.fake_specs(), p['fake_kobuki']))
    steps = sorted((d.t, d.dv, d.dw) for d in cfg.disturbances)
    assert steps == [(10.0, 0.0, 0.5), (15.0, 0.5, 0.0)]


def test_node_defaults_are_safe_on_a_turtlebot2():
    """Without a parameter file: the Kobuki limits, the nominal model, one lap after 5 s."""
    from kobuki_mrac.core.model import KobukiLimits, theta_set
    from kobuki_mrac.core.mrac import MracGains
    from kobuki_mrac.core.rls import RlsGains
    from kobuki_mrac.nodes import params
    lim = KobukiLimits()
    for specs in (params.kinematic_specs(), params.mrac_specs(), params.fake_specs()):
        vals = {s.name: s.default for s in specs}
        assert params.build_limits(vals) == lim
        assert 'scenario' not in vals
    comp = params.build_mrac({s.name: s.default for s in params.mrac_specs()})
    assert comp.theta0 == theta_set('kobuki_nominal')
    # one source of truth: the node defaults are the core's dataclass defaults
    assert comp.gains == MracGains() and comp.rls == RlsGains()
    gen = {s.name: s.default for s in params.trajectory_specs(params.DEFAULT_TRAJECTORY)}
    assert gen['laps'] == 1 and gen['start_delay'] >= 5.0
    traj = params.build_trajectory({**gen, 'trajectory': params.DEFAULT_TRAJECTORY}).trajectory
    r = [traj.sample(0.01 * k) for k in range(2001)]
    assert max(abs(s.v) for s in r) <= lim.v_max and max(abs(s.w) for s in r) <= lim.w_max


def _documented_settings():
    from kobuki_mrac.app.guard import GuardConfig
    from kobuki_mrac.app.supervisor import SupervisorParams
    from kobuki_mrac.core.model import KobukiLimits
    from kobuki_mrac.core.mrac import MracGains
    from kobuki_mrac.core.rls import RlsGains
    return (('mrac', MracGains), ('rls', RlsGains), ('supervisor', SupervisorParams),
            ('limits', KobukiLimits), ('input', GuardConfig))


def test_every_settings_field_is_documented_and_a_node_parameter():
    """A new field of the gains, limits, supervisor, input checks: a parameter, documented once."""
    import dataclasses

    from kobuki_mrac.core.fields import field_doc
    from kobuki_mrac.nodes import params
    specs = {s.name: s for s in params.mrac_specs()}
    kinematic = {s.name for s in params.kinematic_specs()}
    fake = {s.name for s in params.fake_specs()}
    for prefix, cls in _documented_settings():
        for f in dataclasses.fields(cls):
            doc = field_doc(f)  # raises on a field made without documented()
            spec = specs[f'{prefix}.{f.name}']  # KeyError: a field without a parameter
            assert (spec.description, spec.lo, spec.hi) == (doc.description, doc.lo, doc.hi)
            assert doc.unit is None or f'[{doc.unit}]' in doc.description
            assert (doc.lo is None) == (doc.hi is None), f.name
            if not isinstance(getattr(cls(), f.name), (bool, str)):
                # every number has a range: a descriptor (scalar) or the element check (array)
                assert doc.lo is not None or prefix == 'limits', f.name
        if prefix in ('limits', 'input'):
            assert {f'{prefix}.{f.name}' for f in dataclasses.fields(cls)} <= kinematic
        if prefix == 'limits':
            assert {f'limits.{f.name}' for f in dataclasses.fields(cls)} <= fake
    # and the other way: every parameter of these namespaces is a field (input.suspect_hold is
    # the compensator's own)
    names = {f'{p}.{f.name}' for p, cls in _documented_settings() for f in dataclasses.fields(cls)}
    prefixes = {p for p, _ in _documented_settings()}
    assert {n for n in specs if n.split('.')[0] in prefixes} == names | {'input.suspect_hold'}


def test_an_undocumented_field_fails_to_become_a_parameter():
    import dataclasses

    from kobuki_mrac.core.fields import documented
    from kobuki_mrac.nodes.parameters import dataclass_specs

    @dataclasses.dataclass(frozen=True)
    class Gains:
        k: float = documented(1.0, 'A gain [1/s].', unit='1/s', lo=0.0, hi=10.0)
        new: float = 2.0

    with pytest.raises(ValueError, match='new has no documentation'):
        dataclass_specs('g', Gains())
    with pytest.raises(ValueError, match=r'unit \[m\] is not in the description'):
        documented(1.0, 'A length.', unit='m')

    @dataclasses.dataclass(frozen=True)
    class Documented:
        k: float = documented(1.0, 'A gain [1/s].', unit='1/s', lo=0.0, hi=10.0)
        v: tuple = documented((1, 2), 'Two speeds [m/s].', unit='m/s', lo=0.0, hi=5.0)

    assert dataclass_specs('g', Documented(v=(3, 4)), read_only=True) == [
        ('g.k', 1.0, 'A gain [1/s].', True, 0.0, 10.0, None, None),
        ('g.v', [3.0, 4.0], 'Two speeds [m/s].', True, 0.0, 5.0, None, None)]


def test_rate_check_says_when_odometry_disagrees_with_the_period():
    from kobuki_mrac.app.sync import RateCheck
    rc = RateCheck(20_000_000, window=25)
    for k in range(25):
        rc.add(k * 20_000_000)
    assert rc.measured_ns is None  # 24 differences
    rc.add(25 * 20_000_000)
    assert rc.measured_ns == 20_000_000 and not rc.disagrees
    rc = RateCheck(20_000_000, window=25)
    for k in range(40):
        rc.add(k * 10_000_000 + (k % 3) * 100_000)  # 100 Hz with jitter
    assert rc.disagrees and '50.0 Hz' in rc.describe() and ' ms (99' in rc.describe()


def test_file_parameters_follow_rcl_node_name_matching():
    from kobuki_mrac.presets import file_parameters
    data = {'/**': {'ros__parameters': {'use_sim_time': True, 'rls': {'delay_steps': 1}}},
            'mrac_compensator': {'ros__parameters': {'mode': 'fixed'}},
            '/robot/kinematic_controller': {'ros__parameters': {'controller': 'dfl'}},
            '/**/fake_kobuki': {'ros__parameters': {'seed': 3}},
            'trajectory_*': {'ros__parameters': {'laps': 2}}}
    assert file_parameters(data, 'mrac_compensator') == {
        'use_sim_time': True, 'rls.delay_steps': 1, 'mode': 'fixed'}
    assert 'controller' not in file_parameters(data, 'kinematic_controller')
    assert file_parameters(data, 'kinematic_controller', '/robot')['controller'] == 'dfl'
    assert file_parameters(data, 'fake_kobuki', '/a/b')['seed'] == 3
    assert file_parameters(data, 'trajectory_generator')['laps'] == 2
    with pytest.raises(ValueError, match='ros__parameters'):
        file_parameters({'mrac_compensator': {'mode': 'fixed'}}, 'mrac_compensator')
