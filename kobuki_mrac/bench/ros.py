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
The ROS side of the bench: its domain id, the bare relay nodes and the node processes it starts.

The latency section starts its processes as ``python -m kobuki_mrac.bench --relay
odom|command`` (:func:`relay_main`) and, profiled, ``python -m kobuki_mrac.bench --profile-node
TARGET OUTFILE`` (:func:`profiled_node_main`); :mod:`kobuki_mrac.bench.__main__` dispatches
them. The lockstep comparison's ring of three bare relays (:func:`ring_node_classes`) runs in
the bench's own process. rclpy and the message packages are imported only when a node is built.
"""

import cProfile
import os
import signal
import sys
import time

__all__ = ['DOMAIN_ID_MAX', 'default_domain_id', 'relay_node_class', 'ring_node_classes',
           'relay_main', 'profiled_node_main']


#: the largest ROS_DOMAIN_ID (Fast DDS's port mapping ends there; ROS 2's "About Domain ID")
DOMAIN_ID_MAX = 232


def default_domain_id():
    """Return the ROS_DOMAIN_ID of the bench (``KOBUKI_MRAC_BENCH_DOMAIN_ID``, or the pid's)."""
    env = os.environ.get('KOBUKI_MRAC_BENCH_DOMAIN_ID')
    if env:
        try:
            val = int(env)
        except ValueError:
            val = -1
        if not 0 <= val <= DOMAIN_ID_MAX:
            from kobuki_mrac.tools.common import UserError
            raise UserError(f'KOBUKI_MRAC_BENCH_DOMAIN_ID must be an integer in '
                            f'0..{DOMAIN_ID_MAX}, got {env!r}')
        return val
    # 1..101 (the ids whose DDS ports stay below Linux's ephemeral range), never 0 (the
    # default); shifted from the test suite's pid % 101 + 1
    return 1 + (os.getpid() + 50) % 101


def relay_node_class(kind):
    """Return the bare relay node class ``odom`` or ``command`` (imports rclpy)."""
    from geometry_msgs.msg import Twist, TwistStamped
    from nav_msgs.msg import Odometry
    from rclpy.node import Node

    from kobuki_mrac.nodes import qos

    class OdomRelay(Node):
        """Bare relay ``odom`` (Odometry) -> ``kinematic/cmd_vel`` (TwistStamped)."""

        def __init__(self, **kwargs):
            super().__init__(kwargs.pop('node_name', 'bench_odom_relay'), **kwargs)
            self._pub = self.create_publisher(TwistStamped, 'kinematic/cmd_vel',
                                              qos.qos_for(qos.COMMAND))
            self.create_subscription(Odometry, 'odom', self._cb, qos.qos_for(qos.ODOMETRY))

        def _cb(self, msg):
            out = TwistStamped()
            out.header = msg.header
            out.twist = msg.twist.twist
            self._pub.publish(out)

    class CommandRelay(Node):
        """Bare relay ``kinematic/cmd_vel`` (TwistStamped) -> ``cmd_vel`` (Twist)."""

        def __init__(self, **kwargs):
            super().__init__(kwargs.pop('node_name', 'bench_command_relay'), **kwargs)
            self._pub = self.create_publisher(Twist, 'cmd_vel', qos.qos_for(qos.COMMAND))
            self.create_subscription(TwistStamped, 'kinematic/cmd_vel', self._cb,
                                     qos.qos_for(qos.COMMAND))

        def _cb(self, msg):
            self._pub.publish(msg.twist)

    return {'odom': OdomRelay, 'command': CommandRelay}[kind]


def ring_node_classes():
    """
    Return the three bare relays of a lockstep ring, with the message types of the chain.

    ``odom`` (Odometry) -> ``kinematic/cmd_vel`` (TwistStamped) -> ``cmd_vel`` (TwistStamped)
    -> ``odom``: one round is the three DDS hops of one lockstep control period (the base's
    odometry to the kinematic controller, its command to the compensator, the compensator's
    command back to the base), with the chain's QoS (command, and reliable odometry as the chain
    overrides it in lockstep). The base relay counts the rounds, stops after ``warmup +
    rounds`` and times the last ``rounds`` (``wall_time``, ``time.perf_counter``; ``done``, a
    future, is done then); ``kick`` sends the first message (imports rclpy).

    Returns
    -------
    tuple of type
        ``(RingBase, RingKinematic, RingCommand)``.

    """
    from geometry_msgs.msg import TwistStamped
    from nav_msgs.msg import Odometry
    from rclpy.node import Node
    from rclpy.task import Future

    from kobuki_mrac.nodes import qos
    command, odometry = qos.qos_for(qos.COMMAND), qos.qos_for(qos.ODOMETRY)

    class RingBase(Node):
        """Bare relay ``cmd_vel`` (TwistStamped) -> ``odom`` (Odometry), counting rounds."""

        def __init__(self, rounds, warmup=0, **kwargs):
            super().__init__(kwargs.pop('node_name', 'bench_ring_base'), **kwargs)
            self.warmup = int(warmup)
            self.rounds = self.warmup + int(rounds)
            self.count = 0
            self._t0 = None
            self.wall_time = None
            self.done = Future()  # done once the last round is in
            self._pub = self.create_publisher(Odometry, 'odom', odometry)
            self.create_subscription(TwistStamped, 'cmd_vel', self._cb, command)

        def kick(self):
            """Send the first odometry message of the ring."""
            self._pub.publish(Odometry())

        def _cb(self, msg):
            self.count += 1
            if self.count == self.warmup:
                self._t0 = time.perf_counter()
            elif self.count == self.rounds:
                self.wall_time = time.perf_counter() - self._t0
                self.done.set_result(self.count)
            if self.count < self.rounds:
                out = Odometry()
                out.header = msg.header
                out.twist.twist = msg.twist
                self._pub.publish(out)

    class RingKinematic(relay_node_class('odom')):
        """Bare relay ``odom`` (Odometry) -> ``kinematic/cmd_vel`` (TwistStamped)."""

        def __init__(self, **kwargs):
            kwargs.setdefault('node_name', 'bench_ring_kinematic')
            super().__init__(**kwargs)

    class RingCommand(Node):
        """Bare relay ``kinematic/cmd_vel`` -> ``cmd_vel`` (both TwistStamped)."""

        def __init__(self, **kwargs):
            super().__init__(kwargs.pop('node_name', 'bench_ring_command'), **kwargs)
            self._pub = self.create_publisher(TwistStamped, 'cmd_vel', command)
            self.create_subscription(TwistStamped, 'kinematic/cmd_vel', self._cb, command)

        def _cb(self, msg):
            self._pub.publish(msg)

    return RingBase, RingKinematic, RingCommand


def _run_node(cls, profile_path=None):
    """
    Spin one node until SIGINT or SIGTERM (optionally under cProfile, dumped at the end).

    Like :func:`kobuki_mrac.nodes.runner.run`, but the executor wakes up every 0.1 s, so a
    node without timers (a bare relay) still sees the signal.
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    def interrupt(signum, frame):
        raise KeyboardInterrupt
    rclpy.init(args=sys.argv, signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, interrupt)
    signal.signal(signal.SIGTERM, interrupt)
    node = executor = prof = None
    try:
        node = cls()
        if os.environ.get('KOBUKI_MRAC_RELAY_EXECUTOR') == 'events':
            # the nodes' own executor (kobuki_mrac.nodes.runner.run spins every node process
            # on it), for a like-for-like ratio
            from kobuki_mrac.nodes.runner import make_executor
            executor = make_executor()
        else:
            executor = SingleThreadedExecutor()  # what a bare rclpy relay spins on
        executor.add_node(node)
        if profile_path:
            prof = cProfile.Profile()
            prof.enable()
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if prof is not None:
            prof.disable()
            prof.dump_stats(profile_path)
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


def relay_main(argv):
    """Run a bare relay node: ``python -m kobuki_mrac.bench --relay odom|command``."""
    kind = argv[1] if len(argv) > 1 else ''
    if kind not in ('odom', 'command'):
        print('usage: python -m kobuki_mrac.bench --relay odom|command [--ros-args ...]',
              file=sys.stderr)
        return 2
    return _run_node(relay_node_class(kind))


def _node_class(target):
    """Return the node class of ``relay:odom``, ``relay:command`` or a node module name."""
    import importlib

    from rclpy.node import Node
    if target.startswith('relay:'):
        return relay_node_class(target.split(':', 1)[1])
    mod = importlib.import_module(target)
    for name in getattr(mod, '__all__', ()):
        obj = getattr(mod, name, None)
        if isinstance(obj, type) and issubclass(obj, Node):
            return obj
    raise ValueError(f'no node class in {target}')


def profiled_node_main(argv):
    """
    Run one node under cProfile from the first spin to the interrupt, then dump the stats.

    ``python -m kobuki_mrac.bench --profile-node TARGET OUTFILE [--ros-args ...]`` with
    ``TARGET`` a node module (``kobuki_mrac.nodes.mrac_compensator``) or ``relay:odom`` /
    ``relay:command``. Start-up (imports, node construction) is not profiled.
    """
    return _run_node(_node_class(argv[1]), argv[2])
