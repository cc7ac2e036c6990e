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
One simulated run of a scenario per controller of the bench, and the metrics of a run.

Every controller runs through :func:`kobuki_mrac.core.sim.simulate`; the MRAC with the
adaptation supervisor (:func:`kobuki_mrac.app.simulation.simulate_supervised`), as on the robot.
"""

import dataclasses
from pathlib import Path

import numpy as np
import yaml

from kobuki_mrac.app.simulation import simulate_supervised
from kobuki_mrac.core.metrics import tracking_metrics
from kobuki_mrac.core.model import KobukiLimits
from kobuki_mrac.core.mrac import MracGains
from kobuki_mrac.core.sim import SimConfig, simulate, TRACE_COLUMNS
from kobuki_mrac.presets import file_parameters, gains_from_parameters

__all__ = ['CONTROLLERS', 'ZERO_RMS', 'ROBOT_FILE', 'robot_file_gains', 'simulate_controller',
           'row_metrics']

#: controllers of the tracking section: key -> label
CONTROLLERS = {
    'kinematic': 'kinematic only',
    'fixed': 'fixed model-following',
    'mrac': 'MRAC (ours)',
    'mrac_robot': 'MRAC, robot file',
    'mrac_plain': 'MRAC, plain law (unit_dc_gain off)',
    'mrac_dfl': 'MRAC + DFL law',
    'martins': 'Martins et al. 2008',
    'l1': 'L1 adaptive (mode l1)',
}
#: below this both RMS values are numerically zero [m]
ZERO_RMS = 1e-6
#: the trace columns that must be finite: the motion, the references and the commands (``t`` to
#: ``w_cmd`` of :data:`kobuki_mrac.core.sim.TRACE_COLUMNS`)
_MOTION = slice(0, TRACE_COLUMNS.index('w_cmd') + 1)


#: the parameter file of a TurtleBot2 (``mrac_robot`` runs the compensator settings in it)
ROBOT_FILE = 'turtlebot2.yaml'


def robot_file_gains(path=None):
    """
    Return the compensator settings of the robot file, as ``mrac_compensator`` reads them.

    Parameters
    ----------
    path : str or Path, optional
        The file (default: :data:`ROBOT_FILE` of the source checkout's ``config/``, else of
        the installed package's share directory).

    Returns
    -------
    tuple
        ``(MracGains, RlsGains, SupervisorParams)``.

    """
    if path is None:
        path = Path(__file__).resolve().parents[2] / 'config' / ROBOT_FILE
        if not path.is_file():
            from ament_index_python.packages import get_package_share_directory
            path = Path(get_package_share_directory('kobuki_mrac')) / 'config' / ROBOT_FILE
    data = yaml.safe_load(Path(path).read_text())
    return gains_from_parameters(file_parameters(data, 'mrac_compensator'))


def simulate_controller(scenario, controller, seed=0, duration=None, plant=None):
    """
    Simulate a scenario with one of :data:`CONTROLLERS` or ``floor``.

    The MRAC runs as on the robot: with the adaptation supervisor
    (:func:`kobuki_mrac.app.simulation.simulate_supervised`).

    Parameters
    ----------
    scenario : Scenario
        What to run.
    controller : str
        A key of :data:`CONTROLLERS` (``l1``: the L1 mode with its default settings, without
        the supervisor, which watches the MRAC's adaptation), or ``floor`` (tangent law,
        perfect base); ``mrac_robot`` is the MRAC with the settings of :data:`ROBOT_FILE`,
        ``mrac_plain`` the MRAC with the plain law (``MracGains.unit_dc_gain`` False: for a base
        without integral action).
    seed : int
        Seed of the base's noise.
    duration : float, optional
        Override of the scenario duration [s].
    plant : str, optional
        ``wheels`` or ``theta`` (default: the scenario's).

    Returns
    -------
    Trace
        The run.

    """
    if controller == 'floor':
        return simulate(scenario, SimConfig(controller='kinematic', perfect_plant=True,
                                            duration=duration, seed=seed))
    if controller == 'mrac_dfl':
        return simulate_supervised(scenario, SimConfig(controller='mrac', kinematic='dfl',
                                                       duration=duration, seed=seed,
                                                       plant=plant))
    if controller == 'mrac':
        return simulate_supervised(scenario, SimConfig(controller='mrac', duration=duration,
                                                       seed=seed, plant=plant))
    if controller == 'mrac_plain':  # the paper's law: the base's DC gain from the estimate
        gains = dataclasses.replace(scenario.mrac_gains or MracGains(), unit_dc_gain=False)
        return simulate_supervised(scenario, SimConfig(controller='mrac', duration=duration,
                                                       seed=seed, plant=plant,
                                                       mrac_gains=gains))
    if controller == 'mrac_robot':
        mg, rg, sup = robot_file_gains()
        return simulate_supervised(scenario, SimConfig(controller='mrac', duration=duration,
                                                       seed=seed, plant=plant, mrac_gains=mg,
                                                       rls_gains=rg), supervisor=sup)
    if controller in ('kinematic', 'fixed', 'martins', 'l1'):
        return simulate(scenario, SimConfig(controller=controller, duration=duration,
                                            seed=seed, plant=plant))
    raise ValueError(f'unknown controller {controller!r}; known: '
                     f'{", ".join(list(CONTROLLERS) + ["floor"])}')


def _tv(x, t):
    """Total variation per second of a sampled signal."""
    return float(np.sum(np.abs(np.diff(x))) / (t[-1] - t[0])) if len(t) > 1 else 0.0


def row_metrics(trace, window, limits=None):
    """
    Measure a run over a window: odometry, true-pose and drift errors, commands, adaptation.

    Parameters
    ----------
    trace : Trace
        The run.
    window : tuple of float
        Time window [s] (:func:`kobuki_mrac.core.metrics.tracking_metrics`).
    limits : KobukiLimits, optional
        Limits every command must be within (default unlimited).

    Returns
    -------
    dict
        ``rms``, ``max`` of the odometry-tracking error, ``rms_true``, ``max_true``,
        ``rms_drift``, ``max_drift`` [m], ``iae``, energies, ``tv_v``, ``tv_w``,
        ``rms_heading``, ``rms_velocity_error``, ``saturated_fraction``, ``final_theta_hat``,
        ``fallbacks`` (supervisor), ``finite`` and ``within_limits``.

    """
    m = tracking_metrics(trace, window)
    mask = (trace['t'] >= m['window'][0] - 1e-9) & (trace['t'] <= m['window'][1] + 1e-9)
    ev = (trace['v_c'] - trace['v'])[mask]
    ew = (trace['w_c'] - trace['w'])[mask]
    e_odom = np.hypot(trace['x_odom'] - trace['x_ref'], trace['y_odom'] - trace['y_ref'])[mask]
    drift = np.hypot(trace['x_odom'] - trace['x'], trace['y_odom'] - trace['y'])[mask]
    t = trace['t'][mask]
    lim = limits if limits is not None else KobukiLimits.unlimited()
    within = all(lim.within(v, w) for v, w in zip(trace['v_cmd'], trace['w_cmd']))
    sup = trace.meta.get('supervisor') or {}
    return {'rms': float(np.sqrt(np.mean(e_odom ** 2))), 'max': float(np.max(e_odom)),
            'rms_true': m['rms_position'], 'max_true': m['max_position'],
            'rms_drift': float(np.sqrt(np.mean(drift ** 2))), 'max_drift': float(np.max(drift)),
            'iae': m['iae_position'], 'energy_v': m['energy_v'], 'energy_w': m['energy_w'],
            'tv_v': _tv(trace['v_cmd'][mask], t), 'tv_w': _tv(trace['w_cmd'][mask], t),
            'rms_heading': m['rms_heading'],
            'rms_velocity_error': [float(np.sqrt(np.mean(ev ** 2))),
                                   float(np.sqrt(np.mean(ew ** 2)))],
            'saturated_fraction': m['saturated_fraction'],
            'final_theta_hat': m['final_theta_hat'],
            'fallbacks': sup.get('n_fallbacks'),
            'finite': bool(np.all(np.isfinite(trace.data[:, _MOTION]))), 'within_limits': within}
