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
The nodes over real rclpy topics, composed in one process.

Each test runs in a context of its own (a fresh DDS participant on the session's ROS_DOMAIN_ID,
which conftest.py makes unique per session). Runs use lockstep, so what is asserted depends on
simulated time only; the wall-clock limits in :func:`_spin_until` only stop a hung test.
"""

import math
import time

import numpy as np
import pytest

pytestmark = pytest.mark.ros

_DOMAIN_ENV = 'ROS_DOMAIN_ID'
#: the ROS time of a lockstep base's first step [ns] (kobuki_mrac.nodes.fake_kobuki)
LOCKSTEP_START = 1_000_000_000


@pytest.fixture
def ctx():
    """Yield an initialized rclpy context of its own, shut down afterwards."""
    import os

    import rclpy
    from rclpy.context import Context
    c = Context()
    rclpy.init(context=c, domain_id=int(os.environ.get(_DOMAIN_ENV, '0')))
    try:
        yield c
    finally:
        rclpy.try_shutdown(context=c)


def _executor(ctx, *nodes):
    from rclpy.executors import SingleThreadedExecutor
    ex = SingleThreadedExecutor(context=ctx)
    for n in nodes:
        ex.add_node(n)
    return ex


def _spin_until(ex, cond, timeout=30.0):
    deadline = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < deadline, 'timed out waiting (wall-clock guard)'
        ex.spin_once(timeout_sec=0.01)


def _payload(theta):
    from kobuki_mrac.core.scenarios import PAYLOAD_FACTORS as F
    return theta.replace(theta1=theta.theta1 * F['theta1'], theta2=theta.theta2 * F['theta2'],
                         theta3=F['theta3'], theta5=F['theta5'])


def _kobuki():
    """Return the fake base's parameters of every Kobuki effect."""
    from kobuki_mrac.core.base import BaseEffects
    from kobuki_mrac.presets import effects_parameters
    return effects_parameters(BaseEffects.kobuki())


def _run(ctx, duration, **kw):
    from kobuki_mrac.nodes.chain import build_chain, run_chain
    chain = build_chain(context=ctx, **kw)
    try:
        return run_chain(chain, duration)
    finally:
        chain.destroy()


# ------------------------------------------------------------------ chain vs core


def test_lockstep_runs_are_identical_and_faster_than_real_time(ctx, tmp_path):
    kw = {'scenario': 'kobuki-eight', 'controller': 'mrac', 'seed': 3,
          'overrides': {'fake_kobuki': {**_kobuki(), 'velocity_noise': [0.01, 0.02]}}}
    a = _run(ctx, 10.0, **kw)
    b = _run(ctx, 10.0, **kw)
    assert len(a) == len(b) == 501
    assert a.data.tobytes() == b.data.tobytes()
    a.to_csv(tmp_path / 'a.csv')
    b.to_csv(tmp_path / 'b.csv')
    assert (tmp_path / 'a.csv').read_bytes() == (tmp_path / 'b.csv').read_bytes()
    assert a.meta['lockstep_timeouts'] == 0
    assert a.meta['real_time_factor'] > 1.0, a.meta
    # the noise is really on: the measured and true velocities differ
    assert np.std(a['v_odom'] - a['v']) > 0.005


@pytest.mark.parametrize('kinematic, duration', [('tangent', 60.0), ('dfl', 30.0)])
def test_chain_over_topics_matches_core_sim(ctx, kinematic, duration):
    from kobuki_mrac.core.base import BaseEffects
    from kobuki_mrac.core.scenarios import get_scenario
    from kobuki_mrac.app.simulation import simulate_supervised
    from kobuki_mrac.core.sim import SimConfig
    sc = get_scenario('kobuki-eight')
    tr = _run(ctx, duration, scenario=sc.name, controller='mrac', kinematic=kinematic, seed=1,
              overrides={'fake_kobuki': _kobuki()})
    ref = simulate_supervised(sc, SimConfig(controller='mrac', kinematic=kinematic,
                                            duration=duration, seed=1,
                                            effects=BaseEffects.kobuki()))
    assert len(tr) == len(ref)
    np.testing.assert_array_equal(tr['t'], ref['t'])
    assert tr.meta['lockstep_timeouts'] == 0
    # the same rows as the simulator, every column, to rounding (the yaw goes through a
    # quaternion): measured 2.1e-14 at most over the 60 s (tangent) and 9.5e-15 over 12 s
    # (dfl: the simulator derives dv_r, dw_r from the reference samples as the node does,
    # core.trajectory.StreamedReference); asserted 1e-12
    np.testing.assert_allclose(tr.data, ref.data, rtol=0.0, atol=1e-12)


def test_mrac_beats_kinematic_only_on_a_pioneer_with_a_payload(ctx):
    from kobuki_mrac.core.metrics import tracking_metrics
    from kobuki_mrac.core.model import theta_set
    payload = [float(x) for x in _payload(theta_set('pioneer3dx')).as_array()]
    fake = {'plant': 'theta', 'theta': [float(x) for x in theta_set('pioneer3dx').as_array()],
            'theta_change.time': 20.0, 'theta_change.theta': payload}
    rms = {}
    for mode in ('mrac', 'kinematic'):
        tr = _run(ctx, 50.0, scenario='kobuki-eight', controller=mode,
                  overrides={'fake_kobuki': dict(fake)})
        rms[mode] = tracking_metrics(tr, (25.0, 50.0))['rms_position']
    # true-pose RMS measured: MRAC 27.1 mm, kinematic only 129.5 mm (0.21 x); asserted with a
    # 1.5 x margin on both (a 2x regression fails): <= 0.31 x kinematic and <= 41 mm
    assert rms['mrac'] <= 0.31 * rms['kinematic'], rms
    assert rms['mrac'] <= 0.041, rms


def test_pacer_hands_back_in_a_busy_executor_and_ends_when_done(ctx):
    # run_chain spins a lockstep run in turns (nodes.runner.Pacer): the executor's own timeout
    # is not checked while events keep coming (a message loop that never idles here), a turn
    # still ends within its period, and the spinning ends once the future is done
    from rclpy.node import Node
    from rclpy.task import Future
    from std_msgs.msg import Empty

    from kobuki_mrac.nodes.runner import make_executor, Pacer
    node = Node('pacer_loop', context=ctx)
    pub = node.create_publisher(Empty, 'pacer_loop', 10)
    count = [0]

    def echo(msg):
        count[0] += 1
        pub.publish(Empty())
    node.create_subscription(Empty, 'pacer_loop', echo, 10)
    ex = make_executor(ctx)
    ex.add_node(node)
    done = Future()
    try:
        _spin_until(ex, lambda: pub.get_subscription_count() == 1)
        pacer = Pacer(node, done, 0.05)
        pub.publish(Empty())
        for _ in range(3):
            n, t0 = count[0], time.monotonic()
            assert not pacer.spin(ex)
            assert time.monotonic() - t0 < 1.0 and count[0] > n  # busy, and handed back
        done.set_result(None)
        t0 = time.monotonic()
        assert pacer.spin(ex) and time.monotonic() - t0 < 0.01  # done: no more spinning
        pacer.destroy()
        assert not list(node.timers)
    finally:
        ex.shutdown()
        node.destroy_node()


# ------------------------------------------------------------------ parameters


def test_parameters_rejected_with_a_reason_and_gains_applied_while_running(ctx):
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    from kobuki_mrac.core.mrac import MracGains
    from kobuki_mrac.nodes.chain import build_chain, wait_connected
    chain = build_chain('kobuki-eight', 'mrac', context=ctx)
    client_node = Node('param_client', context=ctx)
    ex = _executor(ctx, *chain.nodes, client_node)
    try:
        wait_connected(chain, ex)
        chain.base.start()
        _spin_until(ex, lambda: chain.base.k >= 100)
        kin, comp, base = chain.controller, chain.compensator, chain.base

        r = kin.set_parameters([Parameter('tangent.zeta', value=-1.0)])[0]
        assert not r.successful and 'zeta' in r.reason
        r = kin.set_parameters([Parameter('controller', value='dfl')])[0]
        assert not r.successful and 'read-only' in r.reason
        r = comp.set_parameters([Parameter('mode', value='bogus')])[0]
        assert not r.successful and 'mrac' in r.reason
        r = base.set_parameters([Parameter('theta', value=[0.25, -0.25, 0.0, 1.0, 0.0, 1.0])])[0]
        assert not r.successful and 'theta2' in r.reason
        # an invalid batch changes nothing, not even its valid members
        r = comp.set_parameters_atomically([Parameter('mrac.sigma', value=0.5),
                                            Parameter('mrac.a_m', value=[20.0, -5.0])])
        assert not r.successful and 'a_m' in r.reason
        assert comp.compensator.gains.sigma == MracGains().sigma
        assert comp.get_parameter('mrac.sigma').value == MracGains().sigma

        # the same through the parameter service, as `ros2 param set` does it
        pc = AsyncParameterClient(client_node, 'mrac_compensator')
        assert pc.wait_for_services(timeout_sec=10.0)
        fut = pc.set_parameters([Parameter('input_timeout', value=5.0)])
        _spin_until(ex, fut.done)
        res = fut.result().results[0]
        assert not res.successful and 'input_timeout' in res.reason

        # valid gain changes are applied while the chain runs
        assert kin.set_parameters([Parameter('tangent.zeta', value=1.0)])[0].successful
        assert comp.set_parameters([Parameter('mrac.a_m', value=[10.0, 12.0])])[0].successful
        fut = pc.set_parameters([Parameter('rls.forgetting', value=0.99)])
        _spin_until(ex, fut.done)
        assert fut.result().results[0].successful
        assert kin.controller.gains.zeta == 1.0
        assert comp.compensator.gains.a_m == (10.0, 12.0)
        assert comp.compensator.gains.b_m_eff == (10.0, 12.0)
        assert comp.compensator.rls.gains.forgetting == 0.99
        k = base.k
        _spin_until(ex, lambda: base.k >= k + 100)
        assert base.counters.get('lockstep_timeouts', 0) == 0
        assert base.k <= kin.counters['commands'] <= base.k + 1  # one u_c per odometry
    finally:
        chain.destroy()
        client_node.destroy_node()
        ex.shutdown()


# ------------------------------------------------------------------ the fake base, stopping


class _Harness:
    """A node that records topics by stamp (and publishes what a test needs)."""

    def __init__(self, ctx, name='harness'):
        from geometry_msgs.msg import Twist
        from nav_msgs.msg import Odometry
        from rclpy.node import Node
        self.node = Node(name, context=ctx)
        self.gt = {}
        self.cmds = []
        self.node.create_subscription(Odometry, 'fake_kobuki/ground_truth', self._on_gt, 100)
        self.node.create_subscription(Twist, 'cmd_vel', lambda m: self.cmds.append(
            (m.linear.x, m.angular.z)), 100)

    def _on_gt(self, msg):
        from kobuki_mrac.nodes.convert import odometry_sample
        o = odometry_sample(msg)
        # keyed by the base's own time (a lockstep base starts its clock at LOCKSTEP_START)
        self.gt[round((o.stamp_ns - LOCKSTEP_START) * 1e-9, 6)] = o


def test_fake_base_stops_0_6_s_after_the_last_command(ctx):
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry
    from rclpy.parameter import Parameter

    from kobuki_mrac.nodes.convert import stamp_to_ns
    from kobuki_mrac.nodes.fake_kobuki import FakeKobuki
    # the timeout logic on the theta plant (a smooth first-order response to read it from)
    base = FakeKobuki(context=ctx, parameter_overrides=[
        Parameter('lockstep', value=True),
        Parameter('lockstep_autostart', value=False),
        # 50 ms: an answer is never late on a loaded machine (2 ms was: the last command then
        # landed a period late); the silent 1.6 s cost 4 s of wall time
        Parameter('lockstep_timeout', value=0.05), Parameter('plant', value='theta')])
    h = _Harness(ctx)
    pub = h.node.create_publisher(Twist, 'cmd_vel', 10)
    t_last = 1.0

    def answer(msg):
        if (stamp_to_ns(msg.header.stamp) - LOCKSTEP_START) * 1e-9 < t_last - 1e-9:
            m = Twist()
            m.linear.x = 0.3
            pub.publish(m)
    h.node.create_subscription(Odometry, 'odom', answer, 100)
    ex = _executor(ctx, base, h.node)
    try:
        _spin_until(ex, lambda: base._odom_pub.get_subscription_count() >= 1
                    and pub.get_subscription_count() >= 1)
        base.start()
        _spin_until(ex, lambda: base.sim_time >= 2.6)
    finally:
        base.destroy_node()
        h.node.destroy_node()
        ex.shutdown()
    v = {t: o.v for t, o in h.gt.items()}
    # last command at t = 0.98 s, executed a packet later; the base drops it once more than
    # 0.6 s + one packet have passed (strictly): the period from 1.60 s still has it, the
    # one from 1.62 s does not
    assert v[1.58] > 0.29 and v[1.62] >= v[1.6] >= v[1.58]  # still driven
    assert v[1.72] < v[1.64] < v[1.62]  # stopped from t = 1.62 s
    assert v[2.5] < 0.03
    assert base.base.n_timeouts == 1
    assert base.counters['lockstep_timeouts'] > 50  # the silent steps went by on the timeout


def test_stopping_the_chain_leaves_the_base_stopped(ctx):
    from kobuki_mrac.nodes.chain import build_chain, wait_connected
    chain = build_chain('kobuki-eight', 'mrac', stamped=False, context=ctx,
                        # 50 ms: no step without its command on a loaded machine (with 5 ms
                        # the chain lost the path under load)
                        overrides={'fake_kobuki': {'lockstep_timeout': 0.05}})
    h = _Harness(ctx)
    ex = _executor(ctx, *chain.nodes, h.node)
    comp = chain.compensator
    base = chain.base
    try:
        wait_connected(chain, ex)
        base.start()
        _spin_until(ex, lambda: base.sim_time >= 3.0)
        gt = base.base.ground_truth
        assert abs(gt.v) > 0.1 or abs(gt.w) > 0.5  # it is moving (driving or turning)
        n = len(h.cmds)
        ex.remove_node(comp)
        comp.destroy_node()  # sends the zero command first
        t_stop = base.sim_time
        # the wheel plant's PID unwinds its integral (1 s integral time): 1.5 cm/s are left
        # 1.5 s after the stop (measured), so the base is judged 3 s after it
        _spin_until(ex, lambda: base.sim_time >= t_stop + 3.0)
        assert len(h.cmds) > n and h.cmds[-1] == (0.0, 0.0)
        assert base.last_command == (0.0, 0.0)
        assert base.base.executing == (0.0, 0.0)
        assert abs(base.base.ground_truth.v) < 0.01
    finally:
        chain.destroy()
        h.node.destroy_node()
        ex.shutdown()


# ------------------------------------------------------------------ compensator watchdog


def test_compensator_watchdog_zero_then_smooth_resume(ctx):
    from geometry_msgs.msg import Twist, TwistStamped
    from nav_msgs.msg import Odometry
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock

    from kobuki_mrac.nodes.convert import (ns_to_stamp, odometry_message, stamp_to_ns,
                                           twist_stamped_message)
    from kobuki_mrac.nodes.mrac_compensator import MracCompensatorNode
    comp = MracCompensatorNode(context=ctx, parameter_overrides=[
        Parameter('use_sim_time', value=True)])
    h = Node('harness', context=ctx)
    clock = h.create_publisher(Clock, '/clock', 10)
    odom = h.create_publisher(Odometry, 'odom', 10)
    u_c = h.create_publisher(TwistStamped, 'kinematic/cmd_vel', 10)
    cmds, models = [], {}
    h.create_subscription(Twist, 'cmd_vel', lambda m: cmds.append((m.linear.x, m.angular.z)),
                          100)
    h.create_subscription(TwistStamped, 'mrac/reference_model', lambda m: models.__setitem__(
        stamp_to_ns(m.header.stamp), (m.twist.linear.x, m.twist.angular.z)), 100)
    ex = _executor(ctx, comp, h)
    period = 20_000_000

    def step(k, v, w, send_u_c=True, v_c=0.2, w_c=0.1):
        s = (k + 1) * period
        clock.publish(Clock(clock=ns_to_stamp(s)))
        odom.publish(odometry_message(s, 'odom', 'base_footprint', 0.0, 0.0, 0.0, v, w))
        if send_u_c:
            u_c.publish(twist_stamped_message(s, 'base_footprint', v_c, w_c))
            _spin_until(ex, lambda: s in models)
        else:
            t_end = time.monotonic() + 0.02
            while time.monotonic() < t_end:
                ex.spin_once(timeout_sec=0.005)
    try:
        _spin_until(ex, lambda: odom.get_subscription_count() >= 1
                    and u_c.get_subscription_count() >= 1
                    and clock.get_subscription_count() >= 1)
        for k in range(40):
            step(k, 0.2, 0.1)
        assert not comp.compensator.frozen and comp.counters['commands'] == 40
        n = len(cmds)
        for k in range(40, 75):  # 0.7 s without u_c
            step(k, 0.2, 0.1, send_u_c=False)
        assert comp.compensator.frozen
        assert comp.counters['watchdog_trips'] == 1
        assert len(cmds) > n and all(c == (0.0, 0.0) for c in cmds[n:])
        # inputs back: the reference model restarts from the measured velocity (no jump)
        step(75, 0.15, -0.05)
        assert models[76 * period] == (0.15, -0.05)
        assert not comp.compensator.frozen
        # non-finite inputs: odometry rejected, u_c answered with zero
        odom.publish(odometry_message(77 * period, 'odom', 'b', 0.0, 0.0, 0.0, math.nan, 0.0))
        n = len(cmds)
        u_c.publish(twist_stamped_message(77 * period, 'b', math.inf, 0.0))
        _spin_until(ex, lambda: len(cmds) > n and comp.counters.get('odom_rejected'))
        assert cmds[-1] == (0.0, 0.0) and comp.counters['command_rejected'] == 1
    finally:
        comp.destroy_node()
        h.destroy_node()
        ex.shutdown()


def test_kinematic_controller_rejects_non_finite_odometry(ctx):
    from geometry_msgs.msg import TwistStamped
    from nav_msgs.msg import Odometry
    from rclpy.node import Node

    from kobuki_mrac.core.trajectory import Line
    from kobuki_mrac.nodes.convert import odometry_message, reference_message
    from kobuki_mrac.nodes import qos
    from kobuki_mrac.nodes.kinematic_controller import KinematicControllerNode
    kin = KinematicControllerNode(context=ctx)
    h = Node('harness', context=ctx)
    ref_pub = h.create_publisher(Odometry, 'trajectory/reference', qos.qos_for(qos.REFERENCE))
    odom = h.create_publisher(Odometry, 'odom', 10)
    got = []
    h.create_subscription(TwistStamped, 'kinematic/cmd_vel', got.append, 10)
    ex = _executor(ctx, kin, h)
    line = Line(speed=0.3)
    try:
        _spin_until(ex, lambda: odom.get_subscription_count() >= 1
                    and ref_pub.get_subscription_count() >= 1)
        for k in range(5):
            ref_pub.publish(reference_message(k * 20_000_000, 'odom', line.sample(k * 0.02)))
        odom.publish(odometry_message(0, 'odom', 'b', math.nan, 0.0, 0.0, 0.0, 0.0))
        on_line = line.sample(0.02)
        odom.publish(odometry_message(20_000_000, 'odom', 'b', on_line.x, on_line.y, 0.0, 0.3,
                                      0.0))
        _spin_until(ex, lambda: got)
        assert kin.counters['odom_rejected'] == 1 and len(got) == 1
        assert got[0].twist.linear.x == pytest.approx(0.3)  # on the line: feedforward only
        assert got[0].header.stamp.nanosec == 20_000_000
    finally:
        kin.destroy_node()
        h.destroy_node()
        ex.shutdown()


# ------------------------------------------------------------------ trajectory services


def test_trajectory_start_pause_reset_services(ctx):
    from nav_msgs.msg import Odometry
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock
    from std_srvs.srv import SetBool, Trigger

    from kobuki_mrac.nodes import qos
    from kobuki_mrac.nodes.convert import ns_to_stamp, odometry_sample
    from kobuki_mrac.nodes.trajectory_generator import TrajectoryGenerator
    gen = TrajectoryGenerator(context=ctx, parameter_overrides=[
        Parameter('use_sim_time', value=True), Parameter('autostart', value=False),
        Parameter('start_delay', value=0.0), Parameter('preview', value=0.0)])
    h = Node('harness', context=ctx)
    clock = h.create_publisher(Clock, '/clock', 10)
    refs = {}
    # sample k is stamped (k + 1) periods: a ROS time of zero is a clock not set yet, the grid
    # starts at the first non-zero time
    h.create_subscription(Odometry, 'trajectory/reference', lambda m: refs.__setitem__(
        odometry_sample(m).stamp_ns // 20_000_000 - 1, odometry_sample(m)),
        qos.qos_for(qos.REFERENCE))
    ex = _executor(ctx, gen, h)

    def call(srv, cli, req):
        fut = cli.call_async(req)
        _spin_until(ex, fut.done)
        return fut.result()

    def tick_to(k):
        clock.publish(Clock(clock=ns_to_stamp((k + 1) * 20_000_000)))
        _spin_until(ex, lambda: k in refs)
    try:
        start = h.create_client(Trigger, 'trajectory/start')
        pause = h.create_client(SetBool, 'trajectory/pause')
        reset = h.create_client(Trigger, 'trajectory/reset')
        for c in (start, pause, reset):
            assert c.wait_for_service(timeout_sec=10.0)
        _spin_until(ex, lambda: clock.get_subscription_count() >= 1)
        assert not refs  # nothing before the clock is set
        for k in range(0, 11):
            tick_to(k)
        assert all(refs[k].v == 0.0 for k in range(11))  # waiting for start
        assert call('start', start, Trigger.Request()).success
        assert not call('start', start, Trigger.Request()).success  # already running
        for k in range(11, 31):
            tick_to(k)
        assert refs[30].v > 0.1 and refs[30].x != refs[11].x
        assert call('pause', pause, SetBool.Request(data=True)).success
        for k in range(31, 41):
            tick_to(k)
        assert refs[40].v == 0.0 and refs[40].x == refs[35].x
        assert call('pause', pause, SetBool.Request(data=False)).success
        for k in range(41, 51):
            tick_to(k)
        assert refs[50].v > 0.1
        assert call('reset', reset, Trigger.Request()).success
        tick_to(51)
        assert (refs[51].x, refs[51].y, refs[51].v) == (refs[0].x, refs[0].y, 0.0)
    finally:
        gen.destroy_node()
        h.destroy_node()
        ex.shutdown()


# ------------------------------------------------------------------ config files


@pytest.mark.parametrize('name, checks', [
    ('fake.yaml', {'fake_kobuki': {'encoders': True, 'command_delay': 1},
                   'mrac_compensator': {'rls.delay_steps': 1},
                   'trajectory_generator': {'laps': 3}}),
    ('turtlebot2.yaml', {'mrac_compensator': {'theta0': [0.25, 0.25, 0.0, 1.0, 0.0, 1.0],
                                              'limits.v_max': 0.7, 'mrac.a_m': [10.0, 10.0]},
                         'trajectory_generator': {'start_delay': 5.0}}),
    ('paper.yaml', {'trajectory_generator': {'trajectory': 'circle', 'circle.radius': 2.0},
                    'mrac_compensator': {'limits.v_max': math.inf},
                    'fake_kobuki': {'theta': [0.2604, 0.2509, -0.000499, 0.9965, 0.00263,
                                              1.0768]}}),
])
def test_presets_state_every_value_in_force(name, checks):
    """Each preset names every parameter of its nodes, and the nodes run exactly those."""
    import os
    from pathlib import Path

    import rclpy
    from rclpy.context import Context
    import yaml

    from kobuki_mrac.nodes.fake_kobuki import FakeKobuki
    from kobuki_mrac.nodes.kinematic_controller import KinematicControllerNode
    from kobuki_mrac.nodes.mrac_compensator import MracCompensatorNode
    from kobuki_mrac.nodes.trajectory_generator import TrajectoryGenerator
    from kobuki_mrac.presets import file_parameters
    path = Path(__file__).resolve().parents[1] / 'config' / name
    data = yaml.safe_load(path.read_text())
    c = Context()
    rclpy.init(context=c, args=['test', '--ros-args', '--params-file', str(path)],
               domain_id=int(os.environ.get(_DOMAIN_ENV, '0')))
    nodes = {}
    try:
        for cls in (TrajectoryGenerator, KinematicControllerNode, MracCompensatorNode,
                    FakeKobuki):
            n = cls(context=c)
            nodes[n.get_name()] = n
        for node_name, node in nodes.items():
            stated = file_parameters(data, node_name)
            if not stated:
                assert name == 'turtlebot2.yaml' and node_name == 'fake_kobuki'
                continue
            declared = [p for p in node.list_parameters([], 0).names
                        if not p.startswith('qos_overrides.')
                        and p not in ('use_sim_time', 'start_type_description_service')]
            missing = sorted(set(declared) - set(stated))
            assert not missing, f'{name} does not state {node_name}: {missing}'
            unknown = sorted(set(stated) - set(declared))
            assert not unknown, f'{name} sets what {node_name} does not have: {unknown}'
            for key in declared:
                got = node.get_parameter(key).value
                got = list(got) if isinstance(got, (list, tuple)) else got
                assert got == stated[key], (node_name, key, got, stated[key])
        for node_name, values in checks.items():
            for key, want in values.items():
                got = nodes[node_name].get_parameter(key).value
                assert (list(got) if isinstance(want, list) else got) == want, (node_name, key)
    finally:
        for n in nodes.values():
            n.destroy_node()
        rclpy.try_shutdown(context=c)
