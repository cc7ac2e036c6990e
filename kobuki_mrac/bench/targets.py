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
The targets of the bench: one table of goals keyed by id, and the judge of the results.

Every target is PASS, MISS (with a note saying why) or n/a (not measured).
"""

from kobuki_mrac.bench.memory import TOOL_IMPORTS
from kobuki_mrac.bench.simulation import ZERO_RMS
from kobuki_mrac.bench.text import fmt, mm
from kobuki_mrac.bench.tracking import RECOVERY_ERROR
from kobuki_mrac.core.sim import PLANTS

__all__ = ['TARGETS', 'BASELINES', 'LATENCY_TARGET', 'LATENCY_EVENTS_TARGETS',
           'LOCKSTEP_PERIOD_TARGET', 'evaluate_targets']

#: what the MRAC must beat on every kobuki-* scenario (mrac_dfl is ours, not a baseline)
BASELINES = ('kinematic', 'fixed', 'martins')
#: every goal the bench judges, by target id (the target's text says what is measured on what)
TARGETS = {
    # tracking, on every kobuki-* and fault-* scenario
    'floor_ratio_eight': 1.5,  # MRAC RMS / floor on kobuki-eight, theta plant (<=)
    'tv_ratio': 3.0,  # MRAC command variation / kinematic-only's, v and w, wheel plant (<=)
    'payload_vs_fixed': 0.7,  # MRAC / fixed RMS with a 5 kg payload (<=)
    'payload_vs_kinematic': 0.5,  # MRAC / kinematic-only RMS with a 5 kg payload (<=)
    'recovery_s': 5.0,  # back within RECOVERY_ERROR after a fault [s] (<=)
    # identification
    'held_out_r2': 0.95,  # held-out free-run R^2, worst of v, w and the plants (>=)
    # tune-gains (default search) on the identified twin, run on the wheel plant
    'gain_transfer_rms': 1.0,  # MRAC odometry RMS, tuned / default gains, worst plant (<=)
    # Monte-Carlo
    'mc_failures': 0,  # failures of the MRAC (<=)
    'mc_wall_s': 60.0,  # wall time of the wheel-plant Monte-Carlo [s] (<=)
    # compute, latency, speed
    'step_median_us': 100.0,  # core step (kinematic + MRAC + RLS) median [us] (<=)
    'latency_ratio': 1.3,  # odom -> cmd_vel, chain / bare relays, default executor, median (<=)
    'latency_ratio_events': 1.1,  # the same, relays on the nodes' executor, median and p99 (<=)
    'lockstep_rtf': 20.0,  # lockstep node chain real-time factor (>=)
    'lockstep_period_ratio': 1.2,  # lockstep control period / round of a 3-relay ring (<=)
    'offline_rtf_wheels': 200.0,  # offline simulator real-time factor, wheel plant (>=)
    'offline_rtf_theta': 500.0,  # offline simulator real-time factor, theta plant (>=)
    # memory: resident size against a bare rclpy node started the same way
    'memory_node_ratio': 1.3,  # each node process, after start and after the run (<=)
    'memory_bringup_ratio': 1.5,  # the one-process bringup, after start and after the run (<=)
}

#: the target names of the latency section: the default executor's, then like for like
LATENCY_TARGET = 'latency ratio chain / relays on the default executor (median)'
LATENCY_EVENTS_TARGETS = ('latency ratio chain / relays on the same executor (median)',
                          'latency ratio chain / relays on the same executor (p99)')
#: the target name of the lockstep period
LOCKSTEP_PERIOD_TARGET = 'lockstep control period / one round of three bare relays in a ring'


def _target(name, value, target, ok, note=''):
    return {'target': name, 'value': value, 'goal': target,
            'status': 'n/a' if ok is None else ('PASS' if ok else 'MISS'), 'note': note}


def _gain_transfer_targets(rows):
    """Return the targets of tune-gains checked on the wheel plant (default search judged)."""
    out = []
    for name in ('kinematic', 'all'):
        sel = [r for r in rows or () if r['search'] == name]
        if not sel:
            continue
        ratio = {r['config']: r['plant']['tuned']['mrac']['rms']
                 / r['plant']['default']['mrac']['rms'] for r in sel}
        tv = {}
        for r in sel:
            ours, kin = r['plant']['tuned']['mrac'], r['plant']['tuned']['kinematic']
            tv[r['config']] = max(ours['tv_v'] / kin['tv_v'], ours['tv_w'] / kin['tv_w'])
        worst, worst_tv = max(ratio, key=ratio.get), max(tv, key=tv.get)
        what = ('tune-gains on the identified twin (default search: the kinematic law), on the '
                'wheel plant' if name == 'kinematic' else
                'tune-gains --search all on the identified twin, on the wheel plant '
                '(opt-in, for information)')
        judged = name == 'kinematic'
        goal, goal_tv = TARGETS['gain_transfer_rms'], TARGETS['tv_ratio']
        out.append(_target(f'{what}: MRAC odometry RMS tuned / default gains (worst plant)',
                           ratio[worst], f'<= {goal}' if judged else 'reported',
                           ratio[worst] <= goal if judged else None, f'worst: {worst}'))
        out.append(_target(f'{what}: MRAC command variation / kinematic only, tuned gains '
                           '(worst plant, v or w)', tv[worst_tv],
                           f'<= {goal_tv}' if judged else 'reported',
                           tv[worst_tv] <= goal_tv if judged else None, f'worst: {worst_tv}'))
    return out


def _tracking_targets(row, key, label):
    """Return the tracking targets of one compensator (``key``) on one row of the section."""
    out = []
    ctl = row['controllers']
    name, plant = row['scenario'], row['plant']
    if not name.startswith(('kobuki-', 'fault-')) or key not in ctl:
        return out
    ours = ctl[key]['rms']
    tag = f'{name} ({plant} plant)'
    beaten = [(b, ctl[b]['rms']) for b in BASELINES if b in ctl
              and ours > ctl[b]['rms'] * (1.0 + 1e-9) + ZERO_RMS]
    note = '; '.join(f'{b} is lower ({mm(r)} mm vs {mm(ours)} mm)' for b, r in beaten)
    out.append(_target(f'{label} odometry RMS [mm] <= every baseline on {tag}',
                       ours * 1e3, 'min(' + ', '.join(BASELINES) + ')', not beaten,
                       note))
    if plant != 'wheels':
        return out
    if 'kinematic' in ctl:
        kin = ctl['kinematic']
        ratio = max(ctl[key]['tv_v'] / max(kin['tv_v'], 1e-9),
                    ctl[key]['tv_w'] / max(kin['tv_w'], 1e-9))
        goal = TARGETS['tv_ratio']
        out.append(_target(f'{label} command variation / kinematic-only on {tag}', ratio,
                           f'<= {goal:g} (v and w)', ratio <= goal,
                           '' if ratio <= goal else
                           f'TV v {ctl[key]["tv_v"]:.2f} vs {kin["tv_v"]:.2f}, '
                           f'w {ctl[key]["tv_w"]:.2f} vs {kin["tv_w"]:.2f}; '
                           f'fallbacks {ctl[key].get("fallbacks")}'))
    if name == 'kobuki-payload':
        for b in ('fixed', 'kinematic'):
            goal = TARGETS[f'payload_vs_{b}']
            if b in ctl:
                r = ours / ctl[b]['rms']
                out.append(_target(f'{label} / {b} with a 5 kg payload ({plant} plant)', r,
                                   f'<= {goal:g}', r <= goal,
                                   '' if r <= goal else
                                   f'{mm(ours)} mm vs {mm(ctl[b]["rms"])} mm'))
    rec = ctl[key].get('recovery')
    if rec is not None:
        goal = TARGETS['recovery_s']
        out.append(_target(f'{label} back within {RECOVERY_ERROR * 100:g} cm after the '
                           f'fault of {name} [s]', rec, f'<= {goal:g}',
                           rec <= goal, '' if rec <= goal else
                           'the robot is behind the moving reference after the fault '
                           'and closes the gap at most at the speed limit; kinematic '
                           f'only: {fmt(ctl.get("kinematic", {}).get("recovery"), 2)} '
                           's'))
    ok = ctl[key]['finite'] and ctl[key]['within_limits']
    if not ok:
        out.append(_target(f'{label} commands finite and within the limits on {tag}',
                           False, 'True', False, 'a non-finite or out-of-limit command'))
    return out


def evaluate_targets(results):
    """
    Judge the measured numbers against the goals of :data:`TARGETS`.

    Parameters
    ----------
    results : dict
        The sections' results (as :func:`kobuki_mrac.bench.cli.run_bench` collects them).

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
            for key, label in (('mrac', 'MRAC'), ('mrac_robot', 'MRAC (robot file)')):
                if key == 'mrac' or row['plant'] == 'wheels':
                    out += _tracking_targets(row, key, label)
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
        goal = TARGETS['held_out_r2']
        out.append(_target('identification from a wheel-plant bag: held-out free-run R^2 '
                           '(worst of v, w, every configuration)', low,
                           f'>= {goal}', low >= goal, '' if low >= goal else
                           f'worst: {worst.get("config", "?")}; the theta model misses the '
                           'wheel plant (see the README: where the theta model misses)'))
    out.extend(_gain_transfer_targets(results.get('gain_transfer')))
    for mc in (results.get('montecarlo_wheels'), results.get('montecarlo')):
        if not mc:
            continue
        s = mc['controllers'].get('mrac')
        if s is not None:
            note = ''
            if s['failures']:
                note = (f'failed runs {s["failed_runs"][:10]}'
                        + (f', errors {s["errors"][:3]}' if s['errors'] else ''))
            goal = TARGETS['mc_failures']
            out.append(_target(f'Monte-Carlo failures of MRAC ({mc["runs"]} {mc["kind"]} '
                               'plants)', s['failures'], f'{goal}', s['failures'] <= goal, note))
            if mc['kind'] == 'wheels':
                wall = TARGETS['mc_wall_s']
                out.append(_target(f'Monte-Carlo wall time ({mc["runs"]} runs x '
                                   f'{len(mc["controllers"])} controllers, {mc["workers"]} '
                                   'workers) [s]', mc['wall_time'], f'<= {wall:g}',
                                   mc['wall_time'] <= wall,
                                   '' if mc['wall_time'] <= wall else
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
        rows = [(LATENCY_EVENTS_TARGETS[0], 'ratio_events', 'relay_events', 'median_ms',
                 'latency_ratio_events'),
                (LATENCY_EVENTS_TARGETS[1], 'ratio_events_p99', 'relay_events', 'p99_ms',
                 'latency_ratio_events'),
                (LATENCY_TARGET, 'ratio', 'relay', 'median_ms', 'latency_ratio')]
        for name, key, relay, stat, goal_id in rows:
            goal = TARGETS[goal_id]
            if 'error' in lat:
                out.append(_target(name, None, f'<= {goal}', None, lat['error']))
                continue
            ratio = lat.get(key)
            note = ''
            if ratio is not None and ratio > goal:
                extra = lat['chain'][stat] - lat[relay][stat]
                note = (f'the chain adds {extra:.3f} ms per message over two bare relays '
                        f'({stat[:-3]}); see where_the_time_goes.latency')
            out.append(_target(name, ratio, f'<= {goal}', None if ratio is None else
                               ratio <= goal, note))
    speed = results.get('speed')
    if speed:
        ls = speed.get('lockstep', {})
        goal = TARGETS['lockstep_rtf']
        if ls.get('available'):
            rtf = ls['real_time_factor']
            note = '' if rtf >= goal else 'see where_the_time_goes.lockstep'
            out.append(_target('lockstep chain real-time factor', rtf, f'>= {goal:g}',
                               rtf >= goal, note))
        else:
            out.append(_target('lockstep chain real-time factor', None, f'>= {goal:g}', None,
                               ls.get('reason', 'not available')))
        goal = TARGETS['lockstep_period_ratio']
        ratio = ls.get('period_ratio') if ls.get('available') else None
        name = f'{LOCKSTEP_PERIOD_TARGET} ({ls.get("plant", "wheels")} plant)'
        note = ls.get('reason', 'not available') if not ls.get('available') else ''
        if ratio is not None and ratio > goal:
            note = (f'{ls["period_us"]:.0f} us per control period against '
                    f'{ls["ring_round_us"]:.0f} us per round; see where_the_time_goes.lockstep')
        out.append(_target(name, ratio, f'<= {goal:g}', None if ratio is None else
                           ratio <= goal, note))
        for plant in PLANTS:
            goal = TARGETS[f'offline_rtf_{plant}']
            off = speed['offline'][plant]['real_time_factor']
            out.append(_target(f'offline simulator real-time factor ({plant} plant)', off,
                               f'>= {goal:g}', off >= goal,
                               '' if off >= goal else 'see where_the_time_goes.offline'))
    out.extend(_memory_targets(results.get('memory')))
    return out


def _memory_targets(mem):
    """Judge the memory section: each node process, the bringup, the tools' imports."""
    if not mem:
        return []
    if 'error' in mem:
        return [_target('memory: node processes / bare rclpy node (VmRSS)', None,
                        f'<= {TARGETS["memory_node_ratio"]:g}', None, mem['error'])]
    out = []
    loaded = {}
    for phase, goal_id in (('nodes', 'memory_node_ratio'), ('bringup', 'memory_bringup_ratio')):
        goal = TARGETS[goal_id]
        sim = mem[phase]['sim_time']
        for name, d in mem[phase]['processes'].items():
            ratio = max(d['ratio_start'], d['ratio_end'])
            what = 'kobuki_mrac bringup --lockstep' if phase == 'bringup' else f'{name} process'
            note = (f'{d["start"]["rss_mb"]:.1f} MB ({d["ratio_start"]:.2f} x) after start, '
                    f'{d["end"]["rss_mb"]:.1f} MB ({d["ratio_end"]:.2f} x) after '
                    f'{fmt(sim["end"], 0)} s of lockstep')
            if ratio > goal:
                note += '; see where_the_time_goes.memory'
            out.append(_target(f'memory: {what} / bare rclpy node (VmRSS)', ratio,
                               f'<= {goal:g}', ratio <= goal, note))
            if phase == 'nodes' and d['tool_imports']:
                loaded[name] = d['tool_imports']
    note = '; '.join(f'{n}: {", ".join(m)}' for n, m in loaded.items())
    out.append(_target('memory: node processes that loaded ' + ', '.join(TOOL_IMPORTS),
                       len(loaded), '0', not loaded, note))
    return out
