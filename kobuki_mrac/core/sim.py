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
Closed-loop simulator: kinematic controller, compensator and base at a fixed control period.

Each period ``k`` (``t = k dt``): the base reports odometry; the kinematic controller computes
``u_c`` from it and the reference at ``t``; the compensator turns ``u_c`` into the command; the
base receives it and runs for ``dt`` with it held (zero-order hold), the plant integrated by RK4
substeps. The trace keeps one row per period, the true pose in ``x, y, yaw`` and what the
controller saw in the ``*_odom`` columns.
"""

import csv
from dataclasses import dataclass, field
import math

import numpy as np

from kobuki_mrac.core.base import BaseEffects, KobukiBase
from kobuki_mrac.core.dfl import DflController
from kobuki_mrac.core.files import atomic_write
from kobuki_mrac.core.kinematic import KinematicController
from kobuki_mrac.core.loop import ControlStep
from kobuki_mrac.core.martins import MartinsCompensator
from kobuki_mrac.core.model import rk4_step, unicycle
from kobuki_mrac.core.mrac import MODES, MracCompensator
from kobuki_mrac.core.trajectory import StreamedReference
from kobuki_mrac.core.wheels import WheelBase

__all__ = ['TRACE_COLUMNS', 'KINEMATIC_CONTROLLERS', 'CONTROLLERS', 'PLANTS', 'Trace',
           'SimConfig', 'simulate', 'make_kinematic', 'make_base', 'excite_open_loop']

TRACE_COLUMNS = (
    ('t', 'x', 'y', 'yaw', 'v', 'w', 'x_ref', 'y_ref', 'yaw_ref', 'v_ref', 'w_ref',
     'v_c', 'w_c', 'v_m', 'w_m', 'v_cmd', 'w_cmd')
    + tuple(f'theta_hat_{i}' for i in range(1, 7))
    + tuple(f'theta_c_{i}' for i in range(1, 9))
    + ('e1', 'e2', 'e3', 'x_odom', 'y_odom', 'yaw_odom', 'v_odom', 'w_odom',
       'saturated', 'adapting')
)

#: the kinematic laws :func:`make_kinematic` builds: ``tangent`` (the paper's tangent
#: linearization, core.kinematic) and ``dfl`` (dynamic feedback linearization, core.dfl); the
#: CLI's ``--kinematic-controller`` and the kinematic node's ``controller`` offer these
KINEMATIC_CONTROLLERS = ('tangent', 'dfl')

#: the compensators the simulator runs: the MRAC modes and the Martins et al. 2008 baseline
CONTROLLERS = MODES + ('martins',)

#: the simulated bases: ``wheels`` (core.wheels, the drive train and the firmware PID) and
#: ``theta`` (core.base, the controller's own first-order model)
PLANTS = ('wheels', 'theta')


@dataclass
class Trace:
    """
    A closed-loop run, one row per control period.

    Attributes
    ----------
    data : numpy.ndarray
        Shape (n, len(columns)).
    columns : tuple of str
        Column names (:data:`TRACE_COLUMNS`).
    meta : dict
        Scenario, controller, seed and settings of the run.

    """

    data: np.ndarray
    columns: tuple = TRACE_COLUMNS
    meta: dict = field(default_factory=dict)

    def __getitem__(self, name):
        """Return a column by name."""
        return self.data[:, self.columns.index(name)]

    def __len__(self):
        """Return the number of rows."""
        return self.data.shape[0]

    def to_csv(self, path):
        """
        Write the trace as CSV (header row, then one row per period), atomically.

        Parameters
        ----------
        path : str or os.PathLike
            Output file.

        """
        with atomic_write(path, newline='') as f:
            wr = csv.writer(f)
            wr.writerow(self.columns)
            for row in self.data:
                wr.writerow([repr(float(v)) for v in row])

    @classmethod
    def from_csv(cls, path):
        """
        Read a trace written by :meth:`to_csv`.

        Parameters
        ----------
        path : str or os.PathLike
            CSV file.

        Returns
        -------
        Trace
            The trace (without meta).

        """
        with open(path, newline='') as f:
            rd = csv.reader(f)
            cols = tuple(next(rd))
            rows = [[float(v) for v in r] for r in rd]
        return cls(np.array(rows, dtype=float).reshape(-1, len(cols)), cols)


@dataclass(frozen=True)
class SimConfig:
    """
    Options of a simulation beyond the scenario.

    Attributes
    ----------
    controller : str
        Compensator: ``mrac``, ``fixed``, ``kinematic``, ``l1`` (the modes of core.mrac) or
        ``martins``
        (core.martins, the literature baseline; its ``theta_c`` columns are NaN).
    kinematic : str
        Kinematic controller: ``tangent`` (the paper's) or ``dfl``.
    duration : float or None
        Override of the scenario duration [s].
    seed : int
        Seed of the base's noise.
    effects : BaseEffects or None
        Override of the scenario's base effects.
    perfect_plant : bool
        A base that follows its command at once (the "floor" reference).
    plant : str or None
        ``wheels`` or ``theta``; None: the scenario's (``Scenario.plant``).
    mrac_gains, rls_gains, kinematic_gains, dfl_gains, martins_gains, l1_gains : optional
        Overrides of the default gains (``l1_gains``: :class:`kobuki_mrac.core.l1.L1Gains` of
        the ``l1`` mode).
    substeps : int
        RK4 substeps of the plant per period.
    integral : WheelIntegral, optional
        The creep of the wheel loops' integral that the compensator inverts
        (:mod:`kobuki_mrac.core.wheel_integral`; None: no inverse). Not with ``martins``.

    """

    controller: str = 'mrac'
    kinematic: str = 'tangent'
    duration: float = None
    seed: int = 0
    effects: BaseEffects = None
    perfect_plant: bool = False
    plant: str = None
    mrac_gains: object = None
    rls_gains: object = None
    kinematic_gains: object = None
    dfl_gains: object = None
    martins_gains: object = None
    substeps: int = 2
    l1_gains: object = None
    integral: object = None

    def __post_init__(self):
        if self.controller not in CONTROLLERS:
            raise ValueError(f'unknown controller {self.controller!r}; known: '
                             f'{", ".join(CONTROLLERS)}')
        if self.kinematic not in KINEMATIC_CONTROLLERS:
            raise ValueError(f'unknown kinematic controller {self.kinematic!r}; known: '
                             f'{", ".join(KINEMATIC_CONTROLLERS)}')
        if self.plant is not None and self.plant not in PLANTS:
            raise ValueError(f'unknown plant {self.plant!r}; known: {", ".join(PLANTS)}')
        if self.integral is not None and self.controller == 'martins':
            raise ValueError('the inverse of the creep (integral) runs in MracCompensator, '
                             'not with martins')
        if self.duration is not None and not (math.isfinite(self.duration)
                                              and self.duration > 0.0):
            raise ValueError(f'duration must be > 0, got {self.duration!r}')


def make_base(scenario, plant=None, effects=None, seed=0, substeps=2):
    """
    Build the simulated base of a scenario.

    Parameters
    ----------
    scenario : Scenario
        Its plant, limits, schedule or events and disturbances.
    plant : str, optional
        ``wheels`` or ``theta`` (default: the scenario's).
    effects : BaseEffects, optional
        Override of the command path and sensing (default: the scenario's).
    seed : int
        Seed of the sensing noise.
    substeps : int
        RK4 substeps of the theta plant.

    Returns
    -------
    KobukiBase
        A :class:`KobukiBase` (theta) or :class:`WheelBase` (wheels), not yet reset.

    """
    sc = scenario
    kind = plant if plant is not None else sc.plant
    if kind not in PLANTS:
        raise ValueError(f'unknown plant {kind!r}; known: {", ".join(PLANTS)}')
    if kind == 'wheels':
        return WheelBase(sc.wheel_plant, sc.limits, effects if effects is not None else sc.effects,
                         sc.events, sc.disturbances, seed=seed)
    return KobukiBase(sc.theta_true, sc.limits, effects if effects is not None else sc.effects,
                      sc.schedule, sc.disturbances, seed=seed, substeps=substeps)


def make_kinematic(kind, limits, dt, kinematic_gains=None, dfl_gains=None):
    """
    Build a kinematic controller by name.

    Parameters
    ----------
    kind : str
        ``tangent`` or ``dfl``.
    limits : KobukiLimits
        Output limits.
    dt : float
        Control period [s].
    kinematic_gains, dfl_gains : optional
        Gains of the two laws.

    Returns
    -------
    KinematicController or DflController
        The controller.

    """
    if kind == 'tangent':
        return KinematicController(kinematic_gains, limits)
    if kind == 'dfl':
        return DflController(dfl_gains, limits, dt)
    raise ValueError(f'unknown kinematic controller {kind!r}')


class _PerfectBase:
    """A base whose velocity is its command, at once (the floor of the comparisons)."""

    def __init__(self, s0):
        self.s = list(s0)
        self.t = 0.0
        self.u = (0.0, 0.0)

    def command(self, t, v, w):
        self.u = (v, w)
        return True

    def step(self, dt):
        q = rk4_step(unicycle, self.t, self.s[:3], self.u, None, dt, 1)
        self.s = q + [self.u[0], self.u[1]]
        self.t += dt

    def measure(self):
        return (self.t,) + tuple(self.s)

    ground_truth = property(measure)


def simulate(scenario, config=None, supervisor=None):
    """
    Run a scenario in closed loop.

    Parameters
    ----------
    scenario : Scenario
        What to run (:func:`kobuki_mrac.core.scenarios.get_scenario`).
    config : SimConfig, optional
        Controller choice and overrides.
    supervisor : object, optional
        Called as ``supervisor.prepare(comp)`` before and ``supervisor.update(t, u_c, out,
        comp)`` after every compensator step (the application layer's
        :class:`kobuki_mrac.app.supervisor.AdaptationSupervisor`).

    Returns
    -------
    Trace
        One row per control period from t = 0 to the duration.

    """
    cfg = config if config is not None else SimConfig()
    sc = scenario
    dt = sc.dt
    duration = cfg.duration if cfg.duration is not None else sc.duration
    n = int(round(duration / dt)) + 1
    traj = StreamedReference(sc.trajectory(), dt)  # what the node derives from the samples
    s0 = sc.start_state()
    if cfg.perfect_plant:
        base = _PerfectBase(s0)
    else:
        base = make_base(sc, cfg.plant, cfg.effects, cfg.seed, cfg.substeps)
        base.reset(s0)
    kin = make_kinematic(cfg.kinematic, sc.limits, dt, cfg.kinematic_gains, cfg.dfl_gains)
    if cfg.controller == 'martins' and not cfg.perfect_plant:
        comp = MartinsCompensator(sc.theta0, cfg.martins_gains, sc.limits, dt)
    else:
        comp = MracCompensator(sc.theta0, 'kinematic' if cfg.perfect_plant else cfg.controller,
                               cfg.mrac_gains if cfg.mrac_gains is not None else sc.mrac_gains,
                               cfg.rls_gains if cfg.rls_gains is not None else sc.rls_gains,
                               sc.limits, dt, l1=cfg.l1_gains, integral=cfg.integral)
    step = ControlStep(kin, comp, supervisor)
    step.reset((s0[3], s0[4]), s0[:3])
    rows = []   # the rows one after the other, in the order of TRACE_COLUMNS
    put = rows.extend
    ncol = len(TRACE_COLUMNS)
    drive, sample = step.drive, traj.sample
    for k in range(n):
        t = k * dt
        ref = sample(t)
        m, ko, out = drive(base, t, ref)
        gt = base.ground_truth
        put((t, gt[1], gt[2], gt[3], gt[4], gt[5], ref.x, ref.y, ref.yaw, ref.v, ref.w,
             ko.v_c, ko.w_c, out.v_m, out.w_m, out.v_cmd, out.w_cmd))
        put(out.theta_hat)
        put(out.theta_c)
        put((ko.e1, ko.e2, ko.e3, m[1], m[2], m[3], m[4], m[5], float(out.saturated),
             float(out.adapting)))
        if len(rows) != (k + 1) * ncol:
            raise ValueError(f'a trace row of {len(rows) - k * ncol} values, {ncol} columns')
        base.step(dt)
    rows = np.array(rows, dtype=float).reshape(n, ncol)
    plant = 'perfect' if cfg.perfect_plant else (cfg.plant or sc.plant)
    meta = {'scenario': sc.name, 'controller': cfg.controller, 'kinematic': cfg.kinematic,
            'seed': cfg.seed, 'dt': dt, 'duration': duration,
            'perfect_plant': cfg.perfect_plant, 'plant': plant,
            'effects': (base.effects if not cfg.perfect_plant else sc.effects).as_dict()}
    if supervisor is not None:
        meta['supervisor'] = {'n_fallbacks': supervisor.n_fallbacks,
                              'events': [(t, s, list(r)) for t, s, r in supervisor.events]}
    return Trace(rows, TRACE_COLUMNS, meta)


def excite_open_loop(theta, t, seed=0, effects=None, base=None):
    """
    Drive a base open loop with random piecewise-constant commands (identification data).

    Each command is held for 10 to 59 samples, ``v`` uniform in [-0.3, 0.6] m/s, ``w`` in
    [-2.5, 2.5] rad/s: it excites every parameter of theta.

    Parameters
    ----------
    theta : Theta or None
        True plant of a theta base (ignored when ``base`` is given).
    t : array_like
        Sample times [s] (increasing; the base steps from one to the next).
    seed : int
        Seed of the commands (and of the theta base's noise).
    effects : BaseEffects, optional
        Effects of the theta base (default none).
    base : KobukiBase, optional
        The base to drive instead (e.g. a :class:`kobuki_mrac.core.wheels.WheelBase`); it is
        reset first.

    Returns
    -------
    tuple of numpy.ndarray
        ``(odom, v_cmd, w_cmd)``: the measured ``x, y, yaw, v, w`` per sample (n, 5) and the
        command sent at each sample.

    """
    t = np.asarray(t, dtype=float)
    if base is None:
        base = KobukiBase(theta, effects=effects if effects is not None else BaseEffects(),
                          seed=seed)
    base.reset()
    rng = np.random.default_rng(seed)
    n = len(t)
    uv, uw = np.empty(n), np.empty(n)
    k = 0
    while k < n:
        m = int(rng.integers(10, 60))
        uv[k:k + m] = rng.uniform(-0.3, 0.6)
        uw[k:k + m] = rng.uniform(-2.5, 2.5)
        k += m
    od = np.empty((n, 5))
    for k in range(n):
        m = base.measure()
        od[k] = (m.x, m.y, m.yaw, m.v, m.w)
        base.command(t[k], uv[k], uw[k])
        base.step(t[k + 1] - t[k] if k + 1 < n else (t[k] - t[k - 1] if n > 1 else 0.02))
    return od, uv, uw
