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
``kobuki_mrac bench``: tracking, robustness, compute, latency and speed benchmarks.

Sections (``--sections``, all by default):

- ``tracking``: every ``kobuki-*`` scenario and ``paper-circle`` with the controllers
  kinematic only, fixed model-following, MRAC (ours), MRAC behind the DFL kinematic law and the
  adaptive dynamic compensator of Martins et al. 2008 (:mod:`kobuki_mrac.core.martins`), all on
  the same 50 Hz loop; RMS, maximum, IAE of the position error, control energy and the ratio to
  the floor (the tangent law on a base that follows its command at once).
- ``montecarlo``: ``kobuki-eight`` with random plants (theta1, theta2, theta4, theta6 of
  ``kobuki_nominal`` times U(0.5, 1.5); theta3, theta5 in U(-0.02, 0.02)) and random initial
  estimates (each positive parameter of the drawn plant times U(0.5, 1.5), theta3 = theta5 = 0:
  the estimate error is relative to the truth), drawn from ``numpy.random.default_rng(seed)``;
  RMS distribution and failures (non-finite, a simulation error, or RMS > 10 cm).
- ``compute``: one control step of the core, ``KinematicController.update`` plus
  ``MracCompensator.update`` (the RLS inside), timed with ``time.perf_counter_ns`` in the
  closed loop of ``kobuki-eight``.
- ``latency``: odometry -> ``cmd_vel`` through the ``kinematic_controller`` and
  ``mrac_compensator`` executables (separate processes), against two bare relay processes
  (Odometry -> TwistStamped -> Twist, same QoS) measured interleaved in the same run.
- ``speed``: lockstep real-time factor of the node chain (:mod:`kobuki_mrac.nodes.chain`) and
  of the offline simulator.

Every target is printed PASS or MISS; a MISS says why and, for a speed target, where the time
goes (a cProfile summary). ``--out DIR`` gets ``bench.json``, ``bench.md`` and PNG figures,
written atomically. Every controller runs through :func:`kobuki_mrac.core.sim.simulate`.
"""

import argparse
import cProfile
import dataclasses
import datetime
import math
import multiprocessing
import os
import platform
import pstats
import signal
import subprocess
import sys
import time

import numpy as np

from kobuki_mrac.app.simulation import simulate_supervised
from kobuki_mrac.core.martins import MartinsCompensator
from kobuki_mrac.core.metrics import tracking_metrics
from kobuki_mrac.core.model import KobukiLimits, Theta, theta_set
from kobuki_mrac.core.mrac import MracCompensator
from kobuki_mrac.core.rls import theta_to_arx
from kobuki_mrac.core.scenarios import (draw_physical, get_scenario, robustness_family,
                                        scenario_names)
from kobuki_mrac.core.sim import (excite_open_loop, make_base, make_kinematic, SimConfig,
                                  simulate)
from kobuki_mrac.core.wheels import floor as wheel_floor
from kobuki_mrac.core.wheels import Payload, step_response as wheel_step_response
from kobuki_mrac.core.wheels import WheelBase, WheelPlant
from kobuki_mrac.tools.common import output_dir, UserError, write_json

__all__ = ['CONTROLLERS', 'MC_CONTROLLERS', 'SECTIONS', 'main', 'machine_info',
           'simulate_controller', 'tracking_scenarios', 'run_tracking',
           'draw_montecarlo', 'run_montecarlo', 'run_compute', 'run_latency', 'run_speed',
           'evaluate_targets', 'markdown_report', 'tracking_markdown', 'run_robustness',
           'run_identification', 'recovery_time', 'free_run_r2']

#: controllers of the tracking section: key -> label
CONTROLLERS = {
    'kinematic': 'kinematic only',
    'fixed': 'fixed model-following',
    'mrac': 'MRAC (ours)',
    'mrac_dfl': 'MRAC + DFL law',
    'martins': 'Martins et al. 2008',
}
#: what the MRAC must beat on every kobuki-* scenario (mrac_dfl is ours, not a baseline)
BASELINES = ('kinematic', 'fixed', 'martins')
MC_CONTROLLERS = ('kinematic', 'fixed', 'mrac', 'martins')
SECTIONS = ('tracking', 'robustness', 'montecarlo', 'identification', 'velocity', 'compute',
            'latency', 'speed')

#: the targets of issue 5
TARGETS = {
    'floor_ratio_eight': 1.5,
    'mc_failures': 0,
    'step_median_us': 100.0,
    'latency_ratio': 1.3,
    'lockstep_rtf': 10.0,
    'offline_rtf': 500.0,
}
MC_SCENARIO = 'kobuki-eight'
MC_FAIL_RMS = 0.10  # m
#: a fault scenario has recovered when the odometry position error stays below this [m]
RECOVERY_ERROR = 0.02
#: the wheel plant's targets: recovery after a fault [s], command variation over that of the
#: kinematic-only command, payload ratios, identification, speed
RECOVERY_MAX = 5.0
TV_RATIO_MAX = 3.0
PAYLOAD_VS_FIXED = 0.7
PAYLOAD_VS_KINEMATIC = 0.5
HELD_OUT_R2_MIN = 0.95
WHEELS_OFFLINE_RTF = 200.0
LOCKSTEP_RTF_WHEELS = 20.0
MC_WALL_MAX = 60.0
#: below this both RMS values are numerically zero [m]
_ZERO = 1e-6
_PERIOD_US = 20000.0


# ------------------------------------------------------------------ machine


def machine_info():
    """
    Describe the machine the numbers were measured on.

    Returns
    -------
    dict
        Platform, CPU model (``/proc/cpuinfo``), CPU count, load average, Python, numpy and
        scipy versions, time of the run.

    """
    import scipy
    cpu = platform.processor() or 'unknown'
    try:
        with open('/proc/cpuinfo') as f:
            for line in f:
                if line.startswith('model name'):
                    cpu = line.split(':', 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        load = [round(x, 2) for x in os.getloadavg()]
    except OSError:
        load = None
    return {'platform': platform.platform(), 'cpu': cpu, 'cpu_count': os.cpu_count(),
            'load_average': load, 'python': platform.python_version(),
            'numpy': np.__version__, 'scipy': scipy.__version__,
            'date': datetime.datetime.now().isoformat(timespec='seconds')}


# ------------------------------------------------------------------ simulation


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
        A key of :data:`CONTROLLERS`, or ``floor`` (tangent law, perfect base).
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
    if controller in ('kinematic', 'fixed', 'martins'):
        return simulate(scenario, SimConfig(controller=controller, duration=duration,
                                            seed=seed, plant=plant))
    raise ValueError(f'unknown controller {controller!r}; known: '
                     f'{", ".join(list(CONTROLLERS) + ["floor"])}')


# ------------------------------------------------------------------ 1. tracking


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


def _tv(x, t):
    """Total variation per second of a sampled signal."""
    return float(np.sum(np.abs(np.diff(x))) / (t[-1] - t[0])) if len(t) > 1 else 0.0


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


def _row_metrics(trace, window, limits=None):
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
            'finite': bool(np.all(np.isfinite(trace.data[:, :17]))), 'within_limits': within}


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
        Keys of :data:`CONTROLLERS` (default all).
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
                floor = _row_metrics(simulate_controller(sc, 'floor', seed), sc.window)
            row = {'scenario': name, 'plant': plant, 'window': list(sc.window),
                   'floor': floor, 'controllers': {}}
            for ctl in controllers or CONTROLLERS:
                tr = simulate_controller(sc, ctl, seed, plant=plant)
                m = _row_metrics(tr, sc.window, sc.limits)
                m['ratio_floor'] = m['rms'] / floor['rms_true'] \
                    if floor['rms_true'] > _ZERO else None
                if sc.fault is not None:
                    m['recovery'] = recovery_time(tr, sc.fault[1])
                row['controllers'][ctl] = m
            row['wall_time'] = time.perf_counter() - t0
            rows.append(row)
            if log:
                log(f'tracking {name} ({plant}): ' + ', '.join(
                    f'{k} {v["rms"] * 1e3:.2f} mm' for k, v in row['controllers'].items()))
    return rows


# ------------------------------------------------------------------ 2. robustness family


def run_robustness(seed=0, log=None, duration=None):
    """
    Run the MRAC and the kinematic-only loop over :func:`robustness_family`.

    Parameters
    ----------
    seed : int
        Seed of the sensing noise.
    log : callable, optional
        Progress messages.
    duration : float, optional
        Override of the scenario duration [s] (tests).

    Returns
    -------
    list of dict
        Per member: ``member``, ``kinematic`` and ``mrac`` row metrics (odometry RMS, command
        variation, ...), ``tv_ratio`` (v, w: MRAC over kinematic), ``ok`` (no chatter: both
        ratios <= :data:`TV_RATIO_MAX`, and RMS <= kinematic).

    """
    out = []
    for label, sc in robustness_family():
        window = sc.window if duration is None else (min(sc.window[0], duration / 3.0),
                                                     duration)
        kin = _row_metrics(simulate_controller(sc, 'kinematic', seed, duration), window,
                           sc.limits)
        ours = _row_metrics(simulate_controller(sc, 'mrac', seed, duration), window, sc.limits)
        ratio = (ours['tv_v'] / max(kin['tv_v'], 1e-9), ours['tv_w'] / max(kin['tv_w'], 1e-9))
        ok = ours['rms'] <= kin['rms'] and max(ratio) <= TV_RATIO_MAX and ours['finite'] \
            and ours['within_limits']
        out.append({'member': label, 'kinematic': kin, 'mrac': ours, 'tv_ratio': list(ratio),
                    'ok': bool(ok)})
        if log:
            log(f'robustness {label}: MRAC {ours["rms"] * 1e3:.2f} mm vs kinematic '
                f'{kin["rms"] * 1e3:.2f} mm, command variation {ratio[0]:.2f} x / '
                f'{ratio[1]:.2f} x, fallbacks {ours["fallbacks"]}')
    return out


# ------------------------------------------------------------------ 3. Monte-Carlo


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
    rng = np.random.default_rng(seed)
    return [draw_physical(rng)[1] for _ in range(int(runs))]


def _mc_one(job):
    """Run one Monte-Carlo case -> (odometry RMS [m] or inf, error text or None)."""
    controller, kind, draw, seed, duration = job
    if kind == 'theta':
        true, est = draw
        sc = dataclasses.replace(get_scenario(MC_SCENARIO), theta_true=Theta.from_array(true),
                                 theta0=Theta.from_array(est), plant='theta')
    else:
        rng = np.random.default_rng(seed)
        for _ in range(draw):
            draw_physical(rng)
        sc = draw_physical(rng)[0]
    try:
        tr = simulate_controller(sc, controller, duration=duration)
        window = (min(sc.window[0], tr['t'][-1] / 3.0), min(sc.window[1], tr['t'][-1]))
        m = _row_metrics(tr, window, sc.limits)
        rms = m['rms'] if (m['finite'] and m['within_limits']) else math.inf
    except (ArithmeticError, ValueError) as exc:  # a plant that blew up (math domain, ...)
        return math.inf, f'{type(exc).__name__}: {exc}'
    return (float(rms) if math.isfinite(rms) else math.inf), None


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
        Controllers (keys of :data:`CONTROLLERS`).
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
        draws = draw_montecarlo_physical(runs, seed)
        items = list(range(len(draws)))
    jobs = [(c, kind, d, seed, duration) for c in controllers for d in items]
    if workers is None:
        workers = min(2, os.cpu_count() or 1)
    t0 = time.perf_counter()
    if workers > 1 and len(jobs) > 1:
        method = 'fork' if 'fork' in multiprocessing.get_all_start_methods() else 'spawn'
        with multiprocessing.get_context(method).Pool(workers) as pool:
            res = pool.map(_mc_one, jobs, chunksize=max(1, len(jobs) // (8 * workers)))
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
                f'{_mm(st["median"])} mm, max {_mm(st["max"])} mm')
    return out


# ------------------------------------------------------------------ identification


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
    for flr in ('hard', 'carpet'):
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


# ------------------------------------------------------------------ 3. compute


def _step_loop(steps, comp_factory):
    sc = get_scenario('kobuki-eight')
    dt = sc.dt
    traj = sc.trajectory()
    s0 = sc.start_state()
    base = make_base(sc)
    base.reset(s0)
    kin = make_kinematic('tangent', sc.limits, dt)
    comp = comp_factory(sc)
    comp.reset((s0[3], s0[4]))
    refs = [traj.sample(k * dt) for k in range(steps)]
    ns = np.empty(steps, dtype=np.int64)
    clock = time.perf_counter_ns
    for k in range(steps):
        t = k * dt
        m = base.measure()
        q = (m[1], m[2], m[3])
        x = (m[4], m[5])
        t0 = clock()
        ko = kin.update(t, q, refs[k], x)
        out = comp.update(t, x, (ko.v_c, ko.w_c))
        ns[k] = clock() - t0
        base.command(t, out.v_cmd, out.w_cmd)
        base.step(dt)
    return ns


def _mrac_factory(sc):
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
    _step_loop(min(steps, 200), _mrac_factory)  # warm up (imports, caches)
    out = {'steps': steps, 'period_us': _PERIOD_US,
           'mrac': _stats_us(_step_loop(steps, _mrac_factory)),
           'martins': _stats_us(_step_loop(steps, _martins_factory))}
    out['median_share'] = out['mrac']['median_us'] / _PERIOD_US
    return out


# ------------------------------------------------------------------ 4. latency


def _relay_node_class(kind):
    from geometry_msgs.msg import Twist, TwistStamped
    from nav_msgs.msg import Odometry
    from rclpy.node import Node

    from kobuki_mrac.nodes import qos

    class OdomRelay(Node):
        """Bare relay ``odom`` (Odometry) -> ``kinematic/cmd_vel`` (TwistStamped)."""

        def __init__(self, **kwargs):
            super().__init__(kwargs.pop('node_name', 'bench_odom_relay'), **kwargs)
            self._pub = self.create_publisher(TwistStamped, 'kinematic/cmd_vel',
                                              qos.qos_for(qos.COMMAND))
            self.create_subscription(Odometry, 'odom', self._cb, qos.qos_for(qos.ODOMETRY))

        def _cb(self, msg):
            out = TwistStamped()
            out.header = msg.header
            out.twist = msg.twist.twist
            self._pub.publish(out)

    class CommandRelay(Node):
        """Bare relay ``kinematic/cmd_vel`` (TwistStamped) -> ``cmd_vel`` (Twist)."""

        def __init__(self, **kwargs):
            super().__init__(kwargs.pop('node_name', 'bench_command_relay'), **kwargs)
            self._pub = self.create_publisher(Twist, 'cmd_vel', qos.qos_for(qos.COMMAND))
            self.create_subscription(TwistStamped, 'kinematic/cmd_vel', self._cb,
                                     qos.qos_for(qos.COMMAND))

        def _cb(self, msg):
            self._pub.publish(msg.twist)

    return {'odom': OdomRelay, 'command': CommandRelay}[kind]


def _run_node(cls, profile_path=None):
    """
    Spin one node until SIGINT or SIGTERM (optionally under cProfile, dumped at the end).

    Like :func:`kobuki_mrac.nodes.runner.run`, but the executor wakes up every 0.1 s, so a
    node without timers (a bare relay) still sees the signal.
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    def interrupt(signum, frame):
        raise KeyboardInterrupt
    rclpy.init(args=sys.argv, signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, interrupt)
    signal.signal(signal.SIGTERM, interrupt)
    node = executor = prof = None
    try:
        node = cls()
        if os.environ.get('KOBUKI_MRAC_RELAY_EXECUTOR') == 'events':
            from kobuki_mrac.nodes.runner import make_executor
            executor = make_executor()  # the nodes' own executor, for a like-for-like ratio
        else:
            executor = SingleThreadedExecutor()  # what a bare rclpy relay spins on
        executor.add_node(node)
        if profile_path:
            prof = cProfile.Profile()
            prof.enable()
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if prof is not None:
            prof.disable()
            prof.dump_stats(profile_path)
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


def _relay_main(argv):
    """Run a bare relay node: ``python -m kobuki_mrac.bench --relay odom|command``."""
    kind = argv[1] if len(argv) > 1 else ''
    if kind not in ('odom', 'command'):
        print('usage: python -m kobuki_mrac.bench --relay odom|command [--ros-args ...]',
              file=sys.stderr)
        return 2
    return _run_node(_relay_node_class(kind))


def _node_class(target):
    """Return the node class of ``relay:odom``, ``relay:command`` or a node module name."""
    import importlib

    from rclpy.node import Node
    if target.startswith('relay:'):
        return _relay_node_class(target.split(':', 1)[1])
    mod = importlib.import_module(target)
    for name in getattr(mod, '__all__', ()):
        obj = getattr(mod, name, None)
        if isinstance(obj, type) and issubclass(obj, Node):
            return obj
    raise ValueError(f'no node class in {target}')


def _profiled_node_main(argv):
    """
    Run one node under cProfile from the first spin to the interrupt, then dump the stats.

    ``python -m kobuki_mrac.bench --profile-node TARGET OUTFILE [--ros-args ...]`` with
    ``TARGET`` a node module (``kobuki_mrac.nodes.mrac_compensator``) or ``relay:odom`` /
    ``relay:command``. Start-up (imports, node construction) is not profiled.
    """
    return _run_node(_node_class(argv[1]), argv[2])


def _is_wait(filename, name):
    # rclpy 7: '<built-in method rclpy._rclpy_pybind11.wait>' (older: WaitSet.wait)
    return filename == '~' and 'rclpy' in name and (
        name.endswith('.wait>') or 'WaitSet.wait' in name)


def _process_profile(path, messages):
    """
    Summarize a node process's profile: busy time per message and its areas.

    Own time of the wait-set ``wait`` (the executor blocking for the next message) is idle
    time, not cost; everything else is busy.
    """
    st = pstats.Stats(path)
    idle = busy = 0.0
    areas = {}
    for (fn, _, name), v in st.stats.items():
        if _is_wait(fn, name):
            idle += v[2]
            continue
        busy += v[2]
        a = _area(fn, name)
        areas[a] = areas.get(a, 0.0) + v[2]
    rows = sorted(((k, v) for k, v in st.stats.items() if not _is_wait(k[0], k[2])),
                  key=lambda kv: kv[1][2], reverse=True)[:6]
    return {'busy_s': busy, 'idle_s': idle,
            'busy_us_per_message': busy / messages * 1e6 if messages else None,
            'by_area': [{'area': a, 'tottime_s': float(t), 'share': float(t / (busy or 1.0))}
                        for a, t in sorted(areas.items(), key=lambda kv: -kv[1])],
            'top': [{'function': f'{os.path.basename(fn)}:{line}({name})', 'calls': int(v[1]),
                     'tottime_s': float(v[2]), 'share': float(v[2] / (busy or 1.0))}
                    for (fn, line, name), v in rows]}


def _default_domain_id():
    env = os.environ.get('KOBUKI_MRAC_BENCH_DOMAIN_ID')
    if env:
        return int(env)
    # 1..101 (the ids whose DDS ports stay below Linux's ephemeral range), never 0 (the
    # default); shifted from the test suite's pid % 101 + 1
    return 1 + (os.getpid() + 50) % 101


def _start(cmd, env):
    return subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            start_new_session=True)


def _stop(procs, timeout=5.0):
    """Stop processes started here: SIGINT (clean shutdown), then SIGKILL."""
    for p in procs:
        if p.poll() is None:
            try:
                p.send_signal(signal.SIGINT)
            except OSError:
                pass
    deadline = time.monotonic() + timeout
    for p in procs:
        try:
            p.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def _percentiles_ms(ns):
    if len(ns) == 0:
        return {'n': 0, 'median_ms': None, 'p90_ms': None, 'mean_ms': None, 'max_ms': None}
    ms = np.asarray(ns, dtype=float) / 1e6
    return {'n': int(ms.size), 'median_ms': float(np.median(ms)),
            'p90_ms': float(np.percentile(ms, 90)), 'mean_ms': float(np.mean(ms)),
            'max_ms': float(np.max(ms))}


def run_latency(seconds=30.0, domain_id=None, rate=50.0, warmup=1.0, timeout=0.5,
                connect_timeout=60.0, profile_dir=None, log=None):
    """
    Measure odometry -> ``cmd_vel`` through the node executables and through bare relays.

    Four processes on their own ROS_DOMAIN_ID: ``kinematic_controller`` and
    ``mrac_compensator`` in namespace ``/bench_chain``, the two relays in ``/bench_relay``.
    This process drives both at ``rate``: each period it publishes one ``odom`` to one
    namespace, waits for the one ``cmd_vel`` that answers it, then does the same for the
    other (the order alternates). The chain is closed over a ``KobukiBase`` on ``kobuki-eight``
    (the reference samples are published ``0.2 s`` ahead on ``trajectory/reference``), so the
    controllers see a realistic run. The latency is from just before ``publish`` to the
    ``cmd_vel`` callback (``time.perf_counter_ns``).

    Parameters
    ----------
    seconds : float
        Measured time (after ``warmup``).
    domain_id : int, optional
        ROS_DOMAIN_ID (default derived from the pid, or ``KOBUKI_MRAC_BENCH_DOMAIN_ID``).
    rate : float
        Odometry rate [Hz].
    warmup : float
        Seconds not counted at the start.
    timeout : float
        An answer later than this [s] counts as lost.
    connect_timeout : float
        Wall-clock limit for discovery [s].
    profile_dir : str, optional
        Run every process under cProfile (:func:`_profiled_node_main`) and summarize the
        profiles (``processes``); the latencies of such a run are inflated by the profiler.
    log : callable, optional
        Progress messages.

    Returns
    -------
    dict
        ``chain`` and ``relay``: ``n``, ``median_ms``, ``p90_ms``, ``mean_ms``, ``max_ms``,
        ``lost``; ``ratio`` (median chain / median relay), ``samples_ms`` of both.

    """
    import rclpy
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    from kobuki_mrac.nodes import qos
    from kobuki_mrac.nodes.convert import odometry_message, reference_message

    domain = _default_domain_id() if domain_id is None else int(domain_id)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONUNBUFFERED='1')
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    py = sys.executable
    chain_ns, relay_ns = '/bench_chain', '/bench_relay'
    targets = (('kinematic_controller', 'kobuki_mrac.nodes.kinematic_controller', chain_ns,
                ['-p', 'scenario:=kobuki-eight']),
               ('mrac_compensator', 'kobuki_mrac.nodes.mrac_compensator', chain_ns,
                ['-p', 'scenario:=kobuki-eight']),
               ('relay_odom', 'relay:odom', relay_ns, []),
               ('relay_command', 'relay:command', relay_ns, []))
    cmds, prof_files = [], {}
    for name, target, ns, extra in targets:
        ros = ['--ros-args', '-r', f'__ns:={ns}'] + extra
        if profile_dir is not None:
            prof_files[name] = os.path.join(profile_dir, f'{name}.prof')
            cmds.append([py, '-m', 'kobuki_mrac.bench', '--profile-node', target,
                         prof_files[name]] + ros)
        elif target.startswith('relay:'):
            cmds.append([py, '-m', 'kobuki_mrac.bench', '--relay', target[6:]] + ros)
        else:
            cmds.append([py, '-m', target] + ros)
    procs = []
    ctx = Context()
    node = executor = None
    try:
        for c in cmds:
            procs.append(_start(c, env))
        rclpy.init(context=ctx, domain_id=domain)
        node = rclpy.create_node('bench_latency_driver', context=ctx)
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(node)
        rx = {'chain': [], 'relay': []}

        def on_cmd(key):
            def cb(msg):
                rx[key].append((time.perf_counter_ns(), msg.linear.x, msg.angular.z))
            return cb
        pubs = {
            'chain': node.create_publisher(Odometry, f'{chain_ns}/odom',
                                           qos.qos_for(qos.ODOMETRY)),
            'relay': node.create_publisher(Odometry, f'{relay_ns}/odom',
                                           qos.qos_for(qos.ODOMETRY)),
        }
        ref_pub = node.create_publisher(Odometry, f'{chain_ns}/trajectory/reference',
                                        qos.qos_for(qos.REFERENCE))
        subs = {key: node.create_subscription(Twist, f'{ns}/cmd_vel', on_cmd(key),
                                              qos.qos_for(qos.COMMAND))
                for key, ns in (('chain', chain_ns), ('relay', relay_ns))}
        # discovery: every publisher sees its subscribers, every cmd_vel has its publisher
        deadline = time.monotonic() + connect_timeout
        while not (pubs['chain'].get_subscription_count() >= 2
                   and pubs['relay'].get_subscription_count() >= 1
                   and ref_pub.get_subscription_count() >= 1
                   and subs['chain'].get_publisher_count() >= 1
                   and subs['relay'].get_publisher_count() >= 1):
            dead = [p for p in procs if p.poll() is not None]
            if dead:
                err = dead[0].stderr.read().decode(errors='replace').strip().splitlines()
                raise RuntimeError(f'{" ".join(dead[0].args[:3])} exited with '
                                   f'{dead[0].returncode}: {err[-1] if err else "no output"}')
            if time.monotonic() > deadline:
                raise RuntimeError(f'latency nodes not connected within {connect_timeout} s')
            executor.spin_once(timeout_sec=0.05)
        time.sleep(0.5)  # let the remaining endpoint matches settle
        executor.spin_once(timeout_sec=0.0)

        sc = get_scenario('kobuki-eight')
        dt = 1.0 / rate
        traj = sc.trajectory()
        s0 = sc.start_state()
        base = make_base(sc)
        base.reset(s0)
        preview = max(1, int(round(0.2 / dt)))
        t0_ns = node.get_clock().now().nanoseconds
        period_ns = int(round(dt * 1e9))
        next_ref = 0
        lat = {'chain': [], 'relay': []}
        lost = {'chain': 0, 'relay': 0}
        n_warm = int(round(warmup * rate))
        n_total = n_warm + int(round(seconds * rate))
        wall0 = time.perf_counter()

        def measure(key, msg):
            before = len(rx[key])
            t_pub = time.perf_counter_ns()
            pubs[key].publish(msg)
            limit = t_pub + int(timeout * 1e9)
            while len(rx[key]) == before:
                left = (limit - time.perf_counter_ns()) / 1e9
                if left <= 0.0:
                    return None
                executor.spin_once(timeout_sec=left)
            t_rx, v, w = rx[key][before]
            return t_rx - t_pub, v, w

        for k in range(n_total):
            stamp = t0_ns + k * period_ns
            while next_ref <= k + preview:
                r = traj.sample(next_ref * dt)
                ref_pub.publish(reference_message(t0_ns + next_ref * period_ns, 'odom', r))
                next_ref += 1
            m = base.measure()
            odom = odometry_message(stamp, 'odom', 'base_footprint', m.x, m.y, m.yaw, m.v, m.w)
            for key in (('chain', 'relay') if k % 2 == 0 else ('relay', 'chain')):
                got = measure(key, odom)
                if got is None:
                    lost[key] += int(k >= n_warm)
                    # a late answer must not be taken for the next one: drain, then go on
                    drain = time.monotonic() + timeout
                    while time.monotonic() < drain:
                        executor.spin_once(timeout_sec=0.01)
                    continue
                if k >= n_warm:
                    lat[key].append(got[0])
                if key == 'chain':
                    base.command(k * dt, got[1], got[2])
            base.step(dt)
            wait = wall0 + (k + 1) * dt - time.perf_counter()  # pace at `rate`
            if wait > 0.0:
                time.sleep(wait)
        for key in rx:
            del rx[key][:]
    finally:
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=ctx)
        _stop(procs)
    out = {'domain_id': domain, 'rate_hz': rate, 'seconds': seconds, 'warmup': warmup,
           'timeout': timeout}
    if profile_dir is not None:
        out['processes'] = {}
        for name, path in prof_files.items():
            try:
                out['processes'][name] = _process_profile(path, n_total)
            except (OSError, TypeError, EOFError) as exc:
                out['processes'][name] = {'error': f'no profile ({exc})'}
    for key in ('chain', 'relay'):
        out[key] = dict(_percentiles_ms(lat[key]), lost=lost[key])
        out[key + '_samples_ms'] = [x / 1e6 for x in lat[key]]
    c, r = out['chain']['median_ms'], out['relay']['median_ms']
    out['ratio'] = c / r if c is not None and r else None
    c90, r90 = out['chain']['p90_ms'], out['relay']['p90_ms']
    out['ratio_p90'] = c90 / r90 if c90 is not None and r90 else None
    if log:
        log(f'latency: chain median {_fmt(c, 3)} ms, relay median {_fmt(r, 3)} ms, ratio '
            f'{_fmt(out["ratio"], 2)}')
    return out


# ------------------------------------------------------------------ 5. speed


_AREAS = (
    ('kobuki_mrac core', ('/kobuki_mrac/core/',)),
    ('kobuki_mrac nodes', ('/kobuki_mrac/nodes/', '/kobuki_mrac/bench.py')),
    ('message classes (Python)', ('_msgs/', '/builtin_interfaces/', '/rosgraph_msgs/')),
    ('rclpy (Python: executor, callbacks, publish)', ('/rclpy/',)),
    ('rclpy C extension (wait, take, publish)', ('rclpy',)),
    ('stdlib (contextlib, threading, ...)', ('/lib/python3',)),
)


def _area(filename, name):
    key = filename if filename != '~' else name
    for label, needles in _AREAS:
        if any(n in key for n in needles):
            return label
    return 'other'


def _profile_top(func, n=8):
    """
    Run ``func`` under cProfile.

    Returns
    -------
    dict
        ``top``: the ``n`` functions with the most own time; ``by_area``: own time summed by
        area (core, nodes, message classes, rclpy Python, rclpy C, stdlib, other).

    """
    prof = cProfile.Profile()
    prof.enable()
    try:
        func()
    finally:
        prof.disable()
    st = pstats.Stats(prof)
    total = sum(v[2] for v in st.stats.values()) or 1.0
    rows = sorted(st.stats.items(), key=lambda kv: kv[1][2], reverse=True)[:n]
    areas = {}
    for (fn, _, name), v in st.stats.items():
        a = _area(fn, name)
        areas[a] = areas.get(a, 0.0) + v[2]
    return {'total_s': float(total),
            'by_area': [{'area': a, 'tottime_s': float(t), 'share': float(t / total)}
                        for a, t in sorted(areas.items(), key=lambda kv: -kv[1])],
            'top': [{'function': f'{os.path.basename(fn)}:{line}({name})', 'calls': int(v[1]),
                     'tottime_s': float(v[2]), 'share': float(v[2] / total)}
                    for (fn, line, name), v in rows]}


def _latency_breakdown(domain, n=500):
    """
    Time the callbacks of the two nodes and of the relays in this process (no middleware hop).

    The node callbacks are called directly with the messages the latency run sends: the
    kinematic controller's odometry callback (core law and two publishes), the compensator's
    odometry and ``u_c`` callbacks (core MRAC step and five publishes), the relays' callbacks.

    Returns
    -------
    dict
        ``callbacks_us`` (median per callback), ``chain_us`` and ``relay_us`` (sums on the path
        odom -> cmd_vel), ``profile`` (:func:`_profile_top` of the node callbacks).

    """
    import rclpy
    from rclpy.context import Context

    from kobuki_mrac.nodes.convert import (odometry_message, reference_message,
                                           twist_stamped_message)
    from kobuki_mrac.nodes.kinematic_controller import KinematicControllerNode
    from kobuki_mrac.nodes.mrac_compensator import MracCompensatorNode
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    nodes = []
    try:
        kw = {'context': ctx, 'namespace': '/bench_breakdown'}
        kin = KinematicControllerNode(**kw)
        nodes.append(kin)
        comp = MracCompensatorNode(**kw)
        nodes.append(comp)
        r_odom = _relay_node_class('odom')(**kw)
        nodes.append(r_odom)
        r_cmd = _relay_node_class('command')(**kw)
        nodes.append(r_cmd)
        traj = get_scenario('kobuki-eight').trajectory()
        period = 20_000_000
        t0 = 1_000_000_000_000
        for j in range(12):  # the preview before the first odometry
            kin._on_reference(reference_message(t0 + j * period, 'odom', traj.sample(j * 0.02)))
        clock = time.perf_counter_ns
        names = ('kinematic_controller odom', 'mrac_compensator odom',
                 'mrac_compensator u_c', 'relay odom -> TwistStamped',
                 'relay TwistStamped -> Twist', 'kinematic_controller reference (off the path)')
        ns = {k: [] for k in names}
        msgs = []  # built beforehand: the sender's work is not the nodes'
        for k in range(2 * n):
            stamp = t0 + k * period
            r = traj.sample(k * 0.02)
            msgs.append((stamp, reference_message(stamp + 12 * period, 'odom',
                                                  traj.sample((k + 12) * 0.02)),
                         odometry_message(stamp, 'odom', 'base_footprint', r.x, r.y, r.yaw,
                                          r.v, r.w)))

        def loop(first, count, record):
            for stamp, ref, odom in msgs[first:first + count]:  # stamps only move forward
                z = clock()
                kin._on_reference(ref)
                a = clock()
                kin._on_odom(odom)
                b = clock()
                comp._on_odom(odom)
                c = clock()
                out = kin.last_output
                uc = twist_stamped_message(stamp, 'base_footprint', out.v_c, out.w_c)
                d = clock()
                comp._on_command(uc)
                e = clock()
                r_odom._cb(odom)
                f = clock()
                r_cmd._cb(uc)
                g = clock()
                if record:
                    for key, dt_ns in zip(names, (b - a, c - b, e - d, f - e, g - f, a - z)):
                        ns[key].append(dt_ns)
        loop(0, n, True)
        med = {k: float(np.median(v)) / 1e3 for k, v in ns.items()}
        prof = _profile_top(lambda: loop(n, n, False))
    finally:
        for nd in nodes:
            nd.destroy_node()
        rclpy.try_shutdown(context=ctx)
    return {'n': n, 'callbacks_us': med, 'chain_us': sum(med[k] for k in names[:3]),
            'relay_us': sum(med[k] for k in names[3:5]), 'profile': prof}


def _lockstep(duration, domain):
    import rclpy
    from rclpy.context import Context

    from kobuki_mrac.nodes.chain import build_chain, run_chain
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    try:
        chain = build_chain('kobuki-eight', controller='mrac', seed=0, lockstep=True,
                            context=ctx)
        try:
            tr = run_chain(chain, duration)
        finally:
            chain.destroy()
    finally:
        rclpy.try_shutdown(context=ctx)
    return tr


def run_speed(lockstep_duration=60.0, offline_repeats=3, domain_id=None, lockstep=True,
              log=None):
    """
    Measure the real-time factors of the lockstep node chain and of the offline simulator.

    Parameters
    ----------
    lockstep_duration : float
        Simulated seconds of the lockstep run (``kobuki-eight``, mrac).
    offline_repeats : int
        Offline runs of ``kobuki-eight`` with mrac (60 s simulated); the median counts.
    domain_id : int, optional
        ROS_DOMAIN_ID of the lockstep chain.
    lockstep : bool
        Measure the lockstep chain at all.
    log : callable, optional
        Progress messages.

    Returns
    -------
    dict
        ``lockstep``: ``real_time_factor``, ``wall_time``, ``duration``, ``rows``,
        ``lockstep_timeouts``, ``rms_position`` (or ``available: False`` and the reason);
        ``offline``: ``real_time_factor`` (median), ``wall_times``, ``duration``.

    """
    out = {'offline': {}}
    sc = get_scenario('kobuki-eight')
    for plant in ('wheels', 'theta'):
        walls = []
        for _ in range(max(1, int(offline_repeats))):
            t0 = time.perf_counter()
            simulate_supervised(sc, SimConfig(controller='mrac', plant=plant))
            walls.append(time.perf_counter() - t0)
        wall = float(np.median(walls))
        out['offline'][plant] = {'duration': sc.duration, 'wall_times': walls,
                                 'wall_time': wall, 'real_time_factor': sc.duration / wall}
        if log:
            log(f'offline simulator ({plant} plant): {sc.duration / wall:.0f} x real time')
    if not lockstep:
        out['lockstep'] = {'available': False, 'reason': 'not requested'}
        return out
    try:
        import kobuki_mrac.nodes.chain  # noqa: F401
    except ImportError as exc:
        out['lockstep'] = {'available': False, 'reason': f'not available ({exc})'}
        return out
    domain = _default_domain_id() if domain_id is None else int(domain_id)
    tr = _lockstep(lockstep_duration, domain)
    m = tr.meta
    window = (min(sc.window[0], lockstep_duration / 3.0), lockstep_duration)
    out['lockstep'] = {'available': True, 'duration': lockstep_duration,
                       'real_time_factor': m.get('real_time_factor'),
                       'wall_time': m.get('wall_time'), 'rows': len(tr),
                       'lockstep_timeouts': m.get('lockstep_timeouts'),
                       'rms_position': tracking_metrics(tr, window)['rms_position']}
    if log:
        log(f'lockstep chain: {_fmt(m.get("real_time_factor"), 1)} x real time')
    return out


# ------------------------------------------------------------------ targets


def _mm(x, digits=3):
    return 'n/a' if x is None or not math.isfinite(x) else f'{x * 1e3:.{digits}f}'


def _fmt(x, digits=3):
    return 'n/a' if x is None or not math.isfinite(x) else f'{x:.{digits}f}'


def _target(name, value, target, ok, note=''):
    return {'target': name, 'value': value, 'goal': target,
            'status': 'n/a' if ok is None else ('PASS' if ok else 'MISS'), 'note': note}


def _martins_note(row):
    """Explain, from the row's numbers, why Martins et al. beat the MRAC on a scenario."""
    ctl = row['controllers']
    mv, mw = ctl['mrac']['rms_velocity_error']
    bv, bw = ctl['martins']['rms_velocity_error']
    text = (f'RMS of u_c - x: Martins {bv * 1e3:.2f} mm/s, {bw * 1e3:.2f} mrad/s; MRAC '
            f'{mv * 1e3:.2f} mm/s, {mw * 1e3:.2f} mrad/s. Martins has no reference model: it '
            "drives x to u_c with the feedforward of u_c' (backward difference), which "
            f'anticipates the one-period lag of the held command')
    fl, ml = ctl['martins'].get('ratio_floor'), ctl['mrac'].get('ratio_floor')
    if fl is not None and ml is not None:
        text += (f', so it goes below the floor ({fl:.2f} x) while the MRAC follows its '
                 f'reference model, which lags u_c by half a period by design, and stays at '
                 f'{ml:.2f} x the floor')
    nff = (row.get('diagnostics') or {}).get('martins_no_feedforward_rms')
    if nff is not None:
        text += (f". Ablation: Martins without the u_c' feedforward gets {_mm(nff)} mm "
                 f'(MRAC {_mm(ctl["mrac"]["rms"])} mm)')
    return text


def evaluate_targets(results):
    """
    Judge the measured numbers against the issue's targets.

    Parameters
    ----------
    results : dict
        The sections' results (as :func:`main` collects them).

    Returns
    -------
    list of dict
        ``target``, ``value``, ``goal``, ``status`` (PASS, MISS or n/a when not measured) and
        ``note`` (why a target is missed).

    """
    out = []
    rows = results.get('tracking')
    if rows:
        for row in rows:
            ctl = row['controllers']
            name, plant = row['scenario'], row['plant']
            if not name.startswith(('kobuki-', 'fault-')) or 'mrac' not in ctl:
                continue
            ours = ctl['mrac']['rms']
            tag = f'{name} ({plant} plant)'
            beaten = [(b, ctl[b]['rms']) for b in BASELINES if b in ctl
                      and ours > ctl[b]['rms'] * (1.0 + 1e-9) + _ZERO]
            note = '; '.join(f'{b} is lower ({_mm(r)} mm vs {_mm(ours)} mm)' for b, r in beaten)
            out.append(_target(f'MRAC odometry RMS [mm] <= every baseline on {tag}',
                               ours * 1e3, 'min(' + ', '.join(BASELINES) + ')', not beaten,
                               note))
            if plant != 'wheels':
                continue
            if 'kinematic' in ctl:
                kin = ctl['kinematic']
                ratio = max(ctl['mrac']['tv_v'] / max(kin['tv_v'], 1e-9),
                            ctl['mrac']['tv_w'] / max(kin['tv_w'], 1e-9))
                out.append(_target(f'MRAC command variation / kinematic-only on {tag}', ratio,
                                   f'<= {TV_RATIO_MAX:g} (v and w)', ratio <= TV_RATIO_MAX,
                                   '' if ratio <= TV_RATIO_MAX else
                                   f'TV v {ctl["mrac"]["tv_v"]:.2f} vs {kin["tv_v"]:.2f}, '
                                   f'w {ctl["mrac"]["tv_w"]:.2f} vs {kin["tv_w"]:.2f}; '
                                   f'fallbacks {ctl["mrac"].get("fallbacks")}'))
            if name == 'kobuki-payload':
                for b, goal in (('fixed', PAYLOAD_VS_FIXED), ('kinematic', PAYLOAD_VS_KINEMATIC)):
                    if b in ctl:
                        r = ours / ctl[b]['rms']
                        out.append(_target(f'MRAC / {b} with a 5 kg payload ({plant} plant)', r,
                                           f'<= {goal:g}', r <= goal,
                                           '' if r <= goal else
                                           f'{_mm(ours)} mm vs {_mm(ctl[b]["rms"])} mm'))
            rec = ctl['mrac'].get('recovery')
            if rec is not None:
                out.append(_target(f'MRAC back within {RECOVERY_ERROR * 100:g} cm after the '
                                   f'fault of {name} [s]', rec, f'<= {RECOVERY_MAX:g}',
                                   rec <= RECOVERY_MAX, '' if rec <= RECOVERY_MAX else
                                   'the robot is behind the moving reference after the fault '
                                   'and closes the gap at most at the speed limit; kinematic '
                                   f'only: {_fmt(ctl.get("kinematic", {}).get("recovery"), 2)} '
                                   's'))
            ok = ctl['mrac']['finite'] and ctl['mrac']['within_limits']
            if not ok:
                out.append(_target(f'MRAC commands finite and within the limits on {tag}',
                                   False, 'True', False, 'a non-finite or out-of-limit command'))
        eight = next((r for r in rows if r['scenario'] == 'kobuki-eight'
                      and r['plant'] == 'theta'), None)
        if eight is not None and 'mrac' in eight['controllers']:
            ratio = eight['controllers']['mrac']['ratio_floor']
            goal = TARGETS['floor_ratio_eight']
            out.append(_target('MRAC RMS / floor on kobuki-eight (theta plant)', ratio,
                               f'<= {goal}', None if ratio is None else ratio <= goal))
    rob = results.get('robustness')
    if rob:
        bad = [r['member'] for r in rob if not r['ok']]
        out.append(_target(f'robustness family ({len(rob)} wheel plants): no chatter, never '
                           'worse than kinematic only', len(bad), '0 members failing',
                           not bad, ('failing: ' + ', '.join(bad)) if bad else ''))
    ident = results.get('identification')
    if ident:
        worst = min(ident, key=lambda r: min(r['held_out_r2']))
        low = min(worst['held_out_r2'])
        out.append(_target('identification from a wheel-plant bag: held-out free-run R^2 '
                           '(worst of v, w, every configuration)', low,
                           f'>= {HELD_OUT_R2_MIN}', low >= HELD_OUT_R2_MIN,
                           '' if low >= HELD_OUT_R2_MIN else
                           f'worst: {worst.get("config", "?")}; the theta model misses the '
                           'wheel plant (see the README: where the theta model misses)'))
    for mc in (results.get('montecarlo_wheels'), results.get('montecarlo')):
        if not mc:
            continue
        s = mc['controllers'].get('mrac')
        if s is not None:
            note = ''
            if s['failures']:
                note = (f'failed runs {s["failed_runs"][:10]}'
                        + (f', errors {s["errors"][:3]}' if s['errors'] else ''))
            out.append(_target(f'Monte-Carlo failures of MRAC ({mc["runs"]} {mc["kind"]} '
                               'plants)', s['failures'], '0', s['failures'] == 0, note))
            if mc['kind'] == 'wheels':
                out.append(_target(f'Monte-Carlo wall time ({mc["runs"]} runs x '
                                   f'{len(mc["controllers"])} controllers, {mc["workers"]} '
                                   'workers) [s]', mc['wall_time'], f'<= {MC_WALL_MAX:g}',
                                   mc['wall_time'] <= MC_WALL_MAX,
                                   '' if mc['wall_time'] <= MC_WALL_MAX else
                                   'see where_the_time_goes.offline (the same loop)'))
        others = {c: v['failures'] for c, v in mc['controllers'].items() if c != 'mrac'}
        if others:
            out.append(_target(f'Monte-Carlo failures of the baselines ({mc["kind"]}, for '
                               'information)', others, 'reported', None))
    vel = results.get('velocity')
    if vel:
        for t in vel['targets']:
            t = dict(t)
            if t['status'] == 'MISS' and not t['note']:
                t['note'] = 'see the velocity table'
            out.append(t)
    comp = results.get('compute')
    if comp:
        med = comp['mrac']['median_us']
        goal = TARGETS['step_median_us']
        note = ''
        if comp['steps'] < 10000:
            note = f'quick run: {comp["steps"]} steps (the target asks for >= 10000)'
        if med > goal:
            note = (note + '; ' if note else '') + 'see where_the_time_goes.compute'
        out.append(_target('core step (kinematic + MRAC + RLS) median [us]', med,
                           f'<= {goal:g}', med <= goal, note))
    lat = results.get('latency')
    if lat:
        if 'error' in lat:
            out.append(_target('latency ratio chain / relays (median)', None,
                               f'<= {TARGETS["latency_ratio"]}', None, lat['error']))
        else:
            ratio = lat['ratio']
            goal = TARGETS['latency_ratio']
            note = ''
            if ratio is not None and ratio > goal:
                extra = lat['chain']['median_ms'] - lat['relay']['median_ms']
                note = (f'the chain adds {extra:.3f} ms per message over two bare relays; '
                        'see where_the_time_goes.latency')
            out.append(_target('latency ratio chain / relays (median)', ratio, f'<= {goal}',
                               None if ratio is None else ratio <= goal, note))
    speed = results.get('speed')
    if speed:
        ls = speed.get('lockstep', {})
        goal = LOCKSTEP_RTF_WHEELS
        if ls.get('available'):
            rtf = ls['real_time_factor']
            note = '' if rtf >= goal else 'see where_the_time_goes.lockstep'
            out.append(_target('lockstep chain real-time factor', rtf, f'>= {goal:g}',
                               rtf >= goal, note))
        else:
            out.append(_target('lockstep chain real-time factor', None, f'>= {goal:g}', None,
                               ls.get('reason', 'not available')))
        for plant, goal in (('wheels', WHEELS_OFFLINE_RTF), ('theta', TARGETS['offline_rtf'])):
            off = speed['offline'][plant]['real_time_factor']
            out.append(_target(f'offline simulator real-time factor ({plant} plant)', off,
                               f'>= {goal:g}', off >= goal,
                               '' if off >= goal else 'see where_the_time_goes.offline'))
    return out


def _explain_lockstep(results):
    """Add the profile's areas to the note of a missed lockstep target."""
    prof = (results.get('where_the_time_goes') or {}).get('lockstep')
    if not prof or 'by_area' not in prof:
        return
    areas = ', '.join(f'{a["area"]} {a["share"] * 100:.0f} %' for a in prof['by_area'])
    for t in results['targets']:
        if t['target'].startswith('lockstep') and t['status'] == 'MISS':
            t['note'] = (f'all four nodes and the trace recorder share one Python executor; '
                         f'profile of a short run by area: {areas}')


def _explain_latency(results):
    """Add the measured callback costs to the note of a missed latency target."""
    br = (results.get('where_the_time_goes') or {}).get('latency')
    if not br or 'error' in br:
        return
    cb = br['callbacks_us']
    core = (results.get('compute') or {}).get('mrac', {}).get('median_us')
    areas = ', '.join(f'{a["area"]} {a["share"] * 100:.0f} %'
                      for a in br['profile']['by_area'][:4])
    procs = ((results.get('where_the_time_goes') or {}).get('latency_processes') or {}).get(
        'processes', {})
    busy = {k: v.get('busy_us_per_message') for k, v in procs.items()}
    for t in results['targets']:
        if t['target'].startswith('latency ratio') and t['status'] == 'MISS':
            t['note'] += (f'. In one process the node callbacks on the path take '
                          f'{br["chain_us"]:.0f} us (kinematic_controller odom '
                          f'{cb["kinematic_controller odom"]:.0f}, mrac_compensator odom '
                          f'{cb["mrac_compensator odom"]:.0f}, u_c '
                          f'{cb["mrac_compensator u_c"]:.0f}) against {br["relay_us"]:.0f} us '
                          f'for the relays'
                          + (f'; the core step is {core:.0f} us of it' if core else '')
                          + f'; by area: {areas}')
            if busy and all(v is not None for v in busy.values()):
                t['note'] += ('. Profiled processes, busy time per odometry message '
                              '(cProfile-inflated): '
                              + ', '.join(f'{k} {v:.0f} us' for k, v in busy.items()))


def where_the_time_goes(results, targets, quick=False):
    """
    Profile the code behind every missed speed target.

    Parameters
    ----------
    results : dict
        The sections' results.
    targets : list of dict
        From :func:`evaluate_targets`.
    quick : bool
        Shorter profiled runs.

    Returns
    -------
    dict
        Per missed target (``compute``, ``offline``, ``lockstep``) the top functions by own time.

    """
    missed = {t['target'] for t in targets if t['status'] == 'MISS'}
    if any(t.startswith('Monte-Carlo wall time') for t in missed):
        missed.add('offline simulator real-time factor')
    out = {}
    if any(t.startswith('core step') for t in missed):
        out['compute'] = _profile_top(lambda: _step_loop(1000 if quick else 3000,
                                                         _mrac_factory))
    if any(t.startswith('offline simulator real-time factor') for t in missed):
        sc = get_scenario('kobuki-eight')
        out['offline'] = _profile_top(lambda: simulate_supervised(
            sc, SimConfig(controller='mrac', duration=20.0)))
    if 'lockstep chain real-time factor' in missed:
        domain = _default_domain_id()
        out['lockstep'] = _profile_top(lambda: _lockstep(3.0 if quick else 10.0, domain))
    if 'latency ratio chain / relays (median)' in missed:
        try:
            out['latency'] = _latency_breakdown(_default_domain_id(), 200 if quick else 1000)
        except Exception as exc:  # diagnostics only: never lose the results over it
            out['latency'] = {'error': f'{type(exc).__name__}: {exc}'}
        import tempfile
        with tempfile.TemporaryDirectory(prefix='kobuki_mrac_bench_prof.') as tmp:
            try:
                run = run_latency(3.0 if quick else 10.0, profile_dir=tmp)
                out['latency_processes'] = {'note': 'cProfile inflates every time; compare '
                                            'the shares and the ratios, not the absolute '
                                            'values', 'processes': run['processes']}
            except Exception as exc:  # diagnostics only
                out['latency_processes'] = {'error': f'{type(exc).__name__}: {exc}'}
    return out


# ------------------------------------------------------------------ report


def _md_table(header, rows):
    lines = ['| ' + ' | '.join(header) + ' |', '|' + '---|' * len(header)]
    lines += ['| ' + ' | '.join(str(c) for c in r) + ' |' for r in rows]
    return '\n'.join(lines) + '\n'


def tracking_markdown(rows):
    """
    Format the tracking rows as Markdown (``bench.md`` and the README's results table).

    Parameters
    ----------
    rows : list of dict
        From :func:`run_tracking`.

    Returns
    -------
    str
        An explanatory paragraph and the table.

    """
    parts = []
    parts.append("Over each scenario's window, every Kobuki sensing effect on. **odom**: the "
                 'position error the controller can act on (odometry pose against the '
                 'reference); **true**: true pose against the reference; **drift**: '
                 'odometry pose against the true pose (encoder and gyro drift: no '
                 'controller can act on it); TV: total variation per second of the '
                 'commands (v [m/s^2], w [rad/s^2]); recovery: time after a fault until the '
                 f'odometry error stays below {RECOVERY_ERROR * 100:g} cm. The MRAC runs '
                 'with the adaptation supervisor (fallbacks counted).\n')
    body = []
    for r in rows:
        win = f'{r["window"][0]:g}-{r["window"][1]:g}'
        first = True
        for k, m in r['controllers'].items():
            rms = _mm(m['rms'], 2)
            if k == 'mrac':
                rms = f'**{rms}**'
            rec = m.get('recovery')
            body.append((f'`{r["scenario"]}`' if first else '',
                         r['plant'] if first else '', win if first else '',
                         CONTROLLERS.get(k, k), rms, _mm(m['max'], 1),
                         _mm(m['rms_true'], 2), _mm(m['rms_drift'], 2),
                         _fmt(m['tv_v'], 2), _fmt(m['tv_w'], 2),
                         '' if rec is None else _fmt(rec, 2),
                         '' if m.get('fallbacks') is None else m['fallbacks']))
            first = False
    parts.append(_md_table(['scenario', 'plant', 'window [s]', 'controller',
                            'odom RMS [mm]', 'odom max [mm]', 'true RMS [mm]',
                            'drift RMS [mm]', 'TV v', 'TV w', 'recovery [s]',
                            'fallbacks'], body))
    return '\n'.join(parts)


def markdown_report(results):
    """
    Format the results as Markdown (the tables of ``bench.md``, also printed).

    Parameters
    ----------
    results : dict
        What :func:`main` writes to ``bench.json``.

    Returns
    -------
    str
        The report.

    """
    mi = results['machine']
    parts = ['# kobuki_mrac bench\n',
             f'Machine: {mi["platform"]}; CPU {mi["cpu"]} x {mi["cpu_count"]}; load average '
             f'{mi["load_average"]}; Python {mi["python"]}, numpy {mi["numpy"]}, scipy '
             f'{mi["scipy"]}; {mi["date"]}' + (' (quick run)' if results['quick'] else '')
             + '\n']
    tg = results.get('targets') or []
    if tg:
        parts.append('## Targets\n')
        parts.append(_md_table(['target', 'measured', 'goal', 'status', 'note'], [
            (t['target'], _value(t['value']), t['goal'], f'**{t["status"]}**', t['note'])
            for t in tg]))
    rows = results.get('tracking')
    if rows:
        parts.append('## Tracking\n')
        parts.append(tracking_markdown(rows))
    rob = results.get('robustness')
    if rob:
        parts.append('## Robustness family (wheel plant, kobuki-eight)\n')
        parts.append('One property at a time around the default TurtleBot2, and the corner with '
                     'all of them at once; the controller is the same default everywhere. A '
                     f'member passes when the MRAC is not worse than kinematic only and its '
                     f'command variation is <= {TV_RATIO_MAX:g} x the kinematic-only '
                     "command's.\n")
        parts.append(_md_table(['member', 'kinematic [mm]', 'MRAC [mm]', 'MRAC / kinematic',
                                'TV ratio v', 'TV ratio w', 'fallbacks', 'status'], [
            (r['member'], _mm(r['kinematic']['rms'], 2), _mm(r['mrac']['rms'], 2),
             _fmt(r['mrac']['rms'] / r['kinematic']['rms'], 3), _fmt(r['tv_ratio'][0], 2),
             _fmt(r['tv_ratio'][1], 2), r['mrac']['fallbacks'],
             'PASS' if r['ok'] else 'MISS') for r in rob]))
    for mc in (results.get('montecarlo_wheels'), results.get('montecarlo')):
        if not mc:
            continue
        parts.append(f'## Monte-Carlo ({mc["kind"]} plant)\n')
        if mc['kind'] == 'wheels':
            what = ('random physical wheel plants: total mass 2.5-10 kg, payload position '
                    'within 8 cm, hard floor or carpet, friction x0.5-x2, battery 13-16.8 V, '
                    'factory or integral-dominant PID with gains x0.5-x1.5, speed filter 0-30 '
                    'ms, encoder speed noise 0-5 mm/s, gyro noise 0-0.005 rad/s and bias '
                    '+-0.003 rad/s')
        else:
            what = ('random theta plants: theta1, theta2, theta4, theta6 x U(0.5, 1.5), theta3, '
                    'theta5 in U(-0.02, 0.02); initial estimate: each positive parameter of the '
                    'plant x U(0.5, 1.5)')
        parts.append(f'`{mc["scenario"]}`, {mc["runs"]} runs per controller (seed '
                     f'{mc["seed"]}), {what}. Failure: non-finite, out of the limits, an error, '
                     f'or odometry RMS > {mc["fail_rms"] * 100:g} cm. {mc["workers"]} '
                     f'worker(s), {mc["wall_time"]:.1f} s.\n')
        parts.append(_md_table(['controller', 'failures', 'median RMS [mm]', 'p90 [mm]',
                                'max [mm]'], [
            (CONTROLLERS.get(c, c), f'{st["failures"]} / {mc["runs"]}', _mm(st['median']),
             _mm(st['p90']), _mm(st['max'])) for c, st in mc['controllers'].items()]))
    ident = results.get('identification')
    if ident:
        parts.append('## Identification of the wheel plant\n')
        parts.append('An open-loop excitation recorded as a rosbag2 bag, identified with the '
                     "bag tools (`kobuki_mrac tune`'s identification, delay searched), then the "
                     'identified theta run free on a second, independent run: its free-run R^2 '
                     'there.\n')
        parts.append(_md_table(['plant', 'theta1', 'theta2', 'theta3', 'theta4', 'theta5',
                                'theta6', 'delay', 'free-run R^2 v (same bag)',
                                'held-out R^2 v', 'held-out R^2 w'], [
            (r['config'],) + tuple(f'{x:.4g}' for x in r['theta'])
            + (r['delay_steps'], _fmt(r['fit']['v']['free_run']['r2']),
               _fmt(r['held_out_r2'][0]), _fmt(r['held_out_r2'][1])) for r in ident]))
    steps = results.get('step_responses')
    if steps:
        parts.append('Step responses of the wheel plant (0.3 m/s, 1.5 rad/s, true velocities):'
                     '\n')
        parts.append(_md_table(['plant', 'channel', 't63 [s]', 'overshoot'], [
            (r['config'], r['channel'], _fmt(r['t63'], 2), f'{r["overshoot"] * 100:.1f} %')
            for r in steps]))
    vel = results.get('velocity')
    if vel:
        parts.append('## Velocity tracking behind a velocity source (drop-in mode)\n')
        parts.append('RMS of the measured minus the requested velocity (requested shifted by '
                     'the one-packet delay), MRAC over pass-through, on the wheel-level base '
                     'with every Kobuki effect on (the robot gains of config/nav2.yaml; the '
                     "compensator's law, without the supervisor's warm-up).\n")
        parts.append(vel['markdown'] + '\n')
    comp = results.get('compute')
    if comp:
        parts.append('## Compute\n')
        parts.append(f'One control step in the closed loop of `kobuki-eight`, {comp["steps"]} '
                     f'steps, time.perf_counter_ns; the control period is 20 ms.\n')
        parts.append(_md_table(['step', 'median [us]', 'p99 [us]', 'mean [us]', 'max [us]',
                                'median / period'], [
            (label, _fmt(s['median_us'], 1), _fmt(s['p99_us'], 1), _fmt(s['mean_us'], 1),
             _fmt(s['max_us'], 1), f'{s["median_us"] / comp["period_us"] * 100:.2f} %')
            for label, s in (('kinematic + MRAC + RLS', comp['mrac']),
                             ('kinematic + Martins', comp['martins']))]))
    lat = results.get('latency')
    if lat:
        parts.append('## Latency\n')
        if 'error' in lat:
            parts.append(f'Not measured: {lat["error"]}\n')
        else:
            parts.append(f'odom -> cmd_vel, {lat["rate_hz"]:g} Hz, {lat["seconds"]:g} s, '
                         f'interleaved; ROS_DOMAIN_ID {lat["domain_id"]}. Ratio of the medians '
                         f'{_fmt(lat["ratio"], 2)} (p90: {_fmt(lat["ratio_p90"], 2)}).\n')
            parts.append(_md_table(['path', 'n', 'lost', 'median [ms]', 'p90 [ms]',
                                    'mean [ms]', 'max [ms]'], [
                (label, s['n'], s['lost'], _fmt(s['median_ms']), _fmt(s['p90_ms']),
                 _fmt(s['mean_ms']), _fmt(s['max_ms']))
                for label, s in (('kinematic_controller + mrac_compensator', lat['chain']),
                                 ('two bare relays', lat['relay']))]))
    speed = results.get('speed')
    if speed:
        parts.append('## Speed\n')
        ls = speed['lockstep']
        body = [(f'offline simulator (kobuki-eight, mrac, {plant} plant)', f'{o["duration"]:g}',
                 _fmt(o['wall_time']), _fmt(o['real_time_factor'], 0))
                for plant, o in speed['offline'].items()]
        if ls.get('available'):
            body.append(('lockstep node chain (kobuki-eight, mrac)', f'{ls["duration"]:g}',
                         _fmt(ls['wall_time']), _fmt(ls['real_time_factor'], 1)))
        else:
            body.append(('lockstep node chain', '', '', ls.get('reason', 'not available')))
        parts.append(_md_table(['run', 'simulated [s]', 'wall [s]', 'real-time factor'], body))
    wt = results.get('where_the_time_goes')
    if wt:
        parts.append('## Where the time goes (missed speed targets)\n')
        for key, prof in wt.items():
            if 'error' in prof:
                parts.append(f'`{key}`: not profiled ({prof["error"]})\n')
                continue
            if 'processes' in prof:
                parts.append(f'`{key}`: each process of a latency run under cProfile, busy time '
                             f'(everything but waiting for messages) per odometry message; '
                             f'{prof["note"]}:\n')
                parts.append(_md_table(['process', 'busy per message [us]', 'areas'], [
                    (name, _fmt(pp.get('busy_us_per_message'), 0),
                     pp['error'] if 'error' in pp else ', '.join(
                         f'{a["area"]} {a["share"] * 100:.0f} %' for a in pp['by_area'][:5]))
                    for name, pp in prof['processes'].items()]))
                continue
            if 'callbacks_us' in prof:
                parts.append(f'`{key}`: the callbacks on the path odom -> cmd_vel, called '
                             f'directly in one process ({prof["n"]} messages, median):\n')
                parts.append(_md_table(['callback', 'median [us]'], [
                    (k, f'{v:.1f}') for k, v in prof['callbacks_us'].items()]
                    + [('**chain total**', f'{prof["chain_us"]:.1f}'),
                       ('**relay total**', f'{prof["relay_us"]:.1f}')]))
                prof = prof['profile']
            parts.append(f'`{key}` (cProfile, own time by area; total {prof["total_s"]:.3f} s):'
                         '\n')
            parts.append(_md_table(['area', 'own time [s]', 'share'], [
                (a['area'], f'{a["tottime_s"]:.3f}', f'{a["share"] * 100:.1f} %')
                for a in prof['by_area']]))
            parts.append(_md_table(['function', 'calls', 'own time [s]', 'share'], [
                (f'`{t["function"]}`', t['calls'], f'{t["tottime_s"]:.3f}',
                 f'{t["share"] * 100:.1f} %') for t in prof['top']]))
    return '\n'.join(parts)


def _value(v):
    if isinstance(v, float):
        return f'{v:.4g}'
    return str(v)


def _plots(results, folder):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    written = []
    rows = [r for r in results.get('tracking') or [] if r['plant'] == 'wheels']
    if rows:
        fig, ax = plt.subplots(figsize=(11, 4.5))
        keys = list(rows[0]['controllers'])
        width = 0.8 / len(keys)
        for j, k in enumerate(keys):
            vals = [max(r['controllers'][k]['rms'] * 1e3, 1e-3) for r in rows]
            ax.bar(np.arange(len(rows)) + (j - (len(keys) - 1) / 2) * width, vals, width,
                   label=CONTROLLERS.get(k, k))
        ax.set_yscale('log')
        ax.set_xticks(np.arange(len(rows)))
        ax.set_xticklabels([r['scenario'] for r in rows], rotation=20, fontsize=8)
        ax.set_ylabel('odometry RMS position error [mm] (log)')
        ax.set_title('Tracking on the wheel plant, every sensing effect on')
        ax.legend(fontsize=8, ncol=3)
        ax.grid(True, axis='y', which='both', alpha=0.3)
        fig.tight_layout()
        written.append('tracking_rms.png')
        fig.savefig(os.path.join(folder, written[-1]), dpi=110)
        plt.close(fig)
    steps = results.get('step_responses')
    if steps:
        fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
        for ax, ch, unit in ((axes[0], 'v', '0.3 m/s'), (axes[1], 'w', '1.5 rad/s')):
            for r in steps:
                if r['channel'] == ch:
                    ax.plot(r['t'], r['y'], label=r['config'])
            ax.axhline(1.0, color='k', lw=0.5)
            ax.set_xlabel('t [s]')
            ax.set_title(f'{ch} step of {unit} (normalised)')
            ax.grid(True, alpha=0.3)
        axes[0].set_ylabel('velocity / command')
        axes[0].legend(fontsize=8)
        fig.suptitle('Wheel plant: factory PID (proportional-dominant, 1 s integral time)')
        fig.tight_layout()
        written.append('plant_steps.png')
        fig.savefig(os.path.join(folder, written[-1]), dpi=110)
        plt.close(fig)
    mc = results.get('montecarlo_wheels') or results.get('montecarlo')
    if mc:
        fig, ax = plt.subplots(figsize=(7, 4.5))
        labels, data = [], []
        for c, s in mc['controllers'].items():
            vals = [r * 1e3 for r in s['rms'] if math.isfinite(r)]
            labels.append(f'{CONTROLLERS.get(c, c)}\n{s["failures"]} failed')
            data.append(vals if vals else [math.nan])
        ax.boxplot(data)
        ax.set_xticks(range(1, len(labels) + 1))
        ax.set_xticklabels(labels, fontsize=8)
        ax.axhline(mc['fail_rms'] * 1e3, color='r', ls='--', lw=1, label='failure threshold')
        ax.set_yscale('log')
        ax.set_ylabel('RMS position error [mm]')
        ax.set_title(f'Monte-Carlo on {mc["scenario"]}: {mc["runs"]} random {mc["kind"]} '
                     'plants')
        ax.legend(fontsize=8)
        ax.grid(True, axis='y', which='both', alpha=0.3)
        fig.tight_layout()
        written.append('montecarlo_rms.png')
        fig.savefig(os.path.join(folder, written[-1]), dpi=110)
        plt.close(fig)
    lat = results.get('latency')
    if lat and 'error' not in lat and lat['chain']['n'] and lat['relay']['n']:
        fig, ax = plt.subplots(figsize=(7, 4.5))
        both = lat['chain_samples_ms'] + lat['relay_samples_ms']
        hi = float(np.percentile(both, 99.5))
        bins = np.linspace(0.0, hi, 60)
        for key, label in (('chain', 'kinematic_controller + mrac_compensator'),
                           ('relay', 'two bare relays')):
            ax.hist(np.clip(lat[key + '_samples_ms'], 0.0, hi), bins=bins, alpha=0.6,
                    label=f'{label} (median {lat[key]["median_ms"]:.3f} ms)')
        ax.set_xlabel('odom -> cmd_vel [ms] (clipped at p99.5)')
        ax.set_ylabel('messages')
        ax.set_title(f'Latency, ratio of medians {_fmt(lat["ratio"], 2)}')
        ax.legend(fontsize=8)
        fig.tight_layout()
        written.append('latency_hist.png')
        fig.savefig(os.path.join(folder, written[-1]), dpi=110)
        plt.close(fig)
    return written


# ------------------------------------------------------------------ command line


def build_parser():
    """
    Build the argument parser of ``kobuki_mrac bench``.

    Returns
    -------
    argparse.ArgumentParser
        The parser.

    """
    p = argparse.ArgumentParser(prog='kobuki_mrac bench', description=__doc__.split('\n\n')[0])
    p.add_argument('--out', default=None, help='output folder (default runs/<stamp>-bench)')
    p.add_argument('--overwrite', action='store_true', help='replace a non-empty --out')
    p.add_argument('--quick', action='store_true',
                   help='small CI-sized run (2 scenarios, 10 Monte-Carlo runs, short ROS runs)')
    p.add_argument('--sections', default=','.join(SECTIONS),
                   help=f'comma-separated subset of {",".join(SECTIONS)}')
    p.add_argument('--scenarios', default=None, help='comma-separated tracking scenarios')
    p.add_argument('--mc-runs', type=int, default=None, help='Monte-Carlo runs per controller')
    p.add_argument('--mc-workers', type=int, default=None, help='Monte-Carlo processes')
    p.add_argument('--mc-duration', type=float, default=None,
                   help='override the Monte-Carlo scenario duration [s]')
    p.add_argument('--compute-steps', type=int, default=None, help='timed control steps')
    p.add_argument('--latency-seconds', type=float, default=None, help='measured seconds')
    p.add_argument('--lockstep-seconds', type=float, default=None,
                   help='simulated seconds of the lockstep run')
    p.add_argument('--domain-id', type=int, default=None, help='ROS_DOMAIN_ID of the ROS parts')
    p.add_argument('--seed', type=int, default=0, help='seed (noise and Monte-Carlo draws)')
    p.add_argument('--no-plots', action='store_true', help='skip the PNG figures')
    return p


def run_bench(a, log=print):
    """
    Run the selected sections.

    Parameters
    ----------
    a : argparse.Namespace
        Parsed options (:func:`build_parser`).
    log : callable
        Progress messages.

    Returns
    -------
    dict
        Everything ``bench.json`` holds.

    """
    sections = [s.strip() for s in a.sections.split(',') if s.strip()]
    unknown = set(sections) - set(SECTIONS)
    if unknown:
        raise UserError(f'unknown sections {sorted(unknown)}; known: {", ".join(SECTIONS)}')
    q = a.quick
    res = {'machine': machine_info(), 'quick': bool(q), 'sections': sections}
    t_start = time.perf_counter()
    if 'tracking' in sections:
        scen = ([s.strip() for s in a.scenarios.split(',')] if a.scenarios
                else (['kobuki-eight', 'kobuki-payload'] if q else tracking_scenarios()))
        for s in scen:
            get_scenario(s)  # a bad name is the user's mistake, before any work
        res['tracking'] = run_tracking(scen, seed=a.seed, log=log)
    if 'robustness' in sections:
        res['robustness'] = run_robustness(a.seed, log, duration=20.0 if q else None)
    if 'montecarlo' in sections:
        runs = a.mc_runs if a.mc_runs is not None else (10 if q else 100)
        if runs < 1:
            raise UserError('--mc-runs must be >= 1')
        res['montecarlo_wheels'] = run_montecarlo(runs, a.seed, a.mc_workers,
                                                  duration=a.mc_duration, log=log,
                                                  kind='wheels')
        res['montecarlo'] = run_montecarlo(runs, a.seed, a.mc_workers, duration=a.mc_duration,
                                           log=log, kind='theta')
    if 'identification' in sections:
        configs = identification_configs()[:1] if q else None
        res['identification'] = run_identification(40.0 if q else 120.0, a.seed + 1, log,
                                                   configs)
        res['step_responses'] = step_responses()
    if 'velocity' in sections:
        from kobuki_mrac.core.velocity_profiles import bench_section
        res['velocity'] = bench_section()
        for t in res['velocity']['targets']:
            log(f'{t["target"]}: {t["value"]} {t["status"]}')
    if 'compute' in sections:
        steps = a.compute_steps if a.compute_steps is not None else (2000 if q else 20000)
        if steps < 1:
            raise UserError('--compute-steps must be >= 1')
        res['compute'] = run_compute(steps)
        log(f'compute: median {res["compute"]["mrac"]["median_us"]:.1f} us, p99 '
            f'{res["compute"]["mrac"]["p99_us"]:.1f} us per step')
    if 'latency' in sections:
        secs = a.latency_seconds if a.latency_seconds is not None else (4.0 if q else 30.0)
        try:
            res['latency'] = run_latency(secs, a.domain_id, log=log)
        except ImportError as exc:
            res['latency'] = {'error': f'not available ({exc})'}
        except RuntimeError as exc:
            res['latency'] = {'error': str(exc)}
        if 'error' in res['latency']:
            log(f'latency: {res["latency"]["error"]}')
    if 'speed' in sections:
        dur = a.lockstep_seconds if a.lockstep_seconds is not None else (5.0 if q else 60.0)
        try:
            res['speed'] = run_speed(dur, 1 if q else 3, a.domain_id, log=log)
        except ImportError as exc:
            res['speed'] = run_speed(dur, 1 if q else 3, a.domain_id, lockstep=False, log=log)
            res['speed']['lockstep'] = {'available': False, 'reason': f'not available ({exc})'}
    res['targets'] = evaluate_targets(res)
    res['where_the_time_goes'] = where_the_time_goes(res, res['targets'], q)
    _explain_latency(res)
    _explain_lockstep(res)
    res['wall_time'] = time.perf_counter() - t_start
    return res


def _default_out():
    stamp = datetime.datetime.now().strftime('%Y%m%d-%H%M%S')
    return os.path.join(os.getcwd(), 'runs', f'{stamp}-bench')


def main(args):
    """
    Run ``kobuki_mrac bench`` (called by :mod:`kobuki_mrac.cli` with ``args.rest``).

    Parameters
    ----------
    args : argparse.Namespace or list of str
        The CLI namespace (its ``rest`` holds the bench options) or the options themselves.

    Returns
    -------
    int
        0 when done (whether the targets pass or not: they are in the report).

    """
    argv = list(getattr(args, 'rest', args) or [])
    if argv and argv[0] == '--':
        argv = argv[1:]
    parser = build_parser()
    try:
        a = parser.parse_args(argv)
    except SystemExit as exc:  # --help, or argparse's own error message
        return int(exc.code or 0)
    out = a.out or _default_out()
    with output_dir(out, a.overwrite) as tmp:
        res = run_bench(a)
        md = markdown_report(res)
        write_json(os.path.join(tmp, 'bench.json'), res)
        with open(os.path.join(tmp, 'bench.md'), 'w') as f:
            f.write(md)
        if not a.no_plots:
            res['figures'] = _plots(res, tmp)
    print()
    print(md)
    print(os.path.abspath(out))
    return 0


if __name__ == '__main__':
    if len(sys.argv) > 1 and sys.argv[1] == '--relay':
        sys.exit(_relay_main(sys.argv[1:]))
    if len(sys.argv) > 3 and sys.argv[1] == '--profile-node':
        sys.exit(_profiled_node_main(sys.argv[1:]))
    sys.exit(main(sys.argv[1:]))
