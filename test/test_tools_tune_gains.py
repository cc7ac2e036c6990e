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

"""Tests of ``kobuki_mrac tune-gains`` (gain tuning on a digital twin)."""

import argparse
import dataclasses
import json
import math

import pytest
import yaml

from kobuki_mrac.core.base import BaseEffects
from kobuki_mrac.core.kinematic import KinematicGains
from kobuki_mrac.core.metrics import tracking_metrics
from kobuki_mrac.core.model import Theta
from kobuki_mrac.core.mrac import MracGains
from kobuki_mrac.core.rls import RlsGains
from kobuki_mrac.core.scenarios import get_scenario
from kobuki_mrac.core.sim import SimConfig, simulate
from kobuki_mrac.tools import tune_gains

#: a kobuki_nominal-like twin with a slower linear channel, as `tune` writes it
TWIN_THETA = [0.4, 0.25, 0.0, 1.0, 0.0, 1.0]
TWIN_YAML = f"""# Identified by `kobuki_mrac tune` from a test
mrac_compensator:
  ros__parameters:
    theta0: {TWIN_THETA}
fake_kobuki:
  ros__parameters:
    theta: {TWIN_THETA}
    command_delay: 1
"""


def _twin(folder, text=TWIN_YAML, name='twin.yaml'):
    path = folder / name
    path.write_text(text)
    return str(path)


def _run(argv, capsys):
    rc = tune_gains.main(argparse.Namespace(rest=list(argv)))
    out, err = capsys.readouterr()
    return rc, out, err


def test_the_twin_tune_writes_is_read_in_any_namespace(tmp_path):
    """``tune`` writes ``/**/fake_kobuki`` (any namespace); the twin loader reads that form."""
    import yaml

    from kobuki_mrac.bag.tune import params_yaml
    from kobuki_mrac.core.model import Theta
    from kobuki_mrac.presets import file_parameters
    text = params_yaml(Theta(*TWIN_THETA), 2, 'a test')
    data = yaml.safe_load(text)
    assert set(data) == {'/**/mrac_compensator', '/**/fake_kobuki'}
    assert file_parameters(data, 'mrac_compensator', '/robot1')['theta0'] == TWIN_THETA
    twin = tune_gains.load_twin(_twin(tmp_path, text))
    assert list(twin.theta.as_array()) == TWIN_THETA and twin.command_delay == 2


def test_gain_space_round_trip():
    for per_channel, search in ((False, 'kinematic'), (False, 'all'), (True, 'all')):
        space = tune_gains.GainSpace(per_channel, search)
        d = space.defaults()
        assert space.from_unit(space.to_unit(d)) == d  # the defaults come back exactly
        lo = space.from_unit([0.0] * len(space.names))
        hi = space.from_unit([1.0] * len(space.names))
        for name in space.names:
            key = 'a_m' if name.startswith('a_m') else name
            assert lo[name] == pytest.approx(tune_gains.BOUNDS[key][0], rel=1e-9)
            assert hi[name] == pytest.approx(tune_gains.BOUNDS[key][1], rel=1e-9)
        kg, mg, rg = space.gains(d, 1)
        assert kg == KinematicGains()
        assert mg == MracGains()
        assert rg == RlsGains(delay_steps=1)
        if search == 'kinematic':
            assert space.names == ('zeta', 'b')
            continue
        # a changed a_m keeps unity DC gain (b_m follows a_m)
        _, mg, _ = space.gains(dict(d, **{space.names[0]: 30.0}), 1)
        assert mg.b_m_eff[0] == mg.a_m[0] == 30.0
    with pytest.raises(ValueError, match='search=all'):
        tune_gains.GainSpace(True, 'kinematic')
    with pytest.raises(ValueError, match='unknown search'):
        tune_gains.GainSpace(False, 'mrac')


def test_default_search_keeps_the_adaptation_gains(tmp_path, capsys):
    # by default only the kinematic law is tuned: the adaptation gains tuned on a twin did not
    # carry over to the wheel plant (README, Bags); the file leaves them to the node's defaults
    out = tmp_path / 'tuned'
    rc, stdout, err = _run(['--twin', _twin(tmp_path), '--scenario', 'kobuki-eight', '--out',
                            str(out), '--budget', '6', '--no-plots'], capsys)
    assert rc == 0, err
    assert 'warning' not in err
    rep = json.loads((out / 'report.json').read_text())
    assert rep['search']['gains_searched'] == ['zeta', 'b']
    assert all(set(h['gains']) == {'zeta', 'b'} for h in rep['history'])
    assert rep['node_parameters']['tuned']['gamma'] == list(MracGains().gamma)
    params = yaml.safe_load((out / 'params.yaml').read_text())
    comp = params['/**/mrac_compensator']['ros__parameters']
    assert set(comp) == {'rls', 'theta0'} and comp['rls'] == {'delay_steps': 1}
    assert set(params['/**/kinematic_controller']['ros__parameters']['tangent']) == {'zeta', 'b'}
    rc, stdout, err = _run(['--twin', _twin(tmp_path), '--scenario', 'kobuki-eight', '--out',
                            str(tmp_path / 'other'), '--a-m-per-channel'], capsys)
    assert rc == 2 and '--search all' in err and len(err.strip().splitlines()) == 1


def test_tune_gains_on_twin(tmp_path, capsys):
    twin = _twin(tmp_path)
    out = tmp_path / 'tuned'
    rc, stdout, err = _run(['--twin', twin, '--scenario', 'kobuki-eight', '--out', str(out),
                            '--budget', '8', '--seed', '0', '--search', 'all'], capsys)
    assert rc == 0, err
    assert 'tuned' in stdout and str(out) in stdout
    assert err.startswith('warning: --search all')
    for name in ('params.yaml', 'report.json', 'search.png'):
        assert (out / name).is_file(), name
    assert (out / 'search.png').stat().st_size > 1000
    rep = json.loads((out / 'report.json').read_text())
    assert rep['evaluations'] == 8 and len(rep['history']) == 8
    assert rep['history'][0]['gains'] == rep['gains']['default']
    assert rep['twin']['theta'] == TWIN_THETA and rep['twin']['command_delay'] == 1
    assert rep['effects']['command_delay'] == 1
    # the defaults are the first evaluation and the result is the best one evaluated
    metric = rep['search']['metric']
    tuned, default = rep['metrics']['tuned'][metric], rep['metrics']['default'][metric]
    assert math.isfinite(tuned) and math.isfinite(default)
    assert tuned <= default
    assert rep['cost']['tuned'] <= rep['cost']['default']
    assert rep['cost']['tuned'] == min(h['cost'] for h in rep['history'])
    assert rep['metrics']['tuned']['saturated_fraction'] <= tune_gains.SATURATION_LIMIT
    # a working controller on this twin: well under a centimetre
    assert default < 0.01
    params = yaml.safe_load((out / 'params.yaml').read_text())
    kin = params['/**/kinematic_controller']['ros__parameters']['tangent']
    comp = dict(params['/**/mrac_compensator']['ros__parameters'])
    comp.update(comp.pop('mrac'))  # the node's mrac.* parameters
    b = tune_gains.BOUNDS
    assert b['zeta'][0] <= kin['zeta'] <= b['zeta'][1]
    assert b['b'][0] <= kin['b'] <= b['b'][1]
    assert len(comp['a_m']) == 2 and all(b['a_m'][0] <= x <= b['a_m'][1] for x in comp['a_m'])
    assert len(comp['gamma']) == 8
    assert all(isinstance(x, float) and x > 0.0 for x in comp['gamma'])
    assert b['forgetting'][0] <= comp['rls']['forgetting'] <= b['forgetting'][1]
    assert comp['rls']['delay_steps'] == 1
    assert comp['theta0'] == TWIN_THETA
    # the file's gains are the tuned ones and build valid gain objects
    KinematicGains(kin['zeta'], kin['b'])
    MracGains(a_m=tuple(comp['a_m']), gamma=tuple(comp['gamma']))
    RlsGains(forgetting=comp['rls']['forgetting'], delay_steps=comp['rls']['delay_steps'])
    assert kin['zeta'] == pytest.approx(rep['gains']['tuned']['zeta'], rel=1e-5)


def test_tune_gains_simulates_the_twin(tmp_path, capsys):
    # the Kobuki scenarios default to the wheel plant; tune-gains must run the twin instead
    # (it ran the wheel plant, with the twin only as the initial estimate, until 2026-12-22)
    twin = _twin(tmp_path)
    out = tmp_path / 'tuned'
    rc, _, err = _run(['--twin', twin, '--scenario', 'kobuki-eight', '--out', str(out),
                       '--budget', '1', '--no-plots'], capsys)
    assert rc == 0, err
    rep = json.loads((out / 'report.json').read_text())
    assert rep['scenario']['plant'] == 'theta'
    th = Theta.from_array(TWIN_THETA)
    sc = dataclasses.replace(get_scenario('kobuki-eight'), theta_true=th, theta0=th)
    effects = BaseEffects.kobuki(command_delay=1)
    want = {}
    for plant in ('theta', 'wheels'):
        cfg = SimConfig(controller='mrac', seed=0, effects=effects, plant=plant,
                        rls_gains=RlsGains(delay_steps=1))
        want[plant] = tracking_metrics(simulate(sc, cfg), sc.window)[rep['search']['metric']]
    assert abs(want['theta'] - want['wheels']) > 1e-3  # the two plants are told apart
    assert rep['cost']['default'] == pytest.approx(want['theta'], rel=1e-12)


def test_fault_scenario_is_refused_on_a_twin(tmp_path, capsys):
    out = tmp_path / 'tuned'
    rc, stdout, err = _run(['--twin', _twin(tmp_path), '--scenario', 'fault-stall', '--out',
                            str(out)], capsys)
    assert rc == 2 and stdout == ''
    assert len(err.strip().splitlines()) == 1 and 'wheel plant only' in err
    assert not out.exists()


def test_help(capsys):
    rc, stdout, _ = _run(['--help'], capsys)
    assert rc == 0 and '--twin' in stdout and '--budget' in stdout


BAD_TWINS = {
    'bad_yaml': 'fake_kobuki: [unclosed\n',
    'not_a_mapping': '- 1\n- 2\n',
    'no_fake_kobuki': 'mrac_compensator:\n  ros__parameters:\n    theta0: [1, 1, 0, 1, 0, 1]\n',
    'no_ros_parameters': 'fake_kobuki:\n  theta: [0.4, 0.25, 0.0, 1.0, 0.0, 1.0]\n',
    'no_theta': 'fake_kobuki:\n  ros__parameters:\n    command_delay: 1\n',
    'theta_five': 'fake_kobuki:\n  ros__parameters:\n    theta: [0.4, 0.25, 0.0, 1.0, 0.0]\n',
    'theta_string': 'fake_kobuki:\n  ros__parameters:\n    theta: [a, 0.25, 0.0, 1.0, 0.0, 1]\n',
    'theta_nan': 'fake_kobuki:\n  ros__parameters:\n    theta: [.nan, 0.25, 0, 1, 0, 1]\n',
    'theta_bool': 'fake_kobuki:\n  ros__parameters:\n    theta: [true, 0.25, 0, 1, 0, 1]\n',
    'theta_scalar': 'fake_kobuki:\n  ros__parameters:\n    theta: 0.4\n',
    'theta_negative': 'fake_kobuki:\n  ros__parameters:\n    theta: [-0.4, 0.25, 0, 1, 0, 1]\n',
    'delay_float': 'fake_kobuki:\n  ros__parameters:\n    theta: [0.4, 0.25, 0, 1, 0, 1]\n'
                   '    command_delay: 1.5\n',
    'delay_string': 'fake_kobuki:\n  ros__parameters:\n    theta: [0.4, 0.25, 0, 1, 0, 1]\n'
                    '    command_delay: one\n',
    'delay_large': 'fake_kobuki:\n  ros__parameters:\n    theta: [0.4, 0.25, 0, 1, 0, 1]\n'
                   '    command_delay: 11\n',
}


def _assert_user_error(rc, stdout, err, tmp_path, out, keep):
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('kobuki_mrac: error: '), err
    assert not out.exists()
    # no temporary output folder left behind
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(keep)


@pytest.mark.parametrize('case', sorted(BAD_TWINS))
def test_bad_twin(tmp_path, capsys, case):
    twin = _twin(tmp_path, BAD_TWINS[case])
    out = tmp_path / 'out'
    rc, stdout, err = _run(['--twin', twin, '--scenario', 'kobuki-eight', '--out', str(out)],
                           capsys)
    _assert_user_error(rc, stdout, err, tmp_path, out, ['twin.yaml'])
    assert 'twin' in err


@pytest.mark.parametrize('argv', [
    ['--scenario', 'no-such-scenario'],
    ['--scenario', 'kobuki-eight', '--budget', '0'],
    ['--scenario', 'kobuki-eight', '--budget', 'many'],
    ['--scenario', 'kobuki-eight', '--seed', '-1'],
    ['--scenario', 'kobuki-eight', '--effects', 'gazebo'],
    ['--scenario', 'kobuki-eight', '--no-such-option'],
    ['--scenario', 'kobuki-eight', '--twin', 'missing.yaml'],
    ['--budget', '5'],
], ids=['scenario', 'budget0', 'budget_text', 'seed', 'effects', 'option', 'missing_twin',
        'no_scenario'])
def test_bad_arguments(tmp_path, capsys, argv):
    twin = _twin(tmp_path)
    out = tmp_path / 'out'
    args = ['--twin', twin, '--out', str(out)] + argv
    if 'missing.yaml' in argv:
        args = ['--out', str(out)] + [str(tmp_path / a) if a == 'missing.yaml' else a
                                      for a in argv]
    rc, stdout, err = _run(args, capsys)
    _assert_user_error(rc, stdout, err, tmp_path, out, ['twin.yaml'])


def test_occupied_output_is_kept(tmp_path, capsys):
    twin = _twin(tmp_path)
    out = tmp_path / 'out'
    out.mkdir()
    (out / 'keep.txt').write_text('mine')
    rc, stdout, err = _run(['--twin', twin, '--scenario', 'kobuki-eight', '--out', str(out),
                            '--budget', '2'], capsys)
    assert rc == 2 and len(err.strip().splitlines()) == 1 and 'overwrite' in err
    assert sorted(p.name for p in out.iterdir()) == ['keep.txt']
    assert sorted(p.name for p in tmp_path.iterdir()) == ['out', 'twin.yaml']
