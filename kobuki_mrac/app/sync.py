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
Matching messages by stamp: the reason the node chain is deterministic.

Every value the chain computes for the odometry sample stamped ``t`` depends only on messages
chosen by their stamps, never on the order in which two topics happen to arrive:

- the kinematic controller takes the reference at ``t`` from a :class:`ReferenceBuffer` (the
  sample stamped ``t``, or the linear interpolation between the two samples around ``t``) and
  waits until a sample stamped after ``t`` is in;
- the compensator takes the odometry with the stamp of the ``u_c`` it answers (its header
  carries the odometry stamp) from a :class:`StampedBuffer`, waiting for it when ``u_c`` wins
  the race.

ROS-free (pure Python) so it is tested without a middleware.
"""

import bisect

from kobuki_mrac.core.model import wrap_angle
from kobuki_mrac.core.trajectory import unicycle_sample

__all__ = ['StampedBuffer', 'ReferenceBuffer', 'RateCheck', 'EXACT', 'INTERPOLATED', 'WAIT',
           'STALE', 'EMPTY', 'BEFORE', 'ns_to_sec', 'sec_to_ns']

EXACT = 'exact'
INTERPOLATED = 'interpolated'
WAIT = 'wait'
STALE = 'stale'
EMPTY = 'empty'
BEFORE = 'before'


def ns_to_sec(ns):
    """Return integer nanoseconds as float seconds."""
    return ns * 1e-9


def sec_to_ns(sec):
    """Return float seconds as integer nanoseconds (rounded)."""
    return int(round(sec * 1e9))


class RateCheck:
    """
    Compare the period of a stamped input with the configured control period.

    The measured period is the median of the last ``window`` stamp differences (robust to
    jitter and to a lost message); it disagrees when it is off by more than ``tolerance``
    (relative). Stamps only: deterministic in lockstep.

    Parameters
    ----------
    period_ns : int
        The configured period [ns].
    window : int
        Number of stamp differences looked at.
    tolerance : float
        Relative disagreement that counts.

    """

    def __init__(self, period_ns, window=25, tolerance=0.25):
        self.period_ns = int(period_ns)
        self.window = int(window)
        self.tolerance = float(tolerance)
        self._diffs = []
        self._last = None

    def add(self, stamp_ns):
        """Take the stamp of a new sample."""
        if self._last is not None and stamp_ns > self._last:
            self._diffs.append(stamp_ns - self._last)
            del self._diffs[:-self.window]
        self._last = stamp_ns

    @property
    def measured_ns(self):
        """Return the measured period [ns], None before ``window`` differences."""
        if len(self._diffs) < self.window:
            return None
        d = sorted(self._diffs)
        return d[len(d) // 2]

    @property
    def disagrees(self):
        """Return True when the measured period is off the configured one."""
        m = self.measured_ns
        return m is not None and abs(m - self.period_ns) > self.tolerance * self.period_ns

    def describe(self):
        """Return a one-line description of a disagreement."""
        m = self.measured_ns
        return (f'odom arrives every {m * 1e-9 * 1000:.1f} ms ({1e9 / m:.1f} Hz) but '
                f'control_period is {self.period_ns * 1e-6:.1f} ms '
                f'({1e9 / self.period_ns:.1f} Hz): set control_period to the odometry rate')


class StampedBuffer:
    """
    The last ``capacity`` values by stamp, in stamp order.

    A stamp older than the newest one clears the buffer first (time went backwards: a reset or
    a restarted simulation); the same stamp again replaces the value.

    Parameters
    ----------
    capacity : int
        Number of values kept (> 0).

    """

    def __init__(self, capacity=50):
        if capacity < 1:
            raise ValueError('capacity must be >= 1')
        self.capacity = int(capacity)
        self.clear()

    def clear(self):
        """Forget every value."""
        self._stamps = []
        self._values = []

    def __len__(self):
        """Return the number of values."""
        return len(self._stamps)

    def add(self, stamp_ns, value):
        """
        Insert a value.

        Returns
        -------
        bool
            True when the buffer was cleared first (the stamp went backwards).

        """
        cleared = False
        if self._stamps and stamp_ns < self._stamps[-1]:
            i = bisect.bisect_left(self._stamps, stamp_ns)
            if self._stamps[i] == stamp_ns:
                self._values[i] = value
                return False
            self.clear()
            cleared = True
        if self._stamps and self._stamps[-1] == stamp_ns:
            self._values[-1] = value
            return cleared
        self._stamps.append(stamp_ns)
        self._values.append(value)
        if len(self._stamps) > self.capacity:
            del self._stamps[0]
            del self._values[0]
        return cleared

    @property
    def newest_stamp(self):
        """Return the newest stamp [ns], None when empty."""
        return self._stamps[-1] if self._stamps else None

    @property
    def oldest_stamp(self):
        """Return the oldest stamp [ns], None when empty."""
        return self._stamps[0] if self._stamps else None

    def newest(self):
        """Return ``(stamp_ns, value)`` of the newest value, None when empty."""
        return (self._stamps[-1], self._values[-1]) if self._stamps else None

    def get(self, stamp_ns):
        """Return the value with exactly this stamp, None when there is none."""
        i = bisect.bisect_left(self._stamps, stamp_ns)
        if i < len(self._stamps) and self._stamps[i] == stamp_ns:
            return self._values[i]
        return None

    def at_or_before(self, stamp_ns):
        """Return ``(stamp_ns, value)`` of the newest value not after the stamp, or None."""
        i = bisect.bisect_right(self._stamps, stamp_ns)
        if i == 0:
            return None
        return self._stamps[i - 1], self._values[i - 1]

    def around(self, stamp_ns):
        """
        Return the index of the stamp or of the first stamp after it.

        Returns
        -------
        int
            ``bisect_left`` position.

        """
        return bisect.bisect_left(self._stamps, stamp_ns)

    def item(self, i):
        """Return ``(stamp_ns, value)`` at index ``i``."""
        return self._stamps[i], self._values[i]


class ReferenceBuffer(StampedBuffer):
    """
    Reference samples ``(x, y, yaw, v, w)`` by stamp, and the reference at any stamp.

    :meth:`lookup` needs a sample stamped strictly after the query (for the interpolation and the
    central difference giving ``dv, dw``); the generator publishes ``preview`` seconds ahead so
    that one is normally there already.
    """

    def lookup(self, stamp_ns, timeout_ns=None):
        """
        Return the reference at a stamp.

        Parameters
        ----------
        stamp_ns : int
            Query [ns] (the odometry stamp).
        timeout_ns : int, optional
            When the newest sample is older than the query by more than this, the reference is
            ``STALE``.

        Returns
        -------
        tuple
            ``(status, RefSample or None)``. ``status`` is ``EXACT`` or ``INTERPOLATED`` with a
            sample (``t`` = the query in seconds; ``dv, dw`` by central differences of the
            neighbours; ``xd, yd, xdd, ydd`` of a forward-driving unicycle); ``WAIT`` when no
            sample after the query has arrived yet; ``STALE``; ``EMPTY``; or ``BEFORE`` (the
            query precedes every sample: the oldest sample, held, is returned).

        """
        n = len(self)
        if n == 0:
            return EMPTY, None
        newest = self.newest_stamp
        if timeout_ns is not None and stamp_ns - newest > timeout_ns:
            return STALE, None
        if newest <= stamp_ns:
            return WAIT, None
        i = self.around(stamp_ns)
        t_s = stamp_ns * 1e-9
        if i == 0 and self._stamps[0] > stamp_ns:
            s, (x, y, yaw, v, w) = self.item(0)
            return BEFORE, unicycle_sample(t_s, x, y, yaw, v, w, 0.0, 0.0)
        ts, vals = self._stamps, self._values
        if ts[i] == stamp_ns:
            lo, hi = max(i - 1, 0), i + 1  # hi exists: newest > stamp
            x, y, yaw, v, w = vals[i]
            h = (ts[hi] - ts[lo]) * 1e-9
            dv = (vals[hi][3] - vals[lo][3]) / h
            dw = (vals[hi][4] - vals[lo][4]) / h
            return EXACT, unicycle_sample(t_s, x, y, yaw, v, w, dv, dw)
        a, b = i - 1, i
        ta, tb = ts[a], ts[b]
        f = (stamp_ns - ta) / (tb - ta)
        xa, ya, yawa, va, wa = vals[a]
        xb, yb, yawb, vb, wb = vals[b]
        h = (tb - ta) * 1e-9
        yaw = wrap_angle(yawa + f * wrap_angle(yawb - yawa))
        return INTERPOLATED, unicycle_sample(t_s, xa + f * (xb - xa), ya + f * (yb - ya), yaw,
                                             va + f * (vb - va), wa + f * (wb - wa),
                                             (vb - va) / h, (wb - wa) / h)
