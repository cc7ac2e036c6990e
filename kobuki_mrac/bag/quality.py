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

"""Quality of a fit: one-step and free-run R^2 and NRMSE, excitation, a verdict per channel."""

import math

import numpy as np

from kobuki_mrac.bag.zoh import channel_params
from kobuki_mrac.bag.zoh import kernel_sum

__all__ = ['r2_nrmse', 'free_run', 'excitation', 'verdict', 'REST_RMS']

#: Below this RMS (SI units) a channel is taken as at rest.
REST_RMS = 1e-3


def r2_nrmse(y, yhat):
    """
    Return R^2 and the range-normalised RMSE of a prediction.

    Parameters
    ----------
    y, yhat : numpy.ndarray
        Measured and predicted values.

    Returns
    -------
    dict
        ``r2``, ``nrmse`` (RMSE over the range of ``y``), ``rmse`` and ``n`` (NaN for fewer
        than two values).

    """
    if len(y) < 2:
        return {'r2': float('nan'), 'nrmse': float('nan'), 'rmse': float('nan'), 'n': len(y)}
    err = yhat - y
    sst = float(np.sum((y - y.mean()) ** 2))
    rmse = float(np.sqrt(np.mean(err ** 2)))
    span = float(np.ptp(y))
    return {'r2': 1.0 - float(np.sum(err ** 2)) / sst if sst > 0 else float('nan'),
            'nrmse': rmse / span if span > 0 else float('nan'), 'rmse': rmse, 'n': int(len(y))}


def free_run(theta, grid, v, w):
    """
    Simulate v and w with the measured command, reset to the measurement after each gap.

    Parameters
    ----------
    theta : Theta
        The model.
    grid : Grid
        The fitted steps and their command pieces.
    v, w : numpy.ndarray
        Measured velocities on the odometry grid.

    Returns
    -------
    tuple of numpy.ndarray
        Simulated v and w (the measurement where nothing is simulated).

    """
    p_v = channel_params(theta, 'v')
    p_w = channel_params(theta, 'w')
    tau_v, tau_w = p_v[0] / p_v[2], p_w[0] / p_w[2]
    s_v = (kernel_sum(grid, 0, tau_v) / p_v[2]).tolist()
    s_w = (kernel_sum(grid, 1, tau_w) / p_w[2]).tolist()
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


def excitation(y0, u, coup):
    """
    Return the smallest singular values of the column-normalised regressor ``[y, u, coup]``.

    Parameters
    ----------
    y0, u, coup : numpy.ndarray
        State, time-averaged command and coupling regressor over the fitted steps.

    Returns
    -------
    dict
        ``rms_state``, ``rms_command``, ``rms_coupling``, ``sigma_min_core`` (of ``[y, u]``)
        and ``sigma_min_full`` (0 without coupling).

    """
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


def verdict(exc, std_u):
    """
    Say how well a channel is excited.

    Parameters
    ----------
    exc : dict
        From :func:`excitation`.
    std_u : float
        Standard deviation of the command.

    Returns
    -------
    str
        ``'good'``, ``'fair'``, ``'poor: ...'`` or ``'none: ...'``.

    """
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
