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
Hardening, item 1: bad inputs are rejected, counted, warned, reported and never reach cmd_vel.

The checks themselves (:mod:`kobuki_mrac.app.guard`) are pure Python and tested first. The
node tests drive one node under ``use_sim_time`` from a harness that publishes ``/clock`` and the
inputs, waiting after each message until the node has taken it (its counters), so what is
asserted depends on the messages only. The wall-clock limits in ``_spin_until`` only stop a hung
test.
"""

import math

import pytest
from test_nodes_ros import ctx  # noqa: F401 (the fixture: an rclpy context of its own)

from kobuki_mrac.app import guard

from _lockstep import KinematicHarness  # noqa: I100

PERIOD = 20_000_000  # ns


def _check_odom(g, stamp, now, x=0.0, y=0.0, yaw=0.0, v=0.0, w=0.0, frame='odom',
                child='base_footprint', quat=None, cfg=None, valid=True):
    if quat is None:
        quat = (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0))
    return g.check(cfg or guard.GuardConfig(), valid, stamp, frame, child, x, y, yaw, v, w,
                   quat, now)


# ------------------------------------------------------------------ the checks (no ROS)


@pytest.mark.parametrize('sec, nanosec, valid', [
    (0, 0, False),        # header.stamp never set (ROS's "no time")
    (-1, 0, False), (1, 1_000_000_000, False), (0, -1, False),
    (0, 1, True), (1, 0, True), (1_700_000_000, 999_999_999, True),
])
def test_stamp_valid(sec, nanosec, valid):
    assert guard.stamp_valid(sec, nanosec) is valid


@pytest.mark.parametrize('kw, reason', [
    ({'valid': False}, guard.BAD_STAMP),
    ({'frame': 'map'}, guard.WRONG_FRAME),
    ({'x': math.nan}, guard.NON_FINITE),
    ({'w': -math.inf}, guard.NON_FINITE),
    ({'quat': (0.0, 0.0, math.nan, 1.0)}, guard.NON_FINITE),
    ({'x': 1e308}, guard.OUT_OF_RANGE),
    ({'v': 1e308}, guard.OUT_OF_RANGE),
    ({'w': 25.0}, guard.OUT_OF_RANGE),
    ({'quat': (0.0, 0.0, 0.0, 0.0)}, guard.BAD_ORIENTATION),
    ({'quat': (0.0, 0.0, 1e200, 1.0)}, guard.BAD_ORIENTATION),
])
def test_guard_rejects_bad_values(kw, reason):
    g = guard.OdomGuard()
    assert _check_odom(g, PERIOD, PERIOD).ok
    verdict = _check_odom(g, 2 * PERIOD, 2 * PERIOD, **kw)
    assert not verdict.ok and verdict.reason == reason, verdict
    assert verdict.detail
    # nothing of the rejected message was kept: the next good sample is accepted
    assert _check_odom(g, 3 * PERIOD, 3 * PERIOD).ok


def test_guard_stamps_duplicate_out_of_order_future_and_restart():
    g = guard.OdomGuard()
    now = 100 * PERIOD
    assert _check_odom(g, now, now).ok
    assert _check_odom(g, now, now).reason == guard.DUPLICATE
    assert _check_odom(g, now - PERIOD, now).reason == guard.OUT_OF_ORDER
    # ahead of the clock by one period (lockstep: odometry before /clock) is fine, 5 s is not
    assert _check_odom(g, now + PERIOD, now).ok
    assert _check_odom(g, now + 5_000_000_000, now).reason == guard.FUTURE
    # the clock went back (a restarted simulation): accepted as a restart
    verdict = _check_odom(g, PERIOD, PERIOD)
    assert verdict.ok and verdict.restart
    assert _check_odom(g, 2 * PERIOD, 2 * PERIOD).ok
    # a child frame is checked only when configured
    cfg = guard.GuardConfig(base_frame='base_footprint')
    assert _check_odom(g, 3 * PERIOD, 3 * PERIOD, child='base_link', cfg=cfg).reason == \
        guard.WRONG_FRAME


def test_guard_jump_glitch_is_rejected_and_a_confirmed_jump_accepted():
    g = guard.OdomGuard()
    # driving along x at 0.5 m/s from x = 1 m: consistent samples are accepted
    for k in range(10):
        assert _check_odom(g, k * PERIOD, k * PERIOD, x=1.0 + 0.01 * k, v=0.5).ok
    # a single glitch 1 m away: rejected, and the next consistent sample is accepted normally
    assert _check_odom(g, 10 * PERIOD, 10 * PERIOD, x=2.1, v=0.5).reason == guard.JUMP
    verdict = _check_odom(g, 11 * PERIOD, 11 * PERIOD, x=1.11, v=0.5)
    assert verdict.ok and not verdict.jump
    # an odometry reset to the origin: rejected once, then confirmed by the next sample
    assert _check_odom(g, 12 * PERIOD, 12 * PERIOD, x=0.0, v=0.5).reason == guard.JUMP
    verdict = _check_odom(g, 13 * PERIOD, 13 * PERIOD, x=0.01, v=0.5)
    assert verdict.ok and verdict.jump
    assert _check_odom(g, 14 * PERIOD, 14 * PERIOD, x=0.02, v=0.5).ok
    # a heading jump
    assert _check_odom(g, 15 * PERIOD, 15 * PERIOD, x=0.03, v=0.5, yaw=1.0).reason == \
        guard.JUMP
    # no prediction across a gap longer than JUMP_MAX_GAP: a new pose is accepted
    t = 15 * PERIOD + int(2e9 * guard.JUMP_MAX_GAP)
    assert _check_odom(g, t, t, x=5.0, v=0.0).ok


def test_guard_reference_and_command_checks():
    cfg = guard.GuardConfig(base_frame='base_footprint')
    r = guard.ReferenceGuard()
    q = (0.0, 0.0, 0.0, 1.0)
    assert r.check(cfg, True, PERIOD, 'odom', 0.0, 0.0, 0.0, 0.3, 0.0, q, 0).ok
    # the reference may jump (trajectory/reset): no jump check
    assert r.check(cfg, True, 2 * PERIOD, 'odom', 50.0, 0.0, 0.0, 0.3, 0.0, q, 0).ok
    assert r.check(cfg, True, 2 * PERIOD, 'odom', 50.0, 0.0, 0.0, 0.3, 0.0, q, 0).reason == \
        guard.DUPLICATE
    assert r.check(cfg, True, 3 * PERIOD, 'map', 0.0, 0.0, 0.0, 0.3, 0.0, q, 0).reason == \
        guard.WRONG_FRAME
    c = guard.CommandGuard()
    assert c.check(cfg, True, PERIOD, 'base_footprint', 0.3, 0.1, PERIOD).ok
    assert c.check(cfg, True, PERIOD, 'base_footprint', 0.3, 0.1, PERIOD).reason == \
        guard.DUPLICATE
    assert c.check(cfg, True, 2 * PERIOD, 'base_footprint', math.nan, 0.1, 0).reason == \
        guard.NON_FINITE
    assert c.check(cfg, True, 2 * PERIOD, 'base_footprint', 1e308, 0.1, 0).reason == \
        guard.OUT_OF_RANGE
    assert c.check(cfg, True, 2 * PERIOD, 'other', 0.3, 0.1, 0).reason == guard.WRONG_FRAME
    with pytest.raises(ValueError, match='jump_distance'):
        guard.GuardConfig(jump_distance=0.0)
    with pytest.raises(ValueError, match='max_speed'):
        guard.GuardConfig(max_speed=math.nan)


# ------------------------------------------------------------------ the nodes over topics


def _odom_msg(stamp_ns, x, y, yaw, v, w, frame='odom', child='base_footprint'):
    from kobuki_mrac.nodes.convert import odometry_message
    return odometry_message(stamp_ns, frame, child, x, y, yaw, v, w)


def _bad_cases(stamp, good):
    """Yield ``(reason, message)`` for one bad variant of the good message per defect."""
    import copy
    x, y, yaw, v, w = good

    def msg(**kw):
        vals = dict(zip(('x', 'y', 'yaw', 'v', 'w'), good))
        frame = kw.pop('frame', 'odom')
        vals.update(kw)
        return _odom_msg(stamp, vals['x'], vals['y'], vals['yaw'], vals['v'], vals['w'], frame)
    yield guard.NON_FINITE, msg(x=math.nan)
    yield guard.NON_FINITE, msg(v=math.inf)
    yield guard.OUT_OF_RANGE, msg(x=1e308)
    yield guard.OUT_OF_RANGE, msg(v=-1e308)
    yield guard.WRONG_FRAME, msg(frame='map')
    m = msg()
    m.pose.pose.orientation.w = 0.0
    m.pose.pose.orientation.z = 0.0
    yield guard.BAD_ORIENTATION, m
    m = copy.deepcopy(msg())
    m.header.stamp.nanosec = 1_500_000_000
    yield guard.BAD_STAMP, m
    m = copy.deepcopy(msg())
    m.header.stamp.sec, m.header.stamp.nanosec = 0, 0  # never set: it drove the base once
    yield guard.BAD_STAMP, m
    yield guard.FUTURE, _odom_msg(stamp + 5_000_000_000, x, y, yaw, v, w)


@pytest.mark.ros
def test_kinematic_controller_rejects_bad_odometry_and_references(ctx):  # noqa: F811
    from diagnostic_msgs.msg import DiagnosticStatus
    from test_nodes_ros import _spin_until

    from kobuki_mrac.core.trajectory import Line
    from kobuki_mrac.nodes.convert import reference_message
    h = KinematicHarness(ctx)
    kin, ref_pub, odom, got, diags, ex = h.kin, h.ref, h.odom, h.got, h.diags, h.ex
    line = Line(speed=0.3)
    c = kin.counters

    def taken():
        return c.get('odom', 0) + c.get('odom_rejected', 0)

    def refs_taken():
        return c.get('reference', 0) + c.get('reference_rejected', 0)

    def set_clock(k):
        h.set_clock(k * PERIOD)

    def send_ref(msg):
        n = refs_taken()
        ref_pub.publish(msg)
        _spin_until(ex, lambda: refs_taken() > n)

    def send_odom(msg):
        n = taken()
        odom.publish(msg)
        _spin_until(ex, lambda: taken() > n)

    def good(k):
        r = line.sample(k * PERIOD * 1e-9)
        return r.x, r.y, r.yaw, 0.3, 0.0

    def step(k):
        set_clock(k)
        send_ref(reference_message((k + 5) * PERIOD, 'odom', line.sample((k + 5) * 0.02)))
        send_odom(_odom_msg(k * PERIOD, *good(k)))
        _spin_until(ex, lambda: k * PERIOD in got)
    try:
        h.connect()
        # from stamp 1 period on: a zero stamp is an unset one (rejected as bad_stamp)
        set_clock(1)
        for k in range(1, 6):
            send_ref(reference_message(k * PERIOD, 'odom', line.sample(k * 0.02)))
        for k in range(1, 10):
            step(k)
        expected = {}
        k = 10
        # every defect of an odometry message, each between two good samples
        for reason, msg in _bad_cases(k * PERIOD + PERIOD // 2, good(k)):
            step(k)
            send_odom(msg)
            expected[reason] = expected.get(reason, 0) + 1
            k += 1
        step(k)
        send_odom(_odom_msg(k * PERIOD, *good(k)))  # duplicate
        send_odom(_odom_msg((k - 3) * PERIOD, *good(k - 3)))  # out of order
        expected['duplicate'] = expected['out_of_order'] = 1
        for reason, n in expected.items():
            assert c.get(f'odom_rejected.{reason}') == n, (reason, dict(c))
        assert c['odom_rejected'] == sum(expected.values())
        # no command answered a rejected message: one per good odometry stamp
        assert sorted(got) == [j * PERIOD for j in range(1, k + 1)]
        # a teleport: rejected once, confirmed by the next sample, which is answered
        k += 1
        step(k)
        x, y, yaw, v, w = good(k + 1)
        send_odom(_odom_msg((k + 1) * PERIOD, x + 2.0, y, yaw, v, w))
        assert c['odom_rejected.jump'] == 1 and (k + 1) * PERIOD not in got
        set_clock(k + 2)
        send_ref(reference_message((k + 7) * PERIOD, 'odom', line.sample((k + 7) * 0.02)))
        x, y, yaw, v, w = good(k + 2)
        send_odom(_odom_msg((k + 2) * PERIOD, x + 2.0, y, yaw, v, w))
        _spin_until(ex, lambda: (k + 2) * PERIOD in got)
        assert c['odom_jumps'] == 1
        # the robot is 2 m ahead of the reference now: the command brakes (saturated, finite)
        assert got[(k + 2) * PERIOD][0] < 0.3
        # references: every defect rejected
        ref_cases = 0
        for reason, msg in _bad_cases((k + 8) * PERIOD, good(k + 8)):
            send_ref(msg)
            ref_cases += 1
            assert c[f'reference_rejected.{reason}'] >= 1, reason
        send_ref(reference_message((k + 7) * PERIOD, 'odom', line.sample(0.0)))  # duplicate
        assert c['reference_rejected.duplicate'] == 1
        assert c['reference_rejected'] == ref_cases + 1
        # every command published was finite and inside the limits
        lim = kin.config.limits
        assert all(lim.within(vc, wc) for vc, wc in got.values())
        # a throttled warning per reason (not per message), all counted
        n_reasons = len(expected) + 1 + len({r for r, _ in _bad_cases(0, good(0))})
        assert 1 <= c['log_warnings'] <= n_reasons + 3, dict(c)
        # /diagnostics reports the rejections (WARN) and the counters
        for j in range(k + 3, k + 3 + 60):
            set_clock(j)
        _spin_until(ex, lambda: any('rejected' in s.message for d in diags for s in d.status))
        st = [s for d in diags for s in d.status if 'rejected' in s.message][-1]
        assert st.level == DiagnosticStatus.WARN
        values = {kv.key: kv.value for kv in st.values}
        assert values['odom_rejected.non_finite'] == '2'
        assert values['reference_rejected.duplicate'] == '1'
    finally:
        h.destroy()


@pytest.mark.ros
def test_compensator_rejects_bad_inputs_and_freezes_adaptation_on_suspect_data(ctx):  # noqa: F811
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from geometry_msgs.msg import Twist, TwistStamped
    from nav_msgs.msg import Odometry
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock
    from test_nodes_ros import _executor, _spin_until

    from kobuki_mrac.nodes import qos
    from kobuki_mrac.nodes.convert import ns_to_stamp, stamp_to_ns, twist_stamped_message
    from kobuki_mrac.nodes.mrac_compensator import MracCompensatorNode
    comp = MracCompensatorNode(context=ctx, parameter_overrides=[
        Parameter('use_sim_time', value=True), Parameter('input.suspect_hold', value=1.0)])
    h = Node('harness', context=ctx)
    clock = h.create_publisher(Clock, '/clock', 10)
    odom = h.create_publisher(Odometry, 'odom', qos.qos_for(qos.ODOMETRY))
    u_c = h.create_publisher(TwistStamped, 'kinematic/cmd_vel', qos.qos_for(qos.COMMAND))
    cmds, models, diags = [], {}, []
    h.create_subscription(Twist, 'cmd_vel', lambda m: cmds.append((m.linear.x, m.angular.z)),
                          1000)
    h.create_subscription(DiagnosticArray, '/diagnostics', diags.append, 100)
    h.create_subscription(TwistStamped, 'mrac/reference_model', lambda m: models.__setitem__(
        stamp_to_ns(m.header.stamp), (m.twist.linear.x, m.twist.angular.z)), 1000)
    ex = _executor(ctx, comp, h)
    c = comp.counters
    pose = [0.0]

    def set_clock(k):
        clock.publish(Clock(clock=ns_to_stamp(k * PERIOD)))
        _spin_until(ex, lambda: comp.get_clock().now().nanoseconds == k * PERIOD)

    def send(pub, msg, key):
        n = c.get(key, 0) + c.get(f'{key}_rejected', 0)
        pub.publish(msg)
        _spin_until(ex, lambda: c.get(key, 0) + c.get(f'{key}_rejected', 0) > n)

    def step(k, v=0.2):
        set_clock(k)
        pose[0] += v * 0.02
        send(odom, _odom_msg(k * PERIOD, pose[0], 0.0, 0.0, v, 0.0), 'odom')
        n = len(cmds)
        send(u_c, twist_stamped_message(k * PERIOD, 'base_footprint', 0.25, 0.0), 'u_c')
        _spin_until(ex, lambda: len(cmds) > n and k * PERIOD in models)
    try:
        _spin_until(ex, lambda: odom.get_subscription_count() >= 1
                    and u_c.get_subscription_count() >= 1
                    and clock.get_subscription_count() >= 1)
        for k in range(1, 21):
            step(k)
        assert not comp.compensator.frozen and c.get('odom_rejected', 0) == 0
        k = 21
        # transport/configuration defects: rejected, the adaptation keeps running
        step(k)
        send(odom, _odom_msg(k * PERIOD, pose[0], 0.0, 0.0, 0.2, 0.0), 'odom')  # duplicate
        send(odom, _odom_msg(k * PERIOD + 5_000_000_000, pose[0], 0.0, 0.0, 0.2, 0.0), 'odom')
        send(odom, _odom_msg(k * PERIOD + 1, pose[0], 0.0, 0.0, 0.2, 0.0, frame='map'), 'odom')
        n = len(cmds)
        send(u_c, twist_stamped_message(k * PERIOD, 'base_footprint', 0.25, 0.0), 'command')
        send(u_c, twist_stamped_message((k - 5) * PERIOD, 'base_footprint', 0.25, 0.0),
             'command')
        assert len(cmds) == n  # dropped, not answered
        assert c['odom_rejected.duplicate'] == 1 and c['odom_rejected.future'] == 1
        assert c['odom_rejected.wrong_frame'] == 1
        assert c['command_rejected.duplicate'] == 1 and c['command_rejected.out_of_order'] == 1
        assert not comp.compensator.frozen
        # suspect odometry (a huge velocity): rejected, adaptation frozen for suspect_hold
        k += 1
        step(k)
        send(odom, _odom_msg(k * PERIOD + 1, pose[0], 0.0, 0.0, 1e308, 0.0), 'odom')
        assert c['odom_rejected.out_of_range'] == 1 and comp.compensator.frozen
        frozen_at = k
        while comp.compensator.frozen:
            k += 1
            step(k)
            assert comp.last_output is not None and not comp.last_output.adapting
        assert 1.0 <= (k - frozen_at) * 0.02 <= 1.0 + 0.05  # released after the hold
        # a non-finite u_c: answered with an explicit zero, then a suspect hold
        k += 1
        step(k)
        n = len(cmds)
        set_clock(k + 1)
        send(odom, _odom_msg((k + 1) * PERIOD, pose[0], 0.0, 0.0, 0.2, 0.0), 'odom')
        send(u_c, twist_stamped_message((k + 1) * PERIOD, 'base_footprint', math.nan, 0.0),
             'u_c')
        _spin_until(ex, lambda: len(cmds) > n)
        assert cmds[-1] == (0.0, 0.0) and c['command_rejected.non_finite'] == 1
        assert comp.compensator.frozen
        # the next command restarts the reference model from the measured velocity: no jump
        k += 2
        step(k, v=0.17)
        assert models[k * PERIOD] == (0.17, 0.0)
        # a teleport: rejected once, confirmed, adaptation frozen again
        while comp.compensator.frozen:
            k += 1
            step(k)
        pose[0] += 3.0
        k += 1
        step(k)
        assert c['odom_rejected.jump'] == 1
        k += 1
        step(k)
        assert c['odom_jumps'] == 1 and comp.compensator.frozen
        lim = comp.config.limits
        assert all(lim.within(v, w) for v, w in cmds)
        assert c.get('bad_command', 0) == 0
        assert c['log_warnings'] <= 12, dict(c)
        # /diagnostics: the rejections and the suspect-data hold, as WARN, with the counters
        _spin_until(ex, lambda: any('rejected' in s.message for d in diags for s in d.status))
        st = [s for d in diags for s in d.status if 'rejected' in s.message][-1]
        assert st.level == DiagnosticStatus.WARN
        values = {kv.key: kv.value for kv in st.values}
        assert int(values['odom_rejected']) >= 3 and 'suspect_hold' in values
    finally:
        comp.destroy_node()
        h.destroy_node()
        ex.shutdown()


@pytest.mark.ros
def test_fake_base_survives_garbage_commands(ctx):  # noqa: F811
    from geometry_msgs.msg import Twist
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from test_nodes_ros import _executor, _kobuki, _spin_until

    from kobuki_mrac.nodes.fake_kobuki import FakeKobuki
    # every Kobuki effect, the int16 encoding among them (1e308 would overflow it)
    base = FakeKobuki(context=ctx, parameter_overrides=[Parameter(k, value=v)
                                                        for k, v in _kobuki().items()])
    h = Node('harness', context=ctx)
    pub = h.create_publisher(Twist, 'cmd_vel', 10)
    ex = _executor(ctx, base, h)
    try:
        _spin_until(ex, lambda: pub.get_subscription_count() >= 1)
        bad = [(1e308, 1.0), (1.0, -1e308), (math.nan, 0.0), (0.0, math.inf), (5e3, 0.0)]
        for v, w in bad + [(0.2, 0.5)]:
            m = Twist()
            m.linear.x, m.angular.z = v, w
            pub.publish(m)
        _spin_until(ex, lambda: base.counters.get('commands', 0) >= 1)
        assert base.counters['command_rejected'] == len(bad)
        assert base.last_command == (0.2, 0.5)
    finally:
        base.destroy_node()
        h.destroy_node()
        ex.shutdown()
