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
Hardening, item 2: stale inputs stop the base with explicit zeros at the control rate.

The watchdog's decisions are tested without rclpy in ``test_app_loops``; these tests show the
node's timers and topics carry them out.

Under ``use_sim_time`` with a harness that steps ``/clock`` by one control period and lets the
node run every timer that became due before the next step, the watchdog's timing is a function
of simulated time only: what is asserted (when the first zero goes out, one zero per period,
the restart of the reference model) is deterministic. The last test runs the lockstep chain
with the trajectory generator taken out of the executor (its process hung, say) and put back.
"""

import pytest
from test_nodes_ros import _executor, _spin_until, ctx  # noqa: F401 (ctx: the fixture)

from _lockstep import KinematicHarness, set_clock, settle, zeros_per_step  # noqa: I100

pytestmark = pytest.mark.ros

PERIOD = 20_000_000  # ns


class _CompensatorHarness:
    """Drive a compensator alone: ``/clock``, ``odom``, ``kinematic/cmd_vel``; record outputs."""

    def __init__(self, ctx, **overrides):  # noqa: F811
        from geometry_msgs.msg import Twist, TwistStamped
        from nav_msgs.msg import Odometry
        from rclpy.node import Node
        from rclpy.parameter import Parameter
        from rosgraph_msgs.msg import Clock

        from kobuki_mrac.nodes import qos
        from kobuki_mrac.nodes.convert import stamp_to_ns
        from kobuki_mrac.nodes.mrac_compensator import MracCompensatorNode
        ps = [Parameter('use_sim_time', value=True)]
        ps += [Parameter(k, value=v) for k, v in overrides.items()]
        self.comp = MracCompensatorNode(context=ctx, parameter_overrides=ps)
        self.node = Node('harness', context=ctx)
        self.clock = self.node.create_publisher(Clock, '/clock', 10)
        self.odom = self.node.create_publisher(Odometry, 'odom', qos.qos_for(qos.ODOMETRY))
        self.u_c = self.node.create_publisher(TwistStamped, 'kinematic/cmd_vel',
                                              qos.qos_for(qos.COMMAND))
        self.cmds = []  # (step, v, w)
        self.models = {}
        self.k = 0
        self.node.create_subscription(Twist, 'cmd_vel', lambda m: self.cmds.append(
            (self.k, m.linear.x, m.angular.z)), 1000)
        self.node.create_subscription(TwistStamped, 'mrac/reference_model',
                                      lambda m: self.models.__setitem__(
                                          stamp_to_ns(m.header.stamp),
                                          (m.twist.linear.x, m.twist.angular.z)), 1000)
        self.ex = _executor(ctx, self.comp, self.node)
        _spin_until(self.ex, lambda: self.odom.get_subscription_count() >= 1
                    and self.u_c.get_subscription_count() >= 1
                    and self.clock.get_subscription_count() >= 1)

    def step(self, k, v=0.2, w=0.1, odom=True, u_c=True):
        from kobuki_mrac.nodes.convert import odometry_message, twist_stamped_message
        self.k = k
        s = k * PERIOD
        c = self.comp.counters
        set_clock(self.ex, self.clock, self.comp, s)
        settle(self.ex)
        if odom:
            n = c.get('odom', 0)
            self.odom.publish(odometry_message(s, 'odom', 'base_footprint', 0.0, 0.0, 0.0, v,
                                               w))
            _spin_until(self.ex, lambda: c.get('odom', 0) > n)
        if u_c:
            n = c.get('u_c', 0)
            self.u_c.publish(twist_stamped_message(s, 'base_footprint', 0.25, 0.1))
            _spin_until(self.ex, lambda: c.get('u_c', 0) > n)
            if odom:
                _spin_until(self.ex, lambda: s in self.models)
        settle(self.ex)

    def zeros(self, k0, k1):
        """Return the number of zero commands received per step in ``[k0, k1)``."""
        return zeros_per_step(self.cmds, k0, k1)

    def destroy(self):
        self.comp.destroy_node()
        self.node.destroy_node()
        self.ex.shutdown()


@pytest.mark.parametrize('missing', ['odom'])  # both inputs: test_app_loops, without rclpy
def test_compensator_publishes_zero_at_the_control_rate_while_stale(ctx, missing):  # noqa: F811
    h = _CompensatorHarness(ctx)
    comp = h.comp
    timeout = comp.config.input_timeout
    try:
        for k in range(1, 41):
            h.step(k)
        assert not comp.compensator.frozen and not any(
            (v, w) == (0.0, 0.0) for _, v, w in h.cmds)
        # 3 s with one input missing (u_c: the kinematic controller died; odom: the base or
        # its driver died while u_c still comes)
        last = 40
        for k in range(41, 191):
            h.step(k, odom=missing != 'odom', u_c=missing != 'u_c')
        zeros = h.zeros(41, 191)
        first = min(k for k, n in zeros.items() if n)
        # the first zero: after input_timeout, at the latest one watchdog period (timeout / 4)
        # and one control period later (in simulated time)
        delay = (first - last) * 0.02
        assert timeout < delay <= timeout * 1.25 + 0.02 + 1e-9, delay
        # then at least one zero every control period for as long as the input is missing
        assert all(zeros[k] >= 1 for k in range(first, 191)), zeros
        assert comp.compensator.frozen and comp.counters['watchdog_trips'] == 1
        assert comp.counters['watchdog_zeros'] >= 190 - first
        # nothing but zeros went out meanwhile
        assert all((v, w) == (0.0, 0.0) for k, v, w in h.cmds if k >= first)
        # the input is back: the reference model restarts from the measured velocity, no jump,
        # adaptation released, the zeros stop
        h.step(191, v=0.15, w=-0.05)
        assert h.models[191 * PERIOD] == (0.15, -0.05)
        assert not comp.compensator.frozen
        for k in range(192, 202):
            h.step(k, v=0.15, w=-0.05)
        assert not any((v, w) == (0.0, 0.0) for k, v, w in h.cmds if k >= 192)
        assert comp.counters['watchdog_trips'] == 1
        assert comp.counters['log_warnings'] <= 3  # one 'stale' line, not one per zero
    finally:
        h.destroy()


def test_kinematic_controller_on_a_stale_reference(ctx):  # noqa: F811
    from diagnostic_msgs.msg import DiagnosticStatus

    from kobuki_mrac.core.trajectory import Line
    from kobuki_mrac.nodes.convert import odometry_message, reference_message
    h = KinematicHarness(ctx)
    kin, ref_pub, odom, got, diags, ex = h.kin, h.ref, h.odom, h.got, h.diags, h.ex
    line = Line(speed=0.3)
    c = kin.counters

    def step(k, ref=True):
        h.set_clock(k * PERIOD)
        if ref:
            n = c.get('reference', 0)
            ref_pub.publish(reference_message((k + 5) * PERIOD, 'odom',
                                              line.sample((k + 5) * 0.02)))
            _spin_until(ex, lambda: c.get('reference', 0) > n)
        r = line.sample(k * 0.02)
        n = c.get('odom', 0)
        odom.publish(odometry_message(k * PERIOD, 'odom', 'base_footprint', r.x, r.y, r.yaw,
                                      0.3, 0.0))
        _spin_until(ex, lambda: c.get('odom', 0) > n)
        settle(ex)
    try:
        h.connect()
        # from stamp 1 period on: a zero stamp is an unset one (rejected as bad_stamp)
        for k in range(1, 5):
            ref_pub.publish(reference_message(k * PERIOD, 'odom', line.sample(k * 0.02)))
        for k in range(1, 100):
            step(k)
        assert sorted(got) == [k * PERIOD for k in range(1, 100)]
        # the generator stops: its newest sample is stamped 104; odometry goes on to 199
        for k in range(100, 200):
            step(k, ref=False)
        # commands only while the reference is ahead of the odometry: never extrapolated
        assert max(got) == 103 * PERIOD
        assert c['no_reference'] >= 1
        st = [s for d in diags for s in d.status if 'reference stale' in s.message]
        assert st and st[-1].level == DiagnosticStatus.WARN
        # the generator is back (a restart re-anchors it at the clock): commands resume at once
        for k in range(200, 210):
            step(k)
        assert all(k * PERIOD in got for k in range(200, 210))
        assert all(abs(v) <= kin.config.limits.v_max for v, _ in got.values())
    finally:
        h.destroy()


def test_chain_stops_while_the_generator_hangs_and_converges_after(ctx):  # noqa: F811
    import math

    from geometry_msgs.msg import TwistStamped, Vector3Stamped
    from nav_msgs.msg import Odometry
    from rclpy.node import Node

    from kobuki_mrac.nodes.chain import build_chain, wait_connected
    from kobuki_mrac.nodes.convert import odometry_sample, stamp_to_ns
    from kobuki_mrac.nodes.fake_kobuki import LOCKSTEP_START
    # 50 ms: no step without its answer on a loaded machine (5 ms missed some)
    chain = build_chain('kobuki-eight', 'mrac', record=False, context=ctx,
                        overrides={'fake_kobuki': {'lockstep_timeout': 0.05}})
    h = Node('harness', context=ctx)
    cmds, gt, err = [], {}, {}
    h.create_subscription(TwistStamped, 'cmd_vel', lambda m: cmds.append(
        (stamp_to_ns(m.header.stamp), m.twist.linear.x, m.twist.angular.z)), 1000)
    h.create_subscription(Odometry, 'fake_kobuki/ground_truth', lambda m: gt.__setitem__(
        stamp_to_ns(m.header.stamp), odometry_sample(m)), 1000)
    h.create_subscription(Vector3Stamped, 'kinematic/tracking_error', lambda m: err.__setitem__(
        stamp_to_ns(m.header.stamp), math.hypot(m.vector.x, m.vector.y)), 1000)
    ex = _executor(ctx, *chain.nodes, h)
    base, comp, gen = chain.base, chain.compensator, chain.generator
    try:
        wait_connected(chain, ex)
        base.start()
        _spin_until(ex, lambda: base.sim_time >= 10.0, timeout=60.0)
        assert abs(base.base.ground_truth.v) > 0.1
        ex.remove_node(gen)
        t0 = base.sim_time
        _spin_until(ex, lambda: base.sim_time >= t0 + 3.0, timeout=60.0)
        # stamps are ROS times: the base's own time plus its start time
        stale = [(s, v, w) for s, v, w in cmds
                 if (t0 + 0.5) * 1e9 <= s - LOCKSTEP_START <= (t0 + 3.0) * 1e9]
        assert stale and all((v, w) == (0.0, 0.0) for _, v, w in stale)
        # zeros at the control rate: one per period over the last 2.5 s (stamps on the grid)
        assert len({s for s, _, _ in stale}) >= 0.95 * 2.5 / 0.02
        assert comp.compensator.frozen and comp.counters['watchdog_trips'] == 1
        # the wheel plant's firmware PID unwinds its integral (1 s integral time) before the
        # base is at rest: measured 1.2 cm/s left 3 s after the hang, at rest by 5 s. At rest:
        # each wheel's rim under 1 cm/s, i.e. |v| < 0.01 m/s and |w| < 0.01 / 0.115 rad/s
        # (0.017 rad/s was measured once, 2 mm/s at the rim)
        _spin_until(ex, lambda: base.sim_time >= t0 + 5.0, timeout=60.0)
        half_track = 0.5 * base.base.plant.geometry.wheel_separation
        assert abs(base.base.ground_truth.v) < 0.01
        assert abs(base.base.ground_truth.w) < 0.01 / half_track
        ex.add_node(gen)
        t1 = base.sim_time
        _spin_until(ex, lambda: base.sim_time >= t1 + 15.0, timeout=120.0)
        assert not comp.compensator.frozen
        assert gen.counters.get('clock_jumps', 0) == 1  # re-anchored, trajectory continued
        late = [e for s, e in err.items() if s - LOCKSTEP_START >= (t1 + 10.0) * 1e9]
        assert late and max(late) < 0.02, max(late)
        lim = comp.config.limits
        assert all(lim.within(v, w) for _, v, w in cmds)
    finally:
        chain.destroy()
        h.destroy_node()
        ex.shutdown()
