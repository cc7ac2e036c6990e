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

The grid, the clock handling, the laps and the pause are
:class:`kobuki_mrac.app.schedule.ReferenceSchedule`; this node declares the parameters and
publishes what it returns.
"""

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from std_srvs.srv import SetBool, Trigger

from kobuki_mrac.app import topics
from kobuki_mrac.app.schedule import ReferenceSchedule, Timeline
from kobuki_mrac.app.telemetry import Counters
from kobuki_mrac.nodes import cdr
from kobuki_mrac.nodes import parameters
from kobuki_mrac.nodes import params
from kobuki_mrac.nodes import qos
from kobuki_mrac.nodes.convert import diagnostic_array, ns_to_sec, path_message, sec_to_ns
from kobuki_mrac.nodes.runner import run

__all__ = ['TrajectoryGenerator', 'Timeline', 'main']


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
        self._params = parameters.ParameterSet(self, self._check, self._apply)
        kind = self._params.declare([params.trajectory_kind_spec()])['trajectory']
        self._params.declare(params.trajectory_specs(kind))
        self._params.activate()
        self._cfg = params.build_trajectory(self._params.values)
        v = self._params.values
        self._frame = v['frame_id']
        self._path_step = v['path_step']

        self._pub = qos.publisher(self, Odometry, topics.REFERENCE,
                                  qos.REFERENCE)
        self._path_pub = qos.publisher(self, Path, topics.PATH, qos.PATH)
        self._diag_pub = qos.publisher(self, DiagnosticArray, topics.DIAGNOSTICS,
                                       qos.DIAGNOSTICS)
        # the serialized bytes of each reference, packed directly (cdr.CdrWriter)
        self._write_ref = cdr.odometry_writer()
        self.create_service(Trigger, topics.TRAJECTORY_START, self._on_start)
        self.create_service(SetBool, topics.TRAJECTORY_PAUSE, self._on_pause)
        self.create_service(Trigger, topics.TRAJECTORY_RESET, self._on_reset)

        now = self.get_clock().now().nanoseconds
        self.schedule = ReferenceSchedule(
            self._cfg.trajectory, sec_to_ns(self._cfg.period_s), sec_to_ns(self._cfg.preview),
            self._cfg.start_delay, self._cfg.laps, v['autostart'], now)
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
        sch = self.schedule
        sch.start_delay, sch.laps, sch.autostart = v['start_delay'], v['laps'], v['autostart']
        if 'laps' in names:
            self._publish_path()
        self.get_logger().info(f'parameters changed: {self._params.describe(names)}')

    # ------------------------------------------------------------------ sampling

    @property
    def timeline(self):
        """Return the map from stamps to trajectory time in force."""
        return self.schedule.timeline

    @property
    def next_stamp_ns(self):
        """Return the stamp of the first sample not yet published [ns]."""
        return self.schedule.next_stamp_ns

    def sample(self, stamp_ns):
        """Return the reference at a stamp: :meth:`.ReferenceSchedule.sample`."""
        return self.schedule.sample(stamp_ns)

    @property
    def finished(self):
        """Return True once the last lap is over (at the next unpublished stamp)."""
        return self.schedule.finished

    def _publish_due(self, now_ns):
        if self.schedule.anchor(now_ns):
            self._publish_path()
        due = self.schedule.due(now_ns)
        if due.jump is not None:
            was, now, tau = due.jump
            self.get_logger().info(
                f'clock jumped from {ns_to_sec(was):.3f} s to {ns_to_sec(now):.3f} s: grid '
                f're-anchored, trajectory continues at tau = {tau:.3f} s')
            self.counters.bump('clock_jumps')
        for s, r in due.samples:
            self._pub.publish(self._write_ref(s, self._frame, '', r.x, r.y, r.yaw, r.v, r.w))
            self.counters.bump('published')

    def _on_tick(self):
        self._publish_due(self.get_clock().now().nanoseconds)

    def _publish_path(self):
        self._path_pub.publish(path_message(self.next_stamp_ns, self._frame,
                                            self.schedule.path(self._path_step)))

    # ------------------------------------------------------------------ services

    def _on_start(self, request, response):
        if not self.schedule.start():
            response.success = False
            response.message = 'already running'
            return response
        response.success = True
        response.message = f'started at {ns_to_sec(self.next_stamp_ns):.3f} s'
        self.get_logger().info(response.message)
        return response

    def _on_pause(self, request, response):
        pause = bool(request.data)
        if not self.schedule.pause(pause):
            response.success = False
            response.message = 'already paused' if pause else 'not paused'
            return response
        response.success = True
        response.message = (f'{"paused" if pause else "resumed"} at '
                            f'{ns_to_sec(self.next_stamp_ns):.3f} s')
        self.get_logger().info(response.message)
        return response

    def _on_reset(self, request, response):
        self.schedule.reset()
        self._publish_path()
        response.success = True
        response.message = f'reset at {ns_to_sec(self.next_stamp_ns):.3f} s'
        self.get_logger().info(response.message)
        return response

    # ------------------------------------------------------------------ diagnostics

    def _publish_diagnostics(self):
        sch = self.schedule
        state = sch.state
        values = {'state': state, 'tau': sch.timeline.tau(sch.next_stamp_ns),
                  'trajectory': self._cfg.kind, 'laps': self._cfg.laps, **self.counters}
        self._diag_pub.publish(diagnostic_array(
            self.get_clock().now().nanoseconds,
            [(f'{self.get_name()}: trajectory', DiagnosticStatus.OK, state, '', values)]))


def main(args=None):
    """Run the node (console script ``trajectory_generator``)."""
    return run(TrajectoryGenerator, args)


if __name__ == '__main__':
    raise SystemExit(main())
