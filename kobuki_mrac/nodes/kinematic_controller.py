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
``kinematic_controller``: odometry + reference -> the kinematic command ``u_c``.

Topics (relative names):

- subscribes ``odom`` (nav_msgs/Odometry) and ``trajectory/reference`` (nav_msgs/Odometry, see
  :mod:`.trajectory_generator`);
- publishes ``kinematic/cmd_vel`` (geometry_msgs/TwistStamped, ``u_c = (v_c, w_c)``; the header
  is the odometry's stamp and child frame, so the compensator knows which odometry it answers)
  and ``kinematic/tracking_error`` (geometry_msgs/Vector3Stamped: ``x = e1`` along-track [m],
  ``y = e2`` cross-track [m], ``z = e3`` heading error [rad], eq. (4.1), same stamp), and
  ``/diagnostics`` (1 Hz).

Event driven: exactly one ``u_c`` per odometry message, no timer in the loop. The reference for
an odometry stamp ``t`` is the reference sample stamped ``t`` or, between samples, the linear
interpolation of the two samples around ``t`` (yaw along the shorter arc); ``dv_r, dw_r`` (for
``dfl``) are central differences of the neighbouring samples. The controller waits for a
sample stamped after ``t`` (the generator publishes ``preview`` ahead, so it normally has one):
an odometry message that cannot be answered yet is held until that sample arrives (a newer
odometry message replaces it, counted as ``dropped``). This makes the command a function of
the stamps only, whatever the arrival order of the two topics (deterministic lockstep). No
command at all while the newest reference is older than the odometry by more than
``reference_timeout``: the compensator's watchdog then stops the base.

Input checks (:mod:`.guard`, parameters ``input.*``): odometry and reference samples with a
bad stamp, a wrong frame, non-finite or implausible values, a broken quaternion, a duplicated,
out-of-order or far-future stamp are rejected (counted per reason as ``odom_rejected.<reason>``
and ``reference_rejected.<reason>``, a throttled warning, reported in ``/diagnostics``); an
odometry jump (teleport, odometry reset) is rejected once and accepted when the next sample
confirms it, and then restarts the controller's state. Clock going back (a restarted
simulation) restarts the reference buffer.

A stale reference (the trajectory generator stopped or died): once the odometry passes the
newest reference sample no ``u_c`` is published (the controller never extrapolates the
reference), so the compensator's watchdog publishes zero at its control rate within its
``input_timeout``; this node reports ``reference stale`` (WARN) in ``/diagnostics``. No zero
``u_c`` is sent on purpose: the compensator is the one place that stops the base, and a zero
``u_c`` would only be followed through the reference model. When samples come again, commands
resume at once (the held odometry is answered).

A timer (1 Hz) only watches the inputs (throttled warnings, diagnostics) and resets the
controller's state (``dfl``) after an odometry gap.
"""

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.node import Node

from kobuki_mrac.core.dfl import DflController
from kobuki_mrac.core.kinematic import KinematicController
from kobuki_mrac.nodes import guard
from kobuki_mrac.nodes import params
from kobuki_mrac.nodes import qos
from kobuki_mrac.nodes import sync
from kobuki_mrac.nodes.convert import (all_finite, diagnostic_array, ns_to_sec, odometry_fields,
                                       OdomSample, sec_to_ns, twist_stamped_message,
                                       vector3_stamped)
from kobuki_mrac.nodes.runner import Counters, run, Throttle

__all__ = ['KinematicControllerNode', 'main']

_THROTTLE = 2.0  # s between repeated warnings


class KinematicControllerNode(Node):
    """
    Run ``tangent`` (core.kinematic) or ``dfl`` (core.dfl) once per odometry message.

    Parameters
    ----------
    **kwargs
        Passed to ``rclpy.node.Node`` (``node_name`` defaults to ``kinematic_controller``).

    """

    def __init__(self, **kwargs):
        kwargs.setdefault('node_name', 'kinematic_controller')
        super().__init__(**kwargs)
        self.counters = Counters()
        self._params = params.ParameterSet(self, self._check, self._apply)
        self._params.declare(params.kinematic_specs())
        self._params.activate()
        self.config = params.build_kinematic(self._params.values)
        cfg = self.config
        if cfg.kind == 'dfl':
            self.controller = DflController(cfg.dfl_gains, cfg.limits, cfg.dt,
                                            cfg.velocity_source)
        else:
            self.controller = KinematicController(cfg.gains, cfg.limits)
        self._refs = sync.ReferenceBuffer(capacity=400)
        self._pending = None  # (OdomSample, child_frame_id) waiting for a reference
        self._last_odom_rx = None
        self._last_ref_rx = None
        self._odom_gap = False
        self.last_output = None
        self._odom_guard = guard.OdomGuard()
        self._ref_guard = guard.ReferenceGuard()
        self._log = Throttle(self, self.counters, _THROTTLE)
        self._rejected_since_diag = {}
        self._rate = sync.RateCheck(sec_to_ns(cfg.dt))
        self._rate_warned = False

        self._cmd_pub = qos.publisher(self, TwistStamped, 'kinematic/cmd_vel',
                                      qos.COMMAND)
        self._err_pub = qos.publisher(self, Vector3Stamped, 'kinematic/tracking_error',
                                      qos.STATE)
        self._diag_pub = qos.publisher(self, DiagnosticArray, '/diagnostics',
                                       qos.DIAGNOSTICS)
        qos.subscription(self, Odometry, 'trajectory/reference', self._on_reference,
                         qos.REFERENCE)
        qos.subscription(self, Odometry, 'odom', self._on_odom, qos.ODOMETRY_IN)
        self.create_timer(1.0, self._on_watchdog)
        self.get_logger().info(f'{cfg.kind} controller, limits v <= {cfg.limits.v_max} m/s, '
                               f'w <= {cfg.limits.w_max} rad/s')

    # ------------------------------------------------------------------ parameters

    def _check(self, values):
        params.build_kinematic(values)

    def _apply(self, names):
        self.config = params.build_kinematic(self._params.values)
        if self.config.kind == 'dfl':
            self.controller.gains = self.config.dfl_gains
        else:
            self.controller.gains = self.config.gains
        self.get_logger().info(f'parameters changed: {", ".join(sorted(names))}')

    # ------------------------------------------------------------------ inputs

    def _now_ns(self):
        return self.get_clock().now().nanoseconds

    def _check_rate(self, stamp_ns):
        """Say once (and in /diagnostics) when odom disagrees with ``control_period``."""
        self._rate.add(stamp_ns)
        if self._rate.disagrees and not self._rate_warned:
            self._rate_warned = True
            self.counters.bump('log_warnings')
            self.get_logger().warning(self._rate.describe())

    def _reject(self, topic, verdict):
        key = f'{topic}_rejected'
        self.counters.bump(key)
        self.counters.bump(f'{key}.{verdict.reason}')
        self._rejected_since_diag[f'{topic} {verdict.reason}'] = \
            self._rejected_since_diag.get(f'{topic} {verdict.reason}', 0) + 1
        self._log.warn(key + verdict.reason, f'{topic} rejected ({verdict.reason}): '
                       f'{verdict.detail}')

    def _on_reference(self, msg):
        f = odometry_fields(msg)
        now = self._now_ns()
        verdict = self._ref_guard.check(self.config.guard, f.valid_stamp, f.stamp_ns,
                                        f.frame_id, f.x, f.y, f.yaw, f.v, f.w, f.quat, now)
        if not verdict.ok:
            self._reject('reference', verdict)
            return
        if verdict.restart:
            self._refs.clear()
            self.counters.bump('reference_restarts')
            self.get_logger().info(f'reference: {verdict.detail}: buffer restarted')
        self._refs.add(f.stamp_ns, (f.x, f.y, f.yaw, f.v, f.w))
        self.counters.bump('reference')
        self._last_ref_rx = now
        if self._pending is not None:
            self._process()

    def _on_odom(self, msg):
        f = odometry_fields(msg)
        now = self._now_ns()
        verdict = self._odom_guard.check(self.config.guard, f.valid_stamp, f.stamp_ns,
                                         f.frame_id, f.child_frame_id, f.x, f.y, f.yaw, f.v,
                                         f.w, f.quat, now)
        if not verdict.ok:
            self._reject('odom', verdict)
            return
        o = OdomSample(f.stamp_ns, f.x, f.y, f.yaw, f.v, f.w)
        self._check_rate(f.stamp_ns)
        self.counters.bump('odom')
        self._last_odom_rx = now
        if verdict.jump or verdict.restart:
            self.counters.bump('odom_jumps' if verdict.jump else 'odom_restarts')
            self._log.warn('odom_jump', f'odom: {verdict.detail}; controller state restarted')
        if self._odom_gap or verdict.jump or verdict.restart:
            self.controller.reset((o.x, o.y, o.yaw), (o.v, o.w))
            self._odom_gap = False
        if self._pending is not None:
            self.counters.bump('dropped')
            if len(self._refs):
                self._log.warn('superseded', 'odometry superseded before its reference arrived')
        self._pending = (o, msg.child_frame_id)
        self._process()

    def _process(self):
        o, frame = self._pending
        status, ref = self._refs.lookup(o.stamp_ns, sec_to_ns(self.config.reference_timeout))
        if status in (sync.WAIT, sync.EMPTY):
            return  # answered when the reference arrives (the watchdog warns if it never does)
        self._pending = None
        if status == sync.STALE:
            self.counters.bump('no_reference')
            self._log.warn('stale', 'reference older than reference_timeout: no command')
            return
        if status == sync.BEFORE:
            self.counters.bump('reference_before')
        out = self.controller.update(ns_to_sec(o.stamp_ns), (o.x, o.y, o.yaw), ref, (o.v, o.w))
        self.last_output = out
        v, w = out.v_c, out.w_c
        if not self.config.limits.within(v, w):
            self.counters.bump('bad_command')
            self._log.error('bad_command', f'controller output ({v}, {w}) non-finite or out of '
                            'the limits: zero sent')
            v, w = 0.0, 0.0
        if out.saturated:
            self.counters.bump('saturated')
        self._cmd_pub.publish(twist_stamped_message(o.stamp_ns, frame, v, w))
        if all_finite(out.e1, out.e2, out.e3):
            self._err_pub.publish(vector3_stamped(o.stamp_ns, frame, out.e1, out.e2, out.e3))
        self.counters.bump('commands')

    # ------------------------------------------------------------------ watchdog

    def _age(self, rx_ns, now_ns):
        return None if rx_ns is None else ns_to_sec(now_ns - rx_ns)

    def _on_watchdog(self):
        now = self._now_ns()
        odom_age = self._age(self._last_odom_rx, now)
        ref_age = self._age(self._last_ref_rx, now)
        timeout = self.config.reference_timeout
        problems = []
        if odom_age is None or odom_age > timeout:
            problems.append('no odom' if odom_age is None else f'odom {odom_age:.1f} s old')
            if odom_age is not None:
                self._odom_gap = True
        if ref_age is None or ref_age > timeout:
            problems.append('no reference' if ref_age is None
                            else f'reference stale ({ref_age:.1f} s old)')
        if problems and (odom_age is not None or ref_age is not None):
            self._log.warn('inputs', '; '.join(problems))
        if self._rejected_since_diag:
            problems.append('rejected ' + ', '.join(
                f'{n} {k}' for k, n in sorted(self._rejected_since_diag.items())))
            self._rejected_since_diag = {}
        if self._rate.disagrees:
            problems.append(self._rate.describe())
        level = DiagnosticStatus.WARN if problems else DiagnosticStatus.OK
        out = self.last_output
        values = {'controller': self.config.kind, **self.counters}
        if out is not None:
            values.update({'e1': out.e1, 'e2': out.e2, 'e3': out.e3})
        if self.config.kind == 'dfl':
            values['guard_count'] = self.controller.guard_count
        self._diag_pub.publish(diagnostic_array(now, [(
            f'{self.get_name()}: kinematic controller', level,
            '; '.join(problems) if problems else 'tracking', '', values)]))


def main(args=None):
    """Run the node (console script ``kinematic_controller``)."""
    return run(KinematicControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
