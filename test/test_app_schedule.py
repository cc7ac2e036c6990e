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
The trajectory generator's and the fake base's clock and reports without rclpy.

The grid of stamps (anchored on a set clock, re-anchored after a jump, caught up after a late
tick), the schedule of the reference (preview, laps, pause, reset, path) and the fake base's
covariances and wheel joints.
"""

import math
from typing import NamedTuple

import pytest

from kobuki_mrac.app import schedule
from kobuki_mrac.app.fake_base import odometry_covariances, UNUSED_COVARIANCE, wheel_joints
from kobuki_mrac.app.schedule import ReferenceSchedule, StampGrid
from kobuki_mrac.core.base import BaseEffects
from kobuki_mrac.core.trajectory import Circle

PERIOD = 20_000_000  # ns


def test_stamp_grid_anchors_on_a_set_clock_and_catches_up():
    g = StampGrid(PERIOD)
    assert g.catch_up(0, 0) == (schedule.WAIT, 0) and not g.anchored
    t0 = 5 * 10 ** 9
    assert g.catch_up(0, t0) == (schedule.FIRST, 0) and g.stamp(0) == t0
    assert g.catch_up(0, t0 + PERIOD - 1) == (schedule.IDLE, 0)
    assert g.catch_up(0, t0 + 3 * PERIOD) == (schedule.STEP, 3)  # a late tick: three steps
    # a jump ahead by more than a second, or back by more than a period: re-anchored at k
    assert g.catch_up(3, t0 + 3 * PERIOD + 2 * 10 ** 9) == (schedule.JUMPED, 3)
    assert g.stamp(3) == t0 + 3 * PERIOD + 2 * 10 ** 9
    now = g.stamp(3) - 2 * PERIOD
    assert g.catch_up(3, now) == (schedule.JUMPED, 3) and g.stamp(3) == now


def _schedule(**kw):
    args = {'trajectory': Circle(), 'period_ns': PERIOD, 'preview_ns': 5 * PERIOD,
            'start_delay': 0.0, 'laps': 1, 'autostart': True, 'now_ns': 0}
    args.update(kw)
    return ReferenceSchedule(**args)


def test_schedule_waits_for_the_clock_then_publishes_the_preview():
    sch = _schedule()
    assert not sch.anchor(0) and sch.due(0).samples == []
    t0 = 10 ** 9
    assert sch.anchor(t0) and not sch.anchor(t0)
    due = sch.due(t0)
    assert [s for s, _ in due.samples] == [t0 + n * PERIOD for n in range(6)]
    assert due.samples[0][1].t == 0.0 and due.jump is None
    assert sch.due(t0 + PERIOD // 2).samples == []  # a tick within the period: nothing new
    assert [s for s, _ in sch.due(t0 + 3 * PERIOD).samples] == [
        t0 + n * PERIOD for n in range(6, 9)]  # a late tick: every sample once


def test_schedule_publishes_nothing_while_the_clock_is_back_at_zero():
    """A simulator reset to time 0 is a clock not set: a sample stamped 0 would be refused."""
    sch = _schedule()
    t0 = 10 ** 10
    assert sch.anchor(t0) and sch.due(t0).samples
    assert sch.due(0).samples == [] and sch.due(0).jump is None
    due = sch.due(PERIOD)   # the clock runs again: re-anchored there, as after any jump back
    assert due.jump is not None and due.samples[0][0] == PERIOD


def test_schedule_laps_pause_reset_and_clock_jump():
    traj = Circle()
    sch = _schedule(laps=1, start_delay=1.0)
    t0 = 10 ** 9
    sch.anchor(t0)
    sch.due(t0)
    assert sch.state == 'waiting' and sch.sample(t0).v == 0.0
    assert sch.sample(t0 + 60 * PERIOD).v == pytest.approx(traj.sample(0.2).v)
    assert not sch.start()  # running already
    assert sch.pause(True) and not sch.pause(True) and sch.state == 'paused'
    tau = sch.timeline.tau(sch.next_stamp_ns)
    assert sch.timeline.tau(sch.next_stamp_ns + 10 ** 9) == tau
    assert sch.pause(False)
    sch.reset()
    assert sch.timeline.tau(sch.next_stamp_ns) == -1.0
    # after the last lap: at rest on the end pose
    end = sch.next_stamp_ns + int((traj.period + 2.0) * 1e9)  # start delay 1 s
    r = sch.sample(end)
    assert r.v == 0.0 and r.w == 0.0 and math.isfinite(r.x)
    # a clock jump: the grid re-anchors at the new time, the trajectory continues
    now = sch.next_stamp_ns
    tau = sch.timeline.tau(now)
    due = sch.due(now + 5 * 10 ** 9)
    assert due.jump == (now, now + 5 * 10 ** 9, tau)
    assert due.samples[0][0] == now + 5 * 10 ** 9
    assert sch.timeline.tau(due.samples[0][0]) == tau
    poses = sch.path(0.5)
    tau = sch.timeline.tau(sch.next_stamp_ns)
    assert len(poses) >= int(traj.period / 0.5)
    assert poses[0][0] == sch.next_stamp_ns + round(max(-tau, 0.0) * 1e9)


def test_fake_base_covariances_and_wheel_joints():
    pose, twist = odometry_covariances(BaseEffects())
    assert pose[2:5] == (UNUSED_COVARIANCE,) * 3 and twist[2:5] == (UNUSED_COVARIANCE,) * 3
    gyro = odometry_covariances(BaseEffects(gyro=True))[0][5]
    no_gyro = odometry_covariances(BaseEffects(gyro=False))[0][5]
    assert gyro < no_gyro
    noisy = odometry_covariances(BaseEffects(velocity_noise=(0.1, 0.2)))[1]
    assert noisy[0] == pytest.approx(0.01 + 1e-4) and noisy[5] >= 0.04 + 1e-4

    class Geometry(NamedTuple):
        wheel_radius: float = 0.035
        wheel_separation: float = 0.23
        metres_per_tick: float = 0.001

    g = Geometry()
    (left, right), (vl, vr) = wheel_joints(g, (0.0105, 0.0207), 0.2, 1.0, encoders=False)
    assert (left, right) == (0.0105 / 0.035, 0.0207 / 0.035)
    assert vl == pytest.approx((0.2 - 0.115) / 0.035) and vr == pytest.approx(0.315 / 0.035)
    (left, right), _ = wheel_joints(g, (0.0105, 0.0207), 0.2, 1.0, encoders=True)
    assert left == pytest.approx(0.010 / 0.035) and right == pytest.approx(0.020 / 0.035)
