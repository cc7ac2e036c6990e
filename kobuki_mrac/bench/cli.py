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
``kobuki_mrac bench``: tracking, robustness, compute, latency, speed and memory benchmarks.

The command line (:func:`main`, what ``kobuki_mrac bench`` and ``python -m kobuki_mrac.bench``
call): parse the options, run the selected sections (:func:`run_bench`), judge the targets,
profile what missed a speed target, and write ``bench.json``, ``bench.md`` and the figures
into ``--out`` (atomically).
"""

import math
import os
import time

from kobuki_mrac.bench.compute import run_compute
from kobuki_mrac.bench.creep import CREEP_SCENARIOS, run_creep
from kobuki_mrac.bench.diagnosis import (explain_latency, explain_lockstep, explain_memory,
                                         where_the_time_goes)
from kobuki_mrac.bench.gains import run_gain_transfer
from kobuki_mrac.bench.identification import (identification_configs, run_identification,
                                              step_responses)
from kobuki_mrac.bench.latency import run_latency
from kobuki_mrac.bench.machine import machine_info
from kobuki_mrac.bench.memory import run_memory
from kobuki_mrac.bench.montecarlo import MC_CONTROLLERS, run_montecarlo
from kobuki_mrac.bench.report import write_report
from kobuki_mrac.bench.robustness import run_robustness
from kobuki_mrac.bench.ros import DOMAIN_ID_MAX
from kobuki_mrac.bench.speed import run_speed
from kobuki_mrac.bench.targets import evaluate_targets
from kobuki_mrac.bench.tracking import run_tracking, tracking_scenarios
from kobuki_mrac.bench.velocity import run_velocity
from kobuki_mrac.tools.common import (default_run_dir, output_dir, seed_arg, tool_main,
                                      ToolParser, user_scenario, UserError)

__all__ = ['SECTIONS', 'build_parser', 'run_bench', 'main']

SECTIONS = ('tracking', 'robustness', 'montecarlo', 'identification', 'velocity', 'creep',
            'compute', 'latency', 'speed', 'memory')


def build_parser():
    """
    Build the argument parser of ``kobuki_mrac bench``.

    Returns
    -------
    ToolParser
        The parser (a mistake is one line).

    """
    p = ToolParser(prog='kobuki_mrac bench', description=__doc__.split('\n\n')[0])
    p.add_argument('--out', default=None, help='output folder (default runs/<stamp>-bench)')
    p.add_argument('--overwrite', action='store_true', help='replace a non-empty --out')
    p.add_argument('--quick', action='store_true',
                   help='small CI-sized run (2 scenarios, 10 Monte-Carlo runs, short ROS runs)')
    p.add_argument('--sections', default=','.join(SECTIONS),
                   help=f'comma-separated subset of {",".join(SECTIONS)}')
    p.add_argument('--scenarios', default=None,
                   help='comma-separated tracking scenarios (default: every kobuki-* and '
                   'fault-* scenario and paper-circle; --quick: kobuki-eight, kobuki-payload)')
    p.add_argument('--mc-runs', type=int, default=None,
                   help='Monte-Carlo runs per controller, >= 1 (default 100; --quick 10)')
    p.add_argument('--mc-workers', type=int, default=None,
                   help='Monte-Carlo worker processes, >= 1; 1 runs them in this process '
                   '(default: 2, or the CPU count if smaller)')
    p.add_argument('--mc-duration', type=float, default=None,
                   help='override the Monte-Carlo scenario duration [s] (default: that of '
                   'the scenario)')
    p.add_argument('--compute-steps', type=int, default=None,
                   help='timed control steps, >= 1 (default 20000; --quick 2000)')
    p.add_argument('--latency-seconds', type=float, default=None,
                   help='measured seconds of the latency run (default 30; --quick 4)')
    p.add_argument('--lockstep-seconds', type=float, default=None,
                   help='simulated seconds of the lockstep run (default 60; --quick 5)')
    p.add_argument('--memory-seconds', type=float, default=None,
                   help='simulated seconds of lockstep before the second memory reading '
                   '(default 600; --quick 20)')
    p.add_argument('--domain-id', type=int, default=None,
                   help=f'ROS_DOMAIN_ID of the ROS parts, 0..{DOMAIN_ID_MAX} (default: '
                   '$KOBUKI_MRAC_BENCH_DOMAIN_ID, else 1..101 from the process id)')
    p.add_argument('--seed', type=seed_arg, default=0, help='seed (noise and Monte-Carlo draws)')
    p.add_argument('--no-plots', action='store_true', help='skip the PNG figures')
    return p


def _ros_section(name, log, run):
    """
    Run a section that needs ROS: its results, or ``{'error': ...}`` (logged) when it cannot run.

    Parameters
    ----------
    name : str
        The section, for the log line.
    log : callable
        Takes one line.
    run : callable
        Takes nothing, returns the section's results (a dict).

    Returns
    -------
    dict
        What ``run`` returned; ``{'error': 'not available (...)'}`` on an ImportError (no
        rclpy), ``{'error': str(exc)}`` on a RuntimeError.

    """
    try:
        out = run()
    except ImportError as exc:
        out = {'error': f'not available ({exc})'}
    except RuntimeError as exc:
        out = {'error': str(exc)}
    if 'error' in out:
        log(f'{name}: {out["error"]}')
    return out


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
    if not sections:
        raise UserError(f'--sections names none; known: {", ".join(SECTIONS)}')
    for flag, value in (('--mc-duration', a.mc_duration),
                        ('--latency-seconds', a.latency_seconds),
                        ('--lockstep-seconds', a.lockstep_seconds),
                        ('--memory-seconds', a.memory_seconds)):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise UserError(f'{flag} must be > 0, got {value}')
    for flag, value in (('--mc-runs', a.mc_runs), ('--mc-workers', a.mc_workers),
                        ('--compute-steps', a.compute_steps)):
        if value is not None and value < 1:
            raise UserError(f'{flag} must be >= 1, got {value}')
    if a.domain_id is not None and not 0 <= a.domain_id <= DOMAIN_ID_MAX:
        raise UserError(f'--domain-id must be in 0..{DOMAIN_ID_MAX}, got {a.domain_id}')
    q = a.quick
    res = {'machine': machine_info(), 'quick': bool(q), 'sections': sections}
    t_start = time.perf_counter()
    if 'tracking' in sections:
        scen = ([s.strip() for s in a.scenarios.split(',')] if a.scenarios
                else (['kobuki-eight', 'kobuki-payload'] if q else tracking_scenarios()))
        for s in scen:
            user_scenario(s)  # a bad name is the user's mistake, before any work
        res['tracking'] = run_tracking(scen, seed=a.seed, log=log)
    if 'robustness' in sections:
        res['robustness'] = run_robustness(a.seed, log, duration=20.0 if q else None)
    if 'montecarlo' in sections:
        runs = a.mc_runs if a.mc_runs is not None else (10 if q else 100)
        res['montecarlo_wheels'] = run_montecarlo(runs, a.seed, a.mc_workers,
                                                  duration=a.mc_duration, log=log,
                                                  kind='wheels')
        # the theta plants have no integral action: the plain law beside the default one
        res['montecarlo'] = run_montecarlo(runs, a.seed, a.mc_workers, duration=a.mc_duration,
                                           log=log, kind='theta',
                                           controllers=MC_CONTROLLERS + ('mrac_plain',))
    if 'identification' in sections:
        configs = identification_configs()[:1] if q else identification_configs()
        res['identification'] = run_identification(40.0 if q else 120.0, a.seed + 1, log,
                                                   configs)
        res['gain_transfer'] = run_gain_transfer(res['identification'], configs,
                                                 8 if q else 60, log)
        res['step_responses'] = step_responses()
    if 'velocity' in sections:
        res['velocity'] = run_velocity(log)
    if 'creep' in sections:
        res['creep'] = run_creep(CREEP_SCENARIOS[:2] if q else CREEP_SCENARIOS, a.seed, log)
    if 'compute' in sections:
        steps = a.compute_steps if a.compute_steps is not None else (2000 if q else 20000)
        if steps < 1:
            raise UserError('--compute-steps must be >= 1')
        res['compute'] = run_compute(steps)
        log(f'compute: median {res["compute"]["mrac"]["median_us"]:.1f} us, p99 '
            f'{res["compute"]["mrac"]["p99_us"]:.1f} us per step')
    if 'latency' in sections:
        secs = a.latency_seconds if a.latency_seconds is not None else (4.0 if q else 30.0)
        res['latency'] = _ros_section('latency', log,
                                      lambda: run_latency(secs, a.domain_id, log=log))
    if 'speed' in sections:
        dur = a.lockstep_seconds if a.lockstep_seconds is not None else (5.0 if q else 60.0)
        try:
            res['speed'] = run_speed(dur, 1 if q else 3, a.domain_id, log=log)
        except ImportError as exc:
            res['speed'] = run_speed(dur, 1 if q else 3, a.domain_id, lockstep=False, log=log)
            res['speed']['lockstep'] = {'available': False, 'reason': f'not available ({exc})'}
    if 'memory' in sections:
        secs = a.memory_seconds if a.memory_seconds is not None else (20.0 if q else 600.0)
        res['memory'] = _ros_section('memory', log,
                                     lambda: run_memory(secs, 2.0, a.domain_id, log=log))
    res['targets'] = evaluate_targets(res)
    res['where_the_time_goes'] = where_the_time_goes(res, res['targets'], q)
    explain_latency(res)
    explain_lockstep(res)
    explain_memory(res)
    res['wall_time'] = time.perf_counter() - t_start
    return res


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
        0 when done (whether the targets pass or not: they are in the report), 2 a user's
        mistake (one line, nothing written).

    """
    return tool_main(args, build_parser, _run_and_write, user_os_errors=False)


def _run_and_write(a):
    out = a.out or default_run_dir('bench')
    with output_dir(out, a.overwrite) as tmp:
        md = write_report(tmp, run_bench(a), plots=not a.no_plots)
    print()
    print(md)
    print(os.path.abspath(out))
