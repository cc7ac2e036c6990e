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
Section ``tracking``: every controller on every ``kobuki-*`` and ``fault-*`` scenario.

Each scenario runs on the wheel plant and, where it applies, on the theta plant, with the
controllers of :data:`kobuki_mrac.bench.simulation.CONTROLLERS` on the same 50 Hz loop; the
floor is the tangent law on a base that follows its command at once.
"""

import math
import time

import numpy as np

from kobuki_mrac.bench.simulation import CONTROLLERS, row_metrics, simulate_controller, ZERO_RMS
from kobuki_mrac.core.scenarios import get_scenario, scenario_names

__all__ = ['RECOVERY_ERROR', 'tracking_scenarios', 'recovery_time', 'run_tracking']

#: a fault scenario has recovered when the odometry position error stays below this [m]
RECOVERY_ERROR = 0.02


def tracking_scenarios():
    """
    Return the scenarios of the tracking section.

    Returns
    -------
    list of str
        Every ``kobuki-*`` and ``fault-*`` scenario and ``paper-circle``.

    """
    return [n for n in scenario_names() if n.startswith(('kobuki-', 'fault-'))] \
        + ['paper-circle']


def recovery_time(trace, t_end, threshold=RECOVERY_ERROR):
    """
    Time from ``t_end`` until the odometry position error stays below ``threshold``.

    Parameters
    ----------
    trace : Trace
        The run.
    t_end : float
        End of the fault [s].
    threshold : float
        [m].

    Returns
    -------
    float
        [s]; ``inf`` when the error is above the threshold at the end of the run.

    """
    t = trace['t']
    err = np.hypot(trace['x_odom'] - trace['x_ref'], trace['y_odom'] - trace['y_ref'])
    after = t >= t_end - 1e-9
    bad = np.nonzero(after & (err > threshold))[0]
    if not len(bad):
        return 0.0
    if bad[-1] == len(t) - 1:
        return math.inf
    return float(t[bad[-1] + 1] - t_end)


def _plants_of(name):
    """Return the plants a scenario is compared on: the wheels and, where it applies, theta."""
    sc = get_scenario(name)
    if sc.plant == 'theta':
        return ('theta',)
    return ('wheels',) if sc.events else ('wheels', 'theta')


def run_tracking(scenarios=None, controllers=None, seed=0, log=None, plants=None):
    """
    Run the tracking comparison on the wheel plant and the theta plant side by side.

    Parameters
    ----------
    scenarios : list of str, optional
        Default :func:`tracking_scenarios`.
    controllers : list of str, optional
        Keys of :data:`kobuki_mrac.bench.simulation.CONTROLLERS` (default all).
    seed : int
        Seed of the base's noise.
    log : callable, optional
        Progress messages.
    plants : sequence of str, optional
        Restrict to these plants (default: the wheel plant and, for the scenarios without
        wheel-only events, the theta plant).

    Returns
    -------
    list of dict
        One row per scenario and plant: ``scenario``, ``plant``, ``window``, ``floor`` and
        ``controllers`` (per key ``rms`` and ``max`` of the odometry-tracking error, ``rms_true``,
        ``max_true`` of the true pose, ``rms_drift``, ``max_drift`` of the odometry against the
        true pose [m], ``tv_v``, ``tv_w`` (command total variation per second), ``iae``,
        energies, ``ratio_floor``, ``recovery`` (fault scenarios) ...) and the wall time.

    """
    rows = []
    for name in scenarios or tracking_scenarios():
        sc = get_scenario(name)
        floor = None
        for plant in _plants_of(name):
            if plants is not None and plant not in plants:
                continue
            t0 = time.perf_counter()
            if floor is None:
                floor = row_metrics(simulate_controller(sc, 'floor', seed), sc.window)
            row = {'scenario': name, 'plant': plant, 'window': list(sc.window),
                   'floor': floor, 'controllers': {}}
            for ctl in controllers or CONTROLLERS:
                tr = simulate_controller(sc, ctl, seed, plant=plant)
                m = row_metrics(tr, sc.window, sc.limits)
                m['ratio_floor'] = m['rms'] / floor['rms_true'] \
                    if floor['rms_true'] > ZERO_RMS else None
                if sc.fault is not None:
                    m['recovery'] = recovery_time(tr, sc.fault[1])
                row['controllers'][ctl] = m
            row['wall_time'] = time.perf_counter() - t0
            rows.append(row)
            if log:
                log(f'tracking {name} ({plant}): ' + ', '.join(
                    f'{k} {v["rms"] * 1e3:.2f} mm' for k, v in row['controllers'].items()))
    return rows
