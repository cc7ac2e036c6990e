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
  excitation_v,excitation_w``, flags as 0/1); each only while a subscription is matched (the
  topics are volatile: no one else would receive them);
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

Input checks (:mod:`kobuki_mrac.app.guard`, parameters ``input.*``): odometry and ``u_c`` with a
bad stamp, a wrong frame, non-finite or implausible values, a duplicated, out-of-order or
far-future stamp (odometry also: a broken quaternion, a jump) are rejected, counted per reason
(``odom_rejected.<reason>``, ``command_rejected.<reason>``), warned about (throttled) and reported
in ``/diagnostics``. A non-finite or implausible ``u_c`` is answered with zero (the upstream
controller is broken); the other rejected ``u_c`` are dropped. Suspect data (odometry that is
non-finite, out of range, badly oriented or jumped, a confirmed jump, a rejected ``u_c``) freezes
the adaptation for ``input.suspect_hold`` seconds. After any zero sent outside the control law the
reference model restarts from the measured velocity at the next command.

Safety: every command is checked before it is published (finite and inside the limits); a bad
one is replaced by zero and counted.

Latency: the command is published the moment the loop decides it, before the adaptation
supervisor and the telemetry of the period, as serialized bytes packed directly
(:class:`kobuki_mrac.nodes.cdr.CdrWriter`: the message rclpy would serialize).

The decisions (pairing, input checks, watchdog, holds, resume, diagnostics) are
:class:`kobuki_mrac.app.compensator_loop.CompensatorLoop`; this node declares the parameters,
converts the messages and publishes and logs what the loop returns.
"""

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.duration import Duration
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from kobuki_mrac.app import topics
from kobuki_mrac.app.compensator_loop import (Command, CompensatorLoop, STATUS_NAMES,
                                              Telemetry, THETA_C_NAMES, THETA_NAMES, ZeroTimer)
from kobuki_mrac.app.telemetry import Counters, Log
from kobuki_mrac.app.velocity_request import (INPUT_MODES, RequestHolder, RequestPolicy,
                                              VELOCITY)
from kobuki_mrac.nodes import cdr
from kobuki_mrac.nodes import parameters
from kobuki_mrac.nodes import params
from kobuki_mrac.nodes import qos
from kobuki_mrac.nodes.convert import (diagnostic_array, odometry_fields, twist_stamped_fields,
                                       twist_values)
from kobuki_mrac.nodes.runner import DIAGNOSTIC_LEVELS, run, Throttle, write_log

__all__ = ['MracCompensatorNode', 'main', 'STATUS_NAMES']

_THROTTLE = 2.0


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
        self._params = parameters.ParameterSet(self, self._check, self._apply)
        self._params.declare(params.mrac_specs())
        dropin = self._params.declare([
            params.Spec('input_mode', 'paired', 'paired: u_c on kinematic/cmd_vel paired with '
                        'the odometry of its stamp; velocity: drop-in behind any velocity '
                        'source on cmd_vel_in, one update per odometry sample.',
                        read_only=True, choices=INPUT_MODES),
            params.Spec('request_timeout', 0.5, 'velocity mode: a request older than this [s] '
                        'is stale and the base gets zero.', read_only=True, lo=0.05, hi=0.6)])
        self._params.activate()
        cfg = params.build_mrac(self._params.values)
        self._stamped = self._params.values[params.STAMPED_SPEC_NAME]
        velocity_mode = dropin['input_mode'] == VELOCITY
        requests = (RequestHolder(RequestPolicy(dropin['request_timeout'], cfg.limits))
                    if velocity_mode else None)
        # the base command is published the moment the loop decides it (the rest of the period
        # after it)
        self.loop = CompensatorLoop(cfg, self.counters, requests, self._publish_command)
        self._frame = self._params.values['frame_id']
        self._log = Throttle(self, self.counters, _THROTTLE)

        self._cmd_pub = qos.publisher(self, TwistStamped if self._stamped else Twist,
                                      topics.CMD_VEL, qos.COMMAND)
        self._model_pub = qos.publisher(self, TwistStamped, topics.REFERENCE_MODEL,
                                        qos.STATE)
        self._theta_pub = qos.publisher(self, Float64MultiArray, topics.THETA_HAT,
                                        qos.STATE)
        self._theta_c_pub = qos.publisher(self, Float64MultiArray, topics.THETA_C,
                                          qos.STATE)
        self._status_pub = qos.publisher(self, Float64MultiArray, topics.STATUS,
                                         qos.STATE)
        self._diag_pub = qos.publisher(self, DiagnosticArray, topics.DIAGNOSTICS,
                                       qos.DIAGNOSTICS)
        # the serialized bytes of each outgoing message, packed directly (cdr.CdrWriter)
        self._write_cmd = cdr.twist_stamped_writer() if self._stamped else cdr.twist_writer()
        self._write_model = cdr.twist_stamped_writer()
        self._write_theta = cdr.array_writer('theta_hat', THETA_NAMES)
        self._write_theta_c = cdr.array_writer('theta_c', THETA_C_NAMES)
        self._write_status = cdr.array_writer('status', STATUS_NAMES)
        # raw: the fields are read from the serialized bytes, no Python message built (cdr.py)
        self._read_odom = cdr.odometry_reader()
        self._read_command = cdr.stamped_twist_reader()
        qos.subscription(self, Odometry, topics.ODOM, self._on_odom, qos.ODOMETRY_IN, raw=True)
        if velocity_mode:
            req = qos.subscription(self, TwistStamped if self._stamped else Twist,
                                   topics.CMD_VEL_IN, self._on_request, qos.COMMAND)
            if req.topic_name == self._cmd_pub.topic_name:
                raise ValueError(f'{topics.CMD_VEL_IN} and {topics.CMD_VEL} both resolve to '
                                 f'{req.topic_name}: the compensator would take its own '
                                 'commands as requests; remap one (nav2.launch.xml: input, '
                                 'output)')
        else:
            qos.subscription(self, TwistStamped, topics.KINEMATIC_CMD_VEL, self._on_command,
                             qos.COMMAND, raw=True)
        self.create_service(Trigger, topics.MRAC_RESET, self._on_reset)
        self._watchdog = self.create_timer(cfg.input_timeout / 4.0, self._on_watchdog)
        # zero commands at the control rate while the inputs are stale (cancelled otherwise)
        self._zero_timer = self.create_timer(cfg.dt, self._on_zero_tick)
        self._zero_timer.cancel()
        self.create_timer(1.0, self._publish_diagnostics)
        theta0 = [float(x) for x in cfg.theta0.as_array()]
        self.get_logger().info(f'mode {cfg.mode}, theta0 {theta0}, '
                               f'cmd_vel as {"TwistStamped" if self._stamped else "Twist"}')

    # ------------------------------------------------------------------ the loop's state

    @property
    def config(self):
        """Return the configuration in force (:class:`kobuki_mrac.nodes.params.MracConfig`)."""
        return self.loop.config

    @property
    def compensator(self):
        """Return the core compensator: :class:`kobuki_mrac.core.mrac.MracCompensator`."""
        return self.loop.compensator

    @property
    def supervisor(self):
        """Return the adaptation supervisor."""
        return self.loop.supervisor

    @property
    def requests(self):
        """Return the held velocity requests in ``velocity`` input mode, else None."""
        return self.loop.requests

    @property
    def last_output(self):
        """Return the last core update (None before the first)."""
        return self.loop.last_output

    # ------------------------------------------------------------------ parameters

    def _check(self, values):
        params.build_mrac(values)

    def _apply(self, names):
        old = self.config
        cfg = params.build_mrac(self._params.values)
        self._emit(self.loop.reconfigure(cfg, self._now_ns()))
        if cfg.input_timeout != old.input_timeout:
            self._watchdog.cancel()
            self.destroy_timer(self._watchdog)
            self._watchdog = self.create_timer(cfg.input_timeout / 4.0, self._on_watchdog)
        self.get_logger().info(f'parameters changed: {self._params.describe(names)}')

    # ------------------------------------------------------------------ messages

    def _now_ns(self):
        return self.get_clock().now().nanoseconds

    def _on_odom(self, msg):
        """Take a raw subscription's bytes, or a message (a direct call)."""
        f = self._read_odom(msg) if isinstance(msg, bytes) else odometry_fields(msg)
        self._emit(self.loop.odometry(f, self._now_ns()))

    def _on_request(self, msg):
        self._emit(self.loop.request(*twist_values(msg), self._now_ns()))

    def _on_command(self, msg):
        """Take a raw subscription's bytes, or a message (a direct call)."""
        u = self._read_command(msg) if isinstance(msg, bytes) else twist_stamped_fields(msg)
        self._emit(self.loop.command(u.valid_stamp, u.stamp_ns, u.frame_id, u.v, u.w,
                                     self._now_ns()))

    def _emit(self, items):
        """Publish and log, in order, what the loop returned."""
        for item in items:
            if isinstance(item, Command):
                self._publish_command(item)
            elif isinstance(item, Telemetry):
                self._publish_telemetry(item)
            elif isinstance(item, Log):
                write_log(self, self._log, item)
            elif isinstance(item, ZeroTimer):
                if item.run:
                    self._zero_timer.reset()
                else:
                    self._zero_timer.cancel()

    def _publish_command(self, cmd):
        if self._stamped:  # one frame for every command, zeros included
            self._cmd_pub.publish(self._write_cmd(cmd.stamp_ns, self._frame, cmd.v, cmd.w))
        else:
            self._cmd_pub.publish(self._write_cmd(cmd.v, cmd.w))

    def _publish_telemetry(self, t):
        # volatile topics: with no subscription matched, no one would receive them
        out = t.out
        if self._model_pub.get_subscription_count():
            self._model_pub.publish(self._write_model(t.stamp_ns, t.frame, out.v_m, out.w_m))
        if self._theta_pub.get_subscription_count():
            self._theta_pub.publish(self._write_theta(out.theta_hat))
        if self._theta_c_pub.get_subscription_count():
            self._theta_c_pub.publish(self._write_theta_c(out.theta_c))
        if self._status_pub.get_subscription_count():
            self._status_pub.publish(self._write_status(t.status))

    # ------------------------------------------------------------------ watchdog, services

    def _on_watchdog(self):
        self._emit(self.loop.watchdog(self._now_ns()))

    def _on_zero_tick(self):
        self._emit(self.loop.zero_tick(self._now_ns()))

    def _on_reset(self, request, response):
        x = self.loop.reset()
        response.success = True
        response.message = f'compensator reset at measured velocity {x}'
        self.get_logger().info(response.message)
        return response

    def _publish_diagnostics(self):
        now = self._now_ns()
        level, message, values = self.loop.diagnostics(now)
        self._diag_pub.publish(diagnostic_array(now, [(
            f'{self.get_name()}: MRAC compensator', DIAGNOSTIC_LEVELS[level], message, '',
            values)]))

    def destroy_node(self):
        """Send a zero command (the base must not keep the last one), then destroy."""
        if getattr(self, '_destroyed', False):
            return
        self._destroyed = True
        try:
            if self.context.ok():
                self._emit(self.loop.stop_command(self._now_ns()))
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
