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
``kobuki_mrac calibrate``: identify the robot on the robot, in one command.

Put the robot in the middle of a free square of side ``--square`` metres (its axes along the
robot's heading), start the driver (kobuki_node: ``odom`` and ``cmd_vel``; remap with
``--odom-topic``/``--cmd-topic``), then::

    kobuki_mrac calibrate --square 1.0 --out runs/calibration

The tool answers each odometry sample with one command of a bounded excitation
(:mod:`kobuki_mrac.app.excitation`: spins in place, forward/backward lines, arcs and pauses,
speeds and accelerations below the Kobuki's, cut before the robot could leave the square; the
run is aborted if the odometry ever leaves it), records commands and odometry as a rosbag2 bag
(:class:`kobuki_mrac.bag.writer.BagRecorder`), identifies theta and the input delay on the first
part of the run with the existing identification (``kobuki_mrac tune``), checks the identified
twin's free run on the held-out rest (``--hold-out``, default the last 30 %), and writes into
``--out``:

- ``params.yaml``: ``mrac_compensator.theta0`` and the twin for ``fake_kobuki`` (``theta``,
  ``command_delay``), as ``kobuki_mrac tune`` writes it;
- ``dropin.yaml``: the drop-in mode's overlay for ``config/nav2.yaml``. With the creep of the
  firmware wheel loops' integral identified on the same part of the run
  (:func:`kobuki_mrac.core.wheel_integral.fit_wheel_integral`): ``mode: kinematic`` and
  ``integral.*``, the request through the inverse of the creep; without it (its fit's DC gain
  outside 0.8-1.25, its ``tau`` at an end of the grid or not 3 x the first-order fit's time
  constant, most of the response in the lag): ``theta0`` alone, the preset's MRAC;
- ``report.json``: theta, delay, fit figures, excitation verdicts, held-out R^2, the creep,
  the run;
- ``bag/``: the recording; ``path.png``, ``held_out.png``: the path in the square, the twin's
  free run against the measurement on the held-out part.

Progress goes to the terminal while it drives. Ctrl-C or SIGTERM, odometry older than
``--odom-timeout`` (wall clock; 2 s against the lockstep fake) or leaving the square sends a
zero command at once and writes nothing (exit 130 for Ctrl-C, 143 for SIGTERM, else 2 with the
reason). A run that does not excite both channels, or whose twin does not predict the held-out
part (R^2 < 0.9), is refused with the reason (exit 2, nothing written).

``--fake lockstep`` or ``--fake realtime`` runs against an in-process ``fake_kobuki`` instead of
a robot (``--fake-params FILE``: its parameters, e.g. a twin from an earlier calibration): the
round trip of the tests.
"""

import json
import math
import os
import signal
import sys
import time

import numpy as np

from kobuki_mrac.app import topics
from kobuki_mrac.app.calibration import creep_refusal, r2, refusal, twin_free_run
from kobuki_mrac.app.excitation import ExcitationPlanner, ExcitationPolicy, Geofence
from kobuki_mrac.core.wheel_integral import fit_wheel_integral
from kobuki_mrac.tools.common import (interrupt_status, output_dir, seed_arg, Terminated,
                                      tool_main, ToolParser, UserError, write_json)

__all__ = ['main', 'build_parser', 'run', 'identify_run', 'CalibrationResult', 'PACKET']

#: one Kobuki control packet [s]
PACKET = 0.02
#: wall-clock wait for the first odometry sample [s]
_FIRST_ODOM_TIMEOUT = 15.0
#: rest recorded after the excitation [s]
_TAIL = 1.0
#: odometry timeout against the in-process lockstep fake, wall clock [s]: the simulated base
#: does not move while nobody steps it, and a loaded machine can pause a process for longer
#: than a robot's 0.3 s (the fake steps anyway after its 1 s lockstep timeout)
_LOCKSTEP_STALE = 2.0


def identify_run(bag, end=None):
    """
    Identify theta and the delay from a bag: the one call into the identification.

    The identification lives in :mod:`kobuki_mrac.bag.tune` (``kobuki_mrac tune``); this is the
    only place that calls it.

    Parameters
    ----------
    bag : str
        The recorded bag.
    end : float, optional
        Use the messages up to this time after the first one [s] (the rest is held out).

    Returns
    -------
    tuple
        ``(Identification, delay_packets)``.

    """
    from kobuki_mrac.bag.identify import identify
    from kobuki_mrac.bag.series import read_series
    series = read_series(bag, cmd_topic='/' + topics.CMD_VEL, odom_topic='/' + topics.ODOM,
                         end=end)
    ident = identify(series, delay='auto', timeout='auto')
    packets = int(round(ident.delay / PACKET))
    return ident, packets


def _creep(samples, delay_steps, time_constants, progress):
    """
    Return ``(fit, why)``: the wheel loops' creep, and why dropin.yaml leaves it out (or None).

    ``delay_steps``: the command delay in odometry samples, as the identification found it
    (the fit searches from one below it to two above); ``why`` from
    :func:`kobuki_mrac.app.calibration.creep_refusal`.
    """
    dt = float(np.median(np.diff(samples[:, 0])))
    try:
        # the delay searched around the identification's (its first-order fit's delay need
        # not be the creep's best: the fast part's ringing moves it)
        fit = fit_wheel_integral(samples[:, 6:8], samples[:, 4:6], dt,
                                 range(max(0, delay_steps - 1), delay_steps + 3))
    except ValueError as exc:
        fit, why = None, f'no creep identified ({exc})'
    else:
        why = creep_refusal(fit, time_constants)
    if why:
        progress(f"calibrate: no inverse of the wheel loops' creep in dropin.yaml: {why}")
    return fit, why


def _dropin_yaml(theta, creep, source):
    """Return ``dropin.yaml``: the overlay of ``config/nav2.yaml`` for this robot."""
    import yaml
    comp = {'theta0': [float(f'{x:.6g}') for x in theta.as_array()]}
    if creep is not None:
        comp['mode'] = 'kinematic'
        comp['integral'] = {'alpha': [round(x, 4) for x in creep.alpha],
                            'tau': [round(x, 4) for x in creep.tau]}
        what = "the request through the inverse of the wheel loops' creep, no adaptive law"
    else:
        what = ("no inverse of the wheel loops' creep (report.json: integral.reason): "
                "config/nav2.yaml's MRAC with this theta0")
    head = (f'# Drop-in overlay of config/nav2.yaml identified by `kobuki_mrac calibrate` from '
            f'{source}: {what}\n')
    # any namespace, as config/nav2.yaml (nav2.launch.xml has a namespace argument)
    return head + yaml.safe_dump({'/**/mrac_compensator': {'ros__parameters': comp}},
                                 default_flow_style=None, sort_keys=False)


class CalibrationResult:
    """
    What a calibration run produced (also returned by :func:`run` for tests).

    Attributes
    ----------
    samples : numpy.ndarray
        One row per odometry sample: ``t, x, y, yaw, v, w, v_cmd, w_cmd``.
    theta : Theta
        Identified parameters.
    delay_packets : int
        Identified command delay.
    held_out : dict
        Free-run R^2 of the twin per channel on the held-out part.
    report : dict
        The report written.

    """

    def __init__(self, samples, theta, delay_packets, held_out, report):
        self.samples = samples
        self.theta = theta
        self.delay_packets = delay_packets
        self.held_out = held_out
        self.report = report


def _make_node(policy, recorder, odom_timeout, stamped, progress, context, sim_time):
    """Build the driving node (rclpy imported here: the module imports without ROS)."""
    from geometry_msgs.msg import Twist, TwistStamped
    from nav_msgs.msg import Odometry
    from rclpy.clock import Clock, ClockType
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    from kobuki_mrac.bag.writer import make_odometry, make_twist
    from kobuki_mrac.nodes import qos
    from kobuki_mrac.nodes.convert import odometry_fields, twist_message, twist_stamped_message

    class CalibrationDriver(Node):
        """Answer each odometry sample with the excitation; record; stop on any trouble."""

        def __init__(self):
            super().__init__('kobuki_calibrate', context=context, parameter_overrides=[
                Parameter('use_sim_time', value=sim_time)])
            self.state = 'waiting'
            self.reason = ''
            self.rows = []
            self.planner = None
            self._tail_until = None
            self._last_rx = None
            self._last_stamp = None
            self.skipped = 0   # odometry samples not taken (bad or non-increasing stamps)
            self._next_progress = 0.0
            self._pub = self.create_publisher(TwistStamped if stamped else Twist, topics.CMD_VEL,
                                              qos.qos_for(qos.COMMAND))
            self.create_subscription(Odometry, topics.ODOM, self._on_odom,
                                     qos.qos_for(qos.ODOMETRY))
            self.create_timer(0.02, self._watchdog, clock=Clock(clock_type=ClockType.STEADY_TIME))

        def matched(self):
            """Return True when the command publisher sees a subscriber."""
            return self._pub.get_subscription_count() >= 1

        def _send(self, stamp_ns, v, w):
            if stamped:
                self._pub.publish(twist_stamped_message(stamp_ns, 'base_footprint', v, w))
            else:
                self._pub.publish(twist_message(v, w))

        def stop(self, reason, state='aborted'):
            """Send zero at once (three times: a lost message must not keep the base going)."""
            for _ in range(3):
                self._send(self.get_clock().now().nanoseconds, 0.0, 0.0)
            if self.state not in ('done', 'aborted'):
                self.state, self.reason = state, reason

        def _watchdog(self):
            if self.state != 'running':
                return
            if time.monotonic() - self._last_rx > odom_timeout:
                self.stop(f'stale odometry: nothing for {odom_timeout:g} s (wall clock)')

        def _on_odom(self, msg):
            if self.state in ('done', 'aborted'):
                self._send(0, 0.0, 0.0) if self.state == 'aborted' else None
                return
            f = odometry_fields(msg)
            self._last_rx = time.monotonic()
            if not all(math.isfinite(z) for z in (f.x, f.y, f.yaw, f.v, f.w)):
                self.stop('non-finite odometry')
                return
            if not f.valid_stamp or (self._last_stamp is not None
                                     and f.stamp_ns <= self._last_stamp):
                # unset (zero), invalid, repeated or older: not a sample of the run (a zero
                # first stamp made every later one look like the end of the excitation)
                self.skipped += 1
                return
            self._last_stamp = f.stamp_ns
            now = self.get_clock().now().nanoseconds
            t = f.stamp_ns * 1e-9
            if self.planner is None:
                fence = Geofence(f.x, f.y, f.yaw, policy.side / 2.0)
                self.planner = ExcitationPlanner(policy, fence)
                self.state = 'running'
                self._t0 = t
            if not self.planner.fence.inside(f.x, f.y):
                lx, ly = self.planner.fence.local(f.x, f.y)
                self.stop(f'left the {policy.side:g} m square at ({lx:+.2f}, {ly:+.2f}) m')
                return
            cmd = self.planner.command(t, f.x, f.y, f.yaw, f.v)
            self._send(f.stamp_ns, cmd.v, cmd.w)
            self.rows.append((t, f.x, f.y, f.yaw, f.v, f.w, cmd.v, cmd.w))
            recorder.write('/odom', now, make_odometry(None, f.x, f.y, f.yaw, f.v, f.w,
                                                       stamp_ns=f.stamp_ns))
            recorder.write('/cmd_vel', now, make_twist(cmd.v, cmd.w))
            el = t - self._t0
            if el >= self._next_progress:
                lx, ly = self.planner.fence.local(f.x, f.y)
                progress(f'calibrate: {el:5.1f} / {policy.duration:g} s  {cmd.segment:<5s} '
                         f'v {cmd.v:+.2f} m/s  w {cmd.w:+.2f} rad/s  at ({lx:+.2f}, {ly:+.2f}) m '
                         f'in the {policy.side:g} m square')
                self._next_progress += 5.0
            if cmd.done:
                if self._tail_until is None:
                    self._tail_until = t + _TAIL
                elif t >= self._tail_until:
                    self.stop('', state='done')

    return CalibrationDriver()


def _fake_node(mode, params_file, context):
    from rclpy.parameter import Parameter

    from kobuki_mrac.nodes.fake_kobuki import FakeKobuki
    from kobuki_mrac.nodes.parameters import PARAMETER_ERRORS, undeclared
    overrides = {}
    if params_file:
        overrides = _fake_params(params_file)
    overrides.update({'lockstep': mode == 'lockstep', 'lockstep_autostart': False,
                      'use_sim_time': False})
    try:
        params = [Parameter(k, value=v) for k, v in overrides.items()]
    except TypeError as exc:   # a value no ROS parameter can hold (a mixed list, a null)
        raise UserError(f'--fake-params {params_file}: {exc}') from None
    try:
        node = FakeKobuki(context=context, parameter_overrides=params)
    except PARAMETER_ERRORS as exc:
        if not params_file:
            raise  # the tool's own overrides: a bug
        raise UserError(f'--fake-params {params_file}: {exc}') from None
    unknown = undeclared(node, overrides)
    if unknown:
        print(f'warning: --fake-params {params_file}: fake_kobuki declares no '
              f'{", ".join(unknown)} (ignored)', file=sys.stderr)
    return node


def _fake_params(path):
    import yaml
    try:
        with open(path) as f:
            data = yaml.safe_load(f)
    except OSError as exc:
        raise UserError(f'cannot read --fake-params {path}: {exc.strerror}') from None
    except yaml.YAMLError as exc:
        raise UserError(f'--fake-params {path} is not valid YAML: '
                        f'{str(exc).splitlines()[0]}') from None
    from kobuki_mrac.presets import file_parameters
    try:
        p = file_parameters(data, 'fake_kobuki') if isinstance(data, dict) else {}
    except ValueError as exc:
        raise UserError(f'--fake-params {path}: {exc}') from None
    if not p:
        raise UserError(f'--fake-params {path} has no fake_kobuki.ros__parameters')
    try:
        return {k: ([float(x) for x in v] if k == 'theta' else v) for k, v in p.items()}
    except (TypeError, ValueError):
        raise UserError(f'--fake-params {path}: theta must be a list of numbers') from None


def _drive(opts, policy, bag_path, progress, observe=None):
    """Run the excitation and record it; return the samples (raise on an abort)."""
    import rclpy
    from rclpy.context import Context

    from kobuki_mrac.bag.writer import BagRecorder
    from kobuki_mrac.nodes.runner import make_executor
    ctx = Context()
    rclpy.init(context=ctx, args=['--ros-args', '-r', f'odom:={opts.odom_topic}', '-r',
                                  f'cmd_vel:={opts.cmd_topic}'] if not opts.fake else None)
    nodes = []
    rec = BagRecorder(bag_path)
    driver = ex = None
    try:
        with rec:
            rec.add_topic('/cmd_vel', 'geometry_msgs/msg/Twist')
            rec.add_topic('/odom', 'nav_msgs/msg/Odometry')
            stale = opts.odom_timeout if opts.fake != 'lockstep' else max(opts.odom_timeout,
                                                                          _LOCKSTEP_STALE)
            driver = _make_node(policy, rec, stale, opts.stamped, progress, ctx,
                                sim_time=opts.fake == 'lockstep')
            nodes.append(driver)
            if opts.fake:
                nodes.append(_fake_node(opts.fake, opts.fake_params, ctx))
            ex = make_executor(ctx)
            for n in nodes:
                ex.add_node(n)
            t_start = time.monotonic()
            if opts.fake == 'lockstep':
                # start once both directions are matched: no message lost to discovery
                fake = nodes[1]
                while not (driver.matched() and fake.count_subscribers(topics.ODOM) >= 1
                           and fake.count_publishers(topics.CMD_VEL) >= 1):
                    ex.spin_once(timeout_sec=0.01)
                    if time.monotonic() - t_start > _FIRST_ODOM_TIMEOUT:
                        raise RuntimeError('in-process fake_kobuki not connected')
                fake.start()
            # Ctrl-C and SIGTERM set a flag polled between spins (never raised inside a
            # callback): the zero command goes out on a live context, then the interrupt
            stop = []
            old = {sig: signal.signal(sig, lambda signum, frame: stop.append(signum))
                   for sig in (signal.SIGINT, signal.SIGTERM)}
            try:
                while driver.state not in ('done', 'aborted'):
                    ex.spin_once(timeout_sec=0.05)
                    if stop:
                        raise Terminated() if stop[0] == signal.SIGTERM else KeyboardInterrupt()
                    if driver.state == 'waiting' and \
                            time.monotonic() - t_start > _FIRST_ODOM_TIMEOUT:
                        raise UserError(f'no odometry on {opts.odom_topic} within '
                                        f'{_FIRST_ODOM_TIMEOUT:g} s: is the driver running?')
            except KeyboardInterrupt:
                driver.stop('interrupted')
                raise
            finally:
                for sig, handler in old.items():
                    signal.signal(sig, handler)
            if driver.state == 'aborted':
                raise UserError(f'{driver.reason}: zero command sent, base stopped, nothing '
                                f'written')
    finally:
        if driver is not None and driver.state not in ('done', 'aborted'):
            driver.stop('stopped')
        if observe is not None and ex is not None:
            observe(ex, nodes)
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown(context=ctx)
    return np.array(driver.rows, dtype=float)


def _figures(samples, split, pred, policy, folder):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fence = Geofence(samples[0, 1], samples[0, 2], samples[0, 3], policy.side / 2.0)
    loc = [fence.local(x, y) for x, y in samples[:, 1:3]]
    fig, ax = plt.subplots(figsize=(5, 5))
    h = policy.side / 2.0
    ax.plot([-h, h, h, -h, -h], [-h, -h, h, h, -h], 'k-', label='square')
    hm = h - policy.margin
    ax.plot([-hm, hm, hm, -hm, -hm], [-hm, -hm, hm, hm, -hm], 'k:', label='planning margin')
    ax.plot([p[0] for p in loc], [p[1] for p in loc], 'b-', lw=0.8, label='odometry')
    ax.set_aspect('equal')
    ax.set_xlabel('x [m] (start heading)')
    ax.set_ylabel('y [m]')
    ax.legend(loc='upper right', fontsize=7)
    ax.set_title('calibration run')
    fig.savefig(os.path.join(folder, 'path.png'), dpi=110, bbox_inches='tight')
    plt.close(fig)
    t = samples[split:, 0]
    fig, axs = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    for ax, i, ch, unit, p in ((axs[0], 4, 'v', 'm/s', pred[0]),
                               (axs[1], 5, 'w', 'rad/s', pred[1])):
        ax.plot(t, samples[split:, i + 2], 'k:', lw=0.8, label='command')
        ax.plot(t, samples[split:, i], 'b-', lw=1.0, label='measured')
        ax.plot(t, p, 'r--', lw=1.0, label='twin (free run)')
        ax.set_ylabel(f'{ch} [{unit}]')
        ax.legend(loc='upper right', fontsize=7)
    axs[1].set_xlabel('t [s]')
    axs[0].set_title('held-out part: the identified twin against the measurement')
    fig.savefig(os.path.join(folder, 'held_out.png'), dpi=110, bbox_inches='tight')
    plt.close(fig)


def run(opts, progress=None, observe=None):
    """
    Run ``calibrate`` with parsed options.

    Parameters
    ----------
    opts : argparse.Namespace
        From :func:`build_parser`.
    progress : callable, optional
        Takes a progress line (default: print to stderr).
    observe : callable, optional
        Called with the executor and the nodes (driver first, then the fake) before they are
        destroyed, however the run ends (for tests).

    Returns
    -------
    CalibrationResult
        What was identified and written.

    """
    from kobuki_mrac.bag.tune import params_yaml

    if progress is None:
        def progress(line):
            print(line, file=sys.stderr, flush=True)
    try:
        policy = ExcitationPolicy(side=opts.square, margin=opts.margin, v_max=opts.v_max,
                                  w_max=opts.w_max, accel=opts.accel, alpha=opts.alpha,
                                  duration=opts.duration, seed=opts.seed)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    if not 0.1 <= opts.hold_out <= 0.5:
        raise UserError(f'--hold-out must be in [0.1, 0.5], got {opts.hold_out}')
    if opts.fake_params is not None:
        if not opts.fake:
            raise UserError("--fake-params needs --fake (it sets the fake base's parameters)")
        _fake_params(opts.fake_params)   # readable, before anything runs
    with output_dir(opts.out, opts.overwrite, inputs=(opts.fake_params,)) as tmp:
        bag = os.path.join(tmp, 'bag')
        samples = _drive(opts, policy, bag, progress, observe)
        progress(f'calibrate: recorded {len(samples)} samples; identifying')
        t = samples[:, 0]
        t_split = t[0] + (1.0 - opts.hold_out) * (t[-1] - t[0])
        split = int(len(t) - (t >= t_split).sum())
        ident, packets = identify_run(bag, end=t_split - t[0])
        creep, creep_why = _creep(samples[:split], ident.delay_steps,
                                  ident.theta.time_constants(), progress)
        params_text = params_yaml(ident.theta, packets,
                                  os.path.join(os.path.abspath(opts.out), 'bag'),
                                  tool='kobuki_mrac calibrate')
        dropin_text = _dropin_yaml(ident.theta, creep.model if creep_why is None else None,
                                   os.path.abspath(opts.out))
        pv, pw = twin_free_run(ident.theta, packets, t[split:], samples[split:, 4],
                               samples[split:, 5], samples[split:, 6], samples[split:, 7])
        held = {'v': r2(samples[split:, 4], pv), 'w': r2(samples[split:, 5], pw)}
        why = refusal(ident.channels, held, {'v': float(np.std(samples[split:, 6])),
                                             'w': float(np.std(samples[split:, 7]))})
        if why:
            raise UserError(f'calibration refused: {why} (nothing written)')
        with open(os.path.join(tmp, 'params.yaml'), 'w') as f:
            f.write(params_text)
        with open(os.path.join(tmp, 'dropin.yaml'), 'w') as f:
            f.write(dropin_text)
        _figures(samples, split, (pv, pw), policy, tmp)
        fence = Geofence(samples[0, 1], samples[0, 2], samples[0, 3], policy.side / 2.0)
        loc = [fence.local(x, y) for x, y in samples[:, 1:3]]
        report = {
            'theta': [float(x) for x in ident.theta.as_array()],
            'time_constants': ident.theta.time_constants(),
            'delay': {'samples': ident.delay_steps, 'seconds': ident.delay,
                      'command_delay_packets': packets},
            'timeout': {'seconds': ident.timeout, 'reason': ident.timeout_reason},
            'fit_identification_part': ident.channels,
            'held_out': {'fraction': opts.hold_out, 'from_t': float(t_split - t[0]),
                         'free_run_r2': held, 'twin': 'theta model with the identified command '
                         'delay, driven by the recorded commands from the measured start'},
            'warnings': list(ident.warnings),
            'integral': {**(creep.summary() if creep is not None else {}),
                         'written': creep_why is None, 'reason': creep_why},
            'run': {'samples': int(len(samples)), 'duration': float(t[-1] - t[0]),
                    'square': policy.side, 'margin': policy.margin,
                    'max_abs_x': float(max(abs(p[0]) for p in loc)),
                    'max_abs_y': float(max(abs(p[1]) for p in loc)),
                    'v_max': policy.v_max, 'w_max': policy.w_max, 'accel': policy.accel,
                    'alpha': policy.alpha, 'seed': policy.seed,
                    'source': f'fake_kobuki ({opts.fake})' if opts.fake else 'robot'},
        }
        write_json(os.path.join(tmp, 'report.json'), report)
    tc = ident.theta.time_constants()
    print('theta: ' + ', '.join(f'{x:.5g}' for x in ident.theta.as_array()))
    print(f'  tau_v {tc["tau_v"]:.3f} s, tau_w {tc["tau_w"]:.3f} s; delay {packets} packet(s)')
    for ch in ('v', 'w'):
        f = ident.channels[ch]
        print(f'  {ch}: excitation {f["verdict"]}; free-run R^2 {f["free_run"]["r2"]:.4f} '
              f'(identification part), {held[ch]:.4f} (held-out twin)')
    if creep_why is None:
        m = creep.model
        print(f"  wheel loops' creep: alpha {m.alpha[0]:.3f} / {m.alpha[1]:.3f}, "
              f'tau {m.tau[0]:.2f} / {m.tau[1]:.2f} s (dropin.yaml: its inverse)')
    for w in ident.warnings:
        print(f'warning: {w}')
    print(os.path.abspath(opts.out))
    return CalibrationResult(samples, ident.theta, packets, held, json.loads(json.dumps(
        report, default=float)))


def build_parser():
    """
    Return the argument parser of ``kobuki_mrac calibrate``.

    Returns
    -------
    ToolParser
        One-line mistakes.

    """
    p = ToolParser(prog='kobuki_mrac calibrate',
                   description='Drive a bounded excitation inside a free square, record it, '
                   'identify theta and the delay, check the fit on a held-out part, write the '
                   'params files and a report.')
    p.add_argument('--square', type=float, required=True,
                   help='side of the free square the robot stands in the middle of [m]')
    p.add_argument('--out', required=True, help='output folder (created; must be empty)')
    p.add_argument('--overwrite', action='store_true', help='replace a non-empty --out')
    p.add_argument('--duration', type=float, default=60.0,
                   help='excitation length [s], 10..600 (60)')
    p.add_argument('--v-max', type=float, default=0.3, help='speed limit [m/s] (0.3, < 0.7)')
    p.add_argument('--w-max', type=float, default=1.5,
                   help='turn rate limit [rad/s] (1.5, < pi)')
    p.add_argument('--accel', type=float, default=0.4,
                   help='acceleration [m/s^2] (0.4, < 0.5)')
    p.add_argument('--alpha', type=float, default=2.0,
                   help='angular acceleration [rad/s^2] (2.0, < 3.5)')
    p.add_argument('--margin', type=float, default=0.1,
                   help='planning margin inside the square [m] (0.1, < half the side)')
    p.add_argument('--seed', type=seed_arg, default=0, help='seed of the excitation (0)')
    p.add_argument('--hold-out', type=float, default=0.3,
                   help='fraction of the run held out for the fit check, 0.1..0.5 (0.3)')
    p.add_argument('--odom-timeout', type=float, default=0.3,
                   help='stop when the odometry is older than this, wall clock [s], 0.02..0.6 '
                   '(0.3)')
    p.add_argument('--odom-topic', default=topics.ODOM, help='odometry topic (odom)')
    p.add_argument('--cmd-topic', default=topics.CMD_VEL,
                   help='command topic (cmd_vel; kobuki_node: commands/velocity)')
    p.add_argument('--stamped', action='store_true', help='publish TwistStamped')
    p.add_argument('--fake', choices=('lockstep', 'realtime'), default=None,
                   help='drive an in-process fake_kobuki instead of a robot (default: '
                   'the robot)')
    p.add_argument('--fake-params', default=None,
                   help='params file for the fake (its fake_kobuki section)')
    return p


def main(args):
    """
    Run ``kobuki_mrac calibrate``.

    Parameters
    ----------
    args : argparse.Namespace or list of str
        The CLI namespace with ``rest``, or the argv list.

    Returns
    -------
    int
        0 done, 2 a mistake or a refused/aborted run (one line, nothing written), 130 Ctrl-C,
        143 SIGTERM.

    """
    def go(opts):
        if not (math.isfinite(opts.odom_timeout) and 0.02 <= opts.odom_timeout <= 0.6):
            raise UserError(f'--odom-timeout must be in [0.02, 0.6] s, got {opts.odom_timeout}')
        run(opts)
    try:
        return tool_main(args, build_parser, go)
    except KeyboardInterrupt as exc:   # Ctrl-C, or SIGTERM (tools.common.Terminated)
        print('kobuki_mrac: interrupted: zero command sent, nothing written', file=sys.stderr)
        return interrupt_status(exc)
