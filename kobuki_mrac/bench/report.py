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

"""The bench's report: the Markdown of ``bench.md`` (also printed) and the files of ``--out``."""

import os

from kobuki_mrac.bench.figures import write_figures
from kobuki_mrac.bench.gains import GAIN_SCENARIO
from kobuki_mrac.bench.simulation import CONTROLLERS
from kobuki_mrac.bench.targets import TARGETS
from kobuki_mrac.bench.text import fmt, fmt_value, md_table, mm
from kobuki_mrac.bench.tracking import RECOVERY_ERROR
from kobuki_mrac.tools.common import write_json

__all__ = ['tracking_markdown', 'memory_markdown', 'markdown_report', 'write_report']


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
            rms = mm(m['rms'], 2)
            if k == 'mrac':
                rms = f'**{rms}**'
            rec = m.get('recovery')
            body.append((f'`{r["scenario"]}`' if first else '',
                         r['plant'] if first else '', win if first else '',
                         CONTROLLERS.get(k, k), rms, mm(m['max'], 1),
                         mm(m['rms_true'], 2), mm(m['rms_drift'], 2),
                         fmt(m['tv_v'], 2), fmt(m['tv_w'], 2),
                         '' if rec is None else fmt(rec, 2),
                         '' if m.get('fallbacks') is None else m['fallbacks']))
            first = False
    parts.append(md_table(['scenario', 'plant', 'window [s]', 'controller',
                           'odom RMS [mm]', 'odom max [mm]', 'true RMS [mm]',
                           'drift RMS [mm]', 'TV v', 'TV w', 'recovery [s]',
                           'fallbacks'], body))
    return '\n'.join(parts)


def _creep_text(integ):
    """Return ``alpha a / b, tau c / d s`` of a creep's summary (``WheelIntegralFit.summary``)."""
    return (f"alpha {integ['alpha'][0]:.3f} / {integ['alpha'][1]:.3f}, "
            f"tau {integ['tau'][0]:.2f} / {integ['tau'][1]:.2f} s")


def markdown_report(results):
    """
    Format the results as Markdown (the tables of ``bench.md``, also printed).

    Parameters
    ----------
    results : dict
        What :func:`write_report` writes to ``bench.json``.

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
        parts.append(md_table(['target', 'measured', 'goal', 'status', 'note'], [
            (t['target'], fmt_value(t['value']), t['goal'], f'**{t["status"]}**', t['note'])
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
                     f'command variation is <= {TARGETS["tv_ratio"]:g} x the kinematic-only '
                     "command's. The L1 mode is measured the same way beside it (reported, not "
                     'judged).\n')
        parts.append(md_table(['member', 'kinematic [mm]', 'MRAC [mm]', 'MRAC / kinematic',
                               'TV ratio v', 'TV ratio w', 'fallbacks', 'status',
                               'L1 [mm]', 'L1 TV ratio v / w', 'L1 status'], [
            (r['member'], mm(r['kinematic']['rms'], 2), mm(r['mrac']['rms'], 2),
             fmt(r['mrac']['rms'] / r['kinematic']['rms'], 3), fmt(r['tv_ratio'][0], 2),
             fmt(r['tv_ratio'][1], 2), r['mrac']['fallbacks'],
             'PASS' if r['ok'] else 'MISS', mm(r['l1']['rms'], 2),
             f'{fmt(r["l1_tv_ratio"][0], 2)} / {fmt(r["l1_tv_ratio"][1], 2)}',
             'pass' if r['l1_ok'] else 'miss') for r in rob]))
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
        parts.append(md_table(['controller', 'failures', 'median RMS [mm]', 'p90 [mm]',
                               'max [mm]'], [
            (CONTROLLERS.get(c, c), f'{st["failures"]} / {mc["runs"]}', mm(st['median']),
             mm(st['p90']), mm(st['max'])) for c, st in mc['controllers'].items()]))
    ident = results.get('identification')
    if ident:
        parts.append('## Identification of the wheel plant\n')
        parts.append('An open-loop excitation recorded as a rosbag2 bag, identified with the '
                     "bag tools (`kobuki_mrac tune`'s identification, delay searched), then the "
                     'identified theta run free on a second, independent run: its free-run R^2 '
                     'there.\n')
        parts.append(md_table(['plant', 'theta1', 'theta2', 'theta3', 'theta4', 'theta5',
                               'theta6', 'delay', 'free-run R^2 v (same bag)',
                               'held-out R^2 v', 'held-out R^2 w'], [
            (r['config'],) + tuple(f'{x:.4g}' for x in r['theta'])
            + (r['delay_steps'], fmt(r['fit']['v']['free_run']['r2']),
               fmt(r['held_out_r2'][0]), fmt(r['held_out_r2'][1])) for r in ident]))
    gains = results.get('gain_transfer')
    if gains:
        parts.append('`kobuki_mrac tune-gains` on each identified twin (Nelder-Mead from the '
                     f'defaults, {GAIN_SCENARIO}, the odometry RMS as the cost), the tuned gains '
                     'then run on the wheel plant the bag came from (MRAC with the supervisor); '
                     'command variation as a ratio to kinematic only with the same kinematic '
                     'law:\n')
        rows = []
        for r in gains:
            d, t = r['plant']['default'], r['plant']['tuned']
            tv = max(t['mrac']['tv_v'] / t['kinematic']['tv_v'],
                     t['mrac']['tv_w'] / t['kinematic']['tv_w'])
            rows.append((r['config'], r['search'], ', '.join(
                f'{k} {v:.4g}' for k, v in r['gains'].items()),
                mm(r['twin']['default']), mm(r['twin']['tuned']), mm(d['mrac']['rms']),
                mm(t['mrac']['rms']), fmt(tv, 2), mm(t['kinematic']['rms'])))
        parts.append(md_table(['plant', 'search', 'tuned gains', 'twin: default [mm]',
                               'twin: tuned [mm]', 'plant: default [mm]', 'plant: tuned [mm]',
                               'plant: tuned variation / kinematic', 'plant: kinematic only, '
                               'tuned law [mm]'], rows))
    steps = results.get('step_responses')
    if steps:
        parts.append('Step responses of the wheel plant (0.3 m/s, 1.5 rad/s, true velocities):'
                     '\n')
        parts.append(md_table(['plant', 'channel', 't63 [s]', 'overshoot'], [
            (r['config'], r['channel'], fmt(r['t63'], 2), f'{r["overshoot"] * 100:.1f} %')
            for r in steps]))
    vel = results.get('velocity')
    if vel:
        parts.append('## Velocity tracking behind a velocity source (drop-in mode)\n')
        integ = vel.get('integral')
        fit = f' (here {_creep_text(integ)})' if integ else ''
        parts.append('RMS of the measured minus the requested velocity (requested shifted by '
                     'the one-packet delay), compensator over pass-through, on the wheel-level '
                     'base with every Kobuki effect on: config/nav2.yaml with the dropin.yaml '
                     "that kobuki_mrac calibrate writes (the inverse of the wheel loops' creep, "
                     f'identified first on a calibration run of its own{fit}, no adaptive '
                     'law), and config/nav2.yaml alone (the MRAC, before a calibration) beside '
                     'it. Oracle: '
                     "predictive control on the true base's state, one request ahead; floor: "
                     'a perfect base behind a compensator that does not predict the requests '
                     '(each change of the request one sample late). Both as ratios to the '
                     'pass-through; `*`: a channel never requested.\n')
        parts.append(vel['markdown'] + '\n')
        mis = vel.get('mismatch')
        if mis:
            parts.append('The same inverse on wheel loops unlike the nominal one (the shipped '
                         "values on a robot whose firmware gains differ), and each loop's own "
                         "calibration (refused: the fit fails calibrate's checks, "
                         "config/nav2.yaml's MRAC stays); compensator / pass-through, no "
                         'payload:\n')
            parts.append(mis['markdown'])
    creep = results.get('creep')
    if creep:
        integ = creep['integral']
        parts.append("## The wheel loops' creep inverted behind the paired chain\n")
        parts.append('Odometry-tracking RMS and command variation on the wheel-level scenarios, '
                     "with and without the inverse of the wheel loops' creep (the compensator's "
                     '`integral.*`), identified once on a calibration run of the nominal '
                     f'TurtleBot2 ({_creep_text(integ)}) and kept for every scenario; then the '
                     'robustness family (kobuki-eight with one property of the base changed at '
                     "a time, the same inverse kept: wrong where the firmware's gains differ); "
                     'variation as a ratio to the kinematic-only command. Reported, not '
                     'judged.\n')
        parts.append(creep['markdown'])
    comp = results.get('compute')
    if comp:
        parts.append('## Compute\n')
        parts.append(f'One control step in the closed loop of `kobuki-eight`, {comp["steps"]} '
                     f'steps, time.perf_counter_ns; the control period is 20 ms.\n')
        parts.append(md_table(['step', 'median [us]', 'p99 [us]', 'mean [us]', 'max [us]',
                               'median / period'], [
            (label, fmt(s['median_us'], 1), fmt(s['p99_us'], 1), fmt(s['mean_us'], 1),
             fmt(s['max_us'], 1), f'{s["median_us"] / comp["period_us"] * 100:.2f} %')
            for label, s in (('kinematic + MRAC + RLS', comp['mrac']),
                             ('kinematic + Martins', comp['martins']))]))
    lat = results.get('latency')
    if lat:
        parts.append('## Latency\n')
        if 'error' in lat:
            parts.append(f'Not measured: {lat["error"]}\n')
        else:
            parts.append(f'odom -> cmd_vel, {lat["rate_hz"]:g} Hz, {lat["seconds"]:g} s, '
                         f'interleaved; ROS_DOMAIN_ID {lat["domain_id"]}. The node processes '
                         'spin on the EventsExecutor; like for like (relays on it too): ratio '
                         f'of the medians {fmt(lat.get("ratio_events"), 2)}, of the p99 '
                         f'{fmt(lat.get("ratio_events_p99"), 2)}; relays on the default '
                         f'executor: {fmt(lat["ratio"], 2)} (p99: '
                         f'{fmt(lat.get("ratio_p99"), 2)}).\n')
            paths = [('kinematic_controller + mrac_compensator', 'chain'),
                     ('two bare relays, EventsExecutor', 'relay_events'),
                     ('two bare relays, default executor', 'relay')]
            parts.append(md_table(['path', 'n', 'lost', 'median [ms]', 'p90 [ms]', 'p99 [ms]',
                                   'mean [ms]', 'max [ms]'], [
                (label, s['n'], s['lost'], fmt(s['median_ms']), fmt(s['p90_ms']),
                 fmt(s.get('p99_ms')), fmt(s['mean_ms']), fmt(s['max_ms']))
                for label, s in ((lb, lat[k]) for lb, k in paths if k in lat)]))
    speed = results.get('speed')
    if speed:
        parts.append('## Speed\n')
        ls = speed['lockstep']
        body = [(f'offline simulator (kobuki-eight, mrac, {plant} plant)', f'{o["duration"]:g}',
                 fmt(o['wall_time']), fmt(o['real_time_factor'], 0))
                for plant, o in speed['offline'].items()]
        if ls.get('available'):
            body.append(('lockstep node chain (kobuki-eight, mrac)', f'{ls["duration"]:g}',
                         fmt(ls['wall_time']), fmt(ls['real_time_factor'], 1)))
            if 'ring' in ls:
                parts.append(f'Lockstep control period {fmt(ls["period_us"], 0)} us against '
                             f'{fmt(ls["ring_round_us"], 0)} us per round of three bare relays '
                             f'in a ring on the same executor (before and after the chain: '
                             + ', '.join(f'{r["round_us"]:.0f}' for r in ls['ring'])
                             + f' us): {fmt(ls["period_ratio"], 2)} x.\n')
        else:
            body.append(('lockstep node chain', '', '', ls.get('reason', 'not available')))
        parts.append(md_table(['run', 'simulated [s]', 'wall [s]', 'real-time factor'], body))
    mem = results.get('memory')
    if mem:
        parts.append('## Memory\n')
        parts.append(memory_markdown(mem))
    wt = results.get('where_the_time_goes')
    if wt:
        parts.append('## Where the time goes (missed speed targets)\n')
        for key, prof in wt.items():
            if 'error' in prof:
                parts.append(f'`{key}`: not profiled ({prof["error"]})\n')
                continue
            if key == 'memory':
                for name, b in prof.items():
                    parts.append(f'`memory` of {name}: {b["extra_mb"]:.1f} MB over the bare '
                                 f'node, {b["modules"]} modules imported against '
                                 f'{b["bare_modules"]}; resident size by mapping:\n')
                    parts.append(md_table(['mapping', 'process [MB]', 'bare [MB]',
                                           'extra [MB]'], [
                        (r['mapping'], f'{r["rss_mb"]:.1f}', f'{r["bare_mb"]:.1f}',
                         f'{r["extra_mb"]:+.1f}') for r in b['by_mapping']]))
                continue
            if 'processes' in prof:
                parts.append(f'`{key}`: each process of a latency run under cProfile, busy time '
                             f'(everything but waiting for messages) per odometry message; '
                             f'{prof["note"]}:\n')
                parts.append(md_table(['process', 'busy per message [us]', 'areas'], [
                    (name, fmt(pp.get('busy_us_per_message'), 0),
                     pp['error'] if 'error' in pp else ', '.join(
                         f'{a["area"]} {a["share"] * 100:.0f} %' for a in pp['by_area'][:5]))
                    for name, pp in prof['processes'].items()]))
                continue
            if 'callbacks_us' in prof:
                parts.append(f'`{key}`: the callbacks on the path odom -> cmd_vel, called '
                             f'directly in one process ({prof["n"]} messages, median):\n')
                parts.append(md_table(['callback', 'median [us]'], [
                    (k, f'{v:.1f}') for k, v in prof['callbacks_us'].items()]
                    + [('**chain total**', f'{prof["chain_us"]:.1f}'),
                       ('**relay total**', f'{prof["relay_us"]:.1f}')]))
                prof = prof['profile']
            parts.append(f'`{key}` (cProfile, own time by area; total {prof["total_s"]:.3f} s):'
                         '\n')
            parts.append(md_table(['area', 'own time [s]', 'share'], [
                (a['area'], f'{a["tottime_s"]:.3f}', f'{a["share"] * 100:.1f} %')
                for a in prof['by_area']]))
            parts.append(md_table(['function', 'calls', 'own time [s]', 'share'], [
                (f'`{t["function"]}`', t['calls'], f'{t["tottime_s"]:.3f}',
                 f'{t["share"] * 100:.1f} %') for t in prof['top']]))
    return '\n'.join(parts)


def memory_markdown(mem):
    """
    Format the memory section as Markdown.

    Parameters
    ----------
    mem : dict
        From :func:`kobuki_mrac.bench.memory.run_memory`.

    Returns
    -------
    str
        A paragraph and the table.

    """
    if 'error' in mem:
        return f'Not measured: {mem["error"]}\n'
    parts = [f'VmRSS [MB] after {mem["start_sim"]:g} s and after {mem["sim_seconds"]:g} s of '
             'simulated lockstep running (`kobuki-eight`), against a bare rclpy node (one '
             'publisher, one subscription, a 50 Hz timer) read at the same moment; every '
             'process runs under `python -X importtime`, which lists its imports.\n']
    body = []
    for phase in ('nodes', 'bringup'):
        ph = mem[phase]
        b = ph['bare']
        for name, d in ph['processes'].items():
            body.append((name, fmt(d['start']['rss_mb'], 1), fmt(d['end']['rss_mb'], 1),
                         fmt(d['end'].get('hwm_mb'), 1), fmt(d['ratio_start'], 2),
                         fmt(d['ratio_end'], 2), d['modules'],
                         ', '.join(d['tool_imports']) or 'none'))
        body.append((f'bare node (beside {"the nodes" if phase == "nodes" else "bringup"})',
                     fmt(b['start']['rss_mb'], 1), fmt(b['end']['rss_mb'], 1),
                     fmt(b['end'].get('hwm_mb'), 1), '1', '1',
                     mem['bare']['modules'], ', '.join(mem['bare']['tool_imports']) or 'none'))
    parts.append(md_table(['process', 'after start', 'after the run', 'peak', 'ratio start',
                           'ratio end', 'modules', 'tool imports'], body))
    return '\n'.join(parts)


def write_report(folder, results, plots=True):
    """
    Write the figures (with ``plots``), then ``bench.json`` and ``bench.md`` into ``folder``.

    ``bench.json`` lists the names of the figures written beside it under ``figures``.

    Parameters
    ----------
    folder : str
        An existing folder (the temporary one of :func:`kobuki_mrac.tools.common.output_dir`).
    results : dict
        What :func:`kobuki_mrac.bench.cli.run_bench` returns.
    plots : bool
        Write the PNG figures (:func:`kobuki_mrac.bench.figures.write_figures`).

    Returns
    -------
    str
        The Markdown report (:func:`markdown_report`).

    """
    # the figures first, so that bench.json lists the files beside it (none without plots)
    results['figures'] = write_figures(results, folder) if plots else []
    md = markdown_report(results)
    write_json(os.path.join(folder, 'bench.json'), results)
    with open(os.path.join(folder, 'bench.md'), 'w') as f:
        f.write(md)
    return md
