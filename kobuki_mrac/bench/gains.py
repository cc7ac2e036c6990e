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
Section ``identification``, second part: ``tune-gains`` on each twin, checked on the plant.

For each identified wheel-plant configuration, the gains are tuned on its twin (a theta plant:
the identified theta and delay) as ``kobuki_mrac tune-gains`` does, with the default search (the
kinematic law's gains) and with ``--search all`` (every gain), and then run on the wheel plant the
bag was recorded from: what the twin promised against what the plant does.
"""

import dataclasses
import time

from kobuki_mrac.app.simulation import simulate_supervised
from kobuki_mrac.bench.simulation import row_metrics
from kobuki_mrac.core.base import BaseEffects
from kobuki_mrac.core.model import Theta
from kobuki_mrac.core.scenarios import get_scenario
from kobuki_mrac.core.sim import SimConfig, simulate
from kobuki_mrac.tools.tune_gains import GainSpace, Objective, search, SEARCHES, Twin
from kobuki_mrac.tools.tune_gains import twin_scenario

__all__ = ['GAIN_SCENARIO', 'run_gain_transfer']

#: the scenario the gains are tuned on and checked on
GAIN_SCENARIO = 'kobuki-eight'
#: the metric tune-gains minimises (its default)
_METRIC = 'rms_position_odom'


def _on_plant(scenario, space, values, delay):
    """Run the MRAC (supervised, as the bench runs it) and kinematic only with the gains."""
    kg, mg, rg = space.gains(values, delay)
    out = {}
    mrac = SimConfig(controller='mrac', kinematic_gains=kg, mrac_gains=mg, rls_gains=rg,
                     plant='wheels')
    kin = SimConfig(controller='kinematic', kinematic_gains=kg, plant='wheels')
    for key, tr in (('mrac', simulate_supervised(scenario, mrac)),
                    ('kinematic', simulate(scenario, kin))):
        m = row_metrics(tr, scenario.window, scenario.limits)
        out[key] = {k: m[k] for k in ('rms', 'max', 'tv_v', 'tv_w')}
    return out


def run_gain_transfer(identified, configs, budget=60, log=None):
    """
    Tune the gains on each identified twin and run them on the wheel plant it came from.

    Parameters
    ----------
    identified : list of dict
        Rows of :func:`kobuki_mrac.bench.identification.run_identification` (``theta``,
        ``delay_steps``, ``config``).
    configs : list of tuple
        The ``(label, WheelPlant)`` pairs those rows were identified on, in the same order.
    budget : int
        Simulations per search (``tune-gains --budget``).
    log : callable, optional
        Progress messages.

    Returns
    -------
    list of dict
        Per configuration and search (``kinematic``, ``all``): ``config``, ``search``,
        ``gains`` (tuned), ``twin`` (the cost on the twin, default and tuned [m]) and ``plant``
        (``default`` and ``tuned``: the MRAC's and kinematic only's odometry RMS and maximum
        [m] and command variation per second on the wheel plant), ``wall_time`` [s].

    """
    base = get_scenario(GAIN_SCENARIO)
    rows = []
    for ident, (label, plant) in zip(identified, configs):
        twin = Twin(Theta.from_array(ident['theta']), int(ident['delay_steps']))
        on_plant = dataclasses.replace(base, wheel_plant=plant)
        sc = twin_scenario(on_plant, twin)
        effects = BaseEffects.kobuki(command_delay=twin.command_delay)
        default = None
        for name in SEARCHES:
            t0 = time.perf_counter()
            space = GainSpace(search=name)
            obj = Objective(sc, effects, space, twin.command_delay, budget, 0, _METRIC)
            search(obj)
            best = obj.best
            if default is None:
                default = _on_plant(on_plant, space, space.defaults(), twin.command_delay)
            tuned = _on_plant(on_plant, space, best['gains'], twin.command_delay)
            row = {'config': label, 'search': name, 'gains': best['gains'],
                   'twin': {'default': obj.history[0]['cost'], 'tuned': best['cost']},
                   'plant': {'default': default, 'tuned': tuned},
                   'wall_time': time.perf_counter() - t0}
            rows.append(row)
            if log:
                log(f'tune-gains ({name}) on the twin of {label}: twin '
                    f'{row["twin"]["default"] * 1e3:.2f} -> {row["twin"]["tuned"] * 1e3:.2f} mm, '
                    f'wheel plant MRAC {default["mrac"]["rms"] * 1e3:.2f} -> '
                    f'{tuned["mrac"]["rms"] * 1e3:.2f} mm')
    return rows
