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

"""Tests of ``kobuki_mrac bringup`` (the chain over topics) and ``--record``."""

import json
import os

import pytest
import yaml

from _domains import domain_id  # noqa: I100

pytestmark = pytest.mark.ros


@pytest.fixture(scope='module')
def recorded(tmp_path_factory):
    """Run a 20 s lockstep bringup once, recorded; return the folders."""
    from kobuki_mrac.cli import main
    root = tmp_path_factory.mktemp('bringup')
    out, bag = root / 'out', root / 'bag'
    rc = main(['bringup', '--lockstep', '--scenario', 'kobuki-eight', '--duration', '20',
               '--out', str(out), '--record', str(bag), '--no-plots'])
    assert rc == 0
    return out, bag


def test_outputs_match_the_offline_simulator(recorded):
    """
    The lockstep chain over topics writes the simulator's rows, every column, to rounding.

    Measured: 7.1e-15 at most (the yaw goes through a quaternion); asserted 1e-12 on the trace
    arrays and on the RMS of metrics.json.
    """
    import numpy as np

    from kobuki_mrac.app.simulation import simulate_supervised
    from kobuki_mrac.core.metrics import tracking_metrics
    from kobuki_mrac.core.scenarios import get_scenario
    from kobuki_mrac.core.sim import SimConfig
    from kobuki_mrac.core.sim import Trace
    out, _ = recorded
    tr = Trace.from_csv(out / 'trace.csv')
    assert len(tr) == 1001  # 20 s at 50 Hz, both ends
    m = json.loads((out / 'metrics.json').read_text())['metrics']
    ref = simulate_supervised(get_scenario('kobuki-eight'), SimConfig(duration=20.0))
    assert tr.columns == ref.columns
    np.testing.assert_allclose(tr.data, ref.data, rtol=0.0, atol=1e-12)
    m_sim = tracking_metrics(ref, (0.0, 20.0))
    assert m['rms_position'] == pytest.approx(m_sim['rms_position'], rel=0.0, abs=1e-12)


#: sha256 of the trace.csv of the fixture's run (repr of every float), as the trace recorder
#: wrote it before its store became compact (commit 1b246b2): the pairing must not change a bit
#: (recorded again for the 20 s fixture with the unit-DC-gain law, and when the warm-up began
#: at the first command; the recorder unchanged)
TRACE_SHA256 = 'b168f6fb4313eb7707a0894172d36f8c1f117ca362302085da0db50729d84636'


def test_trace_bytes_unchanged(recorded):
    """
    The lockstep trace is the one of the recorder before it became compact, byte for byte.

    A change of the chain's numbers (a controller, a plant, a default) changes the digest too:
    then check that the recorder is not the cause (``complete_stamps`` and ``trace`` of the
    old and the new recorder side by side on one run) and record the new digest here.
    """
    import hashlib
    out, _ = recorded
    assert hashlib.sha256((out / 'trace.csv').read_bytes()).hexdigest() == TRACE_SHA256


def test_record_writes_a_jazzy_mcap_bag_of_every_chain_topic(recorded):
    from kobuki_mrac.bag.reader import open_bag
    from kobuki_mrac.bringup import RECORDED_TOPICS
    _, bag = recorded
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['version'] == 9
    assert meta['storage_identifier'] == 'mcap'
    with open_bag(bag) as src:
        topics = set(src.topics)
        counts = src.message_counts
    for name in RECORDED_TOPICS:
        assert '/' + name in topics
    # one odometry message per control period
    assert counts['/odom'] == 1001


def test_tune_recovers_the_plant_from_the_recorded_bag(recorded, tmp_path):
    """
    Round trip through the chain: bag of the wheel-level fake base -> tune -> a model that fits.

    The wheel plant has no true theta: the identified model is judged by its free-run R^2 on
    the bag (measured on the 60 s demo bag: v 0.984, w 0.991) and by its delay (the fake base's
    one packet). On this 20 s bag asserted >= 0.95 (the issue's bound; measured v 0.965, w
    0.992; on its first 12 s, the warm-up and the start's transient a fifth of it, v 0.948,
    0.953 before the law took unit DC gain).
    """
    from kobuki_mrac.bag import tune
    _, bag = recorded
    out = tmp_path / 'tuned'
    assert tune.main([str(bag), '--out', str(out), '--no-plots']) == 0
    rep = json.loads((out / 'report.json').read_text())
    assert rep['delay']['steps'] == 1
    for ch in ('v', 'w'):
        assert rep['fit'][ch]['free_run']['r2'] >= 0.95, (ch, rep['fit'][ch])


def test_bad_params_file_is_a_one_line_error(tmp_path, capsys):
    from kobuki_mrac.cli import main
    bad = tmp_path / 'bad.yaml'
    bad.write_text('a: [1, 2\n')
    out = tmp_path / 'out'
    assert main(['bringup', '--params-file', str(bad), '--out', str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'not valid YAML' in err[0]
    assert not os.path.exists(out)
    assert main(['bringup', '--scenario', 'nope']) == 2


@pytest.mark.parametrize('node, line, expect', [
    ('mrac_compensator', 'mrac.a_m: [-5.0, 10.0]', 'mrac.a_m: every value must be in'),
    ('mrac_compensator', 'mode: bogus', "mode = 'bogus' is not one of"),
    ('mrac_compensator', 'input_timeout: "abc"', "expecting type 'DOUBLE'"),
    ('fake_kobuki', 'theta: [-1.0, 0.25, 0.0, 1.0, 0.0, 1.0]', 'theta1 must be > 0'),
    ('trajectory_generator', 'trajectory: spiral', "unknown trajectory type 'spiral'"),
    ('fake_kobuki', 'seed: -3', 'seed'),
])
def test_a_value_the_nodes_refuse_is_a_one_line_error(tmp_path, capsys, node, line, expect):
    """A params file's value that a node refuses: one line naming the file, exit 2, no output."""
    from kobuki_mrac.cli import main
    bad = tmp_path / 'bad.yaml'
    bad.write_text(f'{node}:\n  ros__parameters:\n    {line}\n')
    out = tmp_path / 'out'
    assert main(['bringup', '--lockstep', '--duration', '1', '--params-file', str(bad),
                 '--out', str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f'kobuki_mrac: error: {bad}: ') and \
        expect in err[0], err
    assert not out.exists() and sorted(os.listdir(tmp_path)) == ['bad.yaml']


def test_the_drop_in_preset_is_refused(tmp_path, capsys):
    """config/nav2.yaml runs the compensator behind a velocity source: the paired chain hung."""
    from pathlib import Path

    from kobuki_mrac.cli import main
    nav2 = Path(__file__).resolve().parents[1] / 'config' / 'nav2.yaml'
    assert main(['bringup', '--lockstep', '--duration', '1', '--params-file', str(nav2),
                 '--out', str(tmp_path / 'out')]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "input_mode 'velocity'" in err[0], err


@pytest.mark.parametrize('rule', ['cmd_vel:=bad name', 'odom:='])
def test_a_remap_rule_ros_refuses_is_a_one_line_error(tmp_path, capsys, rule):
    from kobuki_mrac.cli import main
    out = tmp_path / 'out'
    assert main(['bringup', '--lockstep', '--duration', '1', '--remap', rule, '--out',
                 str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'ROS refused the --remap rules' in err[0] and rule in err[0], err
    assert not out.exists()


def test_a_key_no_node_declares_is_named(tmp_path, capfd):
    """A parameter the node does not declare is named (rclpy ignores it: a typo would hide)."""
    from kobuki_mrac.cli import main
    f = tmp_path / 'typo.yaml'
    f.write_text('mrac_compensator:\n  ros__parameters:\n    mrac.gama: [1.0]\n'
                 '    mrac.gamma: [5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0]\n'
                 'mrac_compesator:\n  ros__parameters:\n    mode: fixed\n')
    assert main(['bringup', '--lockstep', '--duration', '0.5', '--no-plots', '--params-file',
                 str(f), '--out', str(tmp_path / 'out')]) == 0
    err = [ln for ln in capfd.readouterr().err.splitlines() if ln.startswith('warning')]
    assert err == [
        f'warning: {f}: mrac_compesator names no node of the chain (trajectory_generator, '
        'kinematic_controller, mrac_compensator, fake_kobuki; ignored)',
        f'warning: {f}: mrac_compensator declares no mrac.gama (ignored)'], err


def test_ctrl_c_stops_cleanly_and_keeps_the_outputs(tmp_path):
    """SIGINT during a real-time run: exit 0, the summary says so, trace written, no traceback."""
    import signal
    import subprocess
    import sys
    import time
    out = tmp_path / 'out'
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id(3)))
    log = tmp_path / 'bringup.log'
    with open(log, 'w') as f:
        proc = subprocess.Popen([sys.executable, '-m', 'kobuki_mrac.cli', 'bringup',
                                 '--duration', '60', '--out', str(out), '--no-plots'],
                                stdout=f, stderr=subprocess.STDOUT, text=True, env=env)
    try:
        # SIGINT once the chain runs (a fixed sleep raced the start-up on a loaded machine)
        deadline = time.monotonic() + 60.0
        while 'free running at' not in log.read_text():
            assert proc.poll() is None and time.monotonic() < deadline, log.read_text()
            time.sleep(0.1)
        time.sleep(2.0)
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=30)
        text = log.read_text()
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, text
    assert 'interrupted' in text
    assert 'Traceback' not in text and 'FATAL' not in text
    assert (out / 'trace.csv').exists() and (out / 'metrics.json').exists()


def test_demo_on_a_fresh_checkout_creates_runs(tmp_path, monkeypatch):
    """scripts/demo's job from a folder without runs/: everything lands in one results folder."""
    import argparse
    from kobuki_mrac.bringup import demo
    monkeypatch.chdir(tmp_path)
    assert not (tmp_path / 'runs').exists()
    assert demo(argparse.Namespace(out=None, seed=0, overwrite=False)) == 0
    (res,) = list((tmp_path / 'runs').iterdir())
    for name in ('trace.csv', 'metrics.json', 'fig_overview.png', 'bag', 'identified'):
        assert (res / name).exists(), name
    rep = json.loads((res / 'identified' / 'report.json').read_text())
    for ch in ('v', 'w'):  # measured 0.984, 0.991 (the wheel plant: no true theta)
        assert rep['fit'][ch]['free_run']['r2'] >= 0.95


def test_replay_reproduces_the_chain_from_its_own_bag(recorded, tmp_path):
    """Replay pairs the reference by header stamp, as the controller does: same commands."""
    from kobuki_mrac.bag.replay import replay
    from kobuki_mrac.core.scenarios import get_scenario
    _, bag = recorded
    res = replay(bag, 'mrac', theta0=get_scenario('kobuki-eight').theta0)
    s = res['summary']
    # the replay runs the same core code on the same inputs: rounding only (measured ~1e-14)
    assert s['rms_diff_v'] < 1e-9 and s['rms_diff_w'] < 1e-9, s


# ------------------------------------------------------------------ precedence


def _opts(argv):
    from kobuki_mrac.bringup import _check_args, _parser
    opts = _parser().parse_args(argv)
    return opts, _check_args(opts)


def _write_params(path, node, key, value):
    params = value
    for part in reversed(key.split('.')):
        params = {part: params}
    path.write_text(yaml.safe_dump({f'/**/{node}': {'ros__parameters': params}}))
    return str(path)


@pytest.mark.parametrize('flag, node, key, in_file, by_flag', [
    (['--controller', 'kinematic'], 'mrac_compensator', 'mode', 'fixed', 'kinematic'),
    (['--kinematic-controller', 'tangent'], 'kinematic_controller', 'controller', 'dfl',
     'tangent'),
    (['--seed', '7'], 'fake_kobuki', 'seed', 3, 7),
    (['--scenario', 'kobuki-circle'], 'trajectory_generator', 'trajectory', 'lemniscate',
     'circle'),
    (['--scenario', 'kobuki-eight'], 'trajectory_generator', 'start_delay', 5.0, 0.0),
    (['--lockstep'], 'mrac_compensator', 'enable_stamped_cmd_vel', False, True),
    (['--lockstep'], 'kinematic_controller', 'use_sim_time', False, True),
])
def test_a_flag_beats_the_params_file_only_when_given(tmp_path, flag, node, key, in_file,
                                                      by_flag):
    from kobuki_mrac.bringup import parameters
    f = _write_params(tmp_path / 'p.yaml', node, key, in_file)
    opts, sc = _opts(['--params-file', f])
    assert key not in parameters(opts, sc)[node]  # the file's value is left in force
    opts, sc = _opts(['--params-file', f] + flag)
    assert parameters(opts, sc)[node][key] == by_flag
    opts, sc = _opts(flag)  # no file: ours
    assert parameters(opts, sc)[node][key] == by_flag


@pytest.mark.ros
def test_params_file_values_are_in_force_in_the_chain(tmp_path):
    """What the issue saw: `mode: fixed`, `start_delay: 5.0` in the file were overridden."""
    import os

    import rclpy
    from rclpy.context import Context

    from kobuki_mrac.bringup import parameters
    from kobuki_mrac.nodes.chain import build_chain
    f = tmp_path / 'p.yaml'
    f.write_text(yaml.safe_dump({
        '/**/mrac_compensator': {'ros__parameters': {'mode': 'fixed',
                                                     'rls': {'delay_steps': 1}}},
        '/**/trajectory_generator': {'ros__parameters': {'start_delay': 5.0}},
        '/**/fake_kobuki': {'ros__parameters': {'seed': 3}}}))
    for argv, mode, seed in ((['--params-file', str(f)], 'fixed', 3),
                             (['--params-file', str(f), '--controller', 'mrac'], 'mrac', 3),
                             (['--params-file', str(f), '--seed', '9'], 'fixed', 9)):
        opts, sc = _opts(argv)
        ctx = Context()
        rclpy.init(context=ctx, args=['bringup', '--ros-args', '--params-file', str(f)],
                   domain_id=int(os.environ.get('ROS_DOMAIN_ID', '0')))
        chain = None
        try:
            chain = build_chain(sc, context=ctx, parameters=parameters(opts, sc), record=False)
            assert chain.compensator.get_parameter('mode').value == mode
            assert chain.compensator.config.rls.delay_steps == 1
            assert chain.generator.get_parameter('start_delay').value == 5.0
            assert chain.base.get_parameter('seed').value == seed
        finally:
            if chain is not None:
                chain.destroy()
            rclpy.try_shutdown(context=ctx)


def test_first_odometry_of_the_recorded_bag_has_a_valid_stamp(recorded):
    from kobuki_mrac.bag.reader import open_bag
    _, bag = recorded
    with open_bag(bag) as src:
        stamps = [m.header.stamp for _, _, _, m in src.messages(['/odom'])]
    assert stamps and all(s.sec > 0 or s.nanosec > 0 for s in stamps)
