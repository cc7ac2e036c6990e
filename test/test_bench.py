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
Tests of ``kobuki_mrac bench`` (the package kobuki_mrac.bench): the parts that need no ROS.

A small run (tracking on one scenario, a 3-run Monte-Carlo, 200 timed steps) through the CLI;
the JSON structure, finite numbers and the files written. No timing assertions: the timings
are only checked to be finite and positive.
"""

import cProfile
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from kobuki_mrac import cli
from kobuki_mrac.bench.montecarlo import (draw_montecarlo, draw_montecarlo_physical,
                                          MC_CONTROLLERS)
from kobuki_mrac.bench.profiling import process_profile
from kobuki_mrac.bench.simulation import CONTROLLERS
from kobuki_mrac.bench.targets import evaluate_targets, TARGETS


def _gain_row(search, default_rms, tuned_rms, tv):
    """Return a row of the gain transfer (the MRAC's RMS, its (v, w) variation; kinematic 0.2)."""
    def run(rms, tv_v, tv_w):
        return {'mrac': {'rms': rms, 'max': rms, 'tv_v': tv_v, 'tv_w': tv_w},
                'kinematic': {'rms': 1e-2, 'max': 1e-2, 'tv_v': 0.2, 'tv_w': 0.2}}
    return {'config': 'hard, 0 kg', 'search': search, 'gains': {},
            'twin': {'default': 1e-3, 'tuned': 5e-4},
            'plant': {'default': run(default_rms, 0.2, 0.2), 'tuned': run(tuned_rms, *tv)}}


def _finite(x):
    return isinstance(x, (int, float)) and math.isfinite(x)


@pytest.fixture(scope='module')
def small_run(tmp_path_factory):
    """Run the ROS-free sections once through the CLI; yield (out folder, JSON)."""
    out = tmp_path_factory.mktemp('bench') / 'out'
    rc = cli.main(['bench', '--', '--quick', '--sections',
                   'tracking,montecarlo,identification,compute', '--scenarios', 'kobuki-eight',
                   '--mc-runs', '3', '--mc-workers', '1', '--mc-duration', '20',
                   '--compute-steps', '200', '--out', str(out)])
    assert rc == 0
    with open(out / 'bench.json') as f:
        return out, json.load(f)


def test_files_written(small_run):
    """The report, the JSON and the figures are written, and no temporary folder is left."""
    out, _ = small_run
    names = set(os.listdir(out))
    assert {'bench.json', 'bench.md', 'tracking_rms.png', 'montecarlo_rms.png',
            'plant_steps.png'} <= names
    md = (out / 'bench.md').read_text()
    for title in ('## Targets', '## Tracking', '## Monte-Carlo (wheels plant)',
                  '## Monte-Carlo (theta plant)', '## Identification of the wheel plant',
                  '## Compute'):
        assert title in md
    assert not [n for n in os.listdir(out.parent) if n.startswith('.out.')]


def test_json_lists_the_figures_written_beside_it(small_run):
    """bench.json is written after the figures and names each PNG of the folder."""
    out, res = small_run
    pngs = sorted(n for n in os.listdir(out) if n.endswith('.png'))
    assert pngs and sorted(res['figures']) == pngs


def test_json_without_plots_lists_no_figures(tmp_path):
    from kobuki_mrac.bench.machine import machine_info
    from kobuki_mrac.bench.report import write_report
    write_report(str(tmp_path), {'machine': machine_info(), 'quick': True, 'sections': []},
                 plots=False)
    assert json.loads((tmp_path / 'bench.json').read_text())['figures'] == []
    assert sorted(os.listdir(tmp_path)) == ['bench.json', 'bench.md']


def test_machine_and_sections(small_run):
    """The machine is described and only the asked sections ran."""
    _, res = small_run
    m = res['machine']
    for key in ('platform', 'cpu', 'python', 'numpy', 'scipy'):
        assert isinstance(m[key], str) and m[key]
    assert res['quick'] is True
    assert res['sections'] == ['tracking', 'montecarlo', 'identification', 'compute']
    assert 'latency' not in res and 'speed' not in res and 'robustness' not in res


def test_tracking_structure(small_run):
    """
    kobuki-eight is run on the wheel plant and on the theta plant, every controller.

    On the wheel plant (every sensing effect on) the MRAC's odometry RMS is measured at 7.02 mm
    against 23.35 mm kinematic-only (0.30 x): asserted <= 0.5 x kinematic (a 2x regression
    fails), and its command variation within 3 x the kinematic-only command's (measured
    1.09 x / 1.08 x).
    """
    _, res = small_run
    rows = {r['plant']: r for r in res['tracking']}
    assert set(rows) == {'wheels', 'theta'}
    for row in rows.values():
        assert row['scenario'] == 'kobuki-eight'
        assert set(row['controllers']) == set(CONTROLLERS)
        for m in row['controllers'].values():
            for key in ('rms', 'max', 'rms_true', 'max_true', 'rms_drift', 'iae', 'tv_v',
                        'tv_w'):
                assert _finite(m[key]) and m[key] >= 0.0, (key, m)
            assert m['max'] >= m['rms'] and m['max_true'] >= m['rms_true']
            assert m['finite'] and m['within_limits']
    wh = rows['wheels']['controllers']
    assert wh['mrac']['rms'] <= 0.5 * wh['kinematic']['rms']
    assert wh['mrac']['tv_v'] <= 3.0 * wh['kinematic']['tv_v']
    assert wh['mrac']['tv_w'] <= 3.0 * wh['kinematic']['tv_w']
    assert wh['mrac']['fallbacks'] == 0


def test_montecarlo_structure(small_run):
    """
    Both Monte-Carlo kinds run the same draws for every controller; the MRAC never fails.

    The theta plants (no integral action) also run the plain law (``mrac_plain``).
    """
    _, res = small_run
    for key, kind, extra in (('montecarlo_wheels', 'wheels', ()),
                             ('montecarlo', 'theta', ('mrac_plain',))):
        mc = res[key]
        assert mc['kind'] == kind and mc['runs'] == 3 and len(mc['draws']) == 3
        assert set(mc['controllers']) == set(MC_CONTROLLERS + extra)
        for s in mc['controllers'].values():
            assert len(s['rms']) == 3
            assert 0 <= s['failures'] <= 3
            assert all(_finite(r) and r >= 0.0 for r in s['rms'] if math.isfinite(r))
        assert mc['controllers']['mrac']['failures'] == 0


def test_identification_structure(small_run):
    """
    The quick identification (hard floor, 40 s runs) through a real bag.

    Measured held-out free-run R^2 0.97-0.98 for v and w; asserted >= 0.95 (the target).
    """
    _, res = small_run
    (row,) = res['identification']
    assert row['config'] == 'hard, 0 kg'
    assert len(row['theta']) == 6 and all(_finite(x) for x in row['theta'])
    assert row['delay_steps'] == 1  # the plant's one-packet delay, found by the search
    assert min(row['held_out_r2']) >= 0.95
    assert len(res['step_responses']) == 8


def test_gain_transfer_structure(small_run):
    """
    tune-gains on the quick run's twin (budget 8), the tuned gains run on the wheel plant.

    Measured (2026-12-22, unit_dc_gain, the warm-up from the first command): the default search
    (zeta, b) 7.02 -> 3.40 mm on the plant (0.48 x), command variation 1.35 x kinematic only's
    (6.73 -> 5.60 mm, 1.38 x with the plain law); asserted: tuned <= default on the plant (the
    target) and <= 2 x the measured variation ratio.
    """
    _, res = small_run
    rows = {r['search']: r for r in res['gain_transfer']}
    assert set(rows) == {'kinematic', 'all'}
    assert set(rows['kinematic']['gains']) == {'zeta', 'b'}
    assert set(rows['all']['gains']) == {'a_m', 'gamma_scale', 'zeta', 'b', 'forgetting'}
    for r in rows.values():
        assert r['config'] == 'hard, 0 kg'
        assert r['twin']['tuned'] <= r['twin']['default']  # the best evaluated on the twin
        assert r['plant']['default'] == rows['kinematic']['plant']['default']
    plant = rows['kinematic']['plant']
    assert plant['tuned']['mrac']['rms'] <= plant['default']['mrac']['rms']
    t = plant['tuned']
    assert max(t['mrac']['tv_v'] / t['kinematic']['tv_v'],
               t['mrac']['tv_w'] / t['kinematic']['tv_w']) <= 2.8


def test_robustness_rows_carry_both_adaptive_modes():
    """Every member of the family is run with the MRAC (judged) and the L1 mode (reported)."""
    from kobuki_mrac.bench.report import markdown_report
    from kobuki_mrac.bench.robustness import run_robustness
    rows = run_robustness(duration=6.0)
    assert len(rows) == 15
    for r in rows:
        for key, pre in (('mrac', ''), ('l1', 'l1_')):
            assert _finite(r[key]['rms']) and r[key]['within_limits']
            tv = r[f'{pre}tv_ratio']
            assert len(tv) == 2 and all(_finite(x) for x in tv)
            assert isinstance(r[f'{pre}ok'], bool)
    from kobuki_mrac.bench.machine import machine_info
    text = markdown_report({'machine': machine_info(), 'quick': True, 'robustness': rows})
    assert 'L1 TV ratio v / w' in text and text.count('\n| ') >= 16


def test_compute_structure(small_run):
    """The timed steps are counted and their statistics are finite and ordered."""
    _, res = small_run
    c = res['compute']
    assert c['steps'] == 200
    for key in ('mrac', 'martins'):
        s = c[key]
        assert s['n'] == 200
        for k in ('median_us', 'p99_us', 'mean_us', 'max_us'):
            assert _finite(s[k]) and s[k] > 0.0
        assert s['p99_us'] >= s['median_us']


def test_targets_listed(small_run):
    """Every target is PASS, MISS or n/a; a miss says why."""
    _, res = small_run
    names = [t['target'] for t in res['targets']]
    assert any('every baseline on kobuki-eight (wheels plant)' in n for n in names)
    assert any('every baseline on kobuki-eight (theta plant)' in n for n in names)
    assert any('floor on kobuki-eight (theta plant)' in n for n in names)
    assert any(n.startswith('Monte-Carlo failures of MRAC') for n in names)
    assert any(n.startswith('Monte-Carlo wall time') for n in names)
    assert any(n.startswith('identification from a wheel-plant bag') for n in names)
    assert any(n.startswith('core step') for n in names)
    for t in res['targets']:
        assert t['status'] in ('PASS', 'MISS', 'n/a')


def test_draws_are_seeded_and_in_range():
    """The theta draws are seeded and inside their stated ranges."""
    a = draw_montecarlo(50, seed=7)
    assert a == draw_montecarlo(50, seed=7)
    assert a != draw_montecarlo(50, seed=8)
    nom = np.array([0.25, 0.25, 0.0, 1.0, 0.0, 1.0])
    for true, est in a:
        true, est = np.array(true), np.array(est)
        for i in (0, 1, 3, 5):
            assert 0.5 * nom[i] <= true[i] <= 1.5 * nom[i]
            assert 0.5 * true[i] <= est[i] <= 1.5 * true[i]
        assert np.all(np.abs(true[[2, 4]]) <= 0.02)
        assert np.all(est[[2, 4]] == 0.0)


def test_physical_draws_are_seeded_and_in_range():
    """The physical draws are seeded and inside the ranges the issue names."""
    a = draw_montecarlo_physical(40, seed=3)
    assert a == draw_montecarlo_physical(40, seed=3)
    assert a != draw_montecarlo_physical(40, seed=4)
    for d in a:
        assert 2.5 <= d['total_mass'] <= 10.0
        assert abs(d['top_mass'] + d['payload'] + 2.35 - d['total_mass']) < 1e-9 or \
            d['total_mass'] < 2.35 + d['top_mass']
        assert 13.0 <= d['battery'] <= 16.8 and 0.5 <= d['pid_gains'] <= 1.5
        assert d['floor'] in ('hard', 'carpet') and d['pid'] in ('factory', 'integral')
    assert {d['floor'] for d in a} == {'hard', 'carpet'}


def _ctl(rms, tv=(0.2, 1.0), recovery=None):
    out = {'rms': rms, 'ratio_floor': rms / 1e-3, 'rms_velocity_error': [1e-3, 1e-3],
           'tv_v': tv[0], 'tv_w': tv[1], 'finite': True, 'within_limits': True}
    if recovery is not None:
        out['recovery'] = recovery
    return out


def test_evaluate_targets_pass_and_miss():
    """The judge of the targets on made-up numbers: each target passes and misses as it should."""
    row = {'scenario': 'kobuki-payload', 'plant': 'wheels', 'window': [20, 60],
           'floor': {'rms_true': 1e-3},
           'controllers': {'kinematic': _ctl(4e-2, (0.2, 1.0)), 'fixed': _ctl(2e-3),
                           'mrac': _ctl(1.2e-3, (0.5, 3.5)), 'martins': _ctl(5e-4),
                           'mrac_dfl': _ctl(5e-5), 'mrac_robot': _ctl(4e-4, (0.5, 1.0))}}
    fault = {'scenario': 'fault-stall', 'plant': 'wheels', 'window': [20, 60],
             'floor': {'rms_true': 1e-3},
             'controllers': {'kinematic': _ctl(4e-2), 'mrac': _ctl(1e-2, recovery=6.0)}}
    res = {'tracking': [row, fault],
           'robustness': [{'member': 'a', 'ok': True}, {'member': 'b', 'ok': False}],
           'identification': [{'held_out_r2': [0.97, 0.94]}],
           'gain_transfer': [_gain_row('kinematic', 2e-3, 3e-3, (0.2, 0.5)),
                             _gain_row('all', 2e-3, 1e-3, (0.1, 0.9))],
           'montecarlo_wheels': {'runs': 3, 'kind': 'wheels', 'workers': 2, 'wall_time': 70.0,
                                 'controllers': {
                                     'mrac': {'failures': 0, 'failed_runs': [], 'errors': []}}},
           'compute': {'steps': 20000, 'mrac': {'median_us': 20.0}},
           'speed': {'lockstep': {'available': False, 'reason': 'not available (test)'},
                     'offline': {'wheels': {'real_time_factor': 150.0},
                                 'theta': {'real_time_factor': 600.0}}}}
    t = {x['target']: x for x in evaluate_targets(res)}
    beat = t['MRAC odometry RMS [mm] <= every baseline on kobuki-payload (wheels plant)']
    assert beat['status'] == 'MISS' and 'martins' in beat['note']  # mrac_dfl is no baseline
    tv = t['MRAC command variation / kinematic-only on kobuki-payload (wheels plant)']
    assert tv['status'] == 'MISS' and abs(tv['value'] - 3.5) < 1e-12
    assert t['MRAC / fixed with a 5 kg payload (wheels plant)']['status'] == 'PASS'
    assert t['MRAC / kinematic with a 5 kg payload (wheels plant)']['status'] == 'PASS'
    # the robot file's MRAC is judged by the same targets, on its own numbers
    robot = t['MRAC (robot file) odometry RMS [mm] <= every baseline on kobuki-payload '
              '(wheels plant)']
    assert robot['status'] == 'PASS' and abs(robot['value'] - 0.4) < 1e-9
    assert t['MRAC (robot file) command variation / kinematic-only on kobuki-payload '
             '(wheels plant)']['status'] == 'PASS'
    rec = [v for k, v in t.items() if k.startswith('MRAC back within')]
    assert len(rec) == 1 and rec[0]['status'] == 'MISS'
    rob = [v for k, v in t.items() if k.startswith('robustness family')]
    assert rob[0]['status'] == 'MISS' and 'b' in rob[0]['note']
    idn = [v for k, v in t.items() if k.startswith('identification')]
    assert idn[0]['status'] == 'MISS' and abs(idn[0]['value'] - 0.94) < 1e-12
    gt = {k: v for k, v in t.items() if k.startswith('tune-gains')}
    assert len(gt) == 4
    judged = [v for k, v in gt.items() if 'default search' in k]
    assert [v['status'] for v in judged] == ['MISS', 'PASS']  # RMS 1.5 x worse; TV 2.5 x
    assert abs(judged[0]['value'] - 1.5) < 1e-12 and abs(judged[1]['value'] - 2.5) < 1e-12
    assert all(v['status'] == 'n/a' for k, v in gt.items() if 'search all' in k)
    assert t['Monte-Carlo failures of MRAC (3 wheels plants)']['status'] == 'PASS'
    wall = [v for k, v in t.items() if k.startswith('Monte-Carlo wall time')]
    assert wall[0]['status'] == 'MISS'
    assert t['offline simulator real-time factor (wheels plant)']['status'] == 'MISS'
    assert t['offline simulator real-time factor (theta plant)']['status'] == 'PASS'
    assert t['lockstep chain real-time factor']['status'] == 'n/a'
    row['controllers']['martins'] = _ctl(1.2e-3)  # a tie within rounding is no miss
    t = {x['target']: x for x in evaluate_targets(res)}
    assert t['MRAC odometry RMS [mm] <= every baseline on kobuki-payload (wheels plant)'][
        'status'] == 'PASS'


def test_goals_come_from_the_targets_table(monkeypatch):
    """Each goal is read from the one table keyed by id: moving a goal moves its verdict."""
    row = {'scenario': 'kobuki-payload', 'plant': 'wheels', 'window': [20, 60],
           'floor': {'rms_true': 1e-3},
           'controllers': {'kinematic': _ctl(4e-2, (0.2, 1.0)), 'fixed': _ctl(2e-3),
                           'mrac': _ctl(1.2e-3, (0.5, 3.5))}}
    res = {'tracking': [row], 'compute': {'steps': 20000, 'mrac': {'median_us': 20.0}}}

    def status():
        return {x['target']: (x['status'], x['goal']) for x in evaluate_targets(res)}
    tv = 'MRAC command variation / kinematic-only on kobuki-payload (wheels plant)'
    step = 'core step (kinematic + MRAC + RLS) median [us]'
    assert status()[tv] == ('MISS', '<= 3 (v and w)')
    assert status()[step] == ('PASS', '<= 100')
    monkeypatch.setitem(TARGETS, 'tv_ratio', 4.0)
    monkeypatch.setitem(TARGETS, 'step_median_us', 10.0)
    assert status()[tv] == ('PASS', '<= 4 (v and w)')
    assert status()[step] == ('MISS', '<= 10')


def test_process_profile_summary(tmp_path):
    """A process's profile is summarized: busy time, its areas and top functions, shares."""
    prof = cProfile.Profile()
    prof.enable()
    sorted(math.sqrt(i) for i in range(20000))
    prof.disable()
    path = str(tmp_path / 'p.prof')
    prof.dump_stats(path)
    s = process_profile(path, 100)
    assert s['busy_s'] > 0.0 and s['idle_s'] == 0.0  # nothing waited on a wait set
    assert s['busy_us_per_message'] == pytest.approx(s['busy_s'] / 100 * 1e6)
    assert 0 < len(s['top']) <= 6
    assert sum(a['share'] for a in s['by_area']) == pytest.approx(1.0)
    assert process_profile(path, 0)['busy_us_per_message'] is None


def _module_main(*args):
    return subprocess.run([sys.executable, '-m', 'kobuki_mrac.bench', *args],
                          capture_output=True, text=True, timeout=120)


def test_module_entry_points():
    """``python -m kobuki_mrac.bench``: the bench's options, and the relay entry's usage."""
    r = _module_main('--help')
    assert r.returncode == 0 and 'usage: kobuki_mrac bench' in r.stdout
    assert '--sections' in r.stdout
    r = _module_main('--relay', 'nonsense')
    assert r.returncode == 2
    assert 'usage: python -m kobuki_mrac.bench --relay odom|command' in r.stderr


def test_robot_file_gains_are_the_files():
    """The bench's robot-file MRAC runs the compensator settings written in the file."""
    from pathlib import Path

    import yaml

    from kobuki_mrac.bench.simulation import ROBOT_FILE, robot_file_gains
    path = Path(__file__).resolve().parents[1] / 'config' / ROBOT_FILE
    params = yaml.safe_load(path.read_text())['/**/mrac_compensator']['ros__parameters']
    mg, rg, sup = robot_file_gains()
    assert list(mg.gamma) == params['mrac']['gamma']
    assert list(mg.a_m) == params['mrac']['a_m'] and mg.sigma == params['mrac']['sigma']
    assert rg.coupling_max == params['rls']['coupling_max']
    assert list(rg.error_dead_zone) == params['rls']['error_dead_zone']
    assert sup.window == params['supervisor']['window']


# ---------------------------------------------------- latency and lockstep like for like


def _ls(period_ratio=1.1, rtf=25.0):
    return {'available': True, 'plant': 'wheels', 'real_time_factor': rtf,
            'period_us': 1000.0 * period_ratio, 'ring_round_us': 1000.0,
            'period_ratio': period_ratio}


def _mem(node_ratio=1.1, bringup_ratio=1.4, tools=()):
    def proc(ratio, loaded=()):
        return {'start': {'rss_mb': 70.0 * ratio}, 'end': {'rss_mb': 70.0 * ratio},
                'ratio_start': ratio, 'ratio_end': ratio, 'tool_imports': list(loaded),
                'modules': 500,
                'mappings': [{'mapping': 'anonymous', 'rss_mb': 30.0 + 70.0 * (ratio - 1)},
                             {'mapping': 'libfastrtps.so', 'rss_mb': 11.0}]}
    bare = {'start': {'rss_mb': 70.0}, 'end': {'rss_mb': 70.0},
            'mappings': [{'mapping': 'anonymous', 'rss_mb': 30.0},
                         {'mapping': 'libfastrtps.so', 'rss_mb': 11.0}]}
    nodes = {n: proc(node_ratio, tools if n == 'mrac_compensator' else ())
             for n in ('fake_kobuki', 'mrac_compensator')}
    return {'sim_seconds': 600.0, 'start_sim': 2.0, 'bare': {'modules': 446, 'tool_imports': []},
            'nodes': {'processes': nodes, 'bare': bare,
                      'sim_time': {'start': 2.0, 'end': 600.0}},
            'bringup': {'processes': {'bringup': proc(bringup_ratio)}, 'bare': bare,
                        'sim_time': {'start': 2.0, 'end': 600.0}}}


def _lat(events=(1.05, 1.08), default=0.95):
    def path(median, p99):
        return {'n': 100, 'lost': 0, 'median_ms': median, 'p90_ms': p99, 'p99_ms': p99,
                'mean_ms': median, 'max_ms': p99}
    return {'chain': path(1.0, 2.0), 'relay_events': path(1.0 / events[0], 2.0 / events[1]),
            'relay': path(1.0 / default, 2.0), 'ratio': default, 'ratio_events': events[0],
            'ratio_events_p99': events[1]}


def test_issue14_targets_flip_with_their_goals(monkeypatch):
    """Like-for-like latency, lockstep period and memory: moving a goal moves the verdict."""
    from kobuki_mrac.bench.targets import (LATENCY_EVENTS_TARGETS, LATENCY_TARGET,
                                           LOCKSTEP_PERIOD_TARGET)
    res = {'latency': _lat(), 'memory': _mem(),
           'speed': {'lockstep': _ls(), 'offline': {
               'wheels': {'real_time_factor': 300.0}, 'theta': {'real_time_factor': 600.0}}}}
    period = f'{LOCKSTEP_PERIOD_TARGET} (wheels plant)'
    node = 'memory: mrac_compensator process / bare rclpy node (VmRSS)'
    bringup = 'memory: kobuki_mrac bringup --lockstep / bare rclpy node (VmRSS)'
    tools = [n for n in (x['target'] for x in evaluate_targets(res))
             if n.startswith('memory: node processes that loaded')]
    assert len(tools) == 1

    def status():
        return {x['target']: x['status'] for x in evaluate_targets(res)}
    s = status()
    assert [s[n] for n in LATENCY_EVENTS_TARGETS + (LATENCY_TARGET, period, node, bringup,
                                                    tools[0])] == ['PASS'] * 7
    monkeypatch.setitem(TARGETS, 'latency_ratio_events', 1.06)  # between median and p99
    monkeypatch.setitem(TARGETS, 'lockstep_period_ratio', 1.05)
    monkeypatch.setitem(TARGETS, 'memory_node_ratio', 1.05)
    monkeypatch.setitem(TARGETS, 'memory_bringup_ratio', 1.3)
    s = status()
    assert s[LATENCY_EVENTS_TARGETS[0]] == 'PASS' and s[LATENCY_EVENTS_TARGETS[1]] == 'MISS'
    assert s[LATENCY_TARGET] == 'PASS'  # its own goal did not move
    assert s[period] == s[node] == s[bringup] == 'MISS'
    t = {x['target']: x for x in evaluate_targets(res)}
    assert 'where_the_time_goes.lockstep' in t[period]['note']
    assert 'where_the_time_goes.memory' in t[node]['note']
    res['memory'] = _mem(tools=('matplotlib',))
    t = {x['target']: x for x in evaluate_targets(res)}
    assert t[tools[0]]['status'] == 'MISS' and t[tools[0]]['value'] == 1
    assert 'mrac_compensator: matplotlib' in t[tools[0]]['note']
    res['speed']['lockstep'] = {'available': False, 'reason': 'not available (test)'}
    res['latency'] = {'error': 'no ROS'}
    res['memory'] = {'error': 'no ROS'}
    s = status()
    assert s[period] == s[LATENCY_EVENTS_TARGETS[0]] == s[LATENCY_TARGET] == 'n/a'
    assert s['memory: node processes / bare rclpy node (VmRSS)'] == 'n/a'


def test_memory_breakdown_and_report():
    """A missed memory target says where the memory goes; the report prints the table."""
    from kobuki_mrac.bench.diagnosis import explain_memory, memory_breakdown
    from kobuki_mrac.bench.report import memory_markdown
    mem = _mem(node_ratio=1.5)
    name = 'memory: fake_kobuki process / bare rclpy node (VmRSS)'
    br = memory_breakdown(mem, {name})
    assert set(br) == {'fake_kobuki'}
    b = br['fake_kobuki']
    assert b['extra_mb'] == pytest.approx(35.0)
    assert b['by_mapping'][0] == {'mapping': 'anonymous', 'rss_mb': pytest.approx(65.0),
                                  'bare_mb': 30.0, 'extra_mb': pytest.approx(35.0)}
    res = {'memory': mem, 'where_the_time_goes': {'memory': br},
           'targets': evaluate_targets({'memory': mem})}
    explain_memory(res)
    t = {x['target']: x for x in res['targets']}
    assert t[name]['status'] == 'MISS' and 'anonymous +35.0 MB' in t[name]['note']
    md = memory_markdown(mem)
    assert '| fake_kobuki |' in md and 'bare node (beside bringup)' in md


def test_memory_readers(tmp_path):
    """VmRSS, the resident size by mapping and the importtime parser, on this process."""
    from kobuki_mrac.bench.memory import (imported_modules, read_status, rss_by_mapping,
                                          TOOL_IMPORTS)
    st = read_status(os.getpid())
    assert _finite(st['rss_mb']) and st['hwm_mb'] >= st['rss_mb'] > 0.0
    rows = rss_by_mapping(os.getpid(), n=50)
    assert rows and all(r['rss_mb'] >= 0.0 for r in rows)
    assert sum(r['rss_mb'] for r in rows) <= st['hwm_mb'] * 1.05 + 1.0
    assert read_status(2 ** 22 + 12345) is None  # above pid_max: no such process
    log = tmp_path / 'err.log'
    log.write_text('import time: self [us] | cumulative | imported package\n'
                   'import time:       120 |        120 |   _io\n'
                   'import time:        80 |        300 |     matplotlib.pyplot\n'
                   '[INFO] [1.0] [node]: import time: not a module | x\n')
    assert imported_modules(str(log)) == {'_io', 'matplotlib.pyplot'}
    assert 'matplotlib' in TOOL_IMPORTS


@pytest.fixture(scope='module')
def ros_run(tmp_path_factory):
    """Run the latency, speed and memory sections once, quick, through the CLI."""
    out = tmp_path_factory.mktemp('bench_ros') / 'out'
    rc = cli.main(['bench', '--', '--quick', '--sections', 'latency,speed,memory',
                   '--latency-seconds', '2', '--lockstep-seconds', '2', '--memory-seconds',
                   '6', '--no-plots', '--out', str(out)])
    assert rc == 0
    with open(out / 'bench.json') as f:
        return out, json.load(f)


@pytest.mark.ros
def test_ros_sections_structure(ros_run):
    """
    Latency (three paths), lockstep against the ring, memory: the structure of the results.

    No timing is judged here (the statuses are the bench's output); the node processes load
    none of the tools' imports (deterministic: test_node_imports.py checks the modules).
    """
    from kobuki_mrac.bench.memory import NODE_NAMES
    out, res = ros_run
    lat = res['latency']
    assert 'error' not in lat, lat.get('error')
    for key in ('chain', 'relay_events', 'relay'):
        s = lat[key]
        assert s['n'] + s['lost'] == 100  # 2 s at 50 Hz
        if s['n']:
            assert 0.0 < s['median_ms'] <= s['p99_ms'] <= s['max_ms']
        assert len(lat[key + '_samples_ms']) == s['n']
    for key in ('ratio', 'ratio_p99', 'ratio_events', 'ratio_events_p99'):
        assert lat[key] is None or (_finite(lat[key]) and lat[key] > 0.0)
    ls = res['speed']['lockstep']
    assert ls['available'] and ls['plant'] == 'wheels' and ls['rows'] == 101
    assert len(ls['ring']) == 2
    for r in ls['ring']:
        assert r['rounds'] == 101 and _finite(r['round_us']) and r['round_us'] > 0.0
    assert ls['period_ratio'] == pytest.approx(ls['period_us'] / ls['ring_round_us'])
    mem = res['memory']
    assert 'error' not in mem, mem.get('error')
    assert set(mem['nodes']['processes']) == set(NODE_NAMES)
    assert set(mem['bringup']['processes']) == {'bringup'}
    for phase in ('nodes', 'bringup'):
        ph = mem[phase]
        assert ph['sim_time']['end'] >= 6.0 and ph['sim_time']['start'] >= 2.0
        for d in ph['processes'].values():
            for when in ('start', 'end'):
                assert _finite(d[when]['rss_mb']) and d[when]['rss_mb'] > 0.0
                assert _finite(d[f'ratio_{when}'])
            assert d['modules'] > 0 and d['mappings']
    for name, d in mem['nodes']['processes'].items():
        assert d['tool_imports'] == [], name
    names = [t['target'] for t in res['targets']]
    for prefix in ('latency ratio chain / relays on the same executor (median)',
                   'latency ratio chain / relays on the same executor (p99)',
                   'latency ratio chain / relays on the default executor (median)',
                   'lockstep control period / one round of three bare relays in a ring',
                   'memory: kobuki_mrac bringup --lockstep', 'memory: node processes that'):
        assert any(n.startswith(prefix) for n in names), prefix
    assert sum(n.startswith('memory: ') and n.endswith('(VmRSS)') for n in names) == 5
    for t in res['targets']:
        assert t['status'] in ('PASS', 'MISS', 'n/a')
    tool = next(t for t in res['targets'] if t['target'].startswith('memory: node processes'))
    assert tool['status'] == 'PASS'
    md = (out / 'bench.md').read_text()
    assert '## Memory' in md and 'two bare relays, EventsExecutor' in md
