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
The four executables as separate processes, with their defaults (free running, wall clock).

``python -m kobuki_mrac.nodes.<name>`` is what the console scripts run. The processes share the
session's ROS_DOMAIN_ID (unique per session, conftest.py) with a listener in this process.
Wall-clock limits only stop a hung test; the assertions are on what flowed.
"""

import math
import os
import signal
import subprocess
import sys
import time

import pytest

from _processes import stop_process  # noqa: I100

pytestmark = pytest.mark.ros

NAMES = ('fake_kobuki', 'mrac_compensator', 'kinematic_controller', 'trajectory_generator')


def _stop(proc):
    return stop_process(proc, signal.SIGINT, 15.0)


def test_the_four_executables_run_as_separate_processes(tmp_path):
    import rclpy
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    env = dict(os.environ)
    env.setdefault('ROS_DOMAIN_ID', '0')
    ctx = Context()
    rclpy.init(context=ctx, domain_id=int(env['ROS_DOMAIN_ID']))
    node = Node('process_listener', context=ctx)
    odom, cmds = [], []
    node.create_subscription(Odometry, 'odom', lambda m: odom.append(m.twist.twist.linear.x), 100)
    node.create_subscription(Twist, 'cmd_vel', lambda m: cmds.append((m.linear.x, m.angular.z)),
                             100)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    procs, logs = {}, {}

    def spin_until(cond, timeout):
        deadline = time.monotonic() + timeout
        while not cond() and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        return cond()
    try:
        for name in NAMES:
            logs[name] = open(tmp_path / f'{name}.log', 'w')
            procs[name] = subprocess.Popen(
                [sys.executable, '-m', f'kobuki_mrac.nodes.{name}'], env=env,
                stdout=logs[name], stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        moving = spin_until(lambda: len(cmds) >= 100 and max(odom[-20:], default=0.0) > 0.1,
                            90.0)
        report = {n: (tmp_path / f'{n}.log').read_text()[-2000:] for n in NAMES}
        assert moving, (len(odom), len(cmds), report)
        assert all(math.isfinite(v) and math.isfinite(w) for v, w in cmds)
        assert max(abs(v) for v, _ in cmds) <= 0.7 + 1e-9
        # stopping the compensator sends an explicit zero
        assert _stop(procs['mrac_compensator']) == 0
        # the listener did not spin while the process stopped: drain what queued up meanwhile
        # (spin until nothing new came for 0.5 s), the zero is the last of it
        last = [len(cmds), time.monotonic()]

        def quiet():
            if len(cmds) != last[0]:
                last[:] = [len(cmds), time.monotonic()]
            return time.monotonic() - last[1] > 0.5
        spin_until(quiet, 10.0)
        assert cmds[-1] == (0.0, 0.0)
        for name in NAMES:
            assert _stop(procs[name]) == 0, (tmp_path / f'{name}.log').read_text()[-2000:]
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
                p.wait()
        for f in logs.values():
            f.close()
        node.destroy_node()
        ex.shutdown()
        rclpy.try_shutdown(context=ctx)


def test_a_node_waiting_for_clock_still_stops_and_bad_parameters_fail_cleanly(tmp_path):
    env = dict(os.environ)
    # use_sim_time without a /clock publisher: no timer ever fires, SIGINT must still work
    log = open(tmp_path / 'gen.log', 'w')
    try:
        proc = subprocess.Popen(
            [sys.executable, '-m', 'kobuki_mrac.nodes.trajectory_generator', '--ros-args', '-p',
             'use_sim_time:=true'], env=env, stdout=log, stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL)
        deadline = time.monotonic() + 60.0
        while 'lemniscate trajectory' not in (tmp_path / 'gen.log').read_text():
            assert proc.poll() is None and time.monotonic() < deadline
            time.sleep(0.1)
        assert _stop(proc) == 0
    finally:
        log.close()
    bad = subprocess.run(
        [sys.executable, '-m', 'kobuki_mrac.nodes.mrac_compensator', '--ros-args', '-p',
         'mode:=bogus'], env=env, capture_output=True, text=True, timeout=60,
        stdin=subprocess.DEVNULL)
    assert bad.returncode == 1
    assert "mode = 'bogus' is not one of" in bad.stderr


_PROBE = """
import os, signal, sys
from rclpy.node import Node
from kobuki_mrac.nodes.runner import run


class Probe(Node):
    def __init__(self):
        super().__init__('sigterm_probe')
        self.create_timer(0.01, self.tick)

    def tick(self):
        os.kill(os.getpid(), signal.SIGTERM)  # the handler runs inside this timer callback
        sum(range(10000))

    def destroy_node(self):
        print('destroyed', flush=True)
        super().destroy_node()


sys.exit(run(Probe, sys.argv))
"""


def test_sigterm_inside_a_callback_stops_quietly(tmp_path):
    """What launch and systemd send: no FATAL, no traceback, the node destroyed, exit 0."""
    probe = tmp_path / 'probe.py'
    probe.write_text(_PROBE)
    res = subprocess.run([sys.executable, str(probe)], env=dict(os.environ),
                         capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL)
    out = res.stdout + res.stderr
    assert res.returncode == 0, out
    assert 'destroyed' in res.stdout, out
    assert 'FATAL' not in out and 'Traceback' not in out and 'KeyboardInterrupt' not in out, out


def test_sigterm_stops_the_compensator_after_its_zero_command(tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray
    import rclpy
    from geometry_msgs.msg import Twist
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    ns = f'/sigterm_{os.getpid()}'
    ctx = Context()
    rclpy.init(context=ctx, domain_id=int(os.environ.get('ROS_DOMAIN_ID', '0')))
    node = Node('listener', namespace=ns, context=ctx)
    cmds = []
    node.create_subscription(Twist, 'cmd_vel', lambda m: cmds.append((m.linear.x, m.angular.z)),
                             100)
    # its diagnostics reaching us show that it has discovered this node's readers (under load
    # one side's matching can lag the graph by seconds, and the single zero would be lost)
    diags = []
    node.create_subscription(DiagnosticArray, '/diagnostics', lambda m: diags.extend(
        st.name for st in m.status if st.name.startswith('mrac_compensator')), 100)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    log = tmp_path / 'comp.log'
    proc = None
    try:
        with open(log, 'w') as f:
            proc = subprocess.Popen(
                [sys.executable, '-m', 'kobuki_mrac.nodes.mrac_compensator', '--ros-args', '-r',
                 f'__ns:={ns}'], env=dict(os.environ), stdout=f, stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL)
        deadline = time.monotonic() + 60.0
        while node.count_publishers(f'{ns}/cmd_vel') < 1 or 'mode mrac' not in log.read_text() \
                or not diags:
            assert proc.poll() is None and time.monotonic() < deadline, log.read_text()
            ex.spin_once(timeout_sec=0.05)
        settle = time.monotonic() + 1.0  # discovery both ways before the zero goes out
        while time.monotonic() < settle:
            ex.spin_once(timeout_sec=0.05)
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=20) == 0, log.read_text()
        deadline = time.monotonic() + 5.0
        while not cmds and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        assert cmds == [(0.0, 0.0)]
        text = log.read_text()
        assert 'FATAL' not in text and 'Traceback' not in text, text
    finally:
        if proc is not None and proc.poll() is None:
            proc.kill()
            proc.wait()
        node.destroy_node()
        ex.shutdown()
        rclpy.try_shutdown(context=ctx)


@pytest.mark.parametrize('node, args, expect', [
    ('mrac_compensator', ['-p', 'control_period:=0.0'], 'control_period out of range'),
    ('mrac_compensator', ['-p', 'input_timeout:=abc'], "expecting type 'DOUBLE'"),
    ('kinematic_controller', ['-p', 'tangent.zeta:=-1.0'], 'tangent.zeta'),
    ('trajectory_generator', ['-p', 'laps:=-1'], 'laps'),
    ('fake_kobuki', ['-p', 'seed:=abc'], 'seed'),
    # the drop-in compensator's input remapped onto its own output: it would answer itself
    ('mrac_compensator', ['-p', 'input_mode:=velocity', '-r', 'cmd_vel_in:=cmd_vel'],
     'both resolve to /cmd_vel'),
])
def test_a_refused_parameter_is_one_line_and_exit_1(tmp_path, node, args, expect):
    env = dict(os.environ, ROS_LOG_DIR=str(tmp_path), ROS_DOMAIN_ID='0',
               ROS_AUTOMATIC_DISCOVERY_RANGE='OFF')
    p = subprocess.run([sys.executable, '-m', f'kobuki_mrac.nodes.{node}', '--ros-args', *args],
                       env=env, capture_output=True, text=True, timeout=60,
                       stdin=subprocess.DEVNULL)
    lines = [ln for ln in p.stderr.splitlines() if ln.strip() and not ln.startswith('[')]
    assert p.returncode == 1 and 'Traceback' not in p.stderr, p.stderr
    assert len(lines) == 1 and expect in lines[0], p.stderr


def test_arguments_before_ros_args_are_named_not_silently_dropped(tmp_path):
    """``--params-file f.yaml`` without ``--ros-args``: rcl never reads it; the node says so."""
    env = dict(os.environ, ROS_LOG_DIR=str(tmp_path), ROS_DOMAIN_ID='0',
               ROS_AUTOMATIC_DISCOVERY_RANGE='OFF', PYTHONUNBUFFERED='1')
    proc = subprocess.Popen([sys.executable, '-m', 'kobuki_mrac.nodes.mrac_compensator',
                             '--params-file', 'mine.yaml'], env=env, stdin=subprocess.DEVNULL,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stderr.readline()  # the warning comes before the node starts
    finally:
        assert stop_process(proc, signal.SIGINT, 15.0) == 0
    assert line.strip() == ('MracCompensatorNode: warning: ignoring --params-file mine.yaml '
                            '(ROS arguments go after --ros-args)'), line
