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
Section ``montecarlo``: ``kobuki-eight`` on random wheel plants and on random theta plants.

The draws come from ``numpy.random.default_rng(seed)``: the same draws for every controller.
A run fails when it is non-finite, leaves the limits, raises a simulation error, or its
odometry RMS exceeds :data:`MC_FAIL_RMS`.
"""

import dataclasses
import math
import multiprocessing
import os
import signal
import time

import numpy as np

from kobuki_mrac.bench.simulation import row_metrics, simulate_controller
from kobuki_mrac.bench.text import mm
from kobuki_mrac.core.model import Theta, theta_set
from kobuki_mrac.core.scenarios import draw_physical, get_scenario

__all__ = ['MC_CONTROLLERS', 'MC_SCENARIO', 'MC_FAIL_RMS', 'draw_montecarlo',
           'draw_montecarlo_physical', 'run_montecarlo']

MC_CONTROLLERS = ('kinematic', 'fixed', 'mrac', 'martins')
MC_SCENARIO = 'kobuki-eight'
MC_FAIL_RMS = 0.10  # m


def draw_montecarlo(runs, seed=0):
    """
    Draw the plants and initial estimates of the theta-plant Monte-Carlo.

    Parameters
    ----------
    runs : int
        Number of draws.
    seed : int
        Seed of ``numpy.random.default_rng``.

    Returns
    -------
    list of tuple
        ``(theta_true, theta0)`` as 6-element lists: theta1, theta2, theta4, theta6 of
        ``kobuki_nominal`` times U(0.5, 1.5), theta3, theta5 in U(-0.02, 0.02); the estimate
        scales each positive parameter of the drawn plant by U(0.5, 1.5) and sets theta3 =
        theta5 = 0.

    """
    rng = np.random.default_rng(seed)
    nom = theta_set('kobuki_nominal').as_array()
    pos = np.array([0, 1, 3, 5])
    out = []
    for _ in range(int(runs)):
        true = nom.copy()
        true[pos] *= rng.uniform(0.5, 1.5, 4)
        true[[2, 4]] = rng.uniform(-0.02, 0.02, 2)
        est = true.copy()
        est[pos] *= rng.uniform(0.5, 1.5, 4)
        est[[2, 4]] = 0.0
        out.append((true.tolist(), est.tolist()))
    return out


def draw_montecarlo_physical(runs, seed=0):
    """
    Draw the wheel plants of the physical Monte-Carlo (:func:`draw_physical`).

    Parameters
    ----------
    runs : int
        Number of draws.
    seed : int
        Seed of ``numpy.random.default_rng``.

    Returns
    -------
    list of dict
        What was drawn, per run (the scenario is rebuilt from it by the same seed stream).

    """
    return [drawn for _, drawn in _physical_draws(runs, seed)]


def _physical_draws(runs, seed):
    """Return ``(scenario, drawn)`` of each run, from one seed stream (:func:`draw_physical`)."""
    rng = np.random.default_rng(seed)
    return [draw_physical(rng) for _ in range(int(runs))]


def _mc_one(job):
    """Run one Monte-Carlo case -> (odometry RMS [m] or inf, error text or None)."""
    controller, kind, draw, duration = job
    if kind == 'theta':
        true, est = draw
        sc = dataclasses.replace(get_scenario(MC_SCENARIO), theta_true=Theta.from_array(true),
                                 theta0=Theta.from_array(est), plant='theta')
    else:
        sc = draw   # the scenario drawn by the parent (:func:`_physical_draws`)
    try:
        tr = simulate_controller(sc, controller, duration=duration)
        window = (min(sc.window[0], tr['t'][-1] / 3.0), min(sc.window[1], tr['t'][-1]))
        m = row_metrics(tr, window, sc.limits)
        rms = m['rms'] if (m['finite'] and m['within_limits']) else math.inf
    except (ArithmeticError, ValueError) as exc:  # a plant that blew up (math domain, ...)
        return math.inf, f'{type(exc).__name__}: {exc}'
    return (float(rms) if math.isfinite(rms) else math.inf), None


def _worker_init():
    """
    Let a worker die quietly (the parent handles the interrupt and ends the pool).

    ``Pool.terminate`` sends SIGTERM at the end of every run: a forked worker inherits the
    command line's handler, which raises :class:`kobuki_mrac.tools.common.Terminated` (each
    worker would print its traceback); Ctrl-C reaches the whole process group.
    """
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def run_montecarlo(runs=100, seed=0, workers=None, controllers=MC_CONTROLLERS, duration=None,
                   log=None, kind='wheels'):
    """
    Run a Monte-Carlo robustness study on ``kobuki-eight``.

    Parameters
    ----------
    runs : int
        Draws per controller (the same draws for every controller).
    seed : int
        Seed of the draws.
    workers : int, optional
        Worker processes (default: up to 2, the cores of the bench machine); 1 runs in this
        process.
    controllers : sequence of str
        Controllers (keys of :data:`kobuki_mrac.bench.simulation.CONTROLLERS`).
    duration : float, optional
        Override of the scenario duration [s] (tests).
    log : callable, optional
        Progress messages.
    kind : str
        ``wheels``: random physical wheel plants (:func:`draw_montecarlo_physical`);
        ``theta``: random theta plants and estimates (:func:`draw_montecarlo`).

    Returns
    -------
    dict
        ``runs``, ``seed``, ``kind``, ``draws``, ``wall_time``, and per controller ``rms``
        (odometry RMS, list [m], inf for a failure), ``failures`` (non-finite, out of the
        limits, an error, or RMS > :data:`MC_FAIL_RMS`), ``errors`` and the median, p90 and
        maximum of the finite RMS.

    """
    if kind == 'theta':
        draws = draw_montecarlo(runs, seed)
        items = draws
    else:
        # drawn once here: each job carries its scenario (a worker replaying the seed stream
        # up to its draw cost 0.6 ms per draw, 50 on average)
        pairs = _physical_draws(runs, seed)
        draws = [drawn for _, drawn in pairs]
        items = [sc for sc, _ in pairs]
    jobs = [(c, kind, d, duration) for c in controllers for d in items]
    if workers is None:
        workers = min(2, os.cpu_count() or 1)
    t0 = time.perf_counter()
    if workers > 1 and len(jobs) > 1:
        method = 'fork' if 'fork' in multiprocessing.get_all_start_methods() else 'spawn'
        with multiprocessing.get_context(method).Pool(workers, _worker_init) as pool:
            # one job at a time: a run takes about 0.3 s, so the dispatch is negligible,
            # and no worker waits at the end while the other finishes a chunk
            res = pool.map(_mc_one, jobs, chunksize=1)
    else:
        res = [_mc_one(j) for j in jobs]
    wall = time.perf_counter() - t0
    out = {'scenario': MC_SCENARIO, 'kind': kind, 'runs': int(runs), 'seed': int(seed),
           'workers': int(workers), 'wall_time': wall, 'fail_rms': MC_FAIL_RMS,
           'draws': ([{'theta_true': t, 'theta0': e} for t, e in draws] if kind == 'theta'
                     else draws), 'controllers': {}}
    n = len(items)
    for i, c in enumerate(controllers):
        part = res[i * n:(i + 1) * n]
        rms = [r for r, _ in part]
        fin = np.array([r for r in rms if math.isfinite(r)])
        fails = [j for j, r in enumerate(rms) if not math.isfinite(r) or r > MC_FAIL_RMS]
        out['controllers'][c] = {
            'rms': rms, 'failures': len(fails), 'failed_runs': fails,
            'errors': sorted({e for _, e in part if e}),
            'median': float(np.median(fin)) if fin.size else None,
            'p90': float(np.percentile(fin, 90)) if fin.size else None,
            'max': float(np.max(fin)) if fin.size else None}
        if log:
            st = out['controllers'][c]
            log(f'monte-carlo ({kind}) {c}: {len(fails)} failures of {runs}, median '
                f'{mm(st["median"])} mm, max {mm(st["max"])} mm')
    return out
