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
Helpers of the tests that drive a node under ``use_sim_time`` from a harness of their own.

The harness publishes ``/clock`` and waits until the node's clock shows it (:func:`set_clock`),
lets the timers due at that time run (:func:`settle`), then publishes the inputs; what is
asserted depends on simulated time only.
"""

from test_nodes_ros import _executor, _spin_until


def settle(ex, n=5):
    """Run what is ready now (timers due at this clock value) without waiting for more."""
    for _ in range(n):
        ex.spin_once(timeout_sec=0.0)


def set_clock(ex, clock, node, s):
    """Publish ``s`` [ns] on ``clock`` (the ``/clock`` publisher); spin until ``node`` has it."""
    from rosgraph_msgs.msg import Clock

    from kobuki_mrac.nodes.convert import ns_to_stamp
    clock.publish(Clock(clock=ns_to_stamp(s)))
    _spin_until(ex, lambda: node.get_clock().now().nanoseconds == s)


def zeros_per_step(cmds, k0, k1):
    """Return the number of zero commands per step in ``[k0, k1)`` of ``(step, v, w)`` rows."""
    per = dict.fromkeys(range(k0, k1), 0)
    for k, v, w in cmds:
        if k0 <= k < k1 and (v, w) == (0.0, 0.0):
            per[k] += 1
    return per


class KinematicHarness:
    """
    A kinematic controller under ``use_sim_time`` and a harness node, connected.

    The harness publishes ``/clock``, ``trajectory/reference`` and ``odom``; ``got`` maps the
    stamp of every ``kinematic/cmd_vel`` received to its ``(v, w)``, ``diags`` holds the
    ``/diagnostics`` arrays.

    Parameters
    ----------
    ctx : rclpy.context.Context
        The test's context.

    """

    def __init__(self, ctx):
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import TwistStamped
        from nav_msgs.msg import Odometry
        from rclpy.node import Node
        from rclpy.parameter import Parameter
        from rosgraph_msgs.msg import Clock

        from kobuki_mrac.nodes import qos
        from kobuki_mrac.nodes.convert import stamp_to_ns
        from kobuki_mrac.nodes.kinematic_controller import KinematicControllerNode
        self.kin = KinematicControllerNode(context=ctx, parameter_overrides=[
            Parameter('use_sim_time', value=True)])
        self.node = Node('harness', context=ctx)
        self.clock = self.node.create_publisher(Clock, '/clock', 10)
        self.ref = self.node.create_publisher(Odometry, 'trajectory/reference',
                                              qos.qos_for(qos.REFERENCE))
        self.odom = self.node.create_publisher(Odometry, 'odom', qos.qos_for(qos.ODOMETRY))
        self.got, self.diags = {}, []
        self.node.create_subscription(
            TwistStamped, 'kinematic/cmd_vel', lambda m: self.got.__setitem__(
                stamp_to_ns(m.header.stamp), (m.twist.linear.x, m.twist.angular.z)), 100)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self.diags.append, 100)
        self.ex = _executor(ctx, self.kin, self.node)

    def connect(self):
        """Spin until the controller subscribes to the three topics."""
        _spin_until(self.ex, lambda: self.odom.get_subscription_count() >= 1
                    and self.ref.get_subscription_count() >= 1
                    and self.clock.get_subscription_count() >= 1)

    def set_clock(self, s):
        """Set the clock to ``s`` [ns] (:func:`set_clock`)."""
        set_clock(self.ex, self.clock, self.kin, s)

    def destroy(self):
        """Destroy both nodes and the executor."""
        self.kin.destroy_node()
        self.node.destroy_node()
        self.ex.shutdown()
