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
Identify ``theta`` and the input delay from a bag's command and odometry series.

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
theta6`` in [0.2, 5], ``|theta3|, |theta5| <= 0.5``; the map is :mod:`kobuki_mrac.bag.zoh`,
the figures of merit :mod:`kobuki_mrac.bag.quality`), started from the linear ARX least-squares
fit at the median dt mapped with :func:`kobuki_mrac.core.rls.arx_to_theta`.

An input delay of N odometry samples shifts every command by ``N * median dt``; ``--delay auto``
fits N = 0..5 and keeps the one with the lowest normalised one-step residual
``sum_ch (1 - R^2_ch)``.

Command timeout (``--timeout``): ``auto`` (default) uses no timeout unless the bag has command
gaps longer than the Kobuki's 0.6 s timeout while a non-zero command is held; then both "held"
(Gazebo, most simulators) and "stopped after 0.6 s" (a Kobuki) are fitted and the better fit is
kept. A number forces that timeout, ``none`` none.
"""

from array import array
from collections import deque
from typing import NamedTuple

import numpy as np
from scipy.optimize import least_squares

from kobuki_mrac.bag.align import align_zoh
from kobuki_mrac.bag.align import CMD_TIMEOUT
from kobuki_mrac.bag.errors import BagError
from kobuki_mrac.bag.quality import excitation
from kobuki_mrac.bag.quality import free_run
from kobuki_mrac.bag.quality import r2_nrmse
from kobuki_mrac.bag.quality import REST_RMS
from kobuki_mrac.bag.quality import verdict
from kobuki_mrac.bag.zoh import build_grid
from kobuki_mrac.bag.zoh import CHANNEL_PARAMS
from kobuki_mrac.bag.zoh import channel_params
from kobuki_mrac.bag.zoh import CHANNELS
from kobuki_mrac.bag.zoh import coupling
from kobuki_mrac.bag.zoh import predict
from kobuki_mrac.bag.zoh import step_terms
from kobuki_mrac.bag.zoh import theta_from_channels
from kobuki_mrac.core.model import Theta
from kobuki_mrac.core.model import theta_set
from kobuki_mrac.core.rls import arx_to_theta
from kobuki_mrac.core.rls import RlsEstimator
from kobuki_mrac.core.rls import RlsGains

__all__ = ['identify', 'run_rls', 'choose_timeouts', 'Identification', 'ChannelFit',
           'DELAY_MAX', 'THETA_BOUNDS', 'GAP_FACTOR']

#: Largest input delay tried by ``--delay auto`` [odometry samples].
DELAY_MAX = 5
#: Bounds of the fit: (theta1, theta2) time parameter, (theta4, theta6) inverse gain, coupling.
THETA_BOUNDS = {'time': (0.005, 5.0), 'gain': (0.2, 5.0), 'coupling': 0.5}
#: Odometry intervals longer than this many median intervals are not fitted (a gap).
GAP_FACTOR = 10.0
# The bounds of (time, coupling, gain), the order of each channel's parameters.
_LOWER = (THETA_BOUNDS['time'][0], -THETA_BOUNDS['coupling'], THETA_BOUNDS['gain'][0])
_UPPER = (THETA_BOUNDS['time'][1], THETA_BOUNDS['coupling'], THETA_BOUNDS['gain'][1])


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
    return _clip_params(channel_params(th, 'v'))  # both channels were given the same map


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
        r = predict(nominal, grid, c, y0, coup) - y1 if len(y1) else np.zeros(0)
        return ChannelFit(tuple(nominal), tuple(nominal), False, float(np.sum(r ** 2)), sst,
                          float('nan'))
    p0 = _arx_initial(y0, y1, u, coup, dt_med, nominal)
    r0 = predict(p0, grid, c, y0, coup) - y1
    scale = 3.0 * 1.4826 * float(np.median(np.abs(r0 - np.median(r0))))
    scale = max(scale, 1e-6 * max(float(np.max(np.abs(y1))), 1e-3))
    has_coupling = float(np.sqrt(np.mean(coup ** 2))) > 1e-6
    if has_coupling:
        lower, upper = _LOWER, _UPPER
        start = p0
    else:
        # the coupling regressor is zero: keep the coupling at 0 (nothing to fit)
        lower, upper = (_LOWER[0], -1e-12, _LOWER[2]), (_UPPER[0], 1e-12, _UPPER[2])
        start = (p0[0], 0.0, p0[2])

    last = [None, None]  # the time constant of the last call and its step terms

    def resid(p):
        # the Jacobian's step in the coupling keeps tau: its terms are those of the last call
        tau = p[0] / p[2]
        if last[0] != tau:
            last[:] = tau, step_terms(grid, c, tau)
        return predict(p, grid, c, y0, coup, last[1]) - y1

    sol = least_squares(resid, start, bounds=(lower, upper), loss='soft_l1', f_scale=scale,
                        x_scale='jac', method='trf', xtol=1e-10, ftol=1e-10, max_nfev=200)
    p = tuple(float(z) for z in sol.x)
    r = resid(p)
    return ChannelFit(p, tuple(p0), True, float(np.sum(r ** 2)), sst, scale)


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
    nom = {ch: channel_params(nominal, ch) for ch in CHANNELS}
    coup = {ch: coupling(ch, v, w) for ch in CHANNELS}
    ys = {'v': v, 'w': w}
    delays = list(range(DELAY_MAX + 1)) if delay == 'auto' else [int(delay)]
    timeouts, t_reason = choose_timeouts(series, timeout)
    cands = []
    best = None
    total = len(delays) * len(timeouts)
    done = 0
    for to in timeouts:
        for d in delays:
            grid = build_grid(t, series.cmd_t, series.cmd_v, series.cmd_w, d * dt_med, to, gap)
            if len(grid.k) < 10:
                done += 1
                continue
            fits = {ch: _fit_channel(grid, i, ys[ch], coup[ch], dt_med, nom[ch])
                    for i, ch in enumerate(CHANNELS)}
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
    theta = theta_from_channels(fits['v'].params, fits['w'].params)
    initial = theta_from_channels(fits['v'].initial, fits['w'].initial)

    # Figures of merit: one-step and free-run.
    warnings = []
    k1 = grid.k + 1
    preds = {ch: predict(fits[ch].params, grid, i, ys[ch][grid.k], coup[ch][grid.k])
             for i, ch in enumerate(CHANNELS)}
    v_free, w_free = free_run(theta, grid, v, w)
    free = {'v': v_free, 'w': w_free}
    channels = {}
    for i, ch in enumerate(CHANNELS):
        y1 = ys[ch][k1]
        exc = excitation(ys[ch][grid.k], grid.u_mean[:, i], coup[ch][grid.k])
        std_u = float(np.std(grid.u_mean[:, i]))
        quality = verdict(exc, std_u)
        channels[ch] = {
            'identified': fits[ch].identified,
            'one_step': r2_nrmse(y1, preds[ch]),
            'free_run': r2_nrmse(y1, free[ch][k1]),
            'excitation': exc, 'command_std': std_u, 'verdict': quality,
            'soft_l1_scale': fits[ch].f_scale,
        }
        names = ', '.join(CHANNEL_PARAMS[ch])
        if not fits[ch].identified:
            warnings.append(f'{ch} channel at rest: {names} cannot be identified; kept the '
                            f'kobuki_nominal values')
        elif quality.startswith('none') or quality.startswith('poor'):
            warnings.append(f'{ch} channel excitation {quality}: {names} are not reliable '
                            f'(drive with changing commands, not a circle or a constant speed)')
        elif exc['rms_coupling'] < 1e-3:
            warnings.append(f'{ch} channel: the coupling regressor is ~0 (no turning while '
                            f'moving): {CHANNEL_PARAMS[ch][1]} is not identified (kept at 0)')
    fixed = [f'theta{i + 1}' for i, p in enumerate(theta.as_array())
             if _at_bound(f'theta{i + 1}', p)]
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
    """Tell whether a parameter (named ``theta1`` .. ``theta6``) sits at a bound of the fit."""
    role = next(names.index(name) for names in CHANNEL_PARAMS.values() if name in names)
    lo, hi = _LOWER[role], _UPPER[role]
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
        Input delay [grid steps], any number (the estimator's own delay line is not used).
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
    # RlsGains holds at most 10 steps of delay: the commands are delayed here, the same way
    est = RlsEstimator(theta0 or theta_set('kobuki_nominal'), dt, RlsGains(delay_steps=0))
    line = deque(maxlen=int(delay_steps) + 1)
    n = len(al.t)
    hist = array('d')
    t, v, w, uv, uw = (getattr(al, k).tolist() for k in ('t', 'v', 'w', 'v_cmd', 'w_cmd'))
    ok = (al.valid).tolist()
    prev = (0.0, 0.0)
    step = max(n // 100, 1)
    for k in range(n):
        if ok[k]:
            line.append(prev)
            if len(line) < line.maxlen:
                # no command has reached the base yet: only remember this sample
                est.interrupt()
                est.update(t[k], (v[k], w[k]), prev)
            else:
                est.update(t[k], (v[k], w[k]), line[0])
        prev = (uv[k], uw[k])
        hist.extend(est.theta_tuple)
        if progress is not None and k % step == 0:
            progress(k / n)
    hist = np.frombuffer(hist, dtype=np.float64).reshape(n, 6) if n else np.zeros((0, 6))
    return {'t': al.t, 'theta': hist, 'final': est.theta.as_array().tolist(),
            'n_updates': est.n_updates, 'dt': dt, 'resampled': not uniform}
