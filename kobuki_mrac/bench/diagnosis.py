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
Where the time goes: the code behind every missed speed target, profiled and explained.

And where the memory goes for a missed memory target: the process's resident size by mapping
against the bare node's (from the readings the memory section kept).
"""

from kobuki_mrac.app.simulation import simulate_supervised
from kobuki_mrac.bench.compute import mrac_factory, step_loop
from kobuki_mrac.bench.latency import latency_breakdown, run_latency
from kobuki_mrac.bench.profiling import profile_top
from kobuki_mrac.bench.ros import default_domain_id
from kobuki_mrac.bench.speed import run_lockstep, run_ring
from kobuki_mrac.bench.targets import (LATENCY_EVENTS_TARGETS, LATENCY_TARGET,
                                       LOCKSTEP_PERIOD_TARGET)
from kobuki_mrac.core.scenarios import get_scenario
from kobuki_mrac.core.sim import SimConfig

__all__ = ['where_the_time_goes', 'explain_latency', 'explain_lockstep', 'explain_memory',
           'memory_breakdown']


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
        Per missed target (``compute``, ``offline``, ``lockstep``) the top functions by own time;
        for the lockstep period also ``lockstep_ring`` (the ring of relays profiled the same
        way; both with ``per_period_us``, profiled time per control period or round); for
        latency ``latency`` (:func:`latency_breakdown`) and ``latency_processes``; for memory
        ``memory`` (:func:`memory_breakdown`).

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
    if 'lockstep chain real-time factor' in missed or any(
            t.startswith(LOCKSTEP_PERIOD_TARGET) for t in missed):
        domain = default_domain_id()
        secs = 3.0 if quick else 10.0
        steps = int(round(secs / 0.02)) + 1
        out['lockstep'] = dict(profile_top(lambda: run_lockstep(secs, domain)), periods=steps)
        out['lockstep_ring'] = dict(profile_top(lambda: run_ring(steps, domain)), periods=steps)
        for key in ('lockstep', 'lockstep_ring'):
            out[key]['per_period_us'] = out[key]['total_s'] / steps * 1e6
    if any(t in missed for t in (LATENCY_TARGET,) + LATENCY_EVENTS_TARGETS):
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
    if any(t.startswith('memory: ') and t.endswith('(VmRSS)') for t in missed):
        out['memory'] = memory_breakdown(results.get('memory') or {}, missed)
    return out


def memory_breakdown(mem, missed=None):
    """
    Where the memory goes: each process's resident size by mapping, against the bare node's.

    Parameters
    ----------
    mem : dict
        The memory section's results (:func:`kobuki_mrac.bench.memory.run_memory`).
    missed : set of str, optional
        Names of the missed targets: only their processes (default every process).

    Returns
    -------
    dict
        Per process: ``extra_mb`` (resident size over the bare node's at the end), ``modules``
        and ``bare_modules`` (how many modules each imported), ``by_mapping`` (``mapping``,
        ``rss_mb``, ``bare_mb``, ``extra_mb``, the largest differences first).

    """
    out = {}
    for phase in ('nodes', 'bringup'):
        ph = mem.get(phase)
        if not ph:
            continue
        bare = {m['mapping']: m['rss_mb'] for m in ph['bare'].get('mappings', [])}
        for name, d in ph['processes'].items():
            what = 'kobuki_mrac bringup --lockstep' if phase == 'bringup' else f'{name} process'
            if missed is not None and f'memory: {what} / bare rclpy node (VmRSS)' not in missed:
                continue
            rows = [{'mapping': m['mapping'], 'rss_mb': m['rss_mb'],
                     'bare_mb': bare.get(m['mapping'], 0.0),
                     'extra_mb': m['rss_mb'] - bare.get(m['mapping'], 0.0)}
                    for m in d.get('mappings', [])]
            out[name] = {'extra_mb': d['end']['rss_mb'] - ph['bare']['end']['rss_mb'],
                         'modules': d.get('modules'),
                         'bare_modules': (mem.get('bare') or {}).get('modules'),
                         'by_mapping': sorted(rows, key=lambda r: -r['extra_mb'])}
    return out


def explain_memory(results):
    """Add where the memory goes to the note of a missed memory target."""
    br = (results.get('where_the_time_goes') or {}).get('memory')
    if not br:
        return
    for t in results['targets']:
        if not (t['target'].startswith('memory: ') and t['status'] == 'MISS'):
            continue
        for name, b in br.items():
            what = 'kobuki_mrac bringup' if name == 'bringup' else f'{name} process'
            if t['target'].startswith(f'memory: {what}'):
                top = ', '.join(f'{r["mapping"]} +{r["extra_mb"]:.1f} MB'
                                for r in b['by_mapping'][:3] if r['extra_mb'] > 0.05)
                t['note'] += (f'. {b["extra_mb"]:.1f} MB over the bare node, by mapping: {top}; '
                              f'{b["modules"]} modules imported against {b["bare_modules"]}')


def explain_lockstep(results):
    """Add the profile's areas to the note of a missed lockstep target."""
    wt = results.get('where_the_time_goes') or {}
    prof = wt.get('lockstep')
    if not prof or 'by_area' not in prof:
        return
    areas = ', '.join(f'{a["area"]} {a["share"] * 100:.0f} %' for a in prof['by_area'])
    ring = wt.get('lockstep_ring') or {}
    for t in results['targets']:
        if t['target'].startswith('lockstep') and t['status'] == 'MISS':
            note = (f'all four nodes and the trace recorder share one executor; profile of a '
                    f'short run by area: {areas}')
            if t['target'].startswith(LOCKSTEP_PERIOD_TARGET) and 'per_period_us' in ring:
                ring_areas = ', '.join(f'{a["area"]} {a["share"] * 100:.0f} %'
                                       for a in ring['by_area'][:4])
                note = (f'{t["note"]}. Profiled (cProfile-inflated) per period: chain '
                        f'{prof["per_period_us"]:.0f} us, ring {ring["per_period_us"]:.0f} us '
                        f'({ring_areas}); chain ' + note)
            t['note'] = note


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
        if t['target'].startswith('latency ratio') and t['status'] == 'MISS' \
                and 'In one process' not in t['note']:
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
