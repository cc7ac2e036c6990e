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
Section ``identification``: theta identified from a wheel-plant bag, judged on a held-out run.

Also the step responses of the wheel plant configurations the section runs on.
"""

import math
import os

import numpy as np

from kobuki_mrac.core.rls import theta_to_arx
from kobuki_mrac.core.sim import excite_open_loop
from kobuki_mrac.core.wheels import floor as wheel_floor
from kobuki_mrac.core.wheels import FLOORS
from kobuki_mrac.core.wheels import Payload, step_response as wheel_step_response
from kobuki_mrac.core.wheels import WheelBase, WheelPlant

__all__ = ['free_run_r2', 'identification_configs', 'run_identification', 'step_responses']


def free_run_r2(theta, delay_steps, od, uv, uw, dt):
    """
    Free-run R^2 of a theta model driven by recorded commands (no measurement fed back).

    The model is the exact zero-order-hold discretisation of the theta velocity dynamics
    (:func:`kobuki_mrac.core.rls.theta_to_arx`, the couplings held over each period) with the
    input delay; it starts from the first measured velocities.

    Parameters
    ----------
    theta : Theta
        The model.
    delay_steps : int
        Input delay [periods].
    od : numpy.ndarray
        Measured ``x, y, yaw, v, w`` per sample (n, 5).
    uv, uw : numpy.ndarray
        Commands sent at each sample.
    dt : float
        Period [s].

    Returns
    -------
    tuple of float
        R^2 of ``v`` and of ``w``.

    """
    (av, bv, gv), (aw, bw, gw) = theta_to_arx(theta, dt)
    n = len(uv)
    v, w = np.empty(n), np.empty(n)
    v[0], w[0] = od[0, 3], od[0, 4]
    d = int(delay_steps)
    for k in range(n - 1):
        j = k - d
        u1, u2 = (uv[j], uw[j]) if j >= 0 else (0.0, 0.0)
        v[k + 1] = av * v[k] + bv * u1 + gv * w[k] * w[k]
        w[k + 1] = aw * w[k] + bw * u2 - gw * v[k] * w[k]
    out = []
    for y, yh in ((od[:, 3], v), (od[:, 4], w)):
        sst = float(np.sum((y - np.mean(y)) ** 2))
        out.append(1.0 - float(np.sum((y - yh) ** 2)) / sst if sst > 0 else math.nan)
    return tuple(out)


def _identify_bag(path):
    """Identify a bag with the bag tools (the one place the bench calls them from)."""
    from kobuki_mrac.bag import read_series
    from kobuki_mrac.bag.identify import identify
    ident = identify(read_series(path), delay='auto')
    return ident.theta, ident.delay_steps, {
        ch: {'one_step': ident.channels[ch]['one_step'],
             'free_run': ident.channels[ch]['free_run']} for ch in ('v', 'w')}


def identification_configs():
    """
    Return the wheel plants the identification section runs on.

    Returns
    -------
    list of tuple
        ``(label, WheelPlant)``: hard floor and carpet, without and with 5 kg.

    """
    out = []
    for flr in FLOORS:
        for load in (0.0, 5.0):
            label = f'{flr}, {load:g} kg'
            out.append((label, WheelPlant(floor=wheel_floor(flr),
                                          payload=Payload(load, 0.05 if load else 0.0))))
    return out


def run_identification(duration=120.0, seed=1, log=None, configs=None):
    """
    Identify theta from a bag of the wheel plant; judge it on an independent run.

    For each configuration: an open-loop excitation (:func:`excite_open_loop`, every sensing
    effect on) is recorded as a rosbag2 bag with the bag writer, identified with the bag tools
    (``kobuki_mrac tune``'s :func:`identify`, delay searched), and the identified model is run
    free on a second, independent excitation (another seed, another noise): its free-run R^2
    there is the figure of merit (there is no true theta to compare with).

    Parameters
    ----------
    duration : float
        Length of each run [s].
    seed : int
        Seed of the identification run (the held-out run uses ``seed + 1000``).
    log : callable, optional
        Progress messages.
    configs : list, optional
        ``(label, WheelPlant)`` pairs (default :func:`identification_configs`).

    Returns
    -------
    list of dict
        ``config``, ``theta``, ``delay_steps``, ``fit`` (one-step and free-run R^2 on the
        identification bag, per channel), ``held_out_r2`` (v, w).

    """
    import tempfile

    from kobuki_mrac.bag.writer import write_series_bag
    dt = 0.02
    t = np.arange(int(round(duration / dt))) * dt
    out = []
    for label, plant in configs or identification_configs():
        with tempfile.TemporaryDirectory(prefix='kobuki_mrac_ident.') as tmp:
            base = WheelBase(plant, seed=seed)
            od, uv, uw = excite_open_loop(None, t, seed, base=base)
            bag = write_series_bag(os.path.join(tmp, 'run'), t, *od.T, uv, uw)
            theta, delay, fit = _identify_bag(bag)
        base = WheelBase(plant, seed=seed + 1000)
        od2, uv2, uw2 = excite_open_loop(None, t, seed + 1000, base=base)
        r2 = free_run_r2(theta, delay, od2, uv2, uw2, dt)
        out.append({'config': label, 'theta': [float(x) for x in theta.as_array()],
                    'delay_steps': int(delay), 'fit': fit, 'held_out_r2': list(r2)})
        if log:
            log(f'identification {label}: theta {np.round(theta.as_array(), 4).tolist()}, '
                f'delay {delay}, held-out free-run R^2 v {r2[0]:.3f}, w {r2[1]:.3f}')
    return out


def step_responses():
    """
    Step responses of the wheel plant (true velocities, no sensing effects).

    Returns
    -------
    list of dict
        Per configuration (:func:`identification_configs`) and channel (a 0.3 m/s and a
        1.5 rad/s step): ``config``, ``channel``, ``t``, ``y`` (normalised), ``t63``,
        ``overshoot``.

    """
    out = []
    for label, plant in identification_configs():
        for ch, v, w in (('v', 0.3, 0.0), ('w', 0.0, 1.5)):
            r = wheel_step_response(plant, v, w, duration=3.0)
            out.append({'config': label, 'channel': ch, 't': r['t'].tolist(),
                        'y': (r[ch] / (v or w)).tolist(), 't63': r[f't63_{ch}'],
                        'overshoot': r[f'overshoot_{ch}']})
    return out
