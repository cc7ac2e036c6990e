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
The exact zero-order-hold one-step map of the velocity model on an irregular odometry grid.

Over each odometry interval ``dt_k = t[k+1] - t[k]`` the velocity dynamics of
:mod:`kobuki_mrac.core.model` map ``v[k]`` to

    v[k+1] = a_k v[k] + (1 - a_k) theta3 w[k]^2 / theta4 + S_k / theta4,
    a_k = exp(-dt_k theta4 / theta1),

where ``S_k`` integrates the held command over the interval with the model's own kernel: it is
``(1 - a_k) u`` when one command is held over the whole interval, and the exact sum over the
pieces when commands change inside it. The coupling term is held at its value at ``t[k]``. The
w channel is the same with ``theta2, theta5, theta6`` and the coupling ``-v[k] w[k]``.

Each channel has the parameters ``(time, coupling, gain)``: ``(theta1, theta3, theta4)`` for v,
``(theta2, theta5, theta6)`` for w (:data:`CHANNEL_PARAMS`, :func:`channel_params`,
:func:`theta_from_channels`).
"""

from typing import NamedTuple

import numpy as np

from kobuki_mrac.core.model import Theta

__all__ = ['CHANNELS', 'CHANNEL_PARAMS', 'channel_params', 'theta_from_channels', 'coupling',
           'Grid', 'build_grid', 'kernel_sum', 'step_terms', 'predict']

#: The two channels, in the order of the command columns.
CHANNELS = ('v', 'w')
#: Names of the ``(time, coupling, gain)`` parameters of each channel.
CHANNEL_PARAMS = {'v': ('theta1', 'theta3', 'theta4'), 'w': ('theta2', 'theta5', 'theta6')}


def channel_params(theta, ch):
    """
    Return the ``(time, coupling, gain)`` parameters of one channel.

    Parameters
    ----------
    theta : Theta
        The model.
    ch : str
        ``'v'`` or ``'w'``.

    Returns
    -------
    tuple of float
        ``(theta1, theta3, theta4)`` for v, ``(theta2, theta5, theta6)`` for w.

    """
    return tuple(getattr(theta, name) for name in CHANNEL_PARAMS[ch])


def theta_from_channels(pv, pw):
    """
    Build a :class:`Theta` from the parameters of the two channels.

    Parameters
    ----------
    pv, pw : sequence of float
        ``(time, coupling, gain)`` of v and of w.

    Returns
    -------
    Theta
        The model.

    """
    values = dict(zip(CHANNEL_PARAMS['v'], pv))
    values.update(zip(CHANNEL_PARAMS['w'], pw))
    return Theta(**values)


def coupling(ch, v, w):
    """
    Return the coupling regressor of a channel: ``w^2`` for v, ``-v w`` for w.

    Parameters
    ----------
    ch : str
        ``'v'`` or ``'w'``.
    v, w : numpy.ndarray
        Measured velocities.

    Returns
    -------
    numpy.ndarray
        The regressor.

    """
    return w * w if ch == 'v' else -v * w


class Grid(NamedTuple):
    """Steps to fit and the command pieces inside each (for one delay and timeout)."""

    k: np.ndarray          # step indices k (t[k] -> t[k+1]) that are fitted
    dt: np.ndarray         # their lengths [s]
    owner: np.ndarray      # for each command piece, its step (index into k)
    rem: np.ndarray        # time from the end of the piece to t[k+1] [s]
    length: np.ndarray     # piece length [s]
    u: np.ndarray          # (pieces, 2) command held over the piece
    u_mean: np.ndarray     # (steps, 2) time-averaged command over the step
    u_start: np.ndarray    # (steps, 2) command held at t[k] (for the figures)
    whole: np.ndarray      # steps over which one command is held (one piece, the whole step)
    whole_u: tuple         # their command, per channel
    split: tuple           # the other pieces: (owner, -rem, -(rem + length), (u_v, u_w))


def _command_breakpoints(cmd_t, cmd_v, cmd_w, delay, timeout):
    """Piecewise-constant effective command: times and values (zero after a timeout)."""
    e = np.asarray(cmd_t, dtype=np.float64) + delay
    vals = np.column_stack([cmd_v, cmd_w]).astype(np.float64)
    if timeout is not None and len(e):
        nxt = np.append(e[1:], np.inf)
        stop = e + timeout
        m = nxt > stop
        e = np.concatenate([e, stop[m]])
        vals = np.concatenate([vals, np.zeros((int(m.sum()), 2))])
    order = np.argsort(e, kind='stable')
    return e[order], vals[order]


def build_grid(t, cmd_t, cmd_v, cmd_w, delay, timeout, gap):
    """
    Cut every odometry interval into pieces of constant command.

    Parameters
    ----------
    t : numpy.ndarray
        Odometry times [s], sorted.
    cmd_t, cmd_v, cmd_w : numpy.ndarray
        Commands (alignment base).
    delay : float
        Input delay [s].
    timeout : float or None
        Command timeout [s].
    gap : float
        Longest interval that is fitted [s].

    Returns
    -------
    Grid
        The fitted steps and their command pieces.

    """
    bp_t, bp_u = _command_breakpoints(cmd_t, cmd_v, cmd_w, delay, timeout)
    n = len(t)
    dt_all = np.diff(t)
    first = bp_t[0] if len(bp_t) else np.inf
    ok = (dt_all > 0.0) & (dt_all <= gap) & (t[:-1] >= first)
    inner = bp_t[(bp_t > t[0]) & (bp_t < t[-1])]
    s = np.union1d(t, inner)
    s0, s1 = s[:-1], s[1:]
    j = np.searchsorted(bp_t, s0, side='right') - 1
    u = np.where((j >= 0)[:, None], bp_u[np.clip(j, 0, None)], 0.0)
    owner = np.searchsorted(t, s0, side='right') - 1
    owner = np.clip(owner, 0, n - 2)
    keep = ok[owner]
    steps = np.flatnonzero(ok)
    index = np.full(n - 1, -1)
    index[steps] = np.arange(len(steps))
    owner_k = owner[keep]
    rem = t[owner_k + 1] - s1[keep]
    length = s1[keep] - s0[keep]
    u = u[keep]
    own = index[owner_k]
    dt = dt_all[steps]
    u_mean = np.column_stack([np.bincount(own, weights=length * u[:, c], minlength=len(steps))
                              for c in range(2)]) / dt[:, None] if len(steps) else \
        np.zeros((0, 2))
    jk = np.searchsorted(bp_t, t[steps], side='right') - 1
    u_start = np.where((jk >= 0)[:, None], bp_u[np.clip(jk, 0, None)], 0.0)
    neg_rem, neg_end = -rem, -(rem + length)
    # a step of one piece that ends at t[k+1] and is exactly the step long: its kernel weight
    # exp(-0 / tau) - exp(-dt / tau) is 1 - a_k, with the a_k of predict() (same bits)
    pieces = np.bincount(own, minlength=len(steps))
    whole = (pieces[own] == 1) & (rem == 0.0) & (length == dt[own])
    split = ~whole
    return Grid(steps, dt, own, rem, length, u, u_mean, u_start,
                own[whole], (u[whole, 0], u[whole, 1]),
                (own[split], neg_rem[split], neg_end[split], (u[split, 0], u[split, 1])))


def kernel_sum(grid, c, tau, a=None):
    """
    Integral of the command of channel ``c`` over each step with the model kernel.

    Each piece weighs ``exp(-rem / tau) - exp(-(rem + length) / tau)`` times its command,
    summed per step in piece order; a step over which one command is held weighs ``1 - a_k``
    (``a``: ``exp(-dt / tau)`` of every step, computed when not given), the same number.
    """
    if a is None:
        a = np.exp(-grid.dt / tau)
    owner, neg_rem, neg_end, u = grid.split
    w = np.exp(neg_rem / tau)
    w -= np.exp(neg_end / tau)
    w *= u[c]
    # (no weights at all give integer zeros)
    out = np.bincount(owner, weights=w, minlength=len(grid.k)).astype(np.float64, copy=False)
    w = 1.0 - a[grid.whole]
    w *= grid.whole_u[c]
    out[grid.whole] += w
    return out


def step_terms(grid, c, tau):
    """Return ``(a, kernel)`` of channel ``c`` at a time constant: what :func:`predict` needs."""
    a = np.exp(-grid.dt / tau)
    return a, kernel_sum(grid, c, tau, a)


def predict(p, grid, c, y0, coup, terms=None):
    """
    One-step prediction of channel ``c`` for parameters ``p = (time, coupling, gain)``.

    ``terms``: :func:`step_terms` at ``tau = p[0] / p[2]`` when the caller has them already
    (they do not depend on the coupling).
    """
    a, ks = terms if terms is not None else step_terms(grid, c, p[0] / p[2])
    # a y0 + (1 - a) p1 coup / p2 + ks / p2, evaluated in this order
    out = a * y0
    tmp = 1.0 - a
    tmp *= p[1]
    tmp *= coup
    tmp /= p[2]
    out += tmp
    out += ks / p[2]
    return out
