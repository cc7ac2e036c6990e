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
Zero-order-hold alignment: the command the base was holding at each odometry sample.

The base holds each command until the next one arrives and stops when no command came for
:data:`CMD_TIMEOUT` seconds (the Kobuki's command timeout). :func:`align_zoh` puts that held
command next to each odometry sample, on the odometry grid or resampled onto a uniform one.
"""

from dataclasses import dataclass
import math

import numpy as np

from kobuki_mrac.core.angles import wrap_angle

__all__ = ['AlignedSeries', 'align_zoh', 'CMD_TIMEOUT']

#: Kobuki base command timeout [s]: with no command for this long the base stops.
CMD_TIMEOUT = 0.6


@dataclass(frozen=True, eq=False)
class AlignedSeries:
    """
    Odometry with the command the base was holding at each sample.

    Attributes
    ----------
    t : numpy.ndarray
        Sample times on the alignment base [s].
    dt : numpy.ndarray
        ``t[k] - t[k-1]`` [s]; ``dt[0]`` is NaN.
    x, y, yaw, v, w : numpy.ndarray
        Odometry at ``t`` (interpolated when resampled; yaw wrapped to [-pi, pi)).
    v_cmd, w_cmd : numpy.ndarray
        Held command [m/s, rad/s]: the latest command received at or before ``t``; zero
        before the first command and after the timeout.
    cmd_age : numpy.ndarray
        Time since that command was received [s] (inf before the first command).
    cmd_seen : numpy.ndarray of bool
        A command had been received at ``t``.
    timed_out : numpy.ndarray of bool
        The command is older than the timeout, so the base is stopping (command taken as 0).
    odom_ok : numpy.ndarray of bool
        The odometry value is a real sample or interpolated across a gap shorter than
        ``max_gap`` (always True on the odometry grid).
    valid : numpy.ndarray of bool
        ``odom_ok & cmd_seen``: samples for identification.
    timeout : float or None
        The command timeout used [s].
    rate : float or None
        Resampling rate [Hz], None on the odometry grid.

    """

    t: np.ndarray
    dt: np.ndarray
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    v: np.ndarray
    w: np.ndarray
    v_cmd: np.ndarray
    w_cmd: np.ndarray
    cmd_age: np.ndarray
    cmd_seen: np.ndarray
    timed_out: np.ndarray
    odom_ok: np.ndarray
    valid: np.ndarray
    timeout: object
    rate: object

    def __len__(self):
        """Return the number of samples."""
        return len(self.t)


def align_zoh(series, rate=None, *, timeout=CMD_TIMEOUT, before_first='zero', max_gap=None):
    """
    Put the held command next to each odometry sample (zero-order hold, like the base).

    The base holds each command until the next one arrives, and stops when no command came for
    ``timeout`` seconds (the Kobuki's 0.6 s command timeout): the command is modelled as zero
    once it is older than ``timeout``. A command received at exactly a sample time counts as
    held at that sample; of several commands with the same time the last one received wins.

    Parameters
    ----------
    series : BagSeries
        From :func:`read_series` (uses ``cmd_t, cmd_v, cmd_w, odom_t, odom_x, odom_y,
        odom_yaw, odom_v, odom_w``; times must be sorted).
    rate : float, optional
        Resample the odometry linearly onto a uniform grid at this rate [Hz], from the first to
        the last odometry sample; by default the odometry samples themselves are the grid.
    timeout : float or None
        Command timeout [s]; None disables it.
    before_first : {'zero', 'drop'}
        Samples before the first command: keep them with a zero command (``cmd_seen`` False)
        or drop them.
    max_gap : float, optional
        With ``rate``, interpolated samples across an odometry gap longer than this are marked
        ``odom_ok = False``; default 5 times the median odometry interval.

    Returns
    -------
    AlignedSeries
        The aligned arrays and masks.

    """
    if before_first not in ('zero', 'drop'):
        raise ValueError(f"before_first must be 'zero' or 'drop', not {before_first!r}")
    if timeout is not None and not (timeout > 0 and math.isfinite(timeout)):
        raise ValueError(f'timeout must be a positive finite number or None, not {timeout!r}')
    o_t = np.asarray(series.odom_t, dtype=np.float64)
    c_t = np.asarray(series.cmd_t, dtype=np.float64)
    if len(o_t) == 0:
        raise ValueError('no odometry samples to align')
    if np.any(np.diff(o_t) < 0) or np.any(np.diff(c_t) < 0):
        raise ValueError('series times must be sorted')
    yaw = np.asarray(series.odom_yaw, dtype=np.float64)
    cols = [np.asarray(getattr(series, f'odom_{k}'), dtype=np.float64)
            for k in ('x', 'y', 'v', 'w')]
    if rate is None:
        t = o_t.copy()
        x, y, v, w = (c.copy() for c in cols)
        yaw_out = yaw.copy()
        odom_ok = np.ones(len(t), dtype=bool)
    else:
        rate = float(rate)
        if not (rate > 0 and math.isfinite(rate)):
            raise ValueError(f'rate must be positive and finite, not {rate!r}')
        n = int(math.floor((o_t[-1] - o_t[0]) * rate + 1e-9)) + 1
        t = o_t[0] + np.arange(n) / rate
        x, y, v, w = (np.interp(t, o_t, c) for c in cols)
        yaw_out = np.interp(t, o_t, np.unwrap(yaw))
        yaw_out = wrap_angle(yaw_out)
        if max_gap is None:
            max_gap = 5.0 * float(np.median(np.diff(o_t))) if len(o_t) > 1 else np.inf
        k = np.clip(np.searchsorted(o_t, t, side='right'), 1, max(len(o_t) - 1, 1))
        gap = o_t[k] - o_t[k - 1] if len(o_t) > 1 else np.zeros(len(t))
        exact = np.isin(t, o_t)
        odom_ok = exact | (gap <= max_gap)

    i = np.searchsorted(c_t, t, side='right') - 1
    seen = i >= 0
    ic = np.clip(i, 0, None)
    if len(c_t):
        age = np.where(seen, t - c_t[ic], np.inf)
        held_v = np.asarray(series.cmd_v, dtype=np.float64)[ic]
        held_w = np.asarray(series.cmd_w, dtype=np.float64)[ic]
    else:
        age = np.full(len(t), np.inf)
        held_v = held_w = np.zeros(len(t))
    timed_out = seen & (age > timeout) if timeout is not None else np.zeros(len(t), bool)
    active = seen & ~timed_out
    v_cmd = np.where(active, held_v, 0.0)
    w_cmd = np.where(active, held_w, 0.0)

    keep = slice(None) if before_first == 'zero' else seen
    t = t[keep]
    dt = np.empty(len(t))
    if len(t):
        dt[0] = np.nan
        dt[1:] = np.diff(t)
    return AlignedSeries(
        t=t, dt=dt, x=x[keep], y=y[keep], yaw=yaw_out[keep], v=v[keep], w=w[keep],
        v_cmd=v_cmd[keep], w_cmd=w_cmd[keep], cmd_age=age[keep], cmd_seen=seen[keep],
        timed_out=timed_out[keep], odom_ok=odom_ok[keep],
        valid=(odom_ok & seen)[keep], timeout=timeout, rate=rate,
    )
