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
Section ``compute``: one control step of the core, timed in the closed loop of ``kobuki-eight``.

The closed-loop step of the simulator (:meth:`kobuki_mrac.core.loop.ControlStep.update`:
``KinematicController.update`` plus ``MracCompensator.update``, the RLS inside), timed with
``time.perf_counter_ns``; the Martins compensator's step the same way, for comparison.
"""

import time

import numpy as np

from kobuki_mrac.core.loop import ControlStep
from kobuki_mrac.core.martins import MartinsCompensator
from kobuki_mrac.core.mrac import MracCompensator
from kobuki_mrac.core.scenarios import get_scenario
from kobuki_mrac.core.sim import make_base, make_kinematic

__all__ = ['PERIOD_US', 'step_loop', 'mrac_factory', 'run_compute']

#: the control period [us]
PERIOD_US = 20000.0


def step_loop(steps, comp_factory):
    """
    Run ``steps`` periods of ``kobuki-eight`` and time the control step of each.

    Parameters
    ----------
    steps : int
        Control periods.
    comp_factory : callable
        ``comp_factory(scenario)`` returns the compensator.

    Returns
    -------
    numpy.ndarray
        The time of each step [ns]: kinematic law plus compensator, the base not counted.

    """
    sc = get_scenario('kobuki-eight')
    dt = sc.dt
    traj = sc.trajectory()
    s0 = sc.start_state()
    base = make_base(sc)
    base.reset(s0)
    step = ControlStep(make_kinematic('tangent', sc.limits, dt), comp_factory(sc))
    step.reset((s0[3], s0[4]))
    update = step.update
    refs = [traj.sample(k * dt) for k in range(steps)]
    ns = np.empty(steps, dtype=np.int64)
    clock = time.perf_counter_ns
    for k in range(steps):
        t = k * dt
        m = base.measure()
        t0 = clock()
        _, out = update(t, (m[1], m[2], m[3]), (m[4], m[5]), refs[k])
        ns[k] = clock() - t0
        base.command(t, out.v_cmd, out.w_cmd)
        base.step(dt)
    return ns


def mrac_factory(sc):
    """Build the MRAC compensator of a scenario (its initial estimate and limits)."""
    return MracCompensator(sc.theta0, 'mrac', None, None, sc.limits, sc.dt)


def _martins_factory(sc):
    return MartinsCompensator(sc.theta0, None, sc.limits, sc.dt)


def _stats_us(ns):
    us = np.asarray(ns, dtype=float) / 1e3
    return {'n': int(us.size), 'median_us': float(np.median(us)),
            'p99_us': float(np.percentile(us, 99)), 'mean_us': float(np.mean(us)),
            'max_us': float(np.max(us))}


def run_compute(steps=10000):
    """
    Time one control step of the core in the closed loop of ``kobuki-eight``.

    The step is ``KinematicController.update`` plus ``MracCompensator.update`` (the RLS
    update inside); the reference samples are computed beforehand, the base outside the timed
    part. The Martins compensator's step is timed the same way for comparison.

    Parameters
    ----------
    steps : int
        Control periods (the trajectory repeats after 60 s).

    Returns
    -------
    dict
        ``mrac`` and ``martins``: ``n``, ``median_us``, ``p99_us``, ``mean_us``, ``max_us``;
        ``period_us`` (20000) and ``median_share`` of the period.

    """
    steps = int(steps)
    if steps < 1:
        raise ValueError('compute needs at least one step')
    step_loop(min(steps, 200), mrac_factory)  # warm up (imports, caches)
    out = {'steps': steps, 'period_us': PERIOD_US,
           'mrac': _stats_us(step_loop(steps, mrac_factory)),
           'martins': _stats_us(step_loop(steps, _martins_factory))}
    out['median_share'] = out['mrac']['median_us'] / PERIOD_US
    return out
