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
The chain's trace recorder: its compact store and how it pairs the topics into rows.

The column log (:mod:`kobuki_mrac.app.columns`) gives back the floats it was given, bit for
bit, and holds at most one block in memory. The recorder's rules are checked on messages fed to
its callbacks (no spinning): a row per odometry stamp with every column in, the last copy of a
stamp counting, the arrays paired by order with the reference model, ``cmd_vel`` by stamp or by
order, an array of the wrong length refused when a row needs it. The trace of a lockstep
bringup is compared byte for byte with the one the recorder wrote before it became compact
(``test_bringup.py``).
"""

import os
import tracemalloc

import numpy as np
import pytest

from kobuki_mrac.app.columns import ColumnLog


def test_column_log_gives_back_every_row_bit_for_bit():
    rng = np.random.default_rng(3)
    values = rng.standard_normal((1000, 3)) * 10.0 ** rng.integers(-300, 300, (1000, 3))
    values[5] = (np.nan, np.inf, -0.0)
    stamps = rng.integers(-2**62, 2**62, 1000)
    for block in (1, 7, 1000, 4096):
        log = ColumnLog(3, block_rows=block)
        for s, v in zip(stamps.tolist(), values.tolist()):
            log.append(s, v)
        got_s, got_v = log.arrays()
        assert len(log) == 1000
        assert got_s.dtype == np.int64 and got_v.dtype == np.float64
        assert got_s.tobytes() == stamps.tobytes()
        assert got_v.tobytes() == values.tobytes()
        log.append(1, (1.0, 2.0, 3.0))  # reading does not end the log
        assert len(log) == 1001 and log.arrays()[1][-1].tolist() == [1.0, 2.0, 3.0]
        log.close()
        assert len(log) == 0


def test_column_log_refuses_a_row_of_the_wrong_width():
    log = ColumnLog(2)
    with pytest.raises(ValueError, match='2 values'):
        log.append(0, (1.0, 2.0, 3.0))
    assert len(log) == 0
    with pytest.raises(ValueError):
        ColumnLog(0)


def test_column_log_memory_stays_flat():
    """
    Python's heap grows by about one block, however many rows.

    Measured (tracemalloc peak): 98 kB over 200000 rows of 5 values with 1024-row blocks, 9.9 MB
    with the rows kept in memory (compact arrays); asserted under 150 kB (a 2x regression
    fails).
    """
    log = ColumnLog(5, block_rows=1024)
    row = (0.1, 0.2, 0.3, 0.4, 0.5)
    tracemalloc.start()
    try:
        base = tracemalloc.get_traced_memory()[0]
        for k in range(200_000):
            log.append(k, row)
        grown = tracemalloc.get_traced_memory()[1] - base
    finally:
        tracemalloc.stop()
    assert grown < 150_000, grown
    assert len(log) == 200_000
    log.close()


@pytest.fixture
def recorder_factory():
    """Yield a maker of trace recorders on a context of their own (namespaced, not spun)."""
    import rclpy
    from rclpy.context import Context

    from kobuki_mrac.nodes.chain import TraceRecorder
    ctx = Context()
    rclpy.init(context=ctx, domain_id=int(os.environ.get('ROS_DOMAIN_ID', '0')))
    made = []

    def make(stamped, block_rows=2):
        rec = TraceRecorder(stamped=stamped, block_rows=block_rows, context=ctx,
                            namespace=f'/rec{len(made)}')
        made.append(rec)
        return rec

    try:
        yield make
    finally:
        for rec in made:
            rec.destroy_node()
        rclpy.try_shutdown(context=ctx)


def _feed(rec, events):
    ns = rec.get_namespace()
    callbacks = {s.topic_name[len(ns) + 1:]: s.callback for s in rec.subscriptions}
    for topic, msg in events:
        callbacks[topic](msg)


def _events(stamped):
    """Return messages of five control periods, with a loss, duplicates and a late sample."""
    from geometry_msgs.msg import Twist, TwistStamped, Vector3Stamped
    from std_msgs.msg import Float64MultiArray

    from kobuki_mrac.app import topics
    from kobuki_mrac.nodes.convert import ns_to_stamp, odometry_message

    def twist(s, v, w):
        m = TwistStamped() if s is not None else Twist()
        t = m.twist if s is not None else m
        if s is not None:
            m.header.stamp = ns_to_stamp(s)
        t.linear.x, t.angular.z = v, w
        return m

    def array(values):
        m = Float64MultiArray()
        m.data = [float(x) for x in values]
        return m

    def error(s, k):
        m = Vector3Stamped()
        m.header.stamp = ns_to_stamp(s)
        m.vector.x, m.vector.y, m.vector.z = 0.1 * k, 0.2 * k, 0.3 * k
        return m

    period = 20_000_000
    t0 = 5 * 10**9
    ev = [(topics.REFERENCE, odometry_message(t0 + k * period, 'odom', '', 10.0 + k, 0.0, 0.0,
                                              0.5, 0.0)) for k in range(5)]
    for k in range(5):
        s = t0 + k * period
        ev += [(topics.ODOM, odometry_message(s, 'odom', 'b', k, 0.0, 0.0, 0.0, 0.0)),
               (topics.GROUND_TRUTH, odometry_message(s, 'odom', 'b', 100.0 + k, 0.0, 0.0, 0.0,
                                                      0.0)),
               (topics.TRACKING_ERROR, error(s, k)),
               (topics.REFERENCE_MODEL, twist(s, 0.01 * k, 0.02 * k)),
               (topics.THETA_HAT, array([k] * 6)),
               (topics.THETA_C, array([-k] * 8)),
               (topics.STATUS, array([k % 2, 1.0, 7.0])),
               (topics.CMD_VEL, twist(s if stamped else None, 1.0 + k, 2.0 + k))]
        if k != 2:  # the kinematic command of period 2 is lost: no row
            ev.append((topics.KINEMATIC_CMD_VEL, twist(s, 0.5 + k, 0.6 + k)))
    # period 1's ground truth again, later: the last copy counts
    ev.append((topics.GROUND_TRUTH, odometry_message(t0 + period, 'odom', 'b', 201.0, 0.0, 0.0,
                                                     0.0, 0.0)))
    return t0, period, ev


@pytest.mark.ros
@pytest.mark.parametrize('stamped', [True, False])
def test_recorder_pairs_the_topics_into_rows(recorder_factory, stamped):
    from kobuki_mrac.core.sim import TRACE_COLUMNS
    rec = recorder_factory(stamped)
    t0, period, ev = _events(stamped)
    _feed(rec, ev)
    # period 2 lacks u_c; period 4 has no reference sample after it (lookup waits)
    assert rec.complete_stamps() == [t0, t0 + period, t0 + 3 * period]
    tr = rec.trace({'run': 1}, period * 1e-9)
    assert tr.columns == TRACE_COLUMNS and tr.meta == {'run': 1}
    assert tr['t'].tolist() == [0.0, 0.02, 3 * 0.02]
    assert tr['x'].tolist() == [100.0, 201.0, 103.0]
    assert tr['x_odom'].tolist() == [0.0, 1.0, 3.0]
    assert tr['x_ref'].tolist() == [10.0, 11.0, 13.0]
    assert tr['v_c'].tolist() == [0.5, 1.5, 3.5]
    assert tr['w_m'].tolist() == [0.0, 0.02, 0.06]
    assert tr['v_cmd'].tolist() == [1.0, 2.0, 4.0]
    assert tr['theta_hat_6'].tolist() == [0.0, 1.0, 3.0]
    assert tr['theta_c_8'].tolist() == [0.0, -1.0, -3.0]
    assert tr['e3'].tolist() == [0.0, 0.3, 0.3 * 3]
    assert tr['saturated'].tolist() == [0.0, 1.0, 1.0]
    assert tr['adapting'].tolist() == [1.0, 1.0, 1.0]
    # without a period: t is the stamp difference in seconds
    assert rec.trace(None)['t'].tolist() == [0.0, period * 1e-9, 3 * period * 1e-9]


@pytest.mark.ros
def test_recorder_refuses_an_array_of_the_wrong_length_only_where_used(recorder_factory):
    from std_msgs.msg import Float64MultiArray

    from kobuki_mrac.app import topics
    t0, period, ev = _events(True)
    short = Float64MultiArray()
    short.data = [1.0, 2.0]
    rec = recorder_factory(True)
    _feed(rec, ev + [(topics.THETA_HAT, short)])  # the 6th theta_hat: no row pairs with it
    assert len(rec.trace()) == 3
    rec = recorder_factory(True)
    ev_bad = list(ev)
    first = next(i for i, (t, _) in enumerate(ev_bad) if t == topics.THETA_HAT)
    ev_bad[first] = (topics.THETA_HAT, short)
    _feed(rec, ev_bad)
    with pytest.raises(ValueError, match='theta_hat message 0'):
        rec.trace()


@pytest.mark.ros
def test_an_empty_recorder_gives_an_empty_trace(recorder_factory):
    from kobuki_mrac.core.sim import TRACE_COLUMNS
    rec = recorder_factory(False)
    assert rec.complete_stamps() == []
    assert rec.trace().data.shape == (0, len(TRACE_COLUMNS))
