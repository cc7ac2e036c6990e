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
Hardening, item 3: kill -9 of any node of the chain stops the base; a restart converges again.

The four executables run as separate processes with their defaults (``fake_kobuki`` free
running on the wall clock, no lockstep) on a ROS domain of their own. Each node in turn gets
SIGKILL (no shutdown handler runs, no zero command on the way out): the base must stop, by the
fake base's 0.6 s command timeout (the compensator died) or by the compensator's explicit zeros
(anything upstream died, or the base itself), and once the node is started again the chain must
track the reference again. The wall-clock limits are generous and only stop a hung test; the
measured delays are printed, not asserted (simulated-time bounds are asserted in
test_hardening_staleness.py).
"""

import contextlib
import math
import os
import signal
import subprocess
import sys
import time

import pytest

from _domains import domain_id  # noqa: I100

pytestmark = pytest.mark.ros

NAMES = ('fake_kobuki', 'mrac_compensator', 'kinematic_controller', 'trajectory_generator')
#: what is killed, in this order (the base last: it restarts at its start pose)
KILL_ORDER = ('mrac_compensator', 'kinematic_controller', 'trajectory_generator', 'fake_kobuki')
#: tracking error below which the chain counts as converged [m], held for CONVERGED_SAMPLES
CONVERGED = 0.05
CONVERGED_SAMPLES = 50


class Processes:
    """The node processes of one test, always cleaned up."""

    def __init__(self, tmp_path, env, cwd=None):
        self.tmp_path = tmp_path
        self.env = env
        self.cwd = cwd
        self.procs = {}
        self.logs = {}
        self.starts = {}

    def start(self, name, *args):
        if name == 'trajectory_generator' and not args:
            # endless, as the old defaults were (a node started bare drives one lap after 5 s)
            args = ('--ros-args', '-p', 'laps:=0', '-p', 'start_delay:=1.0')
        n = self.starts[name] = self.starts.get(name, 0) + 1
        log = self.logs[name] = open(self.tmp_path / f'{name}.{n}.log', 'w')
        self.procs[name] = subprocess.Popen(
            [sys.executable, '-m', f'kobuki_mrac.nodes.{name}', *args], env=self.env,
            cwd=self.cwd, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        return self.procs[name]

    def kill(self, name):
        p = self.procs[name]
        p.send_signal(signal.SIGKILL)
        p.wait(timeout=10)
        self.logs[name].close()

    def tail(self):
        out = {}
        for f in sorted(self.tmp_path.glob('*.log')):
            out[f.name] = f.read_text()[-1500:]
        return out

    def stop_all(self):
        for p in self.procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for p in self.procs.values():
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        for f in self.logs.values():
            f.close()


class Listener:
    """The test's own node: commands, true state, tracking error, the base's diagnostics."""

    def __init__(self, domain):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import Twist, Vector3Stamped
        from nav_msgs.msg import Odometry
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        self.ctx = Context()
        rclpy.init(context=self.ctx, domain_id=domain)
        self.node = Node('failure_listener', context=self.ctx)
        self.cmds = []  # (wall, v, w)
        self.gt = []  # (wall, v, w)
        self.err = []  # (wall, |e|)
        self.timeouts = 0  # the fake base's own command timeouts (diagnostics)
        self.diag_times = []  # wall time of each of the fake base's diagnostics
        self.node.create_subscription(Twist, 'cmd_vel', lambda m: self.cmds.append(
            (time.monotonic(), m.linear.x, m.angular.z)), 1000)
        self.node.create_subscription(Odometry, 'fake_kobuki/ground_truth',
                                      lambda m: self.gt.append(
                                          (time.monotonic(), m.twist.twist.linear.x,
                                           m.twist.twist.angular.z)), 1000)
        self.node.create_subscription(Vector3Stamped, 'kinematic/tracking_error',
                                      lambda m: self.err.append(
                                          (time.monotonic(), math.hypot(m.vector.x,
                                                                        m.vector.y))), 1000)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 100)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)

    def _on_diag(self, msg):
        for st in msg.status:
            if st.hardware_id == 'fake_kobuki':
                self.diag_times.append(time.monotonic())
                v = {kv.key: kv.value for kv in st.values}
                self.timeouts = max(self.timeouts, int(v.get('base_command_timeouts', 0)))

    def spin_until(self, cond, timeout):
        deadline = time.monotonic() + timeout
        while not cond():
            if time.monotonic() > deadline:
                return False
            self.ex.spin_once(timeout_sec=0.02)
        return True

    def converged(self, since):
        e = [x for t, x in self.err if t >= since]
        moving = any(abs(v) > 0.05 for t, v, _ in self.gt[-50:] if t >= since)
        return len(e) >= CONVERGED_SAMPLES and max(e[-CONVERGED_SAMPLES:]) < CONVERGED \
            and moving

    def state(self, since):
        """Describe what came in since ``since`` (for a failure's message)."""
        e = [x for t, x in self.err if t >= since]
        gt = [(round(v, 3), round(w, 3)) for t, v, w in self.gt if t >= since]
        return (f'{len(e)} tracking errors since (last {CONVERGED_SAMPLES} max '
                f'{max(e[-CONVERGED_SAMPLES:]) if e else None}), {len(gt)} ground truths '
                f'(last {gt[-3:]}), {sum(1 for t, _, _ in self.cmds if t >= since)} commands '
                f'(last {self.cmds[-3:]}), {sum(1 for t in self.diag_times if t >= since)} base '
                f'diagnostics')

    def hears_all(self, since):
        """Tell whether commands and the base's diagnostics have come in since ``since``."""
        return any(t >= since for t, _, _ in self.cmds[-5:]) and \
            any(t >= since for t in self.diag_times[-2:])

    def stopped(self, since):
        gt = [(v, w) for t, v, w in self.gt if t >= since]
        return len(gt) >= 10 and all(abs(v) < 0.01 and abs(w) < 0.02 for v, w in gt[-10:])

    def zeros_after(self, since):
        return [t for t, v, w in self.cmds if t >= since and (v, w) == (0.0, 0.0)]

    def destroy(self):
        import rclpy
        self.node.destroy_node()
        self.ex.shutdown()
        rclpy.try_shutdown(context=self.ctx)


@contextlib.contextmanager
def converged_chain(tmp_path, env, domain, cwd=None):
    """
    Start the four node processes and wait until the chain converges; stop them at the end.

    Parameters
    ----------
    tmp_path : pathlib.Path
        Where their logs go.
    env : dict
        Their environment.
    domain : int
        The ROS domain of the listener (theirs is in ``env``).
    cwd : pathlib.Path, optional
        Where they run.

    Yields
    ------
    tuple
        ``(Processes, Listener)``.

    """
    procs = Processes(tmp_path, env, cwd=cwd)
    listener = Listener(domain)
    try:
        for name in NAMES:
            procs.start(name)
        t0 = time.monotonic()
        # converged, and the listener matched to every stream it judges by (under load DDS
        # discovery can take seconds longer for one topic than for the others)
        assert listener.spin_until(lambda: listener.converged(t0) and listener.hears_all(t0),
                                   90.0), procs.tail()
        yield procs, listener
    finally:
        procs.stop_all()
        listener.destroy()


def test_kill_9_of_any_node_stops_the_base_and_a_restart_converges(tmp_path):
    domain = domain_id(0)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_LOG_DIR=str(tmp_path / 'ros_log'),
               PYTHONUNBUFFERED='1')
    report = {}
    with converged_chain(tmp_path, env, domain) as (procs, listener):
        for name in KILL_ORDER:
            timeouts_before = listener.timeouts
            procs.kill(name)
            t_kill = time.monotonic()
            if name == 'fake_kobuki':
                # no base any more: the compensator notices the silent odometry and sends zeros
                assert listener.spin_until(lambda: len(listener.zeros_after(t_kill)) >= 25,
                                           10.0), procs.tail()
            else:
                assert listener.spin_until(lambda: listener.stopped(t_kill), 15.0), \
                    (name, procs.tail())
            zeros = listener.zeros_after(t_kill)
            if name == 'mrac_compensator':
                # nothing sends zeros: the fake base's own 0.6 s timeout stopped it. Every command
                # the listener has now was sent before the kill (the only publisher is dead); the
                # base counts a timeout only when it cuts a non-zero command (core/base.py), so
                # the count is expected when the compensator's last command was not a zero
                assert not zeros
                counted = listener.spin_until(lambda: listener.timeouts > timeouts_before, 10.0)
                last = listener.cmds[-5:]
                diags = sum(1 for t in listener.diag_times if t >= t_kill)
                assert counted or (last and last[-1][1:] == (0.0, 0.0)), (
                    f'no base timeout counted ({timeouts_before} -> {listener.timeouts}) in '
                    f'{diags} diagnostics since the kill; last commands (wall, v, w) {last}, '
                    f'kill at {t_kill:.3f}', procs.tail())
            else:
                # the compensator's watchdog: explicit zeros, at the control rate, still coming
                assert len(zeros) >= 25
                assert listener.spin_until(
                    lambda: len(listener.zeros_after(time.monotonic() - 0.5)) >= 5, 5.0)
            report[name] = {'first_zero_s': round(zeros[0] - t_kill, 3) if zeros else None,
                            'zeros_per_s': round(len(zeros) / max(zeros[-1] - zeros[0], 1e-9),
                                                 1) if len(zeros) > 1 else None,
                            'base_timeouts': listener.timeouts - timeouts_before}
            if name == 'mrac_compensator':  # the command the base kept executing
                report[name]['last_command'] = last[-1][1:]
            procs.start(name)
            t_restart = time.monotonic()
            assert listener.spin_until(lambda: listener.converged(t_restart)
                                       and listener.hears_all(t_restart), 90.0), (
                f'{name} restarted, no reconvergence seen within 90 s: '
                f'{listener.state(t_restart)}; logs:\n'
                + '\n'.join(f'--- {k}\n{v}' for k, v in procs.tail().items()))
            report[name]['reconverged_s'] = round(time.monotonic() - t_restart, 1)
        lim_v, lim_w = 0.7, math.pi
        assert all(math.isfinite(v) and math.isfinite(w) and abs(v) <= lim_v + 1e-9
                   and abs(w) <= lim_w + 1e-9 for _, v, w in listener.cmds)
        print('kill -9 report (wall clock):', report)
