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
The nodes' interfaces as other ROS software meets them: QoS, names, frames, stamps, rates.

- every publisher and subscription takes ``qos_overrides`` from parameters, and a best-effort
  ``odom`` publisher (the sensor-data profile of many drivers and simulators) drives the chain;
- the command type switch is Nav2's ``enable_stamped_cmd_vel`` and every stamped command, the
  zeros of the watchdog and of the shutdown included, carries the same ``frame_id``;
- the fake base's first odometry carries a valid (non-zero) stamp;
- a node that sees odometry at a rate other than its ``control_period`` says so, once, and in
  ``/diagnostics``.

Each test runs its nodes in a namespace of its own (other ROS processes on the machine may
share the domain).
"""

import time

import pytest
from test_nodes_ros import _executor, _spin_until, ctx  # noqa: F401 (ctx: the fixture)

pytestmark = pytest.mark.ros

PERIOD = 20_000_000


def _nodes(ctx, ns, **overrides):  # noqa: F811
    from rclpy.parameter import Parameter

    from kobuki_mrac.nodes.fake_kobuki import FakeKobuki
    from kobuki_mrac.nodes.kinematic_controller import KinematicControllerNode
    from kobuki_mrac.nodes.mrac_compensator import MracCompensatorNode
    from kobuki_mrac.nodes.trajectory_generator import TrajectoryGenerator
    made = {}
    for cls in (TrajectoryGenerator, KinematicControllerNode, MracCompensatorNode, FakeKobuki):
        name = cls.__name__
        params = [Parameter(k, value=v) for k, v in overrides.get(name, {}).items()]
        made[name] = cls(context=ctx, namespace=ns, parameter_overrides=params)
    return made


def test_every_topic_takes_qos_overrides(ctx):  # noqa: F811
    nodes = _nodes(ctx, '/qos_a', MracCompensatorNode={
        'qos_overrides./qos_a/odom.subscription.reliability': 'reliable',
        'qos_overrides./qos_a/cmd_vel.publisher.depth': 3})
    try:
        count = 0
        for node in nodes.values():
            names = set(node.list_parameters([], 0).names)
            for kind, entities in (('publisher', node.publishers),
                                   ('subscription', node.subscriptions)):
                for e in entities:
                    if e.topic_name in ('/rosout', '/parameter_events', '/clock'):
                        continue  # rclpy's own
                    for policy in ('reliability', 'depth', 'history'):
                        key = f'qos_overrides.{e.topic_name}.{kind}.{policy}'
                        assert key in names, (node.get_name(), key)
                    count += 1
        assert count >= 20
        from rclpy.qos import ReliabilityPolicy
        comp = nodes['MracCompensatorNode']
        kin = nodes['KinematicControllerNode']

        def sub_qos(node, topic):
            (s,) = [s for s in node.subscriptions if s.topic_name == topic]
            return s.qos_profile
        # the default odometry subscription is best effort; the override makes it reliable
        assert sub_qos(kin, '/qos_a/odom').reliability == ReliabilityPolicy.BEST_EFFORT
        assert sub_qos(comp, '/qos_a/odom').reliability == ReliabilityPolicy.RELIABLE
        (pub,) = [p for p in comp.publishers if p.topic_name == '/qos_a/cmd_vel']
        assert pub.qos_profile.depth == 3
    finally:
        for n in nodes.values():
            n.destroy_node()


def test_a_best_effort_odometry_publisher_drives_the_chain(ctx):  # noqa: F811
    """A driver publishing odom with the sensor-data profile: the chain answers it."""
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry
    from rclpy.node import Node
    from rclpy.qos import qos_profile_sensor_data

    from kobuki_mrac.nodes.convert import odometry_message
    nodes = _nodes(ctx, '/qos_b', TrajectoryGenerator={'start_delay': 0.0})
    nodes.pop('FakeKobuki').destroy_node()  # the harness is the base
    h = Node('best_effort_driver', namespace='/qos_b', context=ctx)
    odom = h.create_publisher(Odometry, 'odom', qos_profile_sensor_data)
    cmds = []
    h.create_subscription(Twist, 'cmd_vel', lambda m: cmds.append((m.linear.x, m.angular.z)),
                          100)
    ex = _executor(ctx, *nodes.values(), h)
    gen = nodes['TrajectoryGenerator']
    try:
        _spin_until(ex, lambda: odom.get_subscription_count() >= 2)
        r = gen.sample(gen.next_stamp_ns)
        deadline = time.monotonic() + 30.0
        while len(cmds) < 50:
            assert time.monotonic() < deadline, f'{len(cmds)} commands'
            now = h.get_clock().now().nanoseconds
            odom.publish(odometry_message(now, 'odom', 'base_footprint', r.x, r.y, r.yaw, 0.0,
                                          0.0))
            t_end = time.monotonic() + 0.02
            while time.monotonic() < t_end:
                ex.spin_once(timeout_sec=0.005)
        assert any(abs(v) > 0.05 for v, _ in cmds), cmds  # the chain drives the base
    finally:
        for n in nodes.values():
            n.destroy_node()
        h.destroy_node()
        ex.shutdown()


def test_stamped_commands_all_carry_one_frame_zeros_included(ctx):  # noqa: F811
    from geometry_msgs.msg import TwistStamped
    from nav_msgs.msg import Odometry
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock

    from kobuki_mrac.nodes.convert import ns_to_stamp, odometry_message, twist_stamped_message
    from kobuki_mrac.nodes.mrac_compensator import MracCompensatorNode
    comp = MracCompensatorNode(context=ctx, namespace='/frames', parameter_overrides=[
        Parameter('use_sim_time', value=True),
        Parameter('enable_stamped_cmd_vel', value=True)])
    names = set(comp.list_parameters([], 0).names)
    assert 'enable_stamped_cmd_vel' in names and 'use_stamped' not in names
    h = Node('harness', namespace='/frames', context=ctx)
    clock = h.create_publisher(Clock, '/clock', 10)
    odom = h.create_publisher(Odometry, 'odom', 10)
    u_c = h.create_publisher(TwistStamped, 'kinematic/cmd_vel', 10)
    cmds = []
    h.create_subscription(TwistStamped, 'cmd_vel', lambda m: cmds.append(
        (m.header.frame_id, m.twist.linear.x)), 1000)
    ex = _executor(ctx, comp, h)
    try:
        _spin_until(ex, lambda: odom.get_subscription_count() >= 1
                    and u_c.get_subscription_count() >= 1 and clock.get_subscription_count() >= 1
                    and comp.count_subscribers('cmd_vel') >= 1)
        for k in range(1, 60):
            s = k * PERIOD
            clock.publish(Clock(clock=ns_to_stamp(s)))
            _spin_until(ex, lambda: comp.get_clock().now().nanoseconds == s)
            odom.publish(odometry_message(s, 'odom', 'base_footprint', 0.0, 0.0, 0.0, 0.1, 0.0))
            if k < 20:  # then u_c stops: the watchdog's zeros
                n = len(cmds)
                u_c.publish(twist_stamped_message(s, 'base_footprint', 0.2, 0.0))
                _spin_until(ex, lambda: len(cmds) > n)
            else:
                t_end = time.monotonic() + 0.01
                while time.monotonic() < t_end:
                    ex.spin_once(timeout_sec=0.002)
        n_zero = sum(1 for _, v in cmds[19:] if v == 0.0)
        assert n_zero >= 10, cmds
        n = len(cmds)
        comp.destroy_node()  # the shutdown zero
        _spin_until(ex, lambda: len(cmds) > n)
        assert cmds[-1][1] == 0.0
        assert {f for f, _ in cmds} == {'base_footprint'}, {f for f, _ in cmds}
    finally:
        comp.destroy_node()
        h.destroy_node()
        ex.shutdown()


def test_first_odometry_of_the_fake_base_has_a_valid_stamp(ctx):  # noqa: F811
    from nav_msgs.msg import Odometry
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    from kobuki_mrac.nodes.convert import stamp_to_ns
    from kobuki_mrac.nodes.fake_kobuki import FakeKobuki
    h = Node('harness', context=ctx)
    got = {'a': [], 'b': []}
    h.create_subscription(Odometry, '/stamp_a/odom', lambda m: got['a'].append(
        stamp_to_ns(m.header.stamp)), 100)
    h.create_subscription(Odometry, '/stamp_b/odom', lambda m: got['b'].append(
        stamp_to_ns(m.header.stamp)), 100)
    ex = _executor(ctx, h)
    try:
        # free running on use_sim_time without /clock: no odometry with a zero stamp
        # (its own /clock topic: another process on the machine may publish /clock)
        free = FakeKobuki(context=ctx, namespace='/stamp_b', parameter_overrides=[
            Parameter('use_sim_time', value=True)],
            cli_args=['--ros-args', '-r', '/clock:=/stamp_b/clock'])
        ex.add_node(free)
        _spin_until(ex, lambda: free._odom_pub.get_subscription_count() >= 1)
        t_end = time.monotonic() + 0.5
        while time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.01)
        assert got['b'] == []
        ex.remove_node(free)
        free.destroy_node()
        # lockstep: the base's clock starts at LOCKSTEP_START, not at zero
        lock = FakeKobuki(context=ctx, namespace='/stamp_a', parameter_overrides=[
            Parameter('lockstep', value=True), Parameter('lockstep_autostart', value=False)])
        ex.add_node(lock)
        _spin_until(ex, lambda: lock._odom_pub.get_subscription_count() >= 1)
        lock.start(3)
        _spin_until(ex, lambda: len(got['a']) >= 1)
        assert got['a'][0] > 0
        lock.destroy_node()
    finally:
        h.destroy_node()
        ex.shutdown()


def test_odometry_rate_other_than_the_control_period_is_reported(ctx):  # noqa: F811
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from nav_msgs.msg import Odometry
    from rclpy.node import Node

    from kobuki_mrac.nodes.convert import odometry_message
    from kobuki_mrac.nodes.kinematic_controller import KinematicControllerNode
    from kobuki_mrac.nodes.mrac_compensator import MracCompensatorNode
    kin = KinematicControllerNode(context=ctx, namespace='/rate')
    comp = MracCompensatorNode(context=ctx, namespace='/rate')
    h = Node('harness', namespace='/rate', context=ctx)
    odom = h.create_publisher(Odometry, 'odom', 100)
    diags = []
    h.create_subscription(DiagnosticArray, '/diagnostics', lambda m: diags.extend(
        s for s in m.status if s.name.split(':')[0] in ('kinematic_controller',
                                                        'mrac_compensator')
        and 'control_period' in s.message), 100)
    ex = _executor(ctx, kin, comp, h)
    try:
        _spin_until(ex, lambda: odom.get_subscription_count() >= 2)
        t0 = h.get_clock().now().nanoseconds
        for k in range(60):  # 100 Hz stamps against a 50 Hz control period
            odom.publish(odometry_message(t0 + k * PERIOD // 2, 'odom', 'base_footprint',
                                          0.0, 0.0, 0.0, 0.0, 0.0))
            t_end = time.monotonic() + 0.01
            while time.monotonic() < t_end:
                ex.spin_once(timeout_sec=0.002)
        for node in (kin, comp):
            check = node.loop.rate_check
            assert check.rate.disagrees and check.warned, node.get_name()
        _spin_until(ex, lambda: {s.name.split(':')[0] for s in diags} >= {
            'kinematic_controller', 'mrac_compensator'})
        assert all(s.level == DiagnosticStatus.WARN for s in diags)
        assert all('50.0 Hz' in s.message for s in diags)
    finally:
        kin.destroy_node()
        comp.destroy_node()
        h.destroy_node()
        ex.shutdown()
