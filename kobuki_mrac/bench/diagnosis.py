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

"""Where the time goes: the code behind every missed speed target, profiled and explained."""

from kobuki_mrac.app.simulation import simulate_supervised
from kobuki_mrac.bench.compute import mrac_factory, step_loop
from kobuki_mrac.bench.latency import latency_breakdown, run_latency
from kobuki_mrac.bench.profiling import profile_top
from kobuki_mrac.bench.ros import default_domain_id
from kobuki_mrac.bench.speed import run_lockstep
from kobuki_mrac.core.scenarios import get_scenario
from kobuki_mrac.core.sim import SimConfig

__all__ = ['where_the_time_goes', 'explain_latency', 'explain_lockstep']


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
        out['compute'] = profile_top(lambda: step_loop(1000 if quick else 3000,
                                                       mrac_factory))
    if any(t.startswith('offline simulator real-time factor') for t in missed):
        sc = get_scenario('kobuki-eight')
        out['offline'] = profile_top(lambda: simulate_supervised(
            sc, SimConfig(controller='mrac', duration=20.0)))
    if 'lockstep chain real-time factor' in missed:
        domain = default_domain_id()
        out['lockstep'] = profile_top(lambda: run_lockstep(3.0 if quick else 10.0, domain))
    if 'latency ratio chain / relays (median)' in missed:
        try:
            out['latency'] = latency_breakdown(default_domain_id(), 200 if quick else 1000)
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


def explain_lockstep(results):
    """Add the profile's areas to the note of a missed lockstep target."""
    prof = (results.get('where_the_time_goes') or {}).get('lockstep')
    if not prof or 'by_area' not in prof:
        return
    areas = ', '.join(f'{a["area"]} {a["share"] * 100:.0f} %' for a in prof['by_area'])
    for t in results['targets']:
        if t['target'].startswith('lockstep') and t['status'] == 'MISS':
            t['note'] = (f'all four nodes and the trace recorder share one Python executor; '
                         f'profile of a short run by area: {areas}')


def explain_latency(results):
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
