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
Time without ROS: a grid of stamps on a clock that may be unset or jump, and the reference.

- :class:`StampGrid`: stamps ``origin + n * period``; anchored at the first non-zero time (a
  ROS time of zero is a clock not set yet, ``use_sim_time`` before the first ``/clock``) and
  re-anchored when the clock jumps (a restarted simulation). The trajectory generator publishes
  on it, the fake base steps on it.
- :class:`Timeline`: stamps -> trajectory time ``tau``, running or paused.
- :class:`ReferenceSchedule`: what the trajectory generator publishes: every grid sample up to
  ``now + preview`` not yet published, at rest while paused, before the start and after the
  last lap; start, pause and reset at the first unpublished stamp; the path of one lap.
"""

import math
from typing import NamedTuple

from kobuki_mrac.app.sync import sec_to_ns
from kobuki_mrac.core.trajectory import RefSample

__all__ = ['StampGrid', 'Timeline', 'ReferenceSchedule', 'Due', 'CLOCK_JUMP_NS',
           'OPEN_PATH_HORIZON', 'WAIT', 'FIRST', 'JUMPED', 'IDLE', 'STEP']

#: a clock jump larger than this re-anchors a grid [ns]
CLOCK_JUMP_NS = 1_000_000_000
#: horizon of the path of an open trajectory [s]
OPEN_PATH_HORIZON = 30.0

#: :meth:`StampGrid.catch_up` outcomes: the clock is not set; the grid anchored now (serve
#: stamp ``k``); re-anchored after a clock jump; nothing due; steps due
WAIT, FIRST, JUMPED, IDLE, STEP = 'wait', 'first', 'jumped', 'idle', 'step'


class StampGrid:
    """
    Stamps ``origin + n * period`` [ns].

    Parameters
    ----------
    period_ns : int
        The period [ns].
    origin_ns : int, optional
        An origin set already (anchored); None: not anchored yet (origin 0 meanwhile).

    """

    def __init__(self, period_ns, origin_ns=None):
        self.period_ns = int(period_ns)
        self.anchored = origin_ns is not None
        self.origin_ns = int(origin_ns or 0)

    def anchor(self, now_ns, n=0):
        """Put stamp ``n`` at ``now_ns``."""
        self.origin_ns = int(now_ns) - n * self.period_ns
        self.anchored = True

    def stamp(self, n):
        """Return stamp ``n`` [ns]."""
        return self.origin_ns + n * self.period_ns

    def index(self, now_ns):
        """Return the index of the last stamp not after ``now_ns``."""
        return (now_ns - self.origin_ns) // self.period_ns

    def jumped(self, now_ns, n, behind_ns):
        """
        Tell whether the clock jumped away from stamp ``n``.

        Parameters
        ----------
        now_ns : int
            The clock.
        n : int
            The next stamp to serve.
        behind_ns : int
            How far the clock may be behind stamp ``n`` (the lead of the stamps served).

        Returns
        -------
        bool
            True when the clock is ahead of stamp ``n`` by more than :data:`CLOCK_JUMP_NS` or
            behind it by more than ``behind_ns``.

        """
        s = self.stamp(n)
        return now_ns - s > CLOCK_JUMP_NS or s - now_ns > behind_ns

    def catch_up(self, k, now_ns):
        """
        Follow the clock with a step counter (the fake base, free running).

        Parameters
        ----------
        k : int
            The step served last (stamp ``k`` published).
        now_ns : int
            The clock.

        Returns
        -------
        tuple
            ``(outcome, target)``: :data:`WAIT` (clock not set), :data:`FIRST` (anchored now
            at stamp ``k``), :data:`JUMPED` (re-anchored: stamp ``k`` is now), :data:`IDLE`
            (nothing due) or :data:`STEP` (step up to ``target``, the last stamp not after
            the clock; more than one step is a late tick).

        """
        if not self.anchored:
            if now_ns == 0:
                return WAIT, k  # use_sim_time and no /clock yet: no stamp to give
            self.anchor(now_ns, k)
            return FIRST, k
        if self.jumped(now_ns, k + 1, 2 * self.period_ns):
            self.anchor(now_ns, k)
            return JUMPED, k
        target = self.index(now_ns)
        return (STEP if target > k else IDLE), target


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


class Due(NamedTuple):
    """
    What :meth:`ReferenceSchedule.due` found to publish.

    Attributes
    ----------
    samples : list of tuple
        ``(stamp_ns, RefSample)`` in stamp order.
    jump : tuple or None
        ``(from_ns, to_ns, tau)`` when the clock jumped and the grid was re-anchored.

    """

    samples: list
    jump: tuple = None


class ReferenceSchedule:
    """
    The samples of a trajectory on a grid of stamps, with laps, pause, start and reset.

    Parameters
    ----------
    trajectory : kobuki_mrac.core.trajectory.Trajectory
        What is sampled.
    period_ns : int
        Grid period [ns].
    preview_ns : int
        How far ahead of the clock samples are published [ns].
    start_delay : float
        Rest before the start [s].
    laps : int
        Laps (0: endless).
    autostart : bool
        Start after ``start_delay`` (else wait for :meth:`start`).
    now_ns : int
        The clock at construction (the grid is anchored at the first non-zero time anyway).

    """

    def __init__(self, trajectory, period_ns, preview_ns, start_delay, laps, autostart,
                 now_ns):
        self.trajectory = trajectory
        self.preview_ns = int(preview_ns)
        self.start_delay = start_delay
        self.laps = laps
        self.autostart = autostart
        self.grid = StampGrid(period_ns)
        self.grid.origin_ns = int(now_ns)
        self.next_n = 0
        self.timeline = Timeline(now_ns, -start_delay, autostart, period_ns)

    @property
    def next_stamp_ns(self):
        """Return the stamp of the first sample not yet published [ns]."""
        return self.grid.stamp(self.next_n)

    def end_tau(self):
        """Return the trajectory time of the end of the last lap (inf: endless)."""
        period = self.trajectory.period
        if self.laps > 0 and math.isfinite(period):
            return self.laps * period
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
        end = self.end_tau()
        moving = self.timeline.running and 0.0 <= tau < end
        r = self.trajectory.sample(min(tau, end) if math.isfinite(end) else tau)
        if not moving:
            r = RefSample(r.t, r.x, r.y, r.yaw, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        return r

    @property
    def finished(self):
        """Return True once the last lap is over (at the next unpublished stamp)."""
        return self.timeline.tau(self.next_stamp_ns) >= self.end_tau()

    def anchor(self, now_ns):
        """
        Anchor the grid and the start at the first non-zero clock value.

        Returns
        -------
        bool
            True when anchored by this call (the path is to be published).

        """
        if self.grid.anchored or now_ns == 0:
            return False  # anchored already, or the clock is not set yet
        self.grid.anchor(now_ns)
        self.next_n = 0
        self.timeline.reset(now_ns, -self.start_delay, self.autostart)
        return True

    def due(self, now_ns):
        """
        Return the samples to publish at a clock value, and mark them published.

        Returns
        -------
        Due
            Every grid sample up to ``now + preview`` not yet published (none before
            :meth:`anchor`), and a clock jump.

        """
        grid = self.grid
        if not grid.anchored:
            return Due([])
        if now_ns == 0:   # the clock went back to "not set" (a reset simulator): no sample
            return Due([])
        jump = None
        if grid.jumped(now_ns, self.next_n,
                       self.preview_ns + CLOCK_JUMP_NS + grid.period_ns):
            tau = self.timeline.tau(self.next_stamp_ns)
            jump = (self.next_stamp_ns, now_ns, tau)
            grid.anchor(now_ns)
            self.next_n = 0
            self.timeline.reset(now_ns, tau, self.timeline.running)
        samples = []
        horizon = now_ns + self.preview_ns
        while self.next_stamp_ns <= horizon:
            s = self.next_stamp_ns
            samples.append((s, self.sample(s)))
            self.next_n += 1
        return Due(samples, jump)

    def path(self, step):
        """
        Return the poses of one lap (or of the run) from the next unpublished stamp on.

        Parameters
        ----------
        step : float
            Trajectory time between two poses [s].

        Returns
        -------
        list of tuple
            ``(stamp_ns, x, y, yaw)``.

        """
        tl = self.timeline
        period = self.trajectory.period
        span = min(self.end_tau(), period) if math.isfinite(period) else OPEN_PATH_HORIZON
        now_tau = tl.tau(self.next_stamp_ns)
        tau0 = max(now_tau, 0.0)
        n = max(2, int(math.ceil(span / step)) + 1)
        poses = []
        for i in range(n):
            tau = min(tau0 + i * step, tau0 + span)
            r = self.trajectory.sample(tau)
            lead = tau - now_tau
            poses.append((self.next_stamp_ns + sec_to_ns(max(lead, 0.0)), r.x, r.y, r.yaw))
        return poses

    def start(self):
        """
        Start at the next unpublished stamp.

        Returns
        -------
        bool
            False when running already.

        """
        if self.timeline.running:
            return False
        self.timeline.set_running(True, self.next_stamp_ns)
        return True

    def pause(self, pause):
        """
        Pause (True) or resume (False) at the next unpublished stamp.

        Returns
        -------
        bool
            False when paused (resumed) already.

        """
        if pause != self.timeline.running:
            return False
        self.timeline.set_running(not pause, self.next_stamp_ns)
        return True

    def reset(self):
        """Back to rest on the start pose, started after ``start_delay`` if ``autostart``."""
        self.timeline.reset(self.next_stamp_ns, -self.start_delay, self.autostart)

    @property
    def state(self):
        """Return ``finished``, ``running``, ``waiting`` (before the start) or ``paused``."""
        tau = self.timeline.tau(self.next_stamp_ns)
        return ('finished' if self.finished else
                'running' if self.timeline.running and tau >= 0.0 else
                'waiting' if self.timeline.running else 'paused')
