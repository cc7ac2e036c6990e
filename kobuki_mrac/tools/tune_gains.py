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
Tune the controller gains on a digital twin: ``kobuki_mrac tune-gains --twin params.yaml``.

The twin is the ``fake_kobuki`` section of a ``params.yaml`` written by ``kobuki_mrac tune``
(``theta`` and, when a delay was found, ``command_delay`` in 20 ms packets). The named scenario
is run on the twin (a theta plant, :func:`twin_scenario`, not the scenario's default wheel
plant, which is not the user's robot) as the true plant and as the compensator's initial
estimate, the twin's command delay in the base and in the estimator (``RlsGains.delay_steps``),
and the other Kobuki effects per ``--effects`` (``kobuki``: encoding, timeout, encoders, gyro;
``none``: off).

Searched gains, each bounded and searched in log space (forgetting as ``1 - lambda``), scaled
to the unit cube. ``--search kinematic`` (the default) searches ``zeta`` and ``b`` of the kinematic
law and keeps the adaptation gains at their defaults; ``--search all`` searches every gain below
(opt-in). Why: measured on the wheel plant (README, Bags), the kinematic law's gains tuned on a
twin identified from a wheel-plant bag carry over to the wheel plant (MRAC odometry RMS 7.0-8.8 mm
with the defaults, 1.6-2.1 mm tuned; commands varying 2.1-2.3 x kinematic only's), but
the adaptation gains do not: the twin is the controller's own first-order model, without the
wheel loop's unmodelled dynamics (nor its integral, which the default law, ``unit_dc_gain``,
counts on: on the twin the defaults track at 6.9-8.5 mm, 1.7-3.7 mm with the plain law), and
it rewards a slow reference model, a high ``Gamma`` and fast forgetting, which chattered on the
wheel plant (44-90 mm, command variation 4.9-40 x).

- ``a_m``: reference model pole(s) [1/s] in [2, 50], one value for both channels (or one per
  channel with ``--a-m-per-channel``);
- ``gamma_scale``: factor in [0.01, 10] on the default diagonal of ``Gamma``;
- ``zeta`` in [0.3, 1.5] and ``b`` in [1, 50] of the kinematic law;
- ``forgetting`` of the RLS estimator in [0.95, 0.9999].

The cost of a set of gains is the RMS position error (true pose, or odometry pose with
``--metric rms_position_odom``) over the scenario's window, plus penalties: 1000 m when the run
fails, is not finite or sends a command outside the limits (the compensator saturates, so this
should never happen), and ``1 m`` per unit of saturated fraction above 0.2. Every run uses the
same noise seed, so the cost is deterministic. The search is :func:`scipy.optimize.minimize`
Nelder-Mead (bounded) from the defaults, or :func:`scipy.optimize.differential_evolution`
(seeded, with the defaults in the initial population); the defaults are always evaluated first
and the result is the best set evaluated, so it is never worse than the defaults on the twin.
``--budget`` caps the number of simulations.

Outputs: ``params.yaml`` (``kinematic_controller``: ``tangent.zeta``, ``tangent.b``;
``mrac_compensator``: ``theta0``, ``rls.delay_steps`` and, with ``--search all``, ``mrac.a_m``,
``mrac.gamma``, ``rls.forgetting``), ``report.json`` (the
gains, the predicted metrics of the tuned and the default gains, the same on a second noise
seed, every evaluation, the search settings) and ``search.png``.
"""

import dataclasses
import datetime
import functools
import math
import os
import sys
import time

import numpy as np
from scipy.optimize import differential_evolution
from scipy.optimize import minimize

from kobuki_mrac.core.base import BaseEffects
from kobuki_mrac.core.base import EFFECT_PRESETS
from kobuki_mrac.core.kinematic import KinematicGains
from kobuki_mrac.core.metrics import tracking_metrics
from kobuki_mrac.core.model import Theta
from kobuki_mrac.core.mrac import MracGains
from kobuki_mrac.core.rls import RlsGains
from kobuki_mrac.core.sim import SimConfig
from kobuki_mrac.core.sim import simulate
from kobuki_mrac.tools.common import output_dir
from kobuki_mrac.tools.common import seed_arg
from kobuki_mrac.tools.common import tool_main
from kobuki_mrac.tools.common import ToolParser
from kobuki_mrac.tools.common import user_scenario
from kobuki_mrac.tools.common import UserError
from kobuki_mrac.tools.common import write_json
from kobuki_mrac.tools.text import mm

__all__ = ['main', 'build_parser', 'load_twin', 'Twin', 'twin_scenario', 'GainSpace',
           'Objective', 'search', 'params_yaml', 'BOUNDS', 'DEFAULT_BUDGET', 'FAIL_COST',
           'SATURATION_LIMIT', 'SEARCHES']

#: Search bounds of every gain (forgetting: of lambda itself).
BOUNDS = {'a_m': (2.0, 50.0), 'gamma_scale': (0.01, 10.0), 'zeta': (0.3, 1.5),
          'b': (1.0, 50.0), 'forgetting': (0.95, 0.9999)}
#: Default number of simulations (about 0.2 s each for a 60 s scenario).
DEFAULT_BUDGET = 120
#: Cost of a failed, non-finite or out-of-limit run [m].
FAIL_COST = 1000.0
#: Largest saturated fraction of the window that is not penalised.
SATURATION_LIMIT = 0.2
#: Penalty per unit of saturated fraction above the limit [m].
SATURATION_WEIGHT = 1.0
METHODS = ('nelder-mead', 'de')
#: what ``--search`` tunes: the kinematic law's gains (the default), or every gain
SEARCHES = {'kinematic': ('zeta', 'b'), 'all': ('a_m', 'gamma_scale', 'zeta', 'b', 'forgetting')}
METRICS = ('rms_position', 'rms_position_odom')


# ------------------------------------------------------------------------------------------------
# The twin


@dataclasses.dataclass(frozen=True)
class Twin:
    """
    The plant identified by ``kobuki_mrac tune``.

    Attributes
    ----------
    theta : Theta
        Velocity dynamics of the base.
    command_delay : int
        Input delay in control packets (20 ms).
    path : str
        The file it came from.

    """

    theta: Theta
    command_delay: int = 0
    path: str = ''

    def __post_init__(self):
        d = self.command_delay
        if isinstance(d, bool) or not isinstance(d, int) or not 0 <= d <= 10:
            raise ValueError(f'command_delay must be an integer in [0, 10], got {d!r}')


def load_twin(path):
    """
    Read the twin from the ``fake_kobuki`` section of a ``params.yaml``.

    Parameters
    ----------
    path : str
        File written by ``kobuki_mrac tune``.

    Returns
    -------
    Twin
        Its ``theta`` and ``command_delay`` (0 when absent).

    Raises
    ------
    UserError
        Missing or unreadable file, bad YAML, a missing key, a wrong type, theta not six finite
        numbers (or not a valid plant), a bad delay.

    """
    import yaml
    try:
        with open(path) as f:
            text = f.read()
    except OSError as exc:
        raise UserError(f'cannot read twin {path}: {exc.strerror}') from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        where = getattr(exc, 'problem_mark', None)
        line = f' (line {where.line + 1})' if where is not None else ''
        raise UserError(f'twin {path} is not valid YAML{line}') from None
    if not isinstance(data, dict):
        raise UserError(f'twin {path}: expected a mapping of node names, got '
                        f'{type(data).__name__}')
    # the keys that apply to a fake_kobuki node, as rcl reads them (fake_kobuki, /**/fake_kobuki)
    from kobuki_mrac.presets import file_parameters
    try:
        params = file_parameters(data, 'fake_kobuki')
    except ValueError as exc:
        raise UserError(f'twin {path}: {exc}') from None
    if not params:
        raise UserError(f'twin {path} has no fake_kobuki section (write it with '
                        '`kobuki_mrac tune`)')
    if 'theta' not in params:
        raise UserError(f'twin {path}: fake_kobuki.ros__parameters has no theta')
    theta = params['theta']
    if not isinstance(theta, list) or len(theta) != 6 or not all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
            for x in theta):
        raise UserError(f'twin {path}: theta must be a list of 6 finite numbers, got '
                        f'{theta!r}')
    try:
        th = Theta.from_array(theta)
    except ValueError as exc:
        raise UserError(f'twin {path}: {exc}') from None
    delay = params.get('command_delay', 0)
    try:
        return Twin(th, delay, os.path.abspath(path))
    except ValueError as exc:
        raise UserError(f'twin {path}: {exc}') from None


def twin_scenario(scenario, twin):
    """
    Return the scenario with the twin as its plant.

    The twin is a theta plant: the scenario runs on ``plant='theta'`` whatever its default
    (the Kobuki scenarios default to the wheel plant, which is not the user's robot), with the
    twin as the true plant and as the compensator's initial estimate.

    Parameters
    ----------
    scenario : Scenario
        The named scenario.
    twin : Twin
        The identified plant.

    Returns
    -------
    Scenario
        The scenario on the twin.

    Raises
    ------
    UserError
        The scenario's events act on the wheel plant only and it has no theta schedule that
        stands for them (the fault scenarios): on the twin they would silently not happen.

    """
    if scenario.events and not scenario.schedule:
        kinds = ', '.join(sorted({type(e).__name__ for e in scenario.events}))
        raise UserError(f'{scenario.name}: its events ({kinds}) act on the wheel plant only, '
                        'and the twin is a theta plant; choose a scenario without them')
    return dataclasses.replace(scenario, theta_true=twin.theta, theta0=twin.theta,
                               plant='theta')


# ------------------------------------------------------------------------------------------------
# The search space


class GainSpace:
    """
    Map between the unit cube the optimizer sees and the gains.

    Each coordinate is ``(log(g) - log(lo)) / (log(hi) - log(lo))``, 0 at the lower bound and 1
    at the upper; the forgetting factor ``lambda`` is mapped the same way through
    ``-log(1 - lambda)``.

    Parameters
    ----------
    per_channel : bool
        Search ``a_m`` per channel (two coordinates) instead of one shared value (only with
        ``search='all'``).
    search : str
        A key of :data:`SEARCHES`: ``kinematic`` (``zeta``, ``b``; the other gains stay at
        their defaults) or ``all``.

    """

    def __init__(self, per_channel=False, search='kinematic'):
        if search not in SEARCHES:
            raise ValueError(f'unknown search {search!r}; known: {", ".join(SEARCHES)}')
        if per_channel and search != 'all':
            raise ValueError('a_m per channel is searched only with search=all')
        self.per_channel = bool(per_channel)
        self.search = search
        names = SEARCHES[search]
        if per_channel:
            names = ('a_m1', 'a_m2') + names[1:]
        self.names = names

    @staticmethod
    def _log_bounds(name):
        if name == 'forgetting':
            lo, hi = BOUNDS['forgetting']
            return -math.log(1.0 - lo), -math.log(1.0 - hi)
        lo, hi = BOUNDS['a_m' if name.startswith('a_m') else name]
        return math.log(lo), math.log(hi)

    def to_unit(self, values):
        """
        Map named gains to the unit cube.

        Parameters
        ----------
        values : dict
            Gains by name (:attr:`names`).

        Returns
        -------
        numpy.ndarray
            Coordinates in [0, 1].

        """
        out = []
        for name in self.names:
            val = values[name]
            z = -math.log(1.0 - val) if name == 'forgetting' else math.log(val)
            lo, hi = self._log_bounds(name)
            out.append(min(max((z - lo) / (hi - lo), 0.0), 1.0))
        return np.array(out)

    def from_unit(self, u):
        """
        Map unit-cube coordinates (clipped into [0, 1]) to named gains.

        Parameters
        ----------
        u : sequence of float
            Coordinates.

        Returns
        -------
        dict
            Gains by name.

        """
        out = {}
        for name, x in zip(self.names, np.clip(np.asarray(u, dtype=float), 0.0, 1.0)):
            lo, hi = self._log_bounds(name)
            z = math.exp(lo + float(x) * (hi - lo))
            val = 1.0 - 1.0 / z if name == 'forgetting' else z
            out[name] = float(f'{val:.10g}')  # the defaults come back exactly
        return out

    def defaults(self):
        """
        Return the package's default gains.

        Returns
        -------
        dict
            Gains by name.

        """
        out = self._all_defaults()
        return {name: out[name] for name in self.names}

    def _all_defaults(self):
        mg, kg, rg = MracGains(), KinematicGains(), RlsGains()
        out = {'gamma_scale': 1.0, 'zeta': kg.zeta, 'b': kg.b, 'forgetting': rg.forgetting}
        if self.per_channel:
            out['a_m1'], out['a_m2'] = mg.a_m
        else:
            out['a_m'] = mg.a_m[0]
        return out

    def gains(self, values, delay_steps):
        """
        Build the gain objects of a simulation.

        Parameters
        ----------
        values : dict
            Gains by name (the ones not searched: their defaults).
        delay_steps : int
            Input delay of the estimator [control periods].

        Returns
        -------
        tuple
            ``(KinematicGains, MracGains, RlsGains)``.

        """
        values = {**self._all_defaults(), **values}
        a_m = ((values['a_m1'], values['a_m2']) if self.per_channel
               else (values['a_m'], values['a_m']))
        # a new MracGains from the defaults, not replace() on another one: a b_m given there
        # would stay while a_m changes, and change the model's DC gain
        mg = MracGains(a_m=a_m, gamma=tuple(g * values['gamma_scale']
                                            for g in MracGains().gamma))
        rg = RlsGains(forgetting=values['forgetting'], delay_steps=delay_steps)
        return KinematicGains(values['zeta'], values['b']), mg, rg


# ------------------------------------------------------------------------------------------------
# The cost


class _BudgetExhausted(Exception):
    """Raised by the objective to stop the optimizer at the budget."""


class Objective:
    """
    Cost of a set of gains on the scenario, counting and recording every simulation.

    Parameters
    ----------
    scenario : Scenario
        With the twin as the true plant.
    effects : BaseEffects
        Base effects.
    space : GainSpace
        Search space.
    delay_steps : int
        Input delay of the estimator.
    budget : int
        Largest number of simulations.
    seed : int
        Noise seed of every simulation.
    metric : str
        ``rms_position`` or ``rms_position_odom``.

    """

    def __init__(self, scenario, effects, space, delay_steps, budget, seed=0,
                 metric='rms_position'):
        self.scenario = scenario
        self.effects = effects
        self.space = space
        self.delay_steps = int(delay_steps)
        self.budget = int(budget)
        self.seed = int(seed)
        self.metric = metric
        self.history = []       # one dict per simulation
        self.best = None        # the history entry of the lowest cost, with its metrics
        self._cache = {}

    def evaluate(self, values, seed=None):
        """
        Simulate one set of gains (not counted, not recorded).

        Parameters
        ----------
        values : dict
            Gains by name.
        seed : int, optional
            Noise seed (default: the objective's).

        Returns
        -------
        tuple
            ``(cost, metrics or None, reason)``; reason is '' for a valid run.

        """
        sc = self.scenario
        kg, mg, rg = self.space.gains(values, self.delay_steps)
        cfg = SimConfig(controller='mrac', seed=self.seed if seed is None else int(seed),
                        effects=self.effects, mrac_gains=mg, rls_gains=rg,
                        kinematic_gains=kg)
        try:
            trace = simulate(sc, cfg)
        except (ValueError, ArithmeticError) as exc:
            return FAIL_COST, None, f'simulation failed: {exc}'
        cmd = np.column_stack([trace['v_cmd'], trace['w_cmd']])
        pose = np.column_stack([trace['x'], trace['y'], trace['yaw']])
        if not (np.all(np.isfinite(cmd)) and np.all(np.isfinite(pose))):
            return FAIL_COST, None, 'non-finite command or state'
        lim = sc.limits
        if np.any(np.abs(cmd[:, 0]) > lim.v_max + 1e-9) or \
                np.any(np.abs(cmd[:, 1]) > lim.w_max + 1e-9):
            return FAIL_COST, None, 'command outside the limits'
        t_end = float(trace['t'][-1])
        window = (min(sc.window[0], t_end), min(sc.window[1], t_end))
        m = tracking_metrics(trace, window)
        cost = m[self.metric]
        if not math.isfinite(cost):
            return FAIL_COST, m, 'non-finite metric'
        reason = ''
        if m['saturated_fraction'] > SATURATION_LIMIT:
            cost += SATURATION_WEIGHT * (m['saturated_fraction'] - SATURATION_LIMIT)
            reason = f'saturated {100.0 * m["saturated_fraction"]:.0f} % of the window'
        return float(cost), m, reason

    def __call__(self, u):
        """Return the cost at unit-cube coordinates ``u`` (cached; stops at the budget)."""
        u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
        key = tuple(round(float(x), 12) for x in u)
        if key in self._cache:
            return self._cache[key]
        if len(self.history) >= self.budget:
            raise _BudgetExhausted
        values = self.space.from_unit(u)
        cost, m, reason = self.evaluate(values)
        entry = {'index': len(self.history), 'gains': values, 'cost': cost,
                 'metric': None if m is None else m[self.metric],
                 'saturated_fraction': None if m is None else m['saturated_fraction'],
                 'note': reason}
        self.history.append(entry)
        if self.best is None or cost < self.best['cost']:
            self.best = dict(entry, metrics=m)
        self._cache[key] = cost
        return cost


def search(objective, method='nelder-mead', seed=0):
    """
    Minimise the objective from the defaults within its budget.

    Parameters
    ----------
    objective : Objective
        The cost (its history and best are filled in).
    method : str
        ``nelder-mead`` or ``de``.
    seed : int
        Seed of differential evolution.

    Returns
    -------
    dict
        ``method``, ``stopped`` (why the search ended), ``message``.

    """
    space = objective.space
    x0 = space.to_unit(space.defaults())
    objective(x0)  # the defaults: always the first evaluation
    n = len(x0)
    try:
        if method == 'nelder-mead':
            # initial simplex: the defaults and a step of 0.15 of each range, towards the
            # larger side so that it stays inside the cube
            simplex = [x0]
            for i in range(n):
                x = x0.copy()
                x[i] += 0.15 if x0[i] <= 0.5 else -0.15
                simplex.append(x)
            res = minimize(objective, x0, method='Nelder-Mead', bounds=[(0.0, 1.0)] * n,
                           options={'initial_simplex': np.array(simplex), 'xatol': 1e-3,
                                    'fatol': 1e-7, 'maxfev': objective.budget * 4,
                                    'adaptive': True})
        elif method == 'de':
            res = differential_evolution(objective, [(0.0, 1.0)] * n, x0=x0, seed=seed,
                                         popsize=4, maxiter=10000, tol=0.0, atol=0.0,
                                         polish=False, init='latinhypercube', updating='immediate')
        else:
            raise ValueError(f'unknown method {method!r}; known: {", ".join(METHODS)}')
    except _BudgetExhausted:
        return {'method': method, 'stopped': 'budget', 'message': 'the budget was used up'}
    return {'method': method, 'stopped': 'converged', 'message': str(res.message)}


# ------------------------------------------------------------------------------------------------
# Outputs


def _r(x, digits=6):
    return float(f'{float(x):.{digits}g}')


def params_yaml(space, values, twin, source=''):
    """
    Format the ROS parameter file of the tuned controller nodes.

    Parameters
    ----------
    space : GainSpace
        Search space (builds the gain objects).
    values : dict
        Tuned gains by name.
    twin : Twin
        The twin (``theta0`` and the estimator's delay).
    source : str
        Written into the header comment.

    Returns
    -------
    str
        YAML text.

    """
    import yaml
    kg, mg, rg = space.gains(values, twin.command_delay)
    comp = {'rls': {'delay_steps': int(rg.delay_steps)},
            'theta0': [_r(x) for x in twin.theta.as_array()]}
    if space.search == 'all':  # the adaptation gains only when they were searched
        comp = {'mrac': {'a_m': [_r(x) for x in mg.a_m], 'gamma': [_r(x) for x in mg.gamma]},
                'rls': {'forgetting': _r(rg.forgetting, 8), 'delay_steps': int(rg.delay_steps)},
                'theta0': comp['theta0']}
    data = {'/**/kinematic_controller': {'ros__parameters': {
        'tangent': {'zeta': _r(kg.zeta), 'b': _r(kg.b)}}},
            '/**/mrac_compensator': {'ros__parameters': comp}}
    stamp = datetime.datetime.now().isoformat(timespec='seconds')
    head = f'# Tuned by `kobuki_mrac tune-gains` {source} on {stamp}\n'
    return head + yaml.safe_dump(data, default_flow_style=None, sort_keys=False)


def progress_figure(objective, path, title=''):
    """
    Draw the cost of every evaluation and the best so far.

    Parameters
    ----------
    objective : Objective
        After the search.
    path : str
        PNG file.
    title : str
        Figure title.

    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    hist = objective.history
    idx = np.arange(len(hist))
    cost = np.array([h['cost'] for h in hist])
    best = np.minimum.accumulate(cost)
    fig, axes = plt.subplots(2, 1, figsize=(10, 7), sharex=True,
                             gridspec_kw={'height_ratios': [3, 2]})
    ax = axes[0]
    ok = cost < FAIL_COST
    ax.plot(idx[ok], cost[ok] * 1e3, 'o', color='C0', ms=3, alpha=0.6, label='evaluation')
    if np.any(~ok):
        ax.plot(idx[~ok], np.full(int(np.sum(~ok)), np.max(cost[ok]) * 1e3 if np.any(ok)
                                  else 1.0), 'x', color='C3', label='failed / out of limits')
    ax.step(idx, best * 1e3, where='post', color='k', lw=1.5, label='best so far')
    ax.axhline(cost[0] * 1e3, color='C1', ls='--', lw=1.0, label='default gains')
    ax.set_yscale('log')
    ax.set_ylabel(f'cost: {objective.metric} [mm]')
    ax.set_title(title)
    ax.grid(True, which='both', alpha=0.3)
    ax.legend(fontsize=8)
    ax = axes[1]
    space = objective.space
    units = np.array([space.to_unit(h['gains']) for h in hist])
    best_i = [int(np.argmin(cost[:i + 1])) for i in range(len(cost))]
    for j, name in enumerate(space.names):
        ax.plot(idx, units[best_i, j], lw=1.2, label=name)
    ax.set_ylim(-0.05, 1.05)
    ax.set_ylabel('best gains (log scale,\n0 = lower, 1 = upper bound)')
    ax.set_xlabel('evaluation')
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, ncol=len(space.names))
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


# ------------------------------------------------------------------------------------------------
# Command line


def _budget_arg(text):
    val = int(text)
    if not 1 <= val <= 100000:
        raise ValueError
    return val


_budget_arg.__name__ = 'budget (an integer >= 1)'


def build_parser():
    """
    Build the parser of ``kobuki_mrac tune-gains``.

    Returns
    -------
    argparse.ArgumentParser
        The parser.

    """
    p = ToolParser(prog='kobuki_mrac tune-gains',
                   description='Tune the kinematic, MRAC and RLS gains on a digital twin.')
    p.add_argument('--twin', required=True,
                   help='params.yaml written by `kobuki_mrac tune` (its fake_kobuki section)')
    p.add_argument('--scenario', required=True, help='scenario to tune on (kobuki_mrac '
                   'scenarios lists them)')
    p.add_argument('--out', required=True, help='output folder')
    p.add_argument('--effects', choices=EFFECT_PRESETS, default='kobuki',
                   help='Kobuki effects besides the delay of the twin: all of a Kobuki (default: '
                   'encoding, timeout, encoders, gyro) or none')
    p.add_argument('--budget', type=_budget_arg, default=DEFAULT_BUDGET,
                   help=f'number of simulations (default {DEFAULT_BUDGET})')
    p.add_argument('--seed', type=seed_arg, default=0,
                   help='noise seed of the simulations and seed of the search (default 0)')
    p.add_argument('--method', choices=METHODS, default='nelder-mead',
                   help='nelder-mead (local, from the defaults; default) or de (differential '
                   'evolution, global)')
    p.add_argument('--metric', choices=METRICS, default='rms_position_odom',
                   help='cost: RMS error of the odometry pose, what the controller acts on '
                   '(default; the true pose with --effects none), or of the true pose (adds '
                   'the odometry drift, which the gains hardly change)')
    p.add_argument('--search', choices=SEARCHES, default='kinematic',
                   help='kinematic: zeta and b of the kinematic law (default: measured to carry '
                   'over from a twin to the wheel plant); all: also a_m, Gamma and the '
                   'forgetting factor (opt-in: tuned on a twin they chattered on the wheel '
                   'plant)')
    p.add_argument('--a-m-per-channel', action='store_true',
                   help='with --search all: search a_m of v and w separately (default: one '
                   'value)')
    p.add_argument('--overwrite', action='store_true', help='replace a non-empty --out')
    p.add_argument('--no-plots', action='store_true', help='skip the figure')
    return p


#: a cost [m] as printed: millimetres with the unit
_mm = functools.partial(mm, unit=' mm')


def run(opts):
    """
    Run ``tune-gains`` with parsed options.

    Parameters
    ----------
    opts : argparse.Namespace
        From :func:`build_parser`.

    Returns
    -------
    dict
        The report.

    """
    start = time.monotonic()
    if opts.a_m_per_channel and opts.search != 'all':
        raise UserError('--a-m-per-channel needs --search all')
    twin = load_twin(opts.twin)
    base_sc = user_scenario(opts.scenario)
    sc = twin_scenario(base_sc, twin)
    if sc.schedule:
        print(f'note: {sc.name} changes the plant at t = '
              f'{", ".join(f"{c.t:g}" for c in sc.schedule)} s to its own values, not to '
              'values relative to the twin', file=sys.stderr)
    if opts.effects == 'kobuki':
        effects = BaseEffects.kobuki(command_delay=twin.command_delay)
    else:
        effects = BaseEffects(command_delay=twin.command_delay)
    space = GainSpace(opts.a_m_per_channel, opts.search)
    if opts.search == 'all':
        print("warning: --search all tunes the adaptation gains on the twin, the controller's "
              'own model; on the wheel plant such gains chattered (README, Bags): check them on '
              'the robot at low speed first', file=sys.stderr)
    obj = Objective(sc, effects, space, twin.command_delay, opts.budget, opts.seed,
                    opts.metric)
    with output_dir(opts.out, opts.overwrite, inputs=(opts.twin,)) as tmp:
        t0 = time.monotonic()
        obj(space.to_unit(space.defaults()))  # the defaults (search() finds them cached)
        expect = (time.monotonic() - t0) * (opts.budget + 3)
        if expect > 60.0:
            print(f'kobuki_mrac tune-gains: {opts.budget} evaluations of {sc.duration:g} s of '
                  f'{sc.name}: about {expect:.0f} s', file=sys.stderr)
        outcome = search(obj, opts.method, opts.seed)
        default_entry = obj.history[0]
        best = obj.best
        d_cost = default_entry['cost']
        # the metrics of the defaults: re-run (deterministic) unless they are the best
        d_m = best['metrics'] if best['index'] == 0 else obj.evaluate(default_entry['gains'])[1]
        check_seed = opts.seed + 1
        check = {'seed': check_seed,
                 'default': obj.evaluate(default_entry['gains'], check_seed)[1],
                 'tuned': obj.evaluate(best['gains'], check_seed)[1]}
        elapsed = time.monotonic() - start
        improvement = 1.0 - best['cost'] / d_cost if d_cost > 0 else 0.0
        with open(os.path.join(tmp, 'params.yaml'), 'w') as f:
            f.write(params_yaml(space, best['gains'], twin,
                                f'on {sc.name} with the twin {twin.path}'))
        kg, mg, rg = space.gains(best['gains'], twin.command_delay)
        kg0, mg0, rg0 = space.gains(default_entry['gains'], twin.command_delay)
        at_bound = [n for n, x in zip(space.names, space.to_unit(best['gains']))
                    if x < 1e-3 or x > 1.0 - 1e-3]
        report = {
            'twin': {'path': twin.path, 'theta': twin.theta.as_array().tolist(),
                     'command_delay': twin.command_delay},
            'scenario': {'name': sc.name, 'description': base_sc.description, 'plant': sc.plant,
                         'duration': sc.duration, 'window': list(sc.window)},
            'effects': effects.as_dict(),
            'gains': {'tuned': best['gains'], 'default': default_entry['gains']},
            'node_parameters': {
                'tuned': {'zeta': kg.zeta, 'b': kg.b, 'a_m': list(mg.a_m),
                          'gamma': list(mg.gamma), 'rls.forgetting': rg.forgetting},
                'default': {'zeta': kg0.zeta, 'b': kg0.b, 'a_m': list(mg0.a_m),
                            'gamma': list(mg0.gamma), 'rls.forgetting': rg0.forgetting}},
            'cost': {'tuned': best['cost'], 'default': d_cost, 'improvement': improvement},
            'metrics': {'tuned': best['metrics'], 'default': d_m},
            'check_other_seed': check,
            'evaluations': len(obj.history),
            'best_evaluation': best['index'],
            'at_bound': at_bound,
            'search': {'method': opts.method, 'budget': opts.budget, 'seed': opts.seed,
                       'metric': opts.metric, 'a_m_per_channel': bool(opts.a_m_per_channel),
                       'gains_searched': list(space.names),
                       'bounds': BOUNDS, 'space': 'log of each gain (of 1 - forgetting), '
                       'scaled to [0, 1]', 'start': 'default gains',
                       'fail_cost': FAIL_COST, 'saturation_limit': SATURATION_LIMIT,
                       'saturation_weight': SATURATION_WEIGHT, **outcome},
            'history': obj.history,
            'runtime': elapsed,
        }
        if not opts.no_plots:
            progress_figure(obj, os.path.join(tmp, 'search.png'),
                            f'tune-gains on {sc.name} ({opts.method}, twin '
                            f'{os.path.basename(twin.path)})')
        report['runtime'] = time.monotonic() - start
        write_json(os.path.join(tmp, 'report.json'), report)

    print(f'{sc.name} on the twin ({opts.effects} effects, delay {twin.command_delay}): '
          f'{opts.metric} default {_mm(d_cost)} -> tuned {_mm(best["cost"])} '
          f'({100.0 * improvement:.1f} % better) after {len(obj.history)} evaluations '
          f'({outcome["stopped"]}), {report["runtime"]:.1f} s')
    g = best['gains']
    print('tuned: ' + ', '.join(f'{k} {v:.5g}' for k, v in g.items()))
    if check['default'] is not None and check['tuned'] is not None:
        print(f'check on seed {check_seed}: default {_mm(check["default"][opts.metric])}, '
              f'tuned {_mm(check["tuned"][opts.metric])}')
    if at_bound:
        print('note: at a search bound: ' + ', '.join(at_bound))
    if best['note']:
        print(f'warning: the best gains are penalised: {best["note"]}')
    print(os.path.abspath(opts.out))
    return report


def main(args):
    """
    Run ``kobuki_mrac tune-gains``.

    Parameters
    ----------
    args : argparse.Namespace or list of str
        The CLI namespace with ``rest`` (the remaining argv), or the argv list itself.

    Returns
    -------
    int
        0 done, 2 a user's mistake (bad twin, bad option; one line on stderr, nothing written).

    """
    return tool_main(args, build_parser, run)
