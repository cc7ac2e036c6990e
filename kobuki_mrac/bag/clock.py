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
Header stamps against receive times: the clock analysis of one topic.

:func:`clock_offset` measures the offset ``header - receive`` (median, robust spread, extremes),
its drift over the bag, and whether the stamps look like simulation time against a wall-clock
recorder; :attr:`ClockOffset.consistent` says whether the stamps can be moved onto the receive
clock by the median offset (see :mod:`kobuki_mrac.bag.series`).
"""

from dataclasses import dataclass

import numpy as np

__all__ = ['ClockOffset', 'clock_offset', 'OFFSET_FLAG', 'DRIFT_LIMIT', 'SPREAD_LIMIT',
           'SIM_TIME_MAX', 'WALL_TIME_MIN']

#: |median(header - receive)| above this is flagged as a clock offset [s].
OFFSET_FLAG = 0.5
#: Header stamps are not used for alignment when the clocks drift by more than this [-].
DRIFT_LIMIT = 0.01
#: Header stamps are not used for alignment when the robust spread of the offset exceeds it [s].
SPREAD_LIMIT = 0.5
#: Stamps below this look like simulation time (about 3 years after 1970) [s].
SIM_TIME_MAX = 1.0e8
#: Stamps above this look like wall clock (year 2001 on) [s].
WALL_TIME_MIN = 1.0e9


@dataclass(frozen=True)
class ClockOffset:
    """
    Header stamps against receive times of one topic.

    Attributes
    ----------
    n : int
        Messages with a usable (non-zero, finite) header stamp.
    median : float
        Median of ``header - receive`` [s] (NaN when ``n == 0``).
    spread : float
        Robust standard deviation of the offset, 1.4826 * MAD [s].
    offset_min, offset_max : float
        Extremes of the offset [s].
    drift : float
        Slope of the offset against receive time [s/s] (0 when the bag spans under 1 s).
    header_start, receive_start : float
        First header stamp and first receive time [s].
    sim_time : bool
        Header stamps look like simulation time (< 1e8 s) while receive times are wall
        clock (> 1e9 s).
    flagged : bool
        ``sim_time`` or ``|median| > 0.5 s``.
    consistent : bool
        The stamps can be moved onto the receive clock by the median offset: ``n >= 2``, not
        ``sim_time``, ``|drift| < 0.01`` and ``spread < 0.5 s``.

    """

    n: int
    median: float
    spread: float
    offset_min: float
    offset_max: float
    drift: float
    header_start: float
    receive_start: float
    sim_time: bool
    flagged: bool
    consistent: bool


def clock_offset(t_header, t_recv):
    """Analyse header stamps against receive times (arrays in seconds, NaN = no header)."""
    good = np.isfinite(t_header) & (t_header > 0.0)
    n = int(np.count_nonzero(good))
    if n == 0:
        nan = float('nan')
        return ClockOffset(0, nan, nan, nan, nan, nan, nan,
                           float(t_recv[0]) if len(t_recv) else nan, False, False, False)
    h, r = t_header[good], t_recv[good]
    off = h - r
    med = float(np.median(off))
    spread = float(1.4826 * np.median(np.abs(off - med)))
    drift = 0.0
    if n >= 3 and r[-1] - r[0] >= 1.0:
        rr = r - r[0]
        drift = float(np.polyfit(rr, off - med, 1)[0])
    sim_time = bool(h.min() < SIM_TIME_MAX and r.min() > WALL_TIME_MIN)
    flagged = sim_time or abs(med) > OFFSET_FLAG
    consistent = (n >= 2 and not sim_time and abs(drift) < DRIFT_LIMIT
                  and spread < SPREAD_LIMIT)
    return ClockOffset(n, med, spread, float(off.min()), float(off.max()), drift,
                       float(h[0]), float(r[0]), sim_time, flagged, consistent)
