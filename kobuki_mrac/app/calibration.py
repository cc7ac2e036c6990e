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
Checks of ``kobuki_mrac calibrate`` on its recorded run: excitation verdicts, held-out fit.

The identified twin is what the params file gives ``fake_kobuki``: the theta model with the
identified command delay, no other effect. :func:`twin_free_run` drives it with the recorded
commands from the measured velocity at the first sample and never looks at the measurement
again (a free run: the strictest test of a model), :func:`r2` scores it per channel.
:func:`refusal` says why a run cannot be used (None when it can), :func:`creep_refusal` why its
fit of the wheel loops' creep cannot be (the drop-in overlay then leaves the inverse out).
"""

import math

import numpy as np

from kobuki_mrac.core.base import BaseEffects, KobukiBase
from kobuki_mrac.core.model import KobukiLimits
from kobuki_mrac.core.wheel_integral import TAU_GRID

__all__ = ['twin_free_run', 'r2', 'refusal', 'MIN_HELD_OUT_R2', 'EXCITED_VERDICTS',
           'MIN_COMMAND_STD', 'creep_refusal', 'CREEP_DC_GAIN', 'CREEP_TIME_SCALES']

#: a held-out free-run R^2 below this (either channel) refuses the run
MIN_HELD_OUT_R2 = 0.9
#: verdicts of the identification that count as exciting enough
EXCITED_VERDICTS = ('fair', 'good')
#: smallest standard deviation of the commands per channel [m/s, rad/s]: about five encoder
#: ticks per 20 ms (one tick is 4.3 mm/s of v, 37 mrad/s of w): below it the measurement is
#: mostly quantization
MIN_COMMAND_STD = {'v': 0.02, 'w': 0.1}


def twin_free_run(theta, delay_packets, t, v, w, v_cmd, w_cmd):
    """
    Predict the velocities of the twin driven by the recorded commands (free run).

    Parameters
    ----------
    theta : Theta
        Identified parameters.
    delay_packets : int
        Identified command delay [20 ms packets].
    t : array_like
        Sample times [s] (increasing).
    v, w : array_like
        Measured velocities (only the first sample is used: the start state).
    v_cmd, w_cmd : array_like
        Command sent at each sample.

    Returns
    -------
    tuple of numpy.ndarray
        Predicted ``(v, w)`` at each sample.

    """
    t = np.asarray(t, dtype=float)
    n = len(t)
    base = KobukiBase(theta, KobukiLimits.unlimited(),
                      BaseEffects(command_delay=int(delay_packets)))
    base.reset((0.0, 0.0, 0.0, float(v[0]), float(w[0])), float(t[0]))
    out = np.empty((n, 2))
    for k in range(n):
        gt = base.ground_truth
        out[k] = (gt.v, gt.w)
        base.command(t[k], float(v_cmd[k]), float(w_cmd[k]))
        if k + 1 < n:
            base.step(t[k + 1] - t[k])
    return out[:, 0], out[:, 1]


def r2(y, yhat):
    """
    Return the coefficient of determination of a prediction.

    Parameters
    ----------
    y, yhat : array_like
        Measurement and prediction.

    Returns
    -------
    float
        ``1 - SSE / SST`` (nan when the measurement is constant).

    """
    y, yhat = np.asarray(y, dtype=float), np.asarray(yhat, dtype=float)
    sst = float(np.sum((y - y.mean()) ** 2))
    if len(y) < 2 or sst <= 0.0:
        return math.nan
    return 1.0 - float(np.sum((y - yhat) ** 2)) / sst


_HINTS = {'v': 'drive straight segments: give a larger square (--square) or a higher --v-max',
          'w': 'spin in place: a higher --w-max'}


def refusal(channels, held_out, held_out_std=None):
    """
    Say why a calibration run cannot be used.

    Parameters
    ----------
    channels : dict
        ``'v'``, ``'w'`` -> the identification's channel figures (``identified``, ``verdict``,
        ``command_std``).
    held_out : dict
        ``'v'``, ``'w'`` -> held-out free-run R^2.
    held_out_std : dict, optional
        ``'v'``, ``'w'`` -> standard deviation of the commands over the held-out part (an
        unexcited held-out part cannot check the fit).

    Returns
    -------
    str or None
        The reason, None when the run is good.

    """
    for ch in ('v', 'w'):
        f = channels[ch]
        verdict = str(f.get('verdict', ''))
        if not f.get('identified', False) or not verdict.startswith(EXCITED_VERDICTS):
            return (f'the {ch} channel is not excited enough ({verdict or "not identified"}): '
                    f'{_HINTS[ch]}')
        std = float(f.get('command_std', 0.0))
        if not std >= MIN_COMMAND_STD[ch]:
            return (f'the {ch} commands hardly move the robot (standard deviation {std:.3g} < '
                    f'{MIN_COMMAND_STD[ch]:g}, about five encoder ticks per period): '
                    f'{_HINTS[ch]}')
    for ch in ('v', 'w'):
        std = float(held_out_std[ch]) if held_out_std is not None else math.inf
        if not std >= MIN_COMMAND_STD[ch]:
            return (f'the held-out part of the run hardly moves the {ch} channel (command '
                    f'standard deviation {std:.3g} < {MIN_COMMAND_STD[ch]:g}): it cannot check '
                    f'the fit; give a longer --duration')
        val = held_out[ch]
        if not (math.isfinite(val) and val >= MIN_HELD_OUT_R2):
            return (f'the identified model does not predict the held-out part of the run: '
                    f'free-run R^2 {ch} {val:.3f} < {MIN_HELD_OUT_R2} (the robot may not follow '
                    f'the theta model; check the odometry and the floor)')
    return None


#: the DC gain of an identified creep outside this range means the data do not fit its model
CREEP_DC_GAIN = (0.8, 1.25)
#: a creep's time constant is at least this many times the first-order fit's of its channel
CREEP_TIME_SCALES = 3.0


def creep_refusal(fit, time_constants=None, taus=TAU_GRID):
    """
    Say why a fit of the wheel loops' creep cannot be used for the inverse.

    A creep is a second, slower time scale: its ``tau`` must be at least
    :data:`CREEP_TIME_SCALES` times the first-order fit's time constant of the same channel.
    On a first-order base the fit has two exact answers (the fast part or the lag) and finds
    the base's own time constant as ``tau``. A ``tau`` at an end of the searched grid is no
    estimate either.

    Parameters
    ----------
    fit : kobuki_mrac.core.wheel_integral.WheelIntegralFit
        The fit.
    time_constants : dict, optional
        ``tau_v``, ``tau_w`` of the first-order (theta) fit of the same run [s]; without them
        the time-scale check is skipped.
    taus : sequence of float
        The grid the fit searched.

    Returns
    -------
    str or None
        The reason, None when the fit is good.

    """
    lo, hi = CREEP_DC_GAIN
    if not all(lo <= g <= hi for g in fit.dc_gain):
        return (f'the DC gain of its fit is {fit.dc_gain[0]:.3f} / {fit.dc_gain[1]:.3f}, '
                f'outside {lo:g}-{hi:g}')
    if any(t in (taus[0], taus[-1]) for t in fit.model.tau):
        return (f'its time constant {fit.model.tau[0]:.2f} / {fit.model.tau[1]:.2f} s is at '
                f'an end of the searched {taus[0]:g}-{taus[-1]:g} s')
    if time_constants is not None and any(
            t < CREEP_TIME_SCALES * time_constants[k]
            for t, k in zip(fit.model.tau, ('tau_v', 'tau_w'))):
        return (f'its time constants {fit.model.tau[0]:.2f} / {fit.model.tau[1]:.2f} s are not '
                f'{CREEP_TIME_SCALES:g} x the base\'s own ({time_constants["tau_v"]:.2f} / '
                f'{time_constants["tau_w"]:.2f} s): no second, slower time scale')
    if min(fit.alpha_fit) < 0.5:
        return (f'the lag carries most of the response (alpha {fit.alpha_fit[0]:.2f} / '
                f'{fit.alpha_fit[1]:.2f}): no fast part plus a creep')
    return None
