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
``trajectory_generator``: publishes the reference trajectory ``q_r, (v_r, w_r)``.

Topics (relative names):

- ``trajectory/reference`` (nav_msgs/Odometry, QoS ``reference``): pose = ``q_r`` in
  ``frame_id`` (``odom``), twist = ``(v_r, w_r)``; ``header.stamp`` = the ROS time at which the
  robot should be at that pose.
- ``trajectory/path`` (nav_msgs/Path, transient local): one lap (or the run) for RViz.
- ``/diagnostics``.

Timing. Samples lie on a fixed grid of stamps ``origin + n * control_period`` (``origin`` = the
ROS time at start-up). On every timer tick (ROS clock, so per ``/clock`` step under
``use_sim_time``) the generator publishes every grid sample up to ``now + preview`` not yet
published, so a tick that comes late or is skipped changes nothing: the set of published samples
and their values depend on the stamps only (deterministic lockstep). A jump of the clock by more
than a second (a restarted simulation) re-anchors the grid at the new time, the trajectory
continuing where it was. A ROS time of zero is a clock not set yet (``use_sim_time`` before the
first ``/clock``): the grid is anchored, and the first sample published, at the first non-zero
time, so the run starts there exactly (as the offline simulator's ``k = 0``).

Services: ``trajectory/start`` (std_srvs/Trigger), ``trajectory/pause`` (std_srvs/SetBool: true
pauses, false resumes), ``trajectory/reset`` (std_srvs/Trigger: back to rest on the start pose,
then start after ``start_delay`` if ``autostart``). They take effect at the first stamp not yet
published (at most ``preview`` ahead of the clock). While paused, or before the start, or after
the last lap, the reference rests (``v_r = w_r = 0``) on its pose.
"""

import math

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from std_srvs.srv import SetBool, Trigger

from kobuki_mrac.app.telemetry import Counters
from kobuki_mrac.core.trajectory import RefSample
from kobuki_mrac.nodes import params
from kobuki_mrac.nodes import qos
from kobuki_mrac.nodes.convert import (diagnostic_array, ns_to_sec, path_message,
                                       reference_message, sec_to_ns)
from kobuki_mrac.nodes.runner import run

__all__ = ['TrajectoryGenerator', 'Timeline', 'main']

#: a clock jump larger than this re-anchors the grid [ns]
_JUMP_NS = 1_000_000_000
#: horizon of trajectory/path for an open path [s]
_OPEN_PATH_HORIZON = 30.0


class Timeline:
    """
    The map from stamps to trajectory time ``tau``: piecewise, running or frozen.

    ``tau(stamp) = tau_anchor + (stamp - anchor)`` while running, ``tau_anchor`` while paused.
    On the grid the elapsed time is computed as ``n * period`` (``n`` whole periods), so that
    ``tau`` equals the offline simulator's ``k * dt`` to the last bit.
    """

    def __init__(self, anchor_ns, tau0, running, period_ns):
        self.period_ns = int(period_ns)
        self.reset(anchor_ns, tau0, running)

    def reset(self, anchor_ns, tau0, running):
        """Restart at ``tau0`` from ``anchor_ns``."""
        self.anchor_ns = int(anchor_ns)
        self.tau_anchor = float(tau0)
        self.running = bool(running)

    def tau(self, stamp_ns):
        """Return the trajectory time at a stamp [s]."""
        if not self.running:
            return self.tau_anchor
        d = stamp_ns - self.anchor_ns
        n, rem = divmod(d, self.period_ns)
        if rem == 0:
            return self.tau_anchor + n * (self.period_ns * 1e-9)
        return self.tau_anchor + d * 1e-9

    def set_running(self, running, at_ns):
        """Pause or resume from a stamp on, ``tau`` continuous."""
        self.reset(at_ns, self.tau(at_ns), running)


class TrajectoryGenerator(Node):
    """
    Publish the reference of a core trajectory on a fixed grid of stamps.

    Parameters
    ----------
    **kwargs
        Passed to ``rclpy.node.Node`` (``node_name`` defaults to ``trajectory_generator``).

    """

    def __init__(self, **kwargs):
        kwargs.setdefault('node_name', 'trajectory_generator')
        super().__init__(**kwargs)
        self.counters = Counters()
        self._params = params.ParameterSet(self, self._check, self._apply)
        kind = self._params.declare([params.trajectory_kind_spec()])['trajectory']
        self._params.declare(params.trajectory_specs(kind))
        self._params.activate()
        self._cfg = params.build_trajectory(self._params.values)
        v = self._params.values
        self._frame = v['frame_id']
        self._period_ns = sec_to_ns(self._cfg.period_s)
        self._preview_ns = sec_to_ns(self._cfg.preview)
        self._path_step = v['path_step']

        self._pub = qos.publisher(self, Odometry, 'trajectory/reference',
                                  qos.REFERENCE)
        self._path_pub = qos.publisher(self, Path, 'trajectory/path', qos.PATH)
        self._diag_pub = qos.publisher(self, DiagnosticArray, '/diagnostics',
                                       qos.DIAGNOSTICS)
        self.create_service(Trigger, 'trajectory/start', self._on_start)
        self.create_service(SetBool, 'trajectory/pause', self._on_pause)
        self.create_service(Trigger, 'trajectory/reset', self._on_reset)

        now = self.get_clock().now().nanoseconds
        self._origin_ns = now
        self._next_n = 0
        self.timeline = Timeline(now, -self._cfg.start_delay, v['autostart'], self._period_ns)
        self._anchored = False
        self._publish_due(now)
        self.create_timer(self._cfg.period_s, self._on_tick)
        self.create_timer(1.0, self._publish_diagnostics)
        self.get_logger().info(
            f'{self._cfg.kind} trajectory {self._cfg.trajectory!r}, period '
            f'{self._cfg.trajectory.period:.2f} s, laps {self._cfg.laps or "endless"}, start '
            f'delay {self._cfg.start_delay:.2f} s, preview {self._cfg.preview:.2f} s')

    # ------------------------------------------------------------------ parameters

    def _check(self, values):
        params.build_trajectory(values)

    def _apply(self, names):
        v = self._params.values
        self._cfg = self._cfg._replace(start_delay=v['start_delay'], laps=v['laps'])
        if 'laps' in names:
            self._publish_path()

    # ------------------------------------------------------------------ sampling

    def _stamp(self, n):
        return self._origin_ns + n * self._period_ns

    @property
    def next_stamp_ns(self):
        """Return the stamp of the first sample not yet published [ns]."""
        return self._stamp(self._next_n)

    def _end_tau(self):
        period = self._cfg.trajectory.period
        if self._cfg.laps > 0 and math.isfinite(period):
            return self._cfg.laps * period
        return math.inf

    def sample(self, stamp_ns):
        """
        Return the reference at a stamp (on the current timeline).

        Returns
        -------
        RefSample
            The sample; at rest (``v = w = 0``) while paused, before the start and after the
            last lap.

        """
        tau = self.timeline.tau(stamp_ns)
        end = self._end_tau()
        moving = self.timeline.running and 0.0 <= tau < end
        r = self._cfg.trajectory.sample(min(tau, end) if math.isfinite(end) else tau)
        if not moving:
            r = RefSample(r.t, r.x, r.y, r.yaw, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        return r

    @property
    def finished(self):
        """Return True once the last lap is over (at the next unpublished stamp)."""
        return self.timeline.tau(self.next_stamp_ns) >= self._end_tau()

    def _publish_due(self, now_ns):
        if not self._anchored:
            if now_ns == 0:
                return  # the clock is not set yet
            self._origin_ns = now_ns
            self._next_n = 0
            self.timeline.reset(now_ns, -self._cfg.start_delay, self._params.values['autostart'])
            self._anchored = True
            self._publish_path()
        last = self._stamp(self._next_n - 1)
        if now_ns - self.next_stamp_ns > _JUMP_NS or last - now_ns > self._preview_ns + _JUMP_NS:
            tau = self.timeline.tau(self.next_stamp_ns)
            self.get_logger().info(
                f'clock jumped from {ns_to_sec(self.next_stamp_ns):.3f} s to '
                f'{ns_to_sec(now_ns):.3f} s: grid re-anchored, trajectory continues at '
                f'tau = {tau:.3f} s')
            self.counters.bump('clock_jumps')
            self._origin_ns = now_ns
            self._next_n = 0
            self.timeline.reset(now_ns, tau, self.timeline.running)
        horizon = now_ns + self._preview_ns
        while self.next_stamp_ns <= horizon:
            s = self.next_stamp_ns
            self._pub.publish(reference_message(s, self._frame, self.sample(s)))
            self._next_n += 1
            self.counters.bump('published')

    def _on_tick(self):
        self._publish_due(self.get_clock().now().nanoseconds)

    def _publish_path(self):
        tl = self.timeline
        period = self._cfg.trajectory.period
        span = min(self._end_tau(), period) if math.isfinite(period) else _OPEN_PATH_HORIZON
        tau0 = max(tl.tau(self.next_stamp_ns), 0.0)
        n = max(2, int(math.ceil(span / self._path_step)) + 1)
        poses = []
        for i in range(n):
            tau = min(tau0 + i * self._path_step, tau0 + span)
            r = self._cfg.trajectory.sample(tau)
            lead = tau - tl.tau(self.next_stamp_ns)
            poses.append((self.next_stamp_ns + sec_to_ns(max(lead, 0.0)), r.x, r.y, r.yaw))
        self._path_pub.publish(path_message(self.next_stamp_ns, self._frame, poses))

    # ------------------------------------------------------------------ services

    def _on_start(self, request, response):
        if self.timeline.running:
            response.success = False
            response.message = 'already running'
            return response
        self.timeline.set_running(True, self.next_stamp_ns)
        response.success = True
        response.message = f'started at {ns_to_sec(self.next_stamp_ns):.3f} s'
        self.get_logger().info(response.message)
        return response

    def _on_pause(self, request, response):
        pause = bool(request.data)
        if pause != self.timeline.running:
            response.success = False
            response.message = 'already paused' if pause else 'not paused'
            return response
        self.timeline.set_running(not pause, self.next_stamp_ns)
        response.success = True
        response.message = (f'{"paused" if pause else "resumed"} at '
                            f'{ns_to_sec(self.next_stamp_ns):.3f} s')
        self.get_logger().info(response.message)
        return response

    def _on_reset(self, request, response):
        self.timeline.reset(self.next_stamp_ns, -self._cfg.start_delay,
                            self._params.values['autostart'])
        self._publish_path()
        response.success = True
        response.message = f'reset at {ns_to_sec(self.next_stamp_ns):.3f} s'
        self.get_logger().info(response.message)
        return response

    # ------------------------------------------------------------------ diagnostics

    def _publish_diagnostics(self):
        tau = self.timeline.tau(self.next_stamp_ns)
        state = ('finished' if self.finished else
                 'running' if self.timeline.running and tau >= 0.0 else
                 'waiting' if self.timeline.running else 'paused')
        values = {'state': state, 'tau': tau, 'trajectory': self._cfg.kind,
                  'laps': self._cfg.laps, **self.counters}
        self._diag_pub.publish(diagnostic_array(
            self.get_clock().now().nanoseconds,
            [(f'{self.get_name()}: trajectory', DiagnosticStatus.OK, state, '', values)]))


def main(args=None):
    """Run the node (console script ``trajectory_generator``)."""
    return run(TrajectoryGenerator, args)


if __name__ == '__main__':
    raise SystemExit(main())
