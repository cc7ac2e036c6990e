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
Hardening, item 1: fuzzing the running chain's inputs never gets a bad command out.

The lockstep chain runs in this process; after 10 s of tracking, a seeded fuzzer publishes
garbage on every input topic of the controllers (``odom``, ``trajectory/reference``,
``kinematic/cmd_vel``) for 10 s of simulated time: random floats with nan, inf, 1e308 and
denormals, random and invalid stamps (negative, ``nanosec >= 1e9``, far future, duplicated,
slightly ahead of the clock), random frame ids (empty, wrong, long, non-ASCII), broken
quaternions. Every command the kinematic controller and the compensator publish is recorded
where it is published (their publishers are wrapped) and must be finite and inside the limits;
after the fuzzer stops, the chain must track again. ``/clock`` and ``cmd_vel`` are not fuzzed
here: whoever may publish ``/clock`` moves every node's time (only SROS2 access control keeps a
rogue publisher off it), and the fake base's ``cmd_vel`` is test_hardening_inputs.py's.
"""

import math
import random

import pytest
from test_nodes_ros import _executor, _spin_until, ctx  # noqa: F401 (ctx: the fixture)

pytestmark = pytest.mark.ros

SPECIAL = (math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324, 0.0, -0.0, 1e30, 1e6)
FRAMES = ('odom', 'base_footprint', '', 'map', 'odom ', 'x' * 1000, 'odom\u00e9\u4e2d', '/odom')


class _Fuzzer:
    """Seeded garbage for the controllers' input topics."""

    def __init__(self, seed, node, clock_ns):
        from geometry_msgs.msg import TwistStamped
        from nav_msgs.msg import Odometry

        from kobuki_mrac.nodes import qos
        self.rng = random.Random(seed)
        self.clock_ns = clock_ns
        self.pubs = {
            'odom': (node.create_publisher(Odometry, 'odom', qos.qos_for(qos.ODOMETRY)),
                     self._odometry),
            'reference': (node.create_publisher(Odometry, 'trajectory/reference',
                                                qos.qos_for(qos.REFERENCE)), self._odometry),
            'u_c': (node.create_publisher(TwistStamped, 'kinematic/cmd_vel',
                                          qos.qos_for(qos.COMMAND)), self._twist),
        }
        self.sent = 0

    def value(self):
        r = self.rng.random()
        if r < 0.35:
            return self.rng.choice(SPECIAL)
        if r < 0.7:
            return self.rng.uniform(-2.0, 2.0)
        return self.rng.uniform(-1e4, 1e4) * self.rng.choice((1.0, 1e-6, 1e3))

    def frame(self, right):
        # mostly the right frame, so that the later checks see the messages too
        return right if self.rng.random() < 0.6 else self.rng.choice(FRAMES)

    def stamp(self, msg_header):
        rng = self.rng
        now = self.clock_ns()
        r = rng.random()
        if r < 0.4:  # close to the clock: ahead or behind by a few periods
            ns = max(now + rng.randint(-10, 10) * 20_000_000 + rng.choice((0, 1, 7_000_000)), 0)
            sec, nanosec = divmod(ns, 1_000_000_000)
        elif r < 0.55:
            sec, nanosec = now // 1_000_000_000 + rng.randint(10, 10 ** 6), 0
        elif r < 0.7:
            sec, nanosec = rng.randint(-2 ** 31, 2 ** 31 - 1), rng.randint(0, 2 ** 32 - 1)
        elif r < 0.8:
            sec, nanosec = 0, 0
        else:
            sec, nanosec = divmod(now, 1_000_000_000)  # the current stamp again
        msg_header.stamp.sec = int(sec)
        msg_header.stamp.nanosec = int(nanosec)
        msg_header.frame_id = self.frame('odom')

    def _odometry(self):
        from nav_msgs.msg import Odometry
        m = Odometry()
        self.stamp(m.header)
        m.child_frame_id = self.frame('base_footprint')
        p, q, t = m.pose.pose.position, m.pose.pose.orientation, m.twist.twist
        p.x, p.y, p.z = self.value(), self.value(), self.value()
        if self.rng.random() < 0.5:
            yaw = self.value()
            if math.isfinite(yaw):
                q.z, q.w = math.sin(yaw / 2.0), math.cos(yaw / 2.0)
        else:
            q.x, q.y, q.z, q.w = (self.value() for _ in range(4))
        t.linear.x, t.angular.z = self.value(), self.value()
        return m

    def _twist(self):
        from geometry_msgs.msg import TwistStamped
        m = TwistStamped()
        self.stamp(m.header)
        m.twist.linear.x, m.twist.angular.z = self.value(), self.value()
        return m

    def burst(self, n):
        for _ in range(n):
            pub, make = self.pubs[self.rng.choice(tuple(self.pubs))]
            pub.publish(make())
            self.sent += 1


class _Recorder:
    """Wrap a publisher: keep ``(v, w)`` of every message before it goes out."""

    def __init__(self, pub):
        self._pub = pub
        self.values = []

    def publish(self, msg):
        if isinstance(msg, bytes):  # the nodes publish serialized bytes (cdr.CdrWriter)
            from rclpy.serialization import deserialize_message
            msg = deserialize_message(msg, self._pub.msg_type)
        t = msg.twist if hasattr(msg, 'twist') else msg
        self.values.append((t.linear.x, t.angular.z))
        self._pub.publish(msg)

    def __getattr__(self, name):
        return getattr(self._pub, name)


def test_fuzzing_the_inputs_never_gets_a_bad_command_out_and_the_chain_recovers(ctx):  # noqa
    from rclpy.node import Node

    from kobuki_mrac.nodes.chain import build_chain, wait_connected
    chain = build_chain('kobuki-eight', 'mrac', seed=5, record=False, context=ctx,
                        overrides={'fake_kobuki': {'lockstep_timeout': 0.01}})
    kin, comp, base = chain.controller, chain.compensator, chain.base
    u_c_out = kin._cmd_pub = _Recorder(kin._cmd_pub)
    cmd_out = comp._cmd_pub = _Recorder(comp._cmd_pub)
    h = Node('fuzzer', context=ctx)
    fuzz = _Fuzzer(2026, h, lambda: base.stamp_ns)
    ex = _executor(ctx, *chain.nodes, h)
    try:
        wait_connected(chain, ex)
        _spin_until(ex, lambda: all(p.get_subscription_count() >= 1
                                    for p, _ in fuzz.pubs.values()))
        base.start()
        _spin_until(ex, lambda: base.sim_time >= 10.0, timeout=60.0)
        k = base.k
        while base.sim_time < 20.0:  # 10 s of simulated time under fire
            ex.spin_once(timeout_sec=0.05)
            if base.k != k:
                k = base.k
                fuzz.burst(3)
        during = len(cmd_out.values)
        _spin_until(ex, lambda: base.sim_time >= 45.0, timeout=120.0)
        errors = []
        t_end = base.sim_time
        while base.sim_time < t_end + 5.0:
            ex.spin_once(timeout_sec=0.05)
            out = kin.last_output
            errors.append(math.hypot(out.e1, out.e2))
    finally:
        chain.destroy()
        h.destroy_node()
        ex.shutdown()
    rejected = {name: {k: v for k, v in n.counters.items() if '_rejected.' in k}
                for name, n in (('kinematic', kin), ('compensator', comp))}
    print(f'fuzz: {fuzz.sent} garbage messages; commands {len(cmd_out.values)} '
          f'({during} up to the end of the fuzzing); rejected {rejected}; final tracking error '
          f'{max(errors) * 1e3:.2f} mm')
    for name, rec, lim in (('u_c', u_c_out, kin.config.limits),
                           ('cmd_vel', cmd_out, comp.config.limits)):
        bad = [(v, w) for v, w in rec.values if not lim.within(v, w, tol=0.0)]
        assert not bad, (name, bad[:5])
    assert fuzz.sent >= 1400
    # the checks did the work: many rejections, of many kinds, on both nodes
    for name in rejected:
        assert sum(rejected[name].values()) > 300, rejected
        assert len(rejected[name]) >= 5, rejected
    # alive and tracking again afterwards
    assert len(cmd_out.values) > during + 1000
    assert not comp.compensator.frozen
    assert max(errors) < 0.02, max(errors)
    assert comp.counters.get('bad_command', 0) == 0 and kin.counters.get('bad_command', 0) == 0
