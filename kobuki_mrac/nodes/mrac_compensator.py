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
``mrac_compensator``: ``u_c`` + odometry -> the base command (section 4 MRAC, core.mrac).

Topics (relative names):

- subscribes ``kinematic/cmd_vel`` (geometry_msgs/TwistStamped ``u_c``, stamped with the odometry
  it answers) and ``odom`` (nav_msgs/Odometry);
- publishes ``cmd_vel`` (geometry_msgs/Twist; TwistStamped with ``enable_stamped_cmd_vel``,
  stamped like ``u_c``, every command, zeros included, in ``frame_id``), once per ``u_c``
  message;
- publishes, once per ``u_c`` and in the same order (pair them by order, or by the stamp of
  ``mrac/reference_model``): ``mrac/reference_model`` (geometry_msgs/TwistStamped: ``v_m, w_m``),
  ``mrac/theta_hat`` (std_msgs/Float64MultiArray, 6 values, layout label
  ``theta_hat:theta1,...,theta6``), ``mrac/theta_c`` (8 values,
  ``theta_c:m1,m2,m3,m4,l1,l2,l3,l4``) and ``mrac/status`` (``status:saturated,adapting,frozen,
  excitation_v,excitation_w``, flags as 0/1);
- ``/diagnostics`` (1 Hz): adaptation state, excitation, saturation, watchdog, counters.

The measured velocity for a ``u_c`` stamped ``t`` is the odometry stamped ``t`` (waited for when
``u_c`` arrives first; the newest odometry not after ``t`` when that one never comes): a
function of the stamps, not of the arrival order.

Watchdog (timer, ROS clock, every ``input_timeout / 4``): when ``u_c`` or odometry has not
arrived (accepted) for ``input_timeout`` the node freezes the adaptation and publishes an
explicit zero command at once and then every control period (``control_period``, a timer that
only runs while the inputs are stale) for as long as they stay stale; a ``u_c`` answered while
the odometry is stale is answered with zero too. When the inputs return, the reference model
restarts from the measured velocity (``resume``, what was learnt is kept) and the adaptation is
released: no jump. ``mrac/reset`` (std_srvs/Trigger) restarts the estimate and the adaptation
(``reset``) from the measured velocity. Switching ``mode`` while running resumes the same way.
A zero command is also sent when the node stops.

Input checks (:mod:`.guard`, parameters ``input.*``): odometry and ``u_c`` with a bad stamp, a
wrong frame, non-finite or implausible values, a duplicated, out-of-order or far-future stamp
(odometry also: a broken quaternion, a jump) are rejected, counted per reason
(``odom_rejected.<reason>``, ``command_rejected.<reason>``), warned about (throttled) and
reported in ``/diagnostics``. A non-finite or implausible ``u_c`` is answered with zero (the
upstream controller is broken); the other rejected ``u_c`` are dropped. Suspect data (odometry
that is non-finite, out of range, badly oriented or jumped, a confirmed jump, a rejected
``u_c``) freezes the adaptation for ``input.suspect_hold`` seconds. After any zero sent outside
the control law the reference model restarts from the measured velocity at the next command.

Safety: every command is checked before it is published (finite and inside the limits); a bad
one is replaced by zero and counted.
"""

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.duration import Duration
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from kobuki_mrac.app.supervisor import AdaptationSupervisor
from kobuki_mrac.app.velocity_request import (INPUT_MODES, RequestHolder, RequestPolicy,
                                              VELOCITY)
from kobuki_mrac.core.mrac import MracCompensator
from kobuki_mrac.nodes import guard
from kobuki_mrac.nodes import params
from kobuki_mrac.nodes import qos
from kobuki_mrac.nodes import sync
from kobuki_mrac.nodes.convert import (diagnostic_array, labelled_array, ns_to_sec,
                                       odometry_fields, sec_to_ns, stamp_to_ns, twist_message,
                                       twist_stamped_message, twist_values)
from kobuki_mrac.nodes.runner import Counters, run, Throttle

__all__ = ['MracCompensatorNode', 'main', 'STATUS_NAMES']

_THROTTLE = 2.0
STATUS_NAMES = ('saturated', 'adapting', 'frozen', 'excitation_v', 'excitation_w')


class MracCompensatorNode(Node):
    """
    Run core.mrac.MracCompensator once per ``u_c`` message.

    Parameters
    ----------
    **kwargs
        Passed to ``rclpy.node.Node`` (``node_name`` defaults to ``mrac_compensator``).

    """

    def __init__(self, **kwargs):
        kwargs.setdefault('node_name', 'mrac_compensator')
        super().__init__(**kwargs)
        self.counters = Counters()
        self._params = params.ParameterSet(self, self._check, self._apply)
        self._params.declare(params.mrac_specs())
        dropin = self._params.declare([
            params.Spec('input_mode', 'paired', 'paired: u_c on kinematic/cmd_vel paired with '
                        'the odometry of its stamp; velocity: drop-in behind any velocity '
                        'source on cmd_vel_in, one update per odometry sample.',
                        read_only=True, choices=INPUT_MODES),
            params.Spec('request_timeout', 0.5, 'velocity mode: a request older than this [s] '
                        'is stale and the base gets zero.', read_only=True, lo=0.05, hi=0.6)])
        self._params.activate()
        cfg = self.config = params.build_mrac(self._params.values)
        self.compensator = MracCompensator(cfg.theta0, cfg.mode, cfg.gains, cfg.rls, cfg.limits,
                                           cfg.dt)
        self.supervisor = AdaptationSupervisor(cfg.supervisor, cfg.dt)
        self._stamped = self._params.values[params.STAMPED_SPEC_NAME]
        self._velocity_mode = dropin['input_mode'] == VELOCITY
        self.requests = RequestHolder(RequestPolicy(dropin['request_timeout'], cfg.limits))
        self._frame = self._params.values['frame_id']
        self._odom = sync.StampedBuffer(capacity=100)
        self._pending = None  # (stamp_ns, frame, (v_c, w_c)) waiting for its odometry
        self._last_uc_rx = None
        self._last_odom_rx = None
        self._stale_since = None  # ROS time [ns] the inputs went stale, None while fresh
        self._suspect_until = None  # ROS time [ns] the suspect-data hold ends
        self._needs_resume = False  # a zero went out outside the control law
        self.last_output = None
        self._n_adapting = 0
        self._n_updates = 0
        self._odom_guard = guard.OdomGuard()
        self._uc_guard = guard.CommandGuard()
        self._log = Throttle(self, self.counters, _THROTTLE)
        self._rejected_since_diag = {}
        self._rejected_odom = None  # stamp of the last rejected odometry
        self._rate = sync.RateCheck(sec_to_ns(cfg.dt))
        self._rate_warned = False

        self._cmd_pub = qos.publisher(self, TwistStamped if self._stamped else Twist,
                                      'cmd_vel', qos.COMMAND)
        self._model_pub = qos.publisher(self, TwistStamped, 'mrac/reference_model',
                                        qos.STATE)
        self._theta_pub = qos.publisher(self, Float64MultiArray, 'mrac/theta_hat',
                                        qos.STATE)
        self._theta_c_pub = qos.publisher(self, Float64MultiArray, 'mrac/theta_c',
                                          qos.STATE)
        self._status_pub = qos.publisher(self, Float64MultiArray, 'mrac/status',
                                         qos.STATE)
        self._diag_pub = qos.publisher(self, DiagnosticArray, '/diagnostics',
                                       qos.DIAGNOSTICS)
        qos.subscription(self, Odometry, 'odom', self._on_odom, qos.ODOMETRY_IN)
        if self._velocity_mode:
            qos.subscription(self, TwistStamped if self._stamped else Twist, 'cmd_vel_in',
                             self._on_request, qos.COMMAND)
        else:
            qos.subscription(self, TwistStamped, 'kinematic/cmd_vel', self._on_command,
                             qos.COMMAND)
        self.create_service(Trigger, 'mrac/reset', self._on_reset)
        self._watchdog = self.create_timer(cfg.input_timeout / 4.0, self._on_watchdog)
        # zero commands at the control rate while the inputs are stale (cancelled otherwise)
        self._zero_timer = self.create_timer(cfg.dt, self._on_zero_tick)
        self._zero_timer.cancel()
        self.create_timer(1.0, self._publish_diagnostics)
        theta0 = [float(x) for x in cfg.theta0.as_array()]
        self.get_logger().info(f'mode {cfg.mode}, theta0 {theta0}, '
                               f'cmd_vel as {"TwistStamped" if self._stamped else "Twist"}')

    # ------------------------------------------------------------------ parameters

    def _check(self, values):
        params.build_mrac(values)

    def _apply(self, names):
        old = self.config
        cfg = self.config = params.build_mrac(self._params.values)
        comp = self.compensator
        if cfg.gains != old.gains:
            comp.set_gains(cfg.gains)
        if cfg.rls != old.rls:
            comp.set_rls_gains(cfg.rls)
        if cfg.mode != old.mode:
            comp.mode = cfg.mode
            comp.resume(self._measured())
        if cfg.supervisor != old.supervisor or cfg.mode != old.mode:
            # the supervisor restarts (warm-up) with its new thresholds or the new mode
            comp.resume_adaptation()
            self.supervisor = AdaptationSupervisor(cfg.supervisor, cfg.dt)
        if cfg.input_timeout != old.input_timeout:
            self._watchdog.cancel()
            self.destroy_timer(self._watchdog)
            self._watchdog = self.create_timer(cfg.input_timeout / 4.0, self._on_watchdog)
        if cfg.suspect_hold != old.suspect_hold and self._suspect_until is not None:
            self._suspect_until = self._now_ns() + sec_to_ns(cfg.suspect_hold)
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

    def _measured(self):
        newest = self._odom.newest()
        return newest[1] if newest is not None else (0.0, 0.0)

    def _reject(self, topic, verdict):
        key = f'{topic}_rejected'
        self.counters.bump(key)
        self.counters.bump(f'{key}.{verdict.reason}')
        name = f'{topic} {verdict.reason}'
        self._rejected_since_diag[name] = self._rejected_since_diag.get(name, 0) + 1
        self._log.warn(key + verdict.reason, f'{topic} rejected ({verdict.reason}): '
                       f'{verdict.detail}')

    def _suspect(self, now, why):
        """Freeze the adaptation for ``input.suspect_hold`` from now on."""
        hold = self.config.suspect_hold
        if hold <= 0.0:
            return
        self._suspect_until = now + sec_to_ns(hold)
        self.counters.bump('suspect_holds')
        if not self.compensator.frozen:
            self.compensator.freeze(True)
            self._log.warn('suspect', f'{why}: adaptation frozen for {hold:g} s')

    def _hold_active(self, now):
        return self._suspect_until is not None and now < self._suspect_until

    def _on_odom(self, msg):
        f = odometry_fields(msg)
        now = self._now_ns()
        verdict = self._odom_guard.check(self.config.guard, f.valid_stamp, f.stamp_ns,
                                         f.frame_id, f.child_frame_id, f.x, f.y, f.yaw, f.v,
                                         f.w, f.quat, now)
        if not verdict.ok:
            self._reject('odom', verdict)
            if verdict.reason in guard.SUSPECT_REASONS:
                self._suspect(now, f'suspect odometry ({verdict.reason})')
            self._rejected_odom = f.stamp_ns
            if self._pending is not None and self._pending[0] <= f.stamp_ns:
                self._answer(*self._pending)  # its odometry will not come: the previous one
            return
        if verdict.restart:
            self._odom.clear()
            self._needs_resume = True
            self.counters.bump('odom_restarts')
            self.get_logger().info(f'odom: {verdict.detail}: buffer restarted')
        if verdict.jump:
            self.counters.bump('odom_jumps')
            self._suspect(now, 'odometry jump confirmed')
        self._odom.add(f.stamp_ns, (f.v, f.w))
        self._check_rate(f.stamp_ns)
        self.counters.bump('odom')
        self._last_odom_rx = now
        if self._pending is not None and self._odom.newest_stamp >= self._pending[0]:
            self._answer(*self._pending)
        if self._velocity_mode and self.requests.ever:
            held = self.requests.held(ns_to_sec(now))
            if held is None:
                self.counters.bump('request_stale_zeros')
                self._publish_zero(f.stamp_ns, f.child_frame_id)
            else:
                self._answer(f.stamp_ns, f.child_frame_id, held)

    def _on_request(self, msg):
        self._needs_resume |= not self.requests.ever  # first request: model from the measured
        offer = self.requests.offer(ns_to_sec(self._now_ns()), *twist_values(msg))
        self.counters.bump('requests')
        if offer.status != 'accepted':
            self.counters.bump(f'request_{offer.status}')
            self._log.warn('request' + offer.status, f'cmd_vel_in request {offer.status}: '
                           f'holding ({offer.v:g}, {offer.w:g})')

    def _on_command(self, msg):
        stamp = stamp_to_ns(msg.header.stamp)
        st = msg.header.stamp
        v_c, w_c = twist_values(msg)
        now = self._now_ns()
        verdict = self._uc_guard.check(self.config.guard, guard.stamp_valid(st.sec, st.nanosec),
                                       stamp, msg.header.frame_id, v_c, w_c, now)
        if not verdict.ok and verdict.reason not in (guard.NON_FINITE, guard.OUT_OF_RANGE):
            self._reject('command', verdict)  # dropped: the watchdog covers a silence
            return
        self._last_uc_rx = now
        self.counters.bump('u_c')
        if self._pending is not None:
            # the odometry of the previous u_c never came: answer it with what there is
            self._answer(*self._pending)
        if not verdict.ok:
            self._reject('command', verdict)
            self._suspect(now, f'rejected u_c ({verdict.reason})')
            self._publish_zero(stamp, msg.header.frame_id)
            return
        self._pending = (stamp, msg.header.frame_id, (v_c, w_c))
        newest = self._odom.newest_stamp
        if (newest is not None and newest >= stamp) or stamp == self._rejected_odom:
            self._answer(*self._pending)

    def _answer(self, stamp, frame, u_c):
        self._pending = None
        now = self._now_ns()
        timeout = sec_to_ns(self.config.input_timeout)
        if self._last_odom_rx is None or now - self._last_odom_rx > timeout:
            self.counters.bump('odom_stale_answers')
            self._log.warn('no_odom', 'u_c while the odometry is stale: zero sent')
            self._publish_zero(stamp, frame)
            return
        x = self._odom.get(stamp)
        if x is None:
            self.counters.bump('odom_unmatched')
            item = self._odom.at_or_before(stamp) or self._odom.newest()
            if abs(stamp - item[0]) > timeout:  # the odometry of this u_c is long gone
                self.counters.bump('odom_stale_answers')
                self._log.warn('no_odom', 'no recent odometry for this u_c: zero sent')
                self._publish_zero(stamp, frame)
                return
            x = item[1]
        comp = self.compensator
        if self._stale_since is not None:
            self._stale_since = None
            self._zero_timer.cancel()
            self.get_logger().info('inputs back: reference model restarted from the measured '
                                   'velocity')
        if self._needs_resume:
            comp.resume(x)
            self._needs_resume = False
        if comp.frozen and not self._hold_active(now):
            comp.freeze(False)
            self._suspect_until = None
            self.get_logger().info('adaptation released')
        try:
            out = comp.update(ns_to_sec(stamp), x, u_c)
        except (ValueError, ArithmeticError) as exc:  # the input checks should prevent both
            self.counters.bump('bad_command')
            self._log.error('failed', f'compensator failed ({exc}): zero sent, compensator '
                            'reset')
            comp.reset(x)  # a poisoned state must not fail every later period too
            self.supervisor.reset()
            self._suspect(now, 'compensator failure')
            self._publish_zero(stamp, frame)
            return
        st = self.supervisor.update(ns_to_sec(stamp), u_c, out, comp)
        if st.changed:
            text = (f'adaptation supervisor: {st.state}'
                    + (f' ({", ".join(st.reasons)})' if st.reasons else ''))
            if st.state in ('fixed', 'pass_through'):
                self.get_logger().warn(text)
            else:
                self.get_logger().info(text)
        self.last_output = out
        self._n_updates += 1
        self._n_adapting += int(out.adapting)
        if out.saturated:
            self.counters.bump('saturated')
        self._publish_command(stamp, frame, out.v_cmd, out.w_cmd)
        self._model_pub.publish(twist_stamped_message(stamp, frame, out.v_m, out.w_m))
        self._theta_pub.publish(labelled_array('theta_hat', params.THETA_NAMES, out.theta_hat))
        self._theta_c_pub.publish(labelled_array('theta_c', params.THETA_C_NAMES, out.theta_c))
        exc_v, exc_w = out.excitation
        self._status_pub.publish(labelled_array(
            'status', STATUS_NAMES, (float(out.saturated), float(out.adapting),
                                     float(comp.frozen), exc_v, exc_w)))

    def _publish_zero(self, stamp, frame):
        """Send a zero command outside the control law (the model restarts afterwards)."""
        self._needs_resume = True
        self._publish_command(stamp, frame, 0.0, 0.0)

    def _publish_command(self, stamp, frame, v, w):
        if not self.config.limits.within(v, w):
            self.counters.bump('bad_command')
            self._log.error('bad_command', f'command ({v}, {w}) non-finite or out of the '
                            'limits: zero sent')
            v, w = 0.0, 0.0
            self._needs_resume = True
        if self._stamped:  # one frame for every command, zeros included
            self._cmd_pub.publish(twist_stamped_message(stamp, self._frame, v, w))
        else:
            self._cmd_pub.publish(twist_message(v, w))
        self.counters.bump('commands')

    # ------------------------------------------------------------------ watchdog, services

    def _stale_inputs(self, now):
        timeout = sec_to_ns(self.config.input_timeout)
        watched = (('u_c', self._last_uc_rx),) if not self._velocity_mode else ()
        return [name for name, rx in watched + (('odom', self._last_odom_rx),)
                if rx is None or now - rx > timeout]

    def _on_watchdog(self):
        if self._last_uc_rx is None and self._last_odom_rx is None:
            return  # nothing ever came: nothing to stop
        if self._stale_since is not None:
            return  # the zero timer runs until an answer clears the state
        now = self._now_ns()
        stale = self._stale_inputs(now)
        if not stale:
            return
        self._stale_since = now
        self.counters.bump('watchdog_trips')
        self.compensator.freeze(True)
        self._log.warn('stale', f'stale input ({", ".join(stale)}): zero command every '
                       f'{self.config.dt:g} s, adaptation frozen')
        self._zero_timer.reset()
        self._on_zero_tick()

    def _on_zero_tick(self):
        if self._stale_since is None:
            self._zero_timer.cancel()
            return
        self._publish_zero(self._now_ns(), '')
        self.counters.bump('watchdog_zeros')

    def _on_reset(self, request, response):
        x = self._measured()
        self.compensator.reset(x)
        self.supervisor.reset()
        response.success = True
        response.message = f'compensator reset at measured velocity {x}'
        self.get_logger().info(response.message)
        return response

    def _publish_diagnostics(self):
        out = self.last_output
        comp = self.compensator
        now = self._now_ns()
        values = {'mode': self.config.mode, 'frozen': comp.frozen,
                  'watchdog': 'stale' if self._stale_since is not None else 'ok',
                  'suspect_hold': self._hold_active(now),
                  'adapting_fraction': (self._n_adapting / self._n_updates
                                        if self._n_updates else 0.0), **self.counters}
        sup = self.supervisor
        values.update({'supervisor': sup.state, 'supervisor_reasons': ', '.join(sup.reasons),
                       'supervisor_fallbacks': sup.n_fallbacks,
                       'supervisor_latched': sup.latched})
        level = DiagnosticStatus.OK
        message = 'adapting' if (out is not None and out.adapting) else 'running'
        if sup.state in ('fixed', 'pass_through'):
            level = DiagnosticStatus.WARN
            message = (f'adaptation supervisor: fallen back to {sup.state.replace("_", "-")}'
                       + (' (latched)' if sup.latched else '')
                       + (f': {", ".join(sup.reasons)}' if sup.reasons else ''))
        elif sup.state == 'warmup' and self.config.mode == 'mrac':
            message = 'warming up: pass-through until the estimate predicts the base'
        if out is not None:
            values.update({f'theta_hat.{n}': float(x)
                           for n, x in zip(params.THETA_NAMES, out.theta_hat)})
            values.update({f'theta_c.{n}': float(x)
                           for n, x in zip(params.THETA_C_NAMES, out.theta_c)})
            values['excitation_v'], values['excitation_w'] = (float(e) for e in out.excitation)
            values['saturated'] = out.saturated
            if out.saturated:
                level, message = DiagnosticStatus.WARN, 'command saturated'
        if out is None:
            message = 'waiting for u_c'
        if self._hold_active(now):
            level, message = DiagnosticStatus.WARN, 'suspect inputs: adaptation frozen'
        if self._rejected_since_diag:
            level = DiagnosticStatus.WARN
            message += '; rejected ' + ', '.join(
                f'{n} {k}' for k, n in sorted(self._rejected_since_diag.items()))
            self._rejected_since_diag = {}
        if self._stale_since is not None:
            level, message = DiagnosticStatus.WARN, 'inputs stale: zero command, base stopped'
        if self._rate.disagrees:
            level = DiagnosticStatus.WARN
            message += '; ' + self._rate.describe()
        self._n_adapting = self._n_updates = 0
        self._diag_pub.publish(diagnostic_array(now, [(
            f'{self.get_name()}: MRAC compensator', level, message, '', values)]))

    def destroy_node(self):
        """Send a zero command (the base must not keep the last one), then destroy."""
        if getattr(self, '_destroyed', False):
            return
        self._destroyed = True
        try:
            if self.context.ok():
                self._publish_command(self._now_ns(), '', 0.0, 0.0)
                # the process may exit right after: let the reliable readers take the zero
                self._cmd_pub.wait_for_all_acked(Duration(seconds=0.5))
        except Exception as exc:  # never fail the shutdown over the zero command
            self.get_logger().warn(f'could not send the zero command on shutdown: {exc}')
        super().destroy_node()


def main(args=None):
    """Run the node (console script ``mrac_compensator``)."""
    return run(MracCompensatorNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
