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
A velocity request between two messages of its source: on the source's ramp, or held.

A velocity source publishes at 10-20 Hz and the compensator runs at the odometry's 50 Hz, so
the request it holds changes in steps every 2-5 samples. Behind a velocity smoother (Nav2's
``velocity_smoother``, any acceleration-limited source) those steps are samples of a ramp: the
request the source would publish now lies on the line through its last messages. Held, the
staircase costs a sample of lag per step on average and each step is a jump of ``u_c``; on the
ramp, ``u_c`` moves every sample as the source's output does (on the wheel-level base behind
``nav2-ramps``: MRAC / pass-through v / w 0.93 / 0.69 held, 0.82 / 0.53 on the ramp).

The rule (:func:`on_ramp`): when the last two increments of a channel agree in rate (within a
relative ``tolerance``, for the jitter of the receive times), the request moves on along that
rate from the last message's time, for at most one source period; otherwise (a step, the end of
a ramp, a request repeated unchanged) it is held. A ramp is not carried across zero: a stop (or
a reversal) is a target, not a point on the way.
"""

__all__ = ['on_ramp']


def on_ramp(history, now, tolerance=0.1):
    """
    Return the request in force at ``now``: on the source's ramp, or the last one held.

    Parameters
    ----------
    history : sequence of tuple
        The last requests ``(t, v, w)``, oldest first (the last three are used), ``t`` their
        receive times [s] on the clock of ``now``.
    now : float
        Time [s].
    tolerance : float
        Largest relative difference of the last two increments' rates that still counts as a
        ramp [-].

    Returns
    -------
    tuple of float
        ``(v, w)``.

    """
    t2, v2, w2 = history[-1]
    if len(history) < 3 or not now > t2:
        return v2, w2
    (t0, v0, w0), (t1, v1, w1) = history[-3], history[-2]
    p1, p2 = t1 - t0, t2 - t1
    if not (p1 > 0.0 and p2 > 0.0):
        return v2, w2
    h = min(now - t2, p2)
    out = []
    for a, b, c in ((v0, v1, v2), (w0, w1, w2)):
        r1, r2 = (b - a) / p1, (c - b) / p2
        if r2 != 0.0 and abs(r2 - r1) <= tolerance * abs(r2):
            x = c + r2 * h
            out.append(0.0 if c == 0.0 or x * c < 0.0 else x)  # not across zero
        else:
            out.append(c)
    return out[0], out[1]
