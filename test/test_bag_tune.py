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

"""Tests of ``kobuki_mrac tune`` (identification from bags) and ``kobuki_mrac replay``."""

import json
import os
from pathlib import Path
import shutil
import subprocess
import sys

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer
import yaml

from kobuki_mrac import cli
from kobuki_mrac.bag import read_series
from kobuki_mrac.bag import write_series_bag
from kobuki_mrac.bag.identify import run_rls
from kobuki_mrac.core.base import BaseEffects
from kobuki_mrac.core.model import theta_set
from kobuki_mrac.core.scenarios import get_scenario
from kobuki_mrac.core.sim import excite_open_loop

from _bags import EPUCK, needs_bags, RPM, TB3  # noqa: I100

ROOT = Path(__file__).resolve().parents[1]


def _theta_true():
    return theta_set('kobuki_nominal').replace(theta1=0.4, theta3=-0.01, theta5=0.02)


def _excitation_bag(path, theta, duration=90.0, seed=1, delay=0, jitter=False):
    """Random piecewise-constant commands through KobukiBase, written at 50 Hz (or jittered)."""
    rng = np.random.default_rng(seed)
    if jitter:
        dts = rng.uniform(0.02, 0.045, int(duration / 0.02))
        t = np.concatenate([[0.0], np.cumsum(dts)])
        t = t[t <= duration]
    else:
        t = np.arange(int(round(duration / 0.02))) * 0.02
    od, uv, uw = excite_open_loop(theta, t, seed, BaseEffects(velocity_noise=(0.002, 0.005),
                                                              command_delay=delay))
    return write_series_bag(path, t, *od.T, uv, uw)


def _tune(capsys, *argv):
    rc = cli.main(['tune', *[str(a) for a in argv]])
    out, err = capsys.readouterr()
    return rc, out, err


def _outputs(out):
    params = yaml.safe_load((out / 'params.yaml').read_text())
    report = json.loads((out / 'report.json').read_text())
    return params, report


def _check_outputs(out):
    params, report = _outputs(out)
    theta = params['/**/mrac_compensator']['ros__parameters']['theta0']
    assert len(theta) == 6 and all(isinstance(x, float) for x in theta)
    assert params['/**/fake_kobuki']['ros__parameters']['theta'] == theta
    assert len(report['theta']) == 6
    np.testing.assert_allclose(report['theta'], theta, rtol=1e-5)
    for name in ('fit_v.png', 'fit_w.png', 'rls.png'):
        assert (out / name).stat().st_size > 1000
    return params, report


# ------------------------------------------------------------------------------------------------
# Round trips through the simulated base


def test_round_trip_50hz(tmp_path, capsys):
    theta = _theta_true()
    bag = _excitation_bag(tmp_path / 'sim', theta)
    rc, out, err = _tune(capsys, bag, '--out', tmp_path / 'out')
    assert rc == 0, err
    params, report = _check_outputs(tmp_path / 'out')
    est = np.array(report['theta'])
    true = theta.as_array()
    # 5 % on the time and gain parameters, 0.01 absolute on the couplings (the accuracy
    # required of tune); the fit reaches about 0.3 % and 0.0005 on this noise level (0.002 m/s,
    # 0.005 rad/s).
    for i in (0, 1, 3, 5):
        assert est[i] == pytest.approx(true[i], rel=0.05), (i, est)
    for i in (2, 4):
        assert est[i] == pytest.approx(true[i], abs=0.01), (i, est)
    assert report['delay']['steps'] == 0
    fake = params['/**/fake_kobuki']['ros__parameters']
    assert fake['command_delay'] == 0 and fake['plant'] == 'theta'  # the twin states both
    for ch in ('v', 'w'):
        assert report['fit'][ch]['free_run']['r2'] > 0.99
        assert report['fit'][ch]['verdict'] == 'good'
    # the online estimator converges to the same neighbourhood
    np.testing.assert_allclose(report['rls']['final'], true, rtol=0.1, atol=0.01)
    assert 'theta:' in out and 'R^2' in out


def test_round_trip_irregular_grid_and_delay(tmp_path, capsys):
    theta = _theta_true()
    # jittered odometry (22-50 Hz): the exact ZOH map has no bias from the irregular grid
    bag = _excitation_bag(tmp_path / 'jit', theta, duration=60.0, seed=3, jitter=True)
    rc, _, err = _tune(capsys, bag, '--out', tmp_path / 'o1', '--delay', '0', '--no-plots')
    assert rc == 0, err
    est = np.array(_outputs(tmp_path / 'o1')[1]['theta'])
    np.testing.assert_allclose(est[[0, 1, 3, 5]], theta.as_array()[[0, 1, 3, 5]], rtol=0.05)
    np.testing.assert_allclose(est[[2, 4]], theta.as_array()[[2, 4]], atol=0.01)
    # a Kobuki-like one-packet delay at 50 Hz is found
    bag = _excitation_bag(tmp_path / 'del', theta, duration=60.0, seed=4, delay=1)
    rc, _, err = _tune(capsys, bag, '--out', tmp_path / 'o2', '--no-plots')
    assert rc == 0, err
    params, report = _outputs(tmp_path / 'o2')
    assert report['delay']['steps'] == 1
    assert params['/**/fake_kobuki']['ros__parameters']['command_delay'] == 1
    np.testing.assert_allclose(np.array(report['theta'])[[0, 1, 3, 5]],
                               theta.as_array()[[0, 1, 3, 5]], rtol=0.05)


def test_circle_and_rest_warn(tmp_path, capsys):
    n = 1500
    t = np.arange(n) * 0.02
    z = np.zeros(n)
    bag = write_series_bag(tmp_path / 'rest', t, z, z, z, z, z, z, z)
    rc, out, err = _tune(capsys, bag, '--out', tmp_path / 'o1', '--no-plots')
    assert rc == 0, err
    assert 'at rest' in out
    # a circle: constant command, steady state
    v = np.full(n, 0.2)
    w = np.full(n, 0.5)
    bag = write_series_bag(tmp_path / 'circle', t, z, z, z, v, w, v, w)
    rc, out, err = _tune(capsys, bag, '--out', tmp_path / 'o2', '--no-plots')
    assert rc == 0, err
    report = _outputs(tmp_path / 'o2')[1]
    assert any('constant command' in w for w in report['warnings'])


# ------------------------------------------------------------------------------------------------
# The three recorded bags (copied to tmp_path first)


def _copy_bag(src, tmp_path):
    dst = tmp_path / src.name
    if src.is_dir():
        shutil.copytree(src, dst)
    else:
        shutil.copyfile(src, dst)
    for p in [dst, *dst.rglob('*')] if dst.is_dir() else [dst]:
        os.chmod(p, 0o755 if p.is_dir() else 0o644)
    return dst


def _tune_recorded(src, tmp_path, capsys, *options):
    """Tune a copy of a recorded bag into ``tmp_path / 'out'``; return (bag, stdout, report)."""
    bag = _copy_bag(src, tmp_path)
    rc, out, err = _tune(capsys, bag, '--out', tmp_path / 'out', *options)
    assert rc == 0, err
    return bag, out, _check_outputs(tmp_path / 'out')[1]


@needs_bags
def test_turtlebot3_gazebo(tmp_path, capsys):
    bag, _, report = _tune_recorded(TB3, tmp_path, capsys, '--timeout', 'none')
    assert report['topics']['cmd']['name'] == '/cmd_vel'
    assert report['topics']['odom']['name'] == '/odom'
    fit = report['fit']
    # Measured: v one-step 0.999, free-run 0.986; w one-step 0.988, free-run 0.907.
    assert fit['v']['one_step']['r2'] >= 0.9 and fit['v']['free_run']['r2'] >= 0.9
    assert fit['w']['free_run']['r2'] >= 0.85
    tc = report['time_constants']
    # README: gain ~0.99 / ~0.96; tau ~0.16 / ~0.18 s (a rougher first-order fit). Ours:
    # gains 1.00 / 1.01, tau 0.23 / 0.28 s.
    assert tc['gain_v'] == pytest.approx(1.0, abs=0.05)
    assert tc['gain_w'] == pytest.approx(1.0, abs=0.1)
    assert 0.1 < tc['tau_v'] < 0.4 and 0.1 < tc['tau_w'] < 0.4
    # 'auto' picks the same (Gazebo holds commands through the gaps)
    rc, out, err = _tune(capsys, bag, '--out', tmp_path / 'auto', '--no-plots')
    assert rc == 0, err
    auto = _outputs(tmp_path / 'auto')[1]
    assert auto['timeout']['seconds'] is None
    np.testing.assert_allclose(auto['theta'], report['theta'], rtol=1e-6)


@needs_bags
def test_epuck_humble_sqlite(tmp_path, capsys):
    _, _, report = _tune_recorded(EPUCK, tmp_path, capsys)
    assert report['format']['definitions'] == 'default ros2_humble'
    assert report['clock']['odom_time_base'] == 'receive'
    assert any('simulation time' in w for w in report['warnings'])
    # Measured: v free-run R^2 0.98, w 0.995, delay 3 samples (63 ms).
    assert report['fit']['v']['free_run']['r2'] > 0.9
    assert report['fit']['w']['free_run']['r2'] > 0.9


@needs_bags
def test_raspimouse_offset_and_unity_gain(tmp_path, capsys):
    _, out, report = _tune_recorded(RPM, tmp_path, capsys)
    assert report['clock_offset'] == pytest.approx(15.085, abs=0.02)
    assert report['clock']['odom']['flagged']
    assert '+15.085 s' in out
    # open-loop odometry echoes the command: unity gain, (almost) no lag
    assert report['time_constants']['gain_v'] == pytest.approx(1.0, rel=0.1)
    assert report['time_constants']['tau_v'] < 0.05
    assert report['delay']['steps'] == 0


# ------------------------------------------------------------------------------------------------
# Bad input


def _empty_bag(path):
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP):
        pass
    return path


def _small_bag(path):
    t = np.arange(100) * 0.02
    z = np.zeros(100)
    return write_series_bag(path, t, z, z, z, z, z, z + 0.1, z)


def test_bad_input(tmp_path, capsys):
    good = _small_bag(tmp_path / 'good')
    rnd = tmp_path / 'random.bag'
    rnd.write_bytes(np.random.default_rng(7).bytes(4096))
    cut = tmp_path / 'cut'
    shutil.copytree(good, cut)
    mcap = next(cut.glob('*.mcap'))
    with open(mcap, 'r+b') as f:
        f.truncate(mcap.stat().st_size // 2)
    cases = [
        ([cut], 'truncated'),
        ([rnd], 'not a bag'),
        ([_empty_bag(tmp_path / 'empty')], 'empty bag'),
        ([good, '--cmd-topic', '/foo'], "command topic '/foo' is not in the bag"),
        ([good, '--odom-topic', '/cmd_vel'], "odometry topic '/cmd_vel' has type"),
        ([tmp_path / 'nope'], 'does not exist'),
        ([good, '--delay', 'x'], 'invalid'),
        ([good, '--start', '5', '--end', '1'], 'bad time window'),
    ]
    for i, (argv, expect) in enumerate(cases):
        out = tmp_path / f'out{i}'
        rc, stdout, err = _tune(capsys, *argv, '--out', out)
        assert rc == 2, (argv, err)
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith('kobuki_mrac: error: '), err
        assert expect in lines[0], (expect, lines[0])
        assert 'Traceback' not in err + stdout
        assert not out.exists()
        assert not [p for p in tmp_path.iterdir() if p.name.startswith(f'.out{i}')]
    # the same through a separate process (no traceback, exit code 2)
    proc = subprocess.run([sys.executable, '-m', 'kobuki_mrac.cli', 'tune', str(rnd), '--out',
                           str(tmp_path / 'sub')], capture_output=True, text=True, cwd=ROOT,
                          timeout=60)
    assert proc.returncode == 2
    assert proc.stderr.count('\n') == 1 and 'Traceback' not in proc.stderr
    assert not (tmp_path / 'sub').exists()


# ------------------------------------------------------------------------------------------------
# Replay


@pytest.fixture(scope='module')
def chain_bag(tmp_path_factory):
    """Record a lockstep run of our node chain (``kobuki_mrac bringup --record``)."""
    root = tmp_path_factory.mktemp('chain')
    rc = cli.main(['bringup', '--lockstep', '--scenario', 'kobuki-eight', '--duration', '8',
                   '--out', str(root / 'run'), '--record', str(root / 'bag'), '--no-plots'])
    assert rc == 0
    return root / 'bag'


@pytest.mark.ros
def test_replay_of_a_recorded_chain(chain_bag, tmp_path, capsys):
    """Replay gives back the commands the chain sent (same core code on the same inputs)."""
    theta0 = [str(x) for x in get_scenario('kobuki-eight').theta0.as_array()]
    rc = cli.main(['replay', str(chain_bag), '--out', str(tmp_path / 'same'), '--mode', 'mrac',
                   '--theta0', *theta0])
    out, err = capsys.readouterr()
    assert rc == 0, err
    report = json.loads((tmp_path / 'same' / 'report.json').read_text())
    # rounding only (measured ~1e-14)
    assert report['rms_diff_v'] < 1e-9 and report['rms_diff_w'] < 1e-9, report
    n_odom = read_series(chain_bag).odom_stats.kept
    assert report['samples'] >= n_odom - 2
    assert (tmp_path / 'same' / 'replay.png').stat().st_size > 1000
    csv = np.genfromtxt(tmp_path / 'same' / 'replay.csv', delimiter=',', names=True)
    assert len(csv) == report['samples'] and 'v_cmd_replay' in csv.dtype.names
    # another mode commands something else
    rc = cli.main(['replay', str(chain_bag), '--out', str(tmp_path / 'kin'), '--mode',
                   'kinematic', '--no-plots'])
    capsys.readouterr()
    assert rc == 0
    kin = json.loads((tmp_path / 'kin' / 'report.json').read_text())
    assert kin['rms_diff_v'] > 1e-3 or kin['rms_diff_w'] > 1e-3


def test_replay_needs_a_reference(tmp_path, capsys):
    """A bag without a reference topic: a clear error, nothing written."""
    plain = _small_bag(tmp_path / 'plain')
    rc = cli.main(['replay', str(plain), '--out', str(tmp_path / 'bad')])
    _, err = capsys.readouterr()
    assert rc == 2 and 'no reference topic' in err and err.count('\n') == 1
    assert not (tmp_path / 'bad').exists()


# ------------------------------------------------------------------------------------------------
# The online estimator


def test_rls_uses_a_delay_over_10_samples(tmp_path, capsys):
    """--delay takes 0..50 and the estimator uses it (it was cut to 10)."""
    theta = _theta_true()
    t = np.arange(3000) * 0.02
    od, uv, uw = excite_open_loop(theta, t, 5, BaseEffects(velocity_noise=(0.002, 0.005)))
    # the base acts on each command 12 samples (0.24 s) after it was received
    bag = write_series_bag(tmp_path / 'd12', t, *od.T, uv, uw, cmd_t=t - 0.24)
    series = read_series(bag)
    scale = np.array([1.0, 1.0, 0.1, 1.0, 0.1, 1.0])  # couplings in 0.1

    def error(delay):
        final = np.array(run_rls(series, 0.02, delay)['final'])
        return float(np.max(np.abs(final - theta.as_array()) / scale))
    # measured: 0.0049 with the true delay, 0.090 with 10 samples (0.32 with the former 4 s
    # memory of the estimator)
    assert error(12) < 0.01
    assert error(10) > 0.045
    rc, out, err = _tune(capsys, bag, '--out', tmp_path / 'out', '--delay', '12', '--no-plots')
    assert rc == 0, err
    report = _outputs(tmp_path / 'out')[1]
    assert report['delay']['steps'] == 12
    assert report['rls']['final'] == run_rls(series, report['dt_median'], 12)['final']
