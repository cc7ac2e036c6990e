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
Identify ``theta`` from a recorded bag: ``kobuki_mrac tune BAG --out DIR``.

Method
------
The velocity dynamics of :mod:`kobuki_mrac.core.model` are fitted to the odometry with the
command the base was holding (zero-order hold, held until the next command or, with a timeout,
until the base stops). No derivative of the measured velocity is ever taken: a filtered
derivative is biased by tens of percent at 50 Hz (the filter lag and the noise gain trade
against each other). Instead the exact one-step map of the model over each odometry interval
``dt_k = t[k+1] - t[k]`` is fitted, which stays exact on irregular grids (30, 37, 10 Hz):

    v[k+1] = a_k v[k] + (1 - a_k) theta3 w[k]^2 / theta4 + S_k / theta4,
    a_k = exp(-dt_k theta4 / theta1),

where ``S_k`` integrates the held command over the interval with the model's own kernel; it is
``(1 - a_k) u`` when one command is held over the whole interval, and the exact sum over the
pieces when commands change inside it (commands faster than odometry, e.g. the e-puck's
bursts). The coupling term is held at its value at ``t[k]``. The w channel is the same with
``theta2, theta5, theta6`` and the coupling ``-v[k] w[k]``. Each channel (three parameters) is
fitted by :func:`scipy.optimize.least_squares` (soft-L1 loss, scale three robust standard
deviations of the initial residuals; bounds ``theta1, theta2`` in [0.005, 5] s, ``theta4,
theta6`` in [0.2, 5], ``|theta3|, |theta5| <= 0.5``), started from the linear ARX least-squares
fit at the median dt mapped with :func:`kobuki_mrac.core.rls.arx_to_theta`.

An input delay of N odometry samples shifts every command by ``N * median dt``; ``--delay auto``
fits N = 0..5 and keeps the one with the lowest normalised one-step residual
``sum_ch (1 - R^2_ch)``.

Command timeout (``--timeout``): ``auto`` (default) uses no timeout unless the bag has command
gaps longer than the Kobuki's 0.6 s timeout while a non-zero command is held; then both "held"
(Gazebo, most simulators) and "stopped after 0.6 s" (a Kobuki) are fitted and the better fit is
kept. A number forces that timeout, ``none`` none.

Outputs: ``params.yaml`` (``mrac_compensator.theta0`` and ``fake_kobuki.theta`` plus
``command_delay`` in 20 ms packets when a delay was found, so the fake base is a digital twin
of the recorded robot), ``report.json``, and figures ``fit_v.png``, ``fit_w.png``, ``rls.png``.
"""

import datetime
import math
import os
import sys
from typing import NamedTuple

import numpy as np
from scipy.optimize import least_squares

from kobuki_mrac.bag.align import align_zoh
from kobuki_mrac.bag.align import CMD_TIMEOUT
from kobuki_mrac.bag.errors import BagError
from kobuki_mrac.bag.series import read_series
from kobuki_mrac.core.model import Theta
from kobuki_mrac.core.model import theta_set
from kobuki_mrac.core.rls import arx_to_theta
from kobuki_mrac.core.rls import RlsEstimator
from kobuki_mrac.core.rls import RlsGains
from kobuki_mrac.tools.common import output_dir
from kobuki_mrac.tools.common import tool_main
from kobuki_mrac.tools.common import ToolParser
from kobuki_mrac.tools.common import write_json

__all__ = ['main', 'identify', 'run_rls', 'Identification', 'ChannelFit', 'DELAY_MAX',
           'THETA_BOUNDS', 'choose_timeouts', 'fit_figures', 'Progress']

#: Largest input delay tried by ``--delay auto`` [odometry samples].
DELAY_MAX = 5
#: Bounds of the fit: (theta1, theta2) time parameter, (theta4, theta6) inverse gain, coupling.
THETA_BOUNDS = {'time': (0.005, 5.0), 'gain': (0.2, 5.0), 'coupling': 0.5}
#: Odometry intervals longer than this many median intervals are not fitted (a gap).
GAP_FACTOR = 10.0
#: Command period of a Kobuki (one packet) [s], the unit of ``command_delay``.
PACKET = 0.02
#: Below this RMS (SI units) a channel is taken as at rest.
REST_RMS = 1e-3

_CHANNELS = ('v', 'w')


class Progress:
    """
    A one-line progress display on stderr (only when enabled).

    Parameters
    ----------
    enabled : bool
        Show anything at all.
    stream : file, optional
        Default ``sys.stderr``.

    """

    def __init__(self, enabled, stream=None):
        self.enabled = bool(enabled)
        self.stream = stream or sys.stderr
        self._stage = ''
        self._shown = False

    def stage(self, name):
        """Start a named stage."""
        self._stage = name
        self(0.0)

    def __call__(self, frac):
        """Show the fraction done of the current stage."""
        if not self.enabled:
            return
        self.stream.write(f'\rkobuki_mrac tune: {self._stage:<28s} {100.0 * frac:5.1f} %')
        self.stream.flush()
        self._shown = True

    def done(self):
        """End the line."""
        if self.enabled and self._shown:
            self.stream.write('\n')
            self.stream.flush()
            self._shown = False


# ------------------------------------------------------------------------------------------------
# The exact ZOH one-step map on an irregular grid


class _Grid(NamedTuple):
    """Steps to fit and the command pieces inside each (for one delay and timeout)."""

    k: np.ndarray          # step indices k (t[k] -> t[k+1]) that are fitted
    dt: np.ndarray         # their lengths [s]
    owner: np.ndarray      # for each command piece, its step (index into k)
    rem: np.ndarray        # time from the end of the piece to t[k+1] [s]
    length: np.ndarray     # piece length [s]
    u: np.ndarray          # (pieces, 2) command held over the piece
    u_mean: np.ndarray     # (steps, 2) time-averaged command over the step
    u_start: np.ndarray    # (steps, 2) command held at t[k] (for the figures)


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


def _build_grid(t, cmd_t, cmd_v, cmd_w, delay, timeout, gap):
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
    _Grid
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
    return _Grid(steps, dt, own, rem, length, u, u_mean, u_start)


def _kernel_sum(grid, c, tau):
    """Integral of the command of channel ``c`` over each step with the model kernel."""
    w = np.exp(-grid.rem / tau) - np.exp(-(grid.rem + grid.length) / tau)
    return np.bincount(grid.owner, weights=w * grid.u[:, c], minlength=len(grid.k))


def _predict(p, grid, c, y0, coup):
    """One-step prediction of channel ``c`` for parameters ``p = (time, coupling, gain)``."""
    tau = p[0] / p[2]
    a = np.exp(-grid.dt / tau)
    return a * y0 + (1.0 - a) * p[1] * coup / p[2] + _kernel_sum(grid, c, tau) / p[2]


class ChannelFit(NamedTuple):
    """
    Fit of one channel.

    Attributes
    ----------
    params : tuple of float
        ``(theta1, theta3, theta4)`` for v, ``(theta2, theta5, theta6)`` for w.
    initial : tuple of float
        The ARX starting point.
    identified : bool
        False when the channel was at rest (nominal values kept).
    ssr, sst : float
        One-step residual and total sums of squares.
    f_scale : float
        Soft-L1 scale used.

    """

    params: tuple
    initial: tuple
    identified: bool
    ssr: float
    sst: float
    f_scale: float


def _clip_params(p):
    lo_t, hi_t = THETA_BOUNDS['time']
    lo_g, hi_g = THETA_BOUNDS['gain']
    cmax = THETA_BOUNDS['coupling']
    return (min(max(p[0], lo_t * 1.001), hi_t * 0.999),
            min(max(p[1], -cmax * 0.999), cmax * 0.999),
            min(max(p[2], lo_g * 1.001), hi_g * 0.999))


def _arx_initial(y0, y1, u_mean, coup, dt_med, nominal):
    """Linear ARX least squares at the median dt, mapped to ``(time, coupling, gain)``."""
    x = np.column_stack([y0, u_mean, coup])
    try:
        sol, *_ = np.linalg.lstsq(x, y1, rcond=None)
    except np.linalg.LinAlgError:
        return nominal
    a, b, g = (float(z) for z in sol)
    if not (0.0 < a < 1.0 and b > 0.0):
        return nominal
    try:
        th = arx_to_theta((a, b, g), (a, b, g), dt_med)
    except (ValueError, ZeroDivisionError):
        return nominal
    return _clip_params((th.theta1, th.theta3, th.theta4))


def _fit_channel(grid, c, y, coup_all, dt_med, nominal):
    """Fit one channel on a grid; returns a :class:`ChannelFit`."""
    y0 = y[grid.k]
    y1 = y[grid.k + 1]
    coup = coup_all[grid.k]
    sst = float(np.sum((y1 - y1.mean()) ** 2)) if len(y1) else 0.0
    u = grid.u_mean[:, c]
    at_rest = len(y1) < 10 or (np.sqrt(np.mean(u ** 2)) < REST_RMS
                               and np.sqrt(np.mean(y1 ** 2)) < REST_RMS)
    if at_rest:
        r = _predict(nominal, grid, c, y0, coup) - y1 if len(y1) else np.zeros(0)
        return ChannelFit(tuple(nominal), tuple(nominal), False, float(np.sum(r ** 2)), sst,
                          float('nan'))
    p0 = _arx_initial(y0, y1, u, coup, dt_med, nominal)
    r0 = _predict(p0, grid, c, y0, coup) - y1
    scale = 3.0 * 1.4826 * float(np.median(np.abs(r0 - np.median(r0))))
    scale = max(scale, 1e-6 * max(float(np.max(np.abs(y1))), 1e-3))
    lo_t, hi_t = THETA_BOUNDS['time']
    lo_g, hi_g = THETA_BOUNDS['gain']
    cmax = THETA_BOUNDS['coupling']
    has_coupling = float(np.sqrt(np.mean(coup ** 2))) > 1e-6
    if has_coupling:
        lower, upper = (lo_t, -cmax, lo_g), (hi_t, cmax, hi_g)
        start = p0
    else:
        # the coupling regressor is zero: keep the coupling at 0 (nothing to fit)
        lower, upper = (lo_t, -1e-12, lo_g), (hi_t, 1e-12, hi_g)
        start = (p0[0], 0.0, p0[2])

    def resid(p):
        return _predict(p, grid, c, y0, coup) - y1

    sol = least_squares(resid, start, bounds=(lower, upper), loss='soft_l1', f_scale=scale,
                        x_scale='jac', method='trf', xtol=1e-10, ftol=1e-10, max_nfev=200)
    p = tuple(float(z) for z in sol.x)
    r = resid(p)
    return ChannelFit(p, tuple(p0), True, float(np.sum(r ** 2)), sst, scale)


# ------------------------------------------------------------------------------------------------
# Figures of merit


def _r2_nrmse(y, yhat):
    """R^2 and range-normalised RMSE of a prediction."""
    if len(y) < 2:
        return {'r2': float('nan'), 'nrmse': float('nan'), 'rmse': float('nan'), 'n': len(y)}
    err = yhat - y
    sst = float(np.sum((y - y.mean()) ** 2))
    rmse = float(np.sqrt(np.mean(err ** 2)))
    span = float(np.ptp(y))
    return {'r2': 1.0 - float(np.sum(err ** 2)) / sst if sst > 0 else float('nan'),
            'nrmse': rmse / span if span > 0 else float('nan'), 'rmse': rmse, 'n': int(len(y))}


def _free_run(theta, grid, t, v, w):
    """Simulate v and w with the measured command; reset to the measurement over gaps."""
    p_v = (theta.theta1, theta.theta3, theta.theta4)
    p_w = (theta.theta2, theta.theta5, theta.theta6)
    tau_v, tau_w = p_v[0] / p_v[2], p_w[0] / p_w[2]
    s_v = (_kernel_sum(grid, 0, tau_v) / p_v[2]).tolist()
    s_w = (_kernel_sum(grid, 1, tau_w) / p_w[2]).tolist()
    a_v = np.exp(-grid.dt / tau_v).tolist()
    a_w = np.exp(-grid.dt / tau_w).tolist()
    cv, cw = p_v[1] / p_v[2], p_w[1] / p_w[2]
    vh = np.array(v, dtype=np.float64)
    wh = np.array(w, dtype=np.float64)
    prev = -2
    ks = grid.k.tolist()
    for i, k in enumerate(ks):
        if k != prev + 1:
            vk, wk = float(v[k]), float(w[k])
        else:
            vk, wk = vh[k], wh[k]
        vh[k + 1] = a_v[i] * vk + (1.0 - a_v[i]) * cv * wk * wk + s_v[i]
        wh[k + 1] = a_w[i] * wk - (1.0 - a_w[i]) * cw * vk * wk + s_w[i]
        prev = k
    return vh, wh


def _excitation(y0, u, coup):
    """Smallest singular values of the column-normalised regressor ``[y, u, coupling]``."""
    cols = [y0, u, coup]
    rms = [float(np.sqrt(np.mean(x ** 2))) if len(x) else 0.0 for x in cols]
    out = {'rms_state': rms[0], 'rms_command': rms[1], 'rms_coupling': rms[2]}
    if len(y0) < 3 or rms[0] < REST_RMS or rms[1] < REST_RMS:
        out.update(sigma_min_core=0.0, sigma_min_full=0.0)
        return out
    x = np.column_stack([c / r if r > 1e-9 else c for c, r in zip(cols, rms)]) / math.sqrt(
        len(y0))
    out['sigma_min_core'] = float(np.linalg.svd(x[:, :2], compute_uv=False)[-1])
    out['sigma_min_full'] = (float(np.linalg.svd(x, compute_uv=False)[-1])
                             if rms[2] > 1e-9 else 0.0)
    return out


def _verdict(exc, std_u):
    s = exc['sigma_min_core']
    if exc['rms_state'] < REST_RMS and exc['rms_command'] < REST_RMS:
        return 'none: at rest'
    if std_u < 1e-3 * max(exc['rms_command'], 1e-3) or s < 0.01:
        return 'none: constant command (time constant not identifiable, only the DC gain)'
    if s < 0.03:
        return 'poor: the command hardly changes'
    if s < 0.1:
        return 'fair'
    return 'good'


# ------------------------------------------------------------------------------------------------
# Identification


class Identification(NamedTuple):
    """
    Result of :func:`identify`.

    Attributes
    ----------
    theta : Theta
        The identified parameters.
    initial : Theta
        The ARX starting point.
    delay_steps : int
        Input delay [odometry samples].
    delay : float
        Input delay [s].
    timeout : float or None
        Command timeout used [s].
    timeout_reason : str
        Why.
    candidates : list of dict
        Every (delay, timeout) tried with its criterion.
    channels : dict
        ``'v'``, ``'w'`` -> fit figures (one-step and free-run R^2 / NRMSE, excitation, verdict).
    warnings : list of str
        Identifiability warnings.
    dt_median : float
        Median odometry interval [s].
    series : dict
        Arrays for the figures: ``t, v, w, v_cmd, w_cmd, v_1step, w_1step, v_free, w_free``.

    """

    theta: Theta
    initial: Theta
    delay_steps: int
    delay: float
    timeout: object
    timeout_reason: str
    candidates: list
    channels: dict
    warnings: list
    dt_median: float
    series: dict


def choose_timeouts(series, timeout='auto'):
    """
    List the command timeouts to try.

    Parameters
    ----------
    series : BagSeries
        The bag's series.
    timeout : str, float or None
        ``'auto'``, a number [s] or None.

    Returns
    -------
    tuple
        ``(candidates, reason)``.

    """
    if timeout != 'auto':
        return [timeout], 'given' if timeout is not None else 'none (given)'
    ct = np.asarray(series.cmd_t)
    if len(ct) < 2:
        return [None], 'auto: a single command, nothing to time out'
    gaps = np.diff(ct)
    held = np.hypot(series.cmd_v[:-1], series.cmd_w[:-1]) > 1e-6
    long_gap = (gaps > CMD_TIMEOUT) & held
    if not long_gap.any():
        return [None], (f'auto: no command gap over {CMD_TIMEOUT} s with a non-zero command '
                        f'held, so a timeout would change nothing')
    return [None, CMD_TIMEOUT], (f'auto: {int(long_gap.sum())} command gap(s) over '
                                 f'{CMD_TIMEOUT} s with a non-zero command held; '
                                 f'the better fit of "held" and "{CMD_TIMEOUT} s timeout"')


def identify(series, delay='auto', timeout='auto', progress=None):
    """
    Identify ``theta`` (and the input delay) from a bag's series.

    Parameters
    ----------
    series : BagSeries
        From :func:`kobuki_mrac.bag.read_series`.
    delay : int or 'auto'
        Input delay in odometry samples, or ``'auto'`` (0..:data:`DELAY_MAX`).
    timeout : float, None or 'auto'
        Command timeout [s] (see the module notes).
    progress : callable, optional
        Called with the fraction done.

    Returns
    -------
    Identification
        The parameters, fit figures, warnings and arrays for the figures.

    Raises
    ------
    BagError
        Too little overlapping data to fit.

    """
    t = np.asarray(series.odom_t, dtype=np.float64)
    v = np.asarray(series.odom_v, dtype=np.float64)
    w = np.asarray(series.odom_w, dtype=np.float64)
    if len(t) < 10:
        raise BagError(f'too little odometry to identify theta: {len(t)} samples')
    dts = np.diff(t)
    dt_med = float(np.median(dts[dts > 0])) if np.any(dts > 0) else float('nan')
    if not (dt_med > 0):
        raise BagError('odometry times do not advance')
    gap = max(GAP_FACTOR * dt_med, 0.5)
    nominal = theta_set('kobuki_nominal')
    nom = {'v': (nominal.theta1, nominal.theta3, nominal.theta4),
           'w': (nominal.theta2, nominal.theta5, nominal.theta6)}
    coup = {'v': w * w, 'w': -v * w}
    ys = {'v': v, 'w': w}
    delays = list(range(DELAY_MAX + 1)) if delay == 'auto' else [int(delay)]
    timeouts, t_reason = choose_timeouts(series, timeout)
    cands = []
    best = None
    total = len(delays) * len(timeouts)
    done = 0
    for to in timeouts:
        for d in delays:
            grid = _build_grid(t, series.cmd_t, series.cmd_v, series.cmd_w, d * dt_med, to, gap)
            if len(grid.k) < 10:
                done += 1
                continue
            fits = {ch: _fit_channel(grid, i, ys[ch], coup[ch], dt_med, nom[ch])
                    for i, ch in enumerate(_CHANNELS)}
            crit = sum(f.ssr / f.sst for f in fits.values() if f.identified and f.sst > 0)
            cands.append({'delay_steps': d, 'delay': d * dt_med, 'timeout': to,
                          'criterion': crit, 'steps': int(len(grid.k))})
            if best is None or crit < best[0] - 1e-12:
                best = (crit, d, to, grid, fits)
            done += 1
            if progress is not None:
                progress(done / total)
    if best is None:
        raise BagError('too little overlap of commands and odometry to identify theta '
                       '(fewer than 10 odometry intervals after the first command)')
    _, d, to, grid, fits = best
    pv, pw = fits['v'].params, fits['w'].params
    theta = Theta(pv[0], pw[0], pv[1], pv[2], pw[1], pw[2])
    iv, iw = fits['v'].initial, fits['w'].initial
    initial = Theta(iv[0], iw[0], iv[1], iv[2], iw[1], iw[2])

    # Figures of merit: one-step and free-run.
    warnings = []
    k1 = grid.k + 1
    preds = {ch: _predict(fits[ch].params, grid, i, ys[ch][grid.k], coup[ch][grid.k])
             for i, ch in enumerate(_CHANNELS)}
    v_free, w_free = _free_run(theta, grid, t, v, w)
    free = {'v': v_free, 'w': w_free}
    channels = {}
    for i, ch in enumerate(_CHANNELS):
        y1 = ys[ch][k1]
        exc = _excitation(ys[ch][grid.k], grid.u_mean[:, i], coup[ch][grid.k])
        std_u = float(np.std(grid.u_mean[:, i]))
        verdict = _verdict(exc, std_u)
        channels[ch] = {
            'identified': fits[ch].identified,
            'one_step': _r2_nrmse(y1, preds[ch]),
            'free_run': _r2_nrmse(y1, free[ch][k1]),
            'excitation': exc, 'command_std': std_u, 'verdict': verdict,
            'soft_l1_scale': fits[ch].f_scale,
        }
        names = ('theta1, theta3, theta4' if ch == 'v' else 'theta2, theta5, theta6')
        if not fits[ch].identified:
            warnings.append(f'{ch} channel at rest: {names} cannot be identified; kept the '
                            f'kobuki_nominal values')
        elif verdict.startswith('none') or verdict.startswith('poor'):
            warnings.append(f'{ch} channel excitation {verdict}: {names} are not reliable '
                            f'(drive with changing commands, not a circle or a constant speed)')
        elif exc['rms_coupling'] < 1e-3:
            which = 'theta3' if ch == 'v' else 'theta5'
            warnings.append(f'{ch} channel: the coupling regressor is ~0 (no turning while '
                            f'moving): {which} is not identified (kept at 0)')
    fixed = [name for name, p in zip(('theta1', 'theta2', 'theta3', 'theta4', 'theta5',
                                      'theta6'), theta.as_array()) if _at_bound(name, p)]
    if fixed:
        warnings.append(f'at a fit bound: {", ".join(fixed)} (the model may not fit this robot '
                        f'or the data do not determine them)')
    held = np.column_stack([np.zeros(len(t)), np.zeros(len(t))])
    held[grid.k] = grid.u_start
    nan = np.full(len(t), np.nan)
    one_v, one_w = nan.copy(), nan.copy()
    one_v[k1], one_w[k1] = preds['v'], preds['w']
    mask = np.zeros(len(t), bool)
    mask[k1] = True
    arrays = {'t': t, 'v': v, 'w': w, 'v_cmd': held[:, 0], 'w_cmd': held[:, 1],
              'v_1step': one_v, 'w_1step': one_w,
              'v_free': np.where(mask, v_free, np.nan), 'w_free': np.where(mask, w_free, np.nan)}
    return Identification(theta, initial, d, d * dt_med, to, t_reason, cands, channels,
                          warnings, dt_med, arrays)


def _at_bound(name, p):
    if name in ('theta1', 'theta2'):
        lo, hi = THETA_BOUNDS['time']
    elif name in ('theta4', 'theta6'):
        lo, hi = THETA_BOUNDS['gain']
    else:
        lo, hi = -THETA_BOUNDS['coupling'], THETA_BOUNDS['coupling']
    return abs(p - lo) < 1e-6 * (1 + abs(lo)) or abs(p - hi) < 1e-6 * (1 + abs(hi))


def run_rls(series, dt, delay_steps=0, timeout=None, theta0=None, progress=None):
    """
    Run the online estimator over the bag, on a uniform grid at ``dt``.

    Parameters
    ----------
    series : BagSeries
        The bag's series.
    dt : float
        Grid step [s] (the median odometry interval).
    delay_steps : int
        Input delay [grid steps].
    timeout : float or None
        Command timeout [s].
    theta0 : Theta, optional
        Starting estimate (default kobuki_nominal).
    progress : callable, optional
        Called with the fraction done.

    Returns
    -------
    dict
        ``t`` (n), ``theta`` (n, 6) estimates over time, ``final`` (list of 6),
        ``n_updates``, ``dt``, ``resampled``.

    """
    o_t = np.asarray(series.odom_t)
    dts = np.diff(o_t)
    uniform = len(dts) > 0 and float(np.max(np.abs(dts - dt))) <= 0.05 * dt
    al = align_zoh(series, None if uniform else 1.0 / dt, timeout=timeout)
    est = RlsEstimator(theta0 or theta_set('kobuki_nominal'), dt,
                       RlsGains(delay_steps=min(int(delay_steps), 10)))
    n = len(al.t)
    hist = np.empty((n, 6))
    v, w, uv, uw = (getattr(al, k).tolist() for k in ('v', 'w', 'v_cmd', 'w_cmd'))
    ok = (al.valid).tolist()
    prev = (0.0, 0.0)
    step = max(n // 100, 1)
    for k in range(n):
        if ok[k]:
            est.update(al.t[k], (v[k], w[k]), prev)
        prev = (uv[k], uw[k])
        hist[k] = est.theta.as_array()
        if progress is not None and k % step == 0:
            progress(k / n)
    return {'t': al.t, 'theta': hist, 'final': est.theta.as_array().tolist(),
            'n_updates': est.n_updates, 'dt': dt, 'resampled': not uniform}


# ------------------------------------------------------------------------------------------------
# Figures


def fit_figures(ident, rls, folder, title=''):
    """
    Write ``fit_v.png``, ``fit_w.png`` and ``rls.png``.

    Parameters
    ----------
    ident : Identification
        From :func:`identify`.
    rls : dict
        From :func:`run_rls`.
    folder : str
        Output folder.
    title : str
        Figure title prefix.

    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    a = ident.series
    t0 = a['t'][0]
    t = a['t'] - t0
    for ch, unit in (('v', 'm/s'), ('w', 'rad/s')):
        fig, axes = plt.subplots(2, 1, figsize=(11, 6.5), sharex=True,
                                 gridspec_kw={'height_ratios': [3, 1]})
        ax = axes[0]
        ax.step(t, a[f'{ch}_cmd'], where='post', color='0.6', lw=0.8, label='command (held)')
        ax.plot(t, a[ch], 'k', lw=1.0, label='measured')
        ax.plot(t, a[f'{ch}_1step'], 'C0', lw=0.8, label='one-step prediction')
        ax.plot(t, a[f'{ch}_free'], 'C3', lw=0.8, label='free-run simulation')
        f = ident.channels[ch]
        ax.set_title(f'{title}{ch}: one-step R^2 {f["one_step"]["r2"]:.3f}, free-run R^2 '
                     f'{f["free_run"]["r2"]:.3f} (delay {ident.delay_steps} samples)')
        ax.set_ylabel(f'{ch} [{unit}]')
        ax.legend(loc='upper right', fontsize=8)
        ax.grid(True, alpha=0.3)
        axes[1].plot(t, a[f'{ch}_1step'] - a[ch], 'C0', lw=0.6, label='one-step error')
        axes[1].plot(t, a[f'{ch}_free'] - a[ch], 'C3', lw=0.6, label='free-run error')
        axes[1].set_ylabel(f'error [{unit}]')
        axes[1].set_xlabel('t [s] from the first odometry sample')
        axes[1].legend(loc='upper right', fontsize=8)
        axes[1].grid(True, alpha=0.3)
        fig.tight_layout()
        fig.savefig(os.path.join(folder, f'fit_{ch}.png'), dpi=100)
        plt.close(fig)

    fig, axes = plt.subplots(3, 2, figsize=(11, 7.5), sharex=True)
    tr = rls['t'] - t0
    batch = ident.theta.as_array()
    for i, ax in enumerate(axes.T.ravel()):
        ax.plot(tr, rls['theta'][:, i], 'C0', lw=1.0, label='RLS (online)')
        ax.axhline(batch[i], color='C3', ls='--', lw=1.0, label='batch fit')
        ax.set_ylabel(f'theta{i + 1}')
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    axes[-1, 0].set_xlabel('t [s]')
    axes[-1, 1].set_xlabel('t [s]')
    fig.suptitle(f'{title}RLS estimates over the bag (from kobuki_nominal, dt '
                 f'{rls["dt"] * 1e3:.1f} ms)')
    fig.tight_layout()
    fig.savefig(os.path.join(folder, 'rls.png'), dpi=100)
    plt.close(fig)


# ------------------------------------------------------------------------------------------------
# Command line


def _timeout_arg(text):
    if text.lower() in ('none', 'off'):
        return None
    if text.lower() == 'auto':
        return 'auto'
    val = float(text)
    if not (math.isfinite(val) and val > 0):
        raise ValueError
    return val


_timeout_arg.__name__ = 'timeout (seconds, none or auto)'


def _delay_arg(text):
    if text.lower() == 'auto':
        return 'auto'
    val = int(text)
    if not 0 <= val <= 50:
        raise ValueError
    return val


_delay_arg.__name__ = 'delay (0..50 samples or auto)'


def build_parser():
    """
    Build the parser of ``kobuki_mrac tune``.

    Returns
    -------
    argparse.ArgumentParser
        The parser.

    """
    p = ToolParser(prog='kobuki_mrac tune',
                   description='Identify theta (and the input delay) from a bag.')
    p.add_argument('bag', help='rosbag2 folder, metadata.yaml, .db3, .mcap or ROS 1 .bag')
    p.add_argument('--cmd-topic', default=None, help='command topic (default: detected)')
    p.add_argument('--odom-topic', default=None, help='odometry topic (default: detected)')
    p.add_argument('--start', type=float, default=None, help='window start [s from bag start]')
    p.add_argument('--end', type=float, default=None, help='window end [s from bag start]')
    p.add_argument('--timeout', type=_timeout_arg, default='auto',
                   help="command timeout [s], 'none' or 'auto' (default)")
    p.add_argument('--delay', type=_delay_arg, default='auto',
                   help="input delay [odometry samples] or 'auto' (default, 0..5)")
    p.add_argument('--out', required=True, help='output folder')
    p.add_argument('--overwrite', action='store_true', help='replace a non-empty --out')
    p.add_argument('--progress', action='store_true',
                   help='show progress on stderr even when it is not a terminal')
    p.add_argument('--no-plots', action='store_true', help='skip the figures')
    return p


def _r(x, digits=6):
    return float(f'{float(x):.{digits}g}')


def _clock_dict(c):
    if c is None:
        return None
    return {'n': c.n, 'median_offset': c.median, 'spread': c.spread, 'drift': c.drift,
            'offset_min': c.offset_min, 'offset_max': c.offset_max, 'sim_time': c.sim_time,
            'flagged': c.flagged, 'consistent': c.consistent}


def _topic_dict(choice, stats):
    return {'name': choice.name, 'type': choice.msgtype, 'count': choice.count,
            'reason': choice.reason, 'kept': stats.kept, 'rate': stats.rate,
            'median_dt': stats.median_dt, 'max_gap': stats.max_gap}


def params_yaml(theta, delay_packets, source=''):
    """
    Format the ROS parameter file of the tuned nodes.

    Parameters
    ----------
    theta : Theta
        Identified parameters.
    delay_packets : int
        Command delay in 20 ms packets (written for ``fake_kobuki`` when > 0).
    source : str
        Written into the header comment.

    Returns
    -------
    str
        YAML text.

    """
    import yaml
    vals = [_r(x) for x in theta.as_array()]
    fake = {'theta': list(vals)}  # a copy: no YAML alias, which rcl's parser rejects
    if delay_packets > 0:
        fake['command_delay'] = int(delay_packets)
    data = {'mrac_compensator': {'ros__parameters': {'theta0': vals}},
            'fake_kobuki': {'ros__parameters': fake}}
    stamp = datetime.datetime.now().isoformat(timespec='seconds')
    head = f'# Identified by `kobuki_mrac tune` from {source} on {stamp}\n'
    return head + yaml.safe_dump(data, default_flow_style=None, sort_keys=False)


def _fmt(x, spec='.4f'):
    return 'n/a' if x is None or not math.isfinite(x) else format(x, spec)


def run(opts, progress):
    """
    Run ``tune`` with parsed options.

    Parameters
    ----------
    opts : argparse.Namespace
        From :func:`build_parser`.
    progress : Progress
        Progress display.

    Returns
    -------
    dict
        The report.

    """
    with output_dir(opts.out, opts.overwrite) as tmp:
        progress.stage('reading the bag')
        series = read_series(opts.bag, cmd_topic=opts.cmd_topic, odom_topic=opts.odom_topic,
                             start=opts.start, end=opts.end, progress=progress)
        print(f'bag: {opts.bag} ({series.bag_format}, {series.storage}, '
              f'{series.duration:.1f} s, definitions {series.definitions})')
        for role, ch, st in (('commands', series.cmd_topic, series.cmd_stats),
                             ('odometry', series.odom_topic, series.odom_stats)):
            print(f'{role}: {ch.name} [{ch.msgtype}], {st.kept} messages at {st.rate:.1f} Hz '
                  f'({ch.reason})')
        clock = series.odom_clock
        if clock.n:
            print(f'odometry clock: header - receive median {clock.median:+.3f} s (spread '
                  f'{clock.spread:.3f} s); time base: {series.odom_time_base}')
        progress.stage('fitting theta')
        ident = identify(series, delay=opts.delay, timeout=opts.timeout, progress=progress)
        progress.stage('running the RLS estimator')
        rls = run_rls(series, ident.dt_median, ident.delay_steps, ident.timeout,
                      progress=progress)
        progress(1.0)
        if not opts.no_plots:
            progress.stage('drawing figures')
            fit_figures(ident, rls, tmp, title=f'{os.path.basename(str(opts.bag))}: ')
            progress(1.0)
        progress.done()
        theta = ident.theta
        packets = int(round(ident.delay / PACKET))
        with open(os.path.join(tmp, 'params.yaml'), 'w') as f:
            f.write(params_yaml(theta, packets, os.path.abspath(str(opts.bag))))
        warnings = list(series.warnings) + list(ident.warnings)
        report = {
            'bag': os.path.abspath(str(opts.bag)),
            'format': {'bag_format': series.bag_format, 'storage': series.storage,
                       'version': series.version, 'definitions': series.definitions},
            'duration': series.duration, 'window': list(series.window),
            'topics': {'cmd': _topic_dict(series.cmd_topic, series.cmd_stats),
                       'odom': _topic_dict(series.odom_topic, series.odom_stats)},
            'clock': {'odom_time_base': series.odom_time_base,
                      'odom': _clock_dict(series.odom_clock),
                      'cmd': _clock_dict(series.cmd_clock)},
            'clock_offset': series.odom_clock.median,
            'dt_median': ident.dt_median,
            'theta': [float(x) for x in theta.as_array()],
            'theta_named': {f'theta{i + 1}': float(x) for i, x in enumerate(theta.as_array())},
            'theta_initial_arx': [float(x) for x in ident.initial.as_array()],
            'time_constants': theta.time_constants(),
            'delay': {'steps': ident.delay_steps, 'seconds': ident.delay,
                      'command_delay_packets': packets,
                      'mode': 'auto' if opts.delay == 'auto' else 'given'},
            'timeout': {'seconds': ident.timeout, 'reason': ident.timeout_reason},
            'candidates': ident.candidates,
            'fit': ident.channels,
            'rls': {'final': rls['final'], 'n_updates': rls['n_updates'], 'dt': rls['dt'],
                    'resampled': rls['resampled']},
            'method': 'exact ZOH one-step map on the odometry grid, soft-L1 least squares',
            'warnings': warnings,
        }
        write_json(os.path.join(tmp, 'report.json'), report)

    tc = theta.time_constants()
    print(f'timeout: {ident.timeout if ident.timeout is not None else "none"} '
          f'({ident.timeout_reason})')
    print(f'delay: {ident.delay_steps} samples = {ident.delay * 1e3:.1f} ms '
          f'({"auto" if opts.delay == "auto" else "given"})')
    print('theta: ' + ', '.join(f'{x:.5g}' for x in theta.as_array()))
    print(f'  tau_v {tc["tau_v"]:.4f} s, gain_v {tc["gain_v"]:.4f}; '
          f'tau_w {tc["tau_w"]:.4f} s, gain_w {tc["gain_w"]:.4f}')
    for ch in _CHANNELS:
        f = ident.channels[ch]
        print(f'  {ch}: one-step R^2 {_fmt(f["one_step"]["r2"])} NRMSE '
              f'{_fmt(f["one_step"]["nrmse"])}; free-run R^2 {_fmt(f["free_run"]["r2"])} '
              f'NRMSE {_fmt(f["free_run"]["nrmse"])}; excitation '
              f'{_fmt(f["excitation"]["sigma_min_core"], ".3f")} ({f["verdict"]})')
    print('RLS final: ' + ', '.join(f'{x:.4g}' for x in rls['final']))
    for w in warnings:
        print(f'warning: {w}')
    print(os.path.abspath(opts.out))
    return report


def main(args):
    """
    Run ``kobuki_mrac tune``.

    Parameters
    ----------
    args : argparse.Namespace or list of str
        The CLI namespace with ``rest`` (the remaining argv), or the argv list itself.

    Returns
    -------
    int
        0 done, 2 a user's mistake (bad bag, bad option; one line on stderr, nothing written).

    """

    def run_with_progress(opts):
        progress = Progress(opts.progress or sys.stderr.isatty())
        try:
            run(opts, progress)
        except BaseException:
            progress.done()  # end the progress line before the error line
            raise
    return tool_main(args, build_parser, run_with_progress)
