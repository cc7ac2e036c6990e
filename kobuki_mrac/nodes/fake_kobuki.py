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
``fake_kobuki``: the simulated base (core.base.KobukiBase) behind kobuki_node's topics.

Topics (relative names):

- subscribes ``cmd_vel`` (geometry_msgs/Twist; TwistStamped with ``enable_stamped_cmd_vel``);
- publishes ``odom`` (nav_msgs/Odometry, ``odom_frame`` -> ``base_frame``, with kobuki_node's
  pose covariances) every ``control_period`` (50 Hz), ``joint_states`` (sensor_msgs/JointState:
  ``wheel_left_joint``, ``wheel_right_joint`` positions [rad] and velocities [rad/s]), the true
  state on ``fake_kobuki/ground_truth`` (nav_msgs/Odometry, same stamp), ``/diagnostics`` (1 Hz)
  and, in lockstep, ``/clock``.

The node maps parameters to a core configuration (:func:`kobuki_mrac.nodes.params.build_fake`)
and messages to ``KobukiBase.command`` / ``step`` / ``measure``; the Kobuki effects (encoding,
limiter, 0.6 s timeout, packet delay, encoders, gyro, noise, schedules, disturbances) are all in
the core. Non-finite commands, and commands beyond :data:`MAX_COMMAND` (no Kobuki command
encodes them; the core's int16 encoding of such a value would overflow), are rejected and
counted.

Free-running mode (default): a timer on the ROS clock steps the base on the grid
``t0 + k * control_period`` (catching up after a late tick) and publishes the odometry stamped
on that grid; a command is taken at its arrival time.

Lockstep mode (``lockstep``): the node owns the simulated time and publishes ``/clock``. Step
``k``: publish ``/clock = t_k``, then ``odom``, ``ground_truth``, ``joint_states`` stamped
``t_k``; wait for the answer; hand it to the base as the command at ``t_k``; advance the base by
one period; repeat. The answer is the first ``cmd_vel`` received after ``odom`` k with Twist
(the chain sends exactly one command per odometry), or the TwistStamped whose stamp is ``t_k``
with ``enable_stamped_cmd_vel`` (robust to stray or late messages). Without an answer within
``lockstep_timeout`` (wall clock) the base steps anyway with what it is executing; each timeout
is counted (diagnostics, throttled warning) and makes that run non-deterministic. The first step
waits until ``lockstep_subscribers`` subscribers see ``odom`` and ``cmd_vel`` has a publisher
(``lockstep_autostart``), or until :meth:`FakeKobuki.start` is called (the chain does that once
every connection in the process is matched). Simulated time starts at :data:`LOCKSTEP_START`
(1 s, so that the first odometry carries a valid, non-zero stamp; ``/clock`` holds that time
until the first step); the base's own time (the plant change and disturbance times) counts
from there.

Free running on ``use_sim_time``, the base waits for the clock to be set (a non-zero ROS time)
before its first odometry, for the same reason.

The plant is built in one place, :func:`make_base`.
"""

import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.task import Future
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState

from kobuki_mrac.app import schedule
from kobuki_mrac.app import topics
from kobuki_mrac.app.fake_base import odometry_covariances, wheel_joints
from kobuki_mrac.app.schedule import StampGrid
from kobuki_mrac.app.telemetry import Counters
from kobuki_mrac.core.base import KobukiBase
from kobuki_mrac.core.wheels import WheelBase
from kobuki_mrac.nodes import cdr
from kobuki_mrac.nodes import parameters
from kobuki_mrac.nodes import params
from kobuki_mrac.nodes import qos
from kobuki_mrac.nodes.convert import (all_finite, diagnostic_array, joint_state_message,
                                       ns_to_sec, sec_to_ns, twist_stamped_fields,
                                       twist_values)
from kobuki_mrac.nodes.runner import run

__all__ = ['FakeKobuki', 'main', 'make_base', 'MAX_COMMAND', 'LOCKSTEP_START']

#: largest |v| [m/s] or |w| [rad/s] taken from cmd_vel (the int16 mm/s speed of the driver's
#: protocol ends at 32.767 m/s)
MAX_COMMAND = 1000.0
_THROTTLE = 2.0
#: wall-clock period of the lockstep supervisor timer [s]
_LOCKSTEP_POLL = 0.005
#: polls the chain must stay connected before an autostart (0.1 s)
_READY_POLLS = 20
#: ROS time of the first lockstep step [ns]: a zero stamp means "no stamp" to ROS tools
LOCKSTEP_START = 1_000_000_000


def make_base(cfg):
    """
    Build the simulated plant of a fake base configuration (the one place that does).

    Parameters
    ----------
    cfg : kobuki_mrac.nodes.params.FakeConfig
        Plant, limits, effects, schedule, disturbances, seed and start pose.

    Returns
    -------
    kobuki_mrac.core.base.KobukiBase
        The base (a :class:`kobuki_mrac.core.wheels.WheelBase` with ``plant: wheels``, the
        default), reset at rest on the start pose.

    """
    if cfg.plant == 'wheels':
        base = WheelBase(cfg.wheels, cfg.limits, cfg.effects, cfg.events, cfg.disturbances,
                         seed=cfg.seed)
    else:
        base = KobukiBase(cfg.theta, cfg.limits, cfg.effects, cfg.schedule, cfg.disturbances,
                          seed=cfg.seed)
    base.reset(tuple(cfg.start) + (0.0, 0.0))
    return base


class FakeKobuki(Node):
    """
    A simulated Kobuki base with kobuki_node's interface, free running or in lockstep.

    Parameters
    ----------
    **kwargs
        Passed to ``rclpy.node.Node`` (``node_name`` defaults to ``fake_kobuki``).

    """

    def __init__(self, **kwargs):
        kwargs.setdefault('node_name', 'fake_kobuki')
        super().__init__(**kwargs)
        self.counters = Counters()
        self._params = parameters.ParameterSet(self, self._check, self._apply)
        self._params.declare(params.fake_specs())
        self._params.activate()
        v = self._params.values
        cfg = self.config = params.build_fake(v)
        self.base = make_base(cfg)
        self.dt = cfg.dt
        self._period_ns = sec_to_ns(cfg.dt)
        self.k = 0
        self.lockstep = v['lockstep']
        self._stamped = v[params.STAMPED_SPEC_NAME]
        self._frames = (v['odom_frame'], v['base_frame'])
        self._joints = (v['wheel_left_joint_name'], v['wheel_right_joint_name'])
        self.last_command = None

        self._odom_pub = qos.publisher(self, Odometry, topics.ODOM, qos.ODOMETRY)
        self._gt_pub = qos.publisher(self, Odometry, topics.GROUND_TRUTH,
                                     qos.ODOMETRY)
        self._joint_pub = qos.publisher(self, JointState, topics.JOINT_STATES,
                                        qos.JOINT_STATES)
        self._diag_pub = qos.publisher(self, DiagnosticArray, topics.DIAGNOSTICS,
                                       qos.DIAGNOSTICS)
        # the serialized bytes of each outgoing message, packed directly (cdr.CdrWriter)
        self._write_odom = cdr.odometry_writer()
        self._write_gt = cdr.odometry_writer()
        self._write_clock = cdr.clock_writer()
        # raw: the command is read from the serialized bytes, no Python message built (cdr.py)
        self._read_cmd = cdr.stamped_twist_reader() if self._stamped else cdr.twist_reader()
        self._cmd_sub = qos.subscription(self, TwistStamped if self._stamped else Twist,
                                         topics.CMD_VEL, self._on_cmd,
                                         qos.COMMAND, raw=True)
        # lockstep state
        self.started = False
        self.finished = False
        #: done (its result the number of steps) once ``finished``: an executor can spin
        #: until it (``spin_until_future_complete``)
        self.done = Future()
        self._waiting = False
        self._ready_polls = 0
        self._wait_start = 0.0
        self._max_steps = None
        self._wall_start = None
        self._wall_stop = None
        if self.lockstep:
            self._clock_pub = qos.publisher(self, ClockMsg, topics.CLOCK, qos.CLOCK)
            self._grid = StampGrid(self._period_ns, LOCKSTEP_START)
            self.create_timer(_LOCKSTEP_POLL, self._on_lockstep_poll,
                              clock=Clock(clock_type=ClockType.STEADY_TIME))
            self.create_timer(1.0, self._publish_diagnostics,
                              clock=Clock(clock_type=ClockType.STEADY_TIME))
        else:
            self._grid = StampGrid(self._period_ns)
            if self._grid.catch_up(self.k, self.get_clock().now().nanoseconds)[0] == \
                    schedule.FIRST:  # not WAIT: the clock is set
                self._publish_step()
            self.create_timer(cfg.dt, self._on_tick)
            self.create_timer(1.0, self._publish_diagnostics)
        if cfg.plant == 'wheels':
            wp = cfg.wheels
            plant = (f'wheel plant ({wp.floor.name} floor, payload {wp.payload.mass:g} kg, '
                     f'battery {wp.battery_voltage:g} V)')
        else:
            plant = f'theta plant {[float(x) for x in cfg.theta.as_array()]}'
        self.get_logger().info(
            f'{plant}, effects {cfg.effects.as_dict()}, '
            f'{"lockstep" if self.lockstep else "free running"} at {1.0 / cfg.dt:.0f} Hz')

    # ------------------------------------------------------------------ parameters

    def _check(self, values):
        params.build_fake(values)

    def _apply(self, names):
        cfg = self.config = params.build_fake(self._params.values)
        self.base.theta = cfg.theta
        self.base.effects = cfg.effects
        self.get_logger().info(f'parameters changed: {self._params.describe(names)}')

    # ------------------------------------------------------------------ stepping

    @property
    def stamp_ns(self):
        """Return the stamp of the current step [ns]."""
        return self._grid.stamp(self.k)

    @property
    def sim_time(self):
        """Return the base time of the current step [s] (``k * control_period``)."""
        return self.k * self.dt

    def _publish_step(self):
        stamp = self.stamp_ns
        if self.lockstep:
            self._publish_clock(stamp)
        m = self.base.measure()
        gt = self.base.ground_truth
        pose_cov, twist_cov = odometry_covariances(self.config.effects)
        odom_f, base_f = self._frames
        self._odom_pub.publish(self._write_odom(stamp, odom_f, base_f, m.x, m.y, m.yaw, m.v,
                                                m.w, pose_cov, twist_cov))
        self._gt_pub.publish(self._write_gt(stamp, odom_f, base_f, gt.x, gt.y, gt.yaw, gt.v,
                                            gt.w))
        if self._joint_pub.get_subscription_count():  # (volatile: no one matched, no one gets it)
            self._joint_pub.publish(self._joint_state(stamp, gt.v, gt.w))
        self.counters.bump('steps')

    def _publish_clock(self, stamp_ns):
        self._clock_pub.publish(self._write_clock(stamp_ns))

    def _joint_state(self, stamp, v, w):
        positions, velocities = wheel_joints(self.base.geometry, self.base.wheel_travel, v, w,
                                             self.config.effects.encoders)
        return joint_state_message(stamp, self._joints, positions, velocities)

    def _step(self):
        self.base.step(self.dt)
        self.k += 1

    def _on_tick(self):
        now = self.get_clock().now().nanoseconds
        outcome, target = self._grid.catch_up(self.k, now)
        if outcome == schedule.FIRST:
            self._publish_step()
            return
        if outcome == schedule.JUMPED:
            self.get_logger().info(f'clock jumped to {ns_to_sec(now):.3f} s: grid re-anchored')
            self.counters.bump('clock_jumps')
            return
        if outcome != schedule.STEP:
            return
        if target - self.k > 1:
            self.counters.bump('late_ticks')
        while self.k < target:
            self._step()
        self._publish_step()

    # ------------------------------------------------------------------ lockstep

    def start(self, steps=None):
        """
        Start lockstep: publish step 0 and wait for its answer.

        Parameters
        ----------
        steps : int, optional
            Stop after publishing this many odometry messages (``finished`` turns True once the
            last is answered); None: run on.

        """
        if not self.lockstep:
            raise RuntimeError('start() is for lockstep mode')
        if self.started:
            return
        self.started = True
        self._max_steps = steps
        self._wall_start = time.monotonic()
        self._publish_lockstep()

    def _publish_lockstep(self):
        self._publish_step()
        self._waiting = True
        self._wait_start = time.monotonic()

    def _advance(self):
        self._waiting = False
        self._step()
        if self._max_steps is not None and self.k >= self._max_steps:
            self.finished = True
            self._wall_stop = time.monotonic()
            self.done.set_result(self.k)
            return
        self._publish_lockstep()

    @property
    def real_time_factor(self):
        """Return simulated over wall-clock time of the lockstep run so far (None before it)."""
        if self._wall_start is None:
            return None
        wall = (self._wall_stop or time.monotonic()) - self._wall_start
        return self.sim_time / wall if wall > 0.0 else None

    def _on_lockstep_poll(self):
        v = self._params.values
        if not self.started:
            # hold the chain's clock at the start time, so that it is set before step 0 (a
            # jump from 0 at step 0 would look like a silence of a second to the watchdogs)
            self._publish_clock(self.stamp_ns)
            ready = v['lockstep_autostart'] and \
                self._odom_pub.get_subscription_count() >= v['lockstep_subscribers'] and \
                self._cmd_sub.get_publisher_count() >= 1
            # connected for a while: the chain has had the start time on /clock
            self._ready_polls = self._ready_polls + 1 if ready else 0
            if self._ready_polls >= _READY_POLLS:
                self.get_logger().info('lockstep: chain connected, starting')
                self.start()
            return
        if self._waiting and time.monotonic() - self._wait_start > v['lockstep_timeout']:
            n = self.counters.bump('lockstep_timeouts')
            self.get_logger().warn(f'lockstep: no answer to odom at {self.sim_time:.3f} s '
                                   f'within {v["lockstep_timeout"]} s, stepping anyway '
                                   f'({n} timeouts)', throttle_duration_sec=_THROTTLE)
            self._advance()

    # ------------------------------------------------------------------ commands

    def _on_cmd(self, msg):
        """Take a raw subscription's bytes, or a message (a direct call)."""
        if isinstance(msg, bytes):
            u = self._read_cmd(msg)
        else:
            u = twist_stamped_fields(msg) if self._stamped else twist_values(msg)
        v, w = (u.v, u.w) if self._stamped else u
        if not all_finite(v, w) or abs(v) > MAX_COMMAND or abs(w) > MAX_COMMAND:
            self.counters.bump('command_rejected')
            self.get_logger().warn(f'cmd_vel ({v}, {w}) non-finite or beyond {MAX_COMMAND:g} '
                                   'rejected', throttle_duration_sec=_THROTTLE)
            return
        self.last_command = (v, w)
        self.counters.bump('commands')
        if self.lockstep:
            answer = self._waiting and (not self._stamped or u.stamp_ns == self.stamp_ns)
            self.base.command(self.sim_time, v, w)
            if answer:
                self._advance()
            else:
                self.counters.bump('commands_unexpected')
            return
        now = self.get_clock().now().nanoseconds
        if not self._grid.anchored:
            return  # not started: the clock is not set
        self.base.command(max(ns_to_sec(now - self._grid.origin_ns), self.base.t), v, w)

    # ------------------------------------------------------------------ diagnostics

    def _publish_diagnostics(self):
        b = self.base
        gt = b.ground_truth
        values = {'sim_time': self.sim_time, 'v': gt.v, 'w': gt.w,
                  'executing_v': b.executing[0], 'executing_w': b.executing[1],
                  'base_command_timeouts': b.n_timeouts,
                  'plant': self.config.plant, **self.counters}
        theta = b.theta_at(b.t)
        if theta is not None:
            values['theta'] = [float(x) for x in theta.as_array()]
        else:
            values.update({'duty': list(b.duty), 'current': list(b.current),
                           'contact': b.contact})
        level = DiagnosticStatus.OK
        message = 'running'
        if self.lockstep:
            values['real_time_factor'] = self.real_time_factor or 0.0
            message = ('finished' if self.finished else 'lockstep' if self.started
                       else 'waiting for the chain')
            if self.counters.get('lockstep_timeouts'):
                level = DiagnosticStatus.WARN
                message += f', {self.counters["lockstep_timeouts"]} timeouts'
        if not all_finite(gt.v, gt.w):
            level, message = DiagnosticStatus.ERROR, 'plant state not finite'
        self._diag_pub.publish(diagnostic_array(self.stamp_ns, [(
            f'{self.get_name()}: base', level, message, 'fake_kobuki', values)]))


def main(args=None):
    """Run the node (console script ``fake_kobuki``)."""
    return run(FakeKobuki, args)


if __name__ == '__main__':
    raise SystemExit(main())
