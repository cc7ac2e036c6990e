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
The drop-in mode of ``mrac_compensator`` over topics (``input_mode: velocity``).

A harness owns ``/clock`` (``use_sim_time``) and a simulated Kobuki (core ``KobukiBase``, every
Kobuki effect on): each 20 ms it publishes the odometry and hands the node's ``cmd_vel`` answer
to the base. A source publishes requests on ``cmd_vel_in`` at its own rate and phase (the clock
is set to the request's time first, so requests arrive between odometry samples). Everything
is a function of simulated time: deterministic. The node's commands are compared with the
ROS-free :class:`kobuki_mrac.app.velocity_request.VelocityLoop` fed the same samples.
"""

import math

import numpy as np
import pytest
from test_nodes_ros import _executor, _spin_until, ctx  # noqa: F401 (ctx: the fixture)

from _lockstep import set_clock, settle  # noqa: I100

pytestmark = pytest.mark.ros

PERIOD = 20_000_000  # ns
#: the clock and the stamps the node sees start here (a zero stamp is an unset one: refused)
T0 = 1_000_000_000  # ns


class _Harness:

    def __init__(self, ctx, stamped=False, **overrides):  # noqa: F811
        from geometry_msgs.msg import Twist, TwistStamped
        from nav_msgs.msg import Odometry
        from rclpy.node import Node
        from rclpy.parameter import Parameter
        from rosgraph_msgs.msg import Clock

        from kobuki_mrac.core.base import BaseEffects, KobukiBase
        from kobuki_mrac.core.model import KobukiLimits, theta_set
        from kobuki_mrac.nodes import qos
        from kobuki_mrac.nodes.mrac_compensator import MracCompensatorNode
        # the supervisor off: the node is compared with the ROS-free loop alone
        ps = [Parameter('use_sim_time', value=True), Parameter('input_mode', value='velocity'),
              Parameter('enable_stamped_cmd_vel', value=stamped),
              Parameter('supervisor.enabled', value=False)]
        ps += [Parameter(k, value=v) for k, v in overrides.items()]
        self.comp = MracCompensatorNode(context=ctx, parameter_overrides=ps)
        self.node = Node('dropin_harness', context=ctx)
        self.stamped = stamped
        self.clock = self.node.create_publisher(Clock, '/clock', 10)
        self.odom = self.node.create_publisher(Odometry, 'odom', qos.qos_for(qos.ODOMETRY))
        cmd_type = TwistStamped if stamped else Twist
        self.req = self.node.create_publisher(cmd_type, 'cmd_vel_in', qos.qos_for(qos.COMMAND))
        self.cmds = []

        def on_cmd(m):
            tw = m.twist if stamped else m
            self.cmds.append((tw.linear.x, tw.angular.z, m.header.stamp if stamped else None))
        self.node.create_subscription(cmd_type, 'cmd_vel', on_cmd, 1000)
        self.base = KobukiBase(theta_set('kobuki_nominal'), KobukiLimits(), BaseEffects.kobuki(),
                               seed=0)
        self.ex = _executor(ctx, self.comp, self.node)
        _spin_until(self.ex, lambda: self.odom.get_subscription_count() >= 1
                    and self.req.get_subscription_count() >= 1
                    and self.clock.get_subscription_count() >= 1
                    and self.node.count_publishers('cmd_vel') >= 1)
        self.rows = []  # (t, v_meas, w_meas, v_cmd, w_cmd) per odometry sample

    def _set_clock(self, s):
        set_clock(self.ex, self.clock, self.comp, s)
        settle(self.ex)

    def request(self, s, v, w, stamp_ns=None):
        """Publish a request received at ``s`` [ns], its header stamped ``stamp_ns``."""
        from geometry_msgs.msg import Twist

        from kobuki_mrac.nodes.convert import twist_stamped_message
        self._set_clock(T0 + s)
        c = self.comp.counters
        n = c.get('requests', 0)
        if self.stamped:
            msg = twist_stamped_message(T0 + s if stamp_ns is None else stamp_ns, 'base_link', v,
                                        w)
        else:
            msg = Twist()
            msg.linear.x, msg.angular.z = float(v), float(w)
        self.req.publish(msg)
        _spin_until(self.ex, lambda: c.get('requests', 0) > n)

    def odometry(self, k):
        """Publish odometry sample ``k``, wait for the answer (if any), step the base."""
        from kobuki_mrac.nodes.convert import odometry_message
        s = k * PERIOD   # the rows' time; the node's is T0 later
        self._set_clock(T0 + s)
        c = self.comp.counters
        n_odom, n_cmd = c.get('odom', 0), len(self.cmds)
        m = self.base.measure()
        self.odom.publish(odometry_message(T0 + s, 'odom', 'base_footprint', m.x, m.y, m.yaw,
                                           m.v, m.w))
        _spin_until(self.ex, lambda: c.get('odom', 0) > n_odom)
        if self.comp.requests.ever:
            _spin_until(self.ex, lambda: len(self.cmds) > n_cmd)
        settle(self.ex)
        assert len(self.cmds) <= n_cmd + 1, 'more than one command for one odometry sample'
        v, w = self.cmds[-1][:2] if len(self.cmds) > n_cmd else (math.nan, math.nan)
        if len(self.cmds) > n_cmd:
            self.base.command(s * 1e-9, v, w)
        self.rows.append((s * 1e-9, m.v, m.w, v, w))
        self.base.step(0.02)

    def destroy(self):
        self.comp.destroy_node()
        self.node.destroy_node()
        self.ex.shutdown()


def _source(rate, duration, seed=0, phase_ns=3_700_000, silent_after=None, scale=1.0):
    """Seeded requests ``(receive ns, v, w)`` of a source at ``rate``, changing every ~1 s."""
    rng = np.random.default_rng(seed)
    period = int(round(1e9 / rate))
    out = []
    target = (0.0, 0.0)
    s = phase_ns
    while s < duration * 1e9 and (silent_after is None or s < silent_after * 1e9):
        if rng.random() < period / 1e9:
            target = (scale * float(rng.uniform(0.0, 0.4)),
                      scale * float(rng.uniform(-1.0, 1.0)))
        out.append((s, target[0], target[1]))
        s += period
    return out


def _run(h, requests, duration, stamp=None):
    it = iter(requests)
    nxt = next(it, None)
    for k in range(int(round(duration / 0.02)) + 1):
        while nxt is not None and nxt[0] <= k * PERIOD:
            h.request(nxt[0], nxt[1], nxt[2], None if stamp is None else stamp(nxt[0]))
            nxt = next(it, None)
        h.odometry(k)


def _offline(rows, requests, timeout=0.5, mode='mrac', integral=None):
    """Run the ROS-free loop on the same odometry samples and requests."""
    from kobuki_mrac.app.velocity_request import RequestHolder, RequestPolicy, VelocityLoop
    from kobuki_mrac.core.model import KobukiLimits, theta_set
    from kobuki_mrac.core.mrac import MracCompensator
    comp = MracCompensator(theta_set('kobuki_nominal'), mode, limits=KobukiLimits(),
                           integral=integral)
    loop = VelocityLoop(comp, RequestHolder(RequestPolicy(timeout, KobukiLimits())))
    out = []
    i = 0
    for t, v, w, _, _ in rows:
        while i < len(requests) and requests[i][0] * 1e-9 <= t + 1e-12:
            loop.holder.offer(requests[i][0] * 1e-9, requests[i][1], requests[i][2])
            i += 1
        st = loop.step(t, (v, w), t)
        out.append((st.v, st.w) if loop.holder.ever else (math.nan, math.nan))
    return np.array(out)


@pytest.mark.parametrize('rate', [5.0, 20.0, 50.0])
def test_dropin_follows_a_source_at_any_rate(ctx, rate):  # noqa: F811
    h = _Harness(ctx, theta0_set='kobuki_nominal')
    try:
        reqs = _source(rate, 6.0)
        _run(h, reqs, 6.0)
        rows = np.array(h.rows)
        cmd = rows[:, 3:5]
        got = ~np.isnan(cmd[:, 0])
        assert got.sum() == len(rows) - 1  # one command per odometry sample after the first
        assert np.all(np.abs(cmd[got, 0]) <= 0.7) and np.all(np.abs(cmd[got, 1]) <= math.pi)
        # the node computes what the ROS-free loop computes on the same samples
        ref = _offline(h.rows, reqs)
        np.testing.assert_allclose(cmd[got], ref[got], rtol=0, atol=1e-12)
        assert h.comp.counters.get('requests') == len(reqs)
    finally:
        h.destroy()


def test_dropin_with_the_inverse_of_the_creep(ctx):  # noqa: F811
    """The calibrated drop-in compensator (the inverse alone) over topics equals the loop's."""
    from kobuki_mrac.core.velocity_profiles import CALIBRATED_MODE, dropin_integral
    model = dropin_integral()
    params = {'integral.alpha': list(model.alpha), 'integral.tau': list(model.tau)}
    h = _Harness(ctx, mode=CALIBRATED_MODE, **params)
    try:
        assert h.comp.compensator.integral is not None
        reqs = _source(20.0, 6.0)
        _run(h, reqs, 6.0)
        rows = np.array(h.rows)
        cmd = rows[:, 3:5]
        got = ~np.isnan(cmd[:, 0])
        ref = _offline(h.rows, reqs, mode=CALIBRATED_MODE, integral=model)
        np.testing.assert_allclose(cmd[got], ref[got], rtol=0, atol=1e-12)
        # the inverse acts: a step of the request is answered with 1 / alpha of it at once
        held = _offline(h.rows, reqs, mode=CALIBRATED_MODE)
        assert np.max(np.abs(cmd[got] - held[got])) > 0.05
        assert np.all(np.abs(cmd[got, 0]) <= 0.7) and np.all(np.abs(cmd[got, 1]) <= math.pi)
    finally:
        h.destroy()


def test_dropin_silent_source_gets_zero_within_the_timeout(ctx):  # noqa: F811
    h = _Harness(ctx, theta0_set='kobuki_nominal')
    try:
        reqs = _source(20.0, 5.0, silent_after=2.0, scale=1.5)
        _run(h, reqs, 4.0)
        last = reqs[-1][0] * 1e-9
        rows = np.array(h.rows)
        zero = (rows[:, 3] == 0.0) & (rows[:, 4] == 0.0)
        after = rows[:, 0] > last + 0.5 + 1e-9
        assert np.all(zero[after])  # every command once the request is older than 0.5 s
        first = rows[after][0, 0]
        assert first <= last + 0.5 + 0.02 + 1e-9  # at the first odometry sample after it
        assert not np.all(zero[(rows[:, 0] > last - 0.3) & (rows[:, 0] <= last + 0.5)])
        assert h.comp.counters.get('request_stale_zeros') == int(after.sum())
        assert abs(rows[-1, 1]) < 0.01 and abs(rows[-1, 2]) < 0.02  # the base stopped
    finally:
        h.destroy()


def test_dropin_requests_beyond_the_limits_are_clipped(ctx):  # noqa: F811
    h = _Harness(ctx)
    try:
        reqs = [(3_700_000 + j * 50_000_000, 2.0, 4.0 * (-1) ** (j // 20))
                for j in range(60)]
        reqs[30] = (reqs[30][0], math.nan, 0.0)
        reqs[31] = (reqs[31][0], 0.3, math.inf)
        reqs[32] = (reqs[32][0], 1e6, 0.0)
        _run(h, reqs, 3.0)
        rows = np.array(h.rows)
        cmd = rows[1:, 3:5]
        assert np.all(np.isfinite(cmd))
        assert np.all(np.abs(cmd[:, 0]) <= 0.7 + 1e-12)
        assert np.all(np.abs(cmd[:, 1]) <= math.pi + 1e-12)
        c = h.comp.counters
        assert c.get('request_clipped') == 57
        assert c.get('request_non_finite') == 2 and c.get('request_implausible') == 1
        assert c.get('bad_command', 0) == 0
    finally:
        h.destroy()


def test_dropin_twist_stamped_with_foreign_stamps(ctx):  # noqa: F811
    """A source stamping with its own clock (zero, far ahead, behind) is held by receipt."""
    reqs = _source(20.0, 2.5)
    stamps = {0: lambda s: 0, 1: lambda s: s + 10**18, 2: lambda s: max(s - 7 * 10**9, 1)}
    runs = []
    for key in (None, 0, 1, 2):
        h = _Harness(ctx, stamped=key is not None)
        try:
            _run(h, reqs, 2.5, stamp=None if key is None else stamps[key])
            runs.append(np.array(h.rows)[:, 3:5])
            if key is not None:
                # the output is stamped with the odometry it answers, whatever the request's
                from kobuki_mrac.nodes.convert import stamp_to_ns
                got = [stamp_to_ns(c[2]) for c in h.cmds]
                assert got == [T0 + round(r[0] * 1e9) for r in h.rows[1:]]
        finally:
            h.destroy()
    for r in runs[1:]:
        np.testing.assert_array_equal(r, runs[0])
