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
  ``y = e2`` cross-track [m], ``z = e3`` heading error [rad], eq. (4.1), same stamp; only
  while a subscription is matched: the topic is volatile, so no one else would receive it),
  and ``/diagnostics`` (1 Hz). ``u_c`` goes out first, as serialized bytes packed directly
  (:class:`kobuki_mrac.nodes.cdr.CdrWriter`: the message rclpy would serialize).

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

Input checks (:mod:`kobuki_mrac.app.guard`, parameters ``input.*``): odometry and reference samples
with a bad stamp, a wrong frame, non-finite or implausible values, a broken quaternion, a
duplicated, out-of-order or far-future stamp are rejected (counted per reason as
``odom_rejected.<reason>`` and ``reference_rejected.<reason>``, a throttled warning, reported in
``/diagnostics``); an odometry jump (teleport, odometry reset) is rejected once and accepted when
the next sample confirms it, and then restarts the controller's state. Clock going back (a
restarted simulation) restarts the reference buffer.

A stale reference (the trajectory generator stopped or died): once the odometry passes the
newest reference sample no ``u_c`` is published (the controller never extrapolates the
reference), so the compensator's watchdog publishes zero at its control rate within its
``input_timeout``; this node reports ``reference stale`` (WARN) in ``/diagnostics``. No zero
``u_c`` is sent on purpose: the compensator is the one place that stops the base, and a zero
``u_c`` would only be followed through the reference model. When samples come again, commands
resume at once (the held odometry is answered).

A timer (1 Hz) only watches the inputs (throttled warnings, diagnostics) and resets the
controller's state (``dfl``) after an odometry gap.

The decisions (pairing, input checks, watchdog, diagnostics) are
:class:`kobuki_mrac.app.kinematic_loop.KinematicLoop`; this node declares the parameters,
converts the messages and publishes and logs what the loop returns.
"""

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.node import Node

from kobuki_mrac.app import topics
from kobuki_mrac.app.kinematic_loop import KinematicCommand, KinematicLoop
from kobuki_mrac.app.telemetry import Counters
from kobuki_mrac.nodes import cdr
from kobuki_mrac.nodes import parameters
from kobuki_mrac.nodes import params
from kobuki_mrac.nodes import qos
from kobuki_mrac.nodes.convert import diagnostic_array, odometry_fields
from kobuki_mrac.nodes.runner import DIAGNOSTIC_LEVELS, run, Throttle, write_log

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
        self._params = parameters.ParameterSet(self, self._check, self._apply)
        self._params.declare(params.kinematic_specs())
        self._params.activate()
        cfg = params.build_kinematic(self._params.values)
        self.loop = KinematicLoop(cfg, self.counters)
        self._log = Throttle(self, self.counters, _THROTTLE)

        self._cmd_pub = qos.publisher(self, TwistStamped, topics.KINEMATIC_CMD_VEL,
                                      qos.COMMAND)
        self._err_pub = qos.publisher(self, Vector3Stamped, topics.TRACKING_ERROR,
                                      qos.STATE)
        self._diag_pub = qos.publisher(self, DiagnosticArray, topics.DIAGNOSTICS,
                                       qos.DIAGNOSTICS)
        # the serialized bytes of each outgoing message, packed directly (cdr.CdrWriter)
        self._write_cmd = cdr.twist_stamped_writer()
        self._write_err = cdr.vector3_stamped_writer()
        # raw: the fields are read from the serialized bytes, no Python message built (cdr.py)
        self._read_odom = cdr.odometry_reader()
        qos.subscription(self, Odometry, topics.REFERENCE, self._on_reference,
                         qos.REFERENCE, raw=True)
        qos.subscription(self, Odometry, topics.ODOM, self._on_odom, qos.ODOMETRY_IN, raw=True)
        self.create_timer(1.0, self._on_watchdog)
        self.get_logger().info(f'{cfg.kind} controller, limits v <= {cfg.limits.v_max} m/s, '
                               f'w <= {cfg.limits.w_max} rad/s')

    @property
    def config(self):
        """Return the configuration in force: a :class:`.params.KinematicConfig`."""
        return self.loop.config

    @property
    def controller(self):
        """Return the core controller: tangent or dfl."""
        return self.loop.controller

    @property
    def last_output(self):
        """Return the last core update (None before the first)."""
        return self.loop.last_output

    # ------------------------------------------------------------------ parameters

    def _check(self, values):
        params.build_kinematic(values)

    def _apply(self, names):
        self.loop.reconfigure(params.build_kinematic(self._params.values))
        self.get_logger().info(f'parameters changed: {self._params.describe(names)}')

    # ------------------------------------------------------------------ messages

    def _now_ns(self):
        return self.get_clock().now().nanoseconds

    def _odom_fields(self, msg):
        """Read a raw subscription's bytes, or a message (a direct call)."""
        return self._read_odom(msg) if isinstance(msg, bytes) else odometry_fields(msg)

    def _on_reference(self, msg):
        self._emit(self.loop.reference(self._odom_fields(msg), self._now_ns()))

    def _on_odom(self, msg):
        self._emit(self.loop.odometry(self._odom_fields(msg), self._now_ns()))

    def _emit(self, items):
        """Publish and log, in order, what the loop returned."""
        for item in items:
            if isinstance(item, KinematicCommand):
                self._cmd_pub.publish(self._write_cmd(item.stamp_ns, item.frame, item.v,
                                                      item.w))
                # volatile: with no subscription matched, no one would receive it
                if item.error is not None and self._err_pub.get_subscription_count():
                    self._err_pub.publish(self._write_err(item.stamp_ns, item.frame,
                                                          *item.error))
            else:
                write_log(self, self._log, item)

    # ------------------------------------------------------------------ watchdog

    def _on_watchdog(self):
        now = self._now_ns()
        self._emit(self.loop.watchdog(now))
        level, message, values = self.loop.diagnostics()
        self._diag_pub.publish(diagnostic_array(now, [(
            f'{self.get_name()}: kinematic controller', DIAGNOSTIC_LEVELS[level], message, '',
            values)]))


def main(args=None):
    """Run the node (console script ``kinematic_controller``)."""
    return run(KinematicControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
