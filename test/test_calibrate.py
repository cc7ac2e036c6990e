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
``kobuki_mrac calibrate`` end to end against an in-process ``fake_kobuki``.

The fake is a robot the tool knows nothing about (theta off the nominal set, a one-packet
command delay, every Kobuki effect: encoders, gyro, command encoding, timeout). The round trip:
calibrate on one run, then drive a fresh run (another excitation seed, another noise seed) and
predict it with the identified twin in free run. Lockstep (deterministic) and one real-time run.
"""

import json
import os

import pytest

pytestmark = pytest.mark.ros

TRUTH = (0.5, 0.4, -0.01, 1.1, 0.02, 0.9)


def _fake_params(tmp_path, name='fake.yaml', seed=3, **extra):
    lines = ['fake_kobuki:', '  ros__parameters:', '    plant: theta', f'    theta: {list(TRUTH)}',
             '    command_delay: 1', f'    seed: {seed}']
    lines += [f'    {k}: {json.dumps(v)}' for k, v in extra.items()]
    path = tmp_path / name
    path.write_text('\n'.join(lines) + '\n')
    return str(path)


def _opts(*argv):
    from kobuki_mrac.calibrate import build_parser
    return build_parser().parse_args(list(argv))


def _calibrate(tmp_path, out, *argv, fake_seed=3, fake='lockstep', progress=None,
               observe=None, **extra):
    from kobuki_mrac.calibrate import run
    opts = _opts('--square', '1.0', '--out', str(tmp_path / out), '--fake', fake,
                 '--fake-params', _fake_params(tmp_path, f'{out}.yaml', fake_seed, **extra),
                 *argv)
    lines = []
    res = run(opts, progress=progress or lines.append, observe=observe)
    return res, lines


def _fresh_r2(res, fresh):
    from kobuki_mrac.app.calibration import r2, twin_free_run
    s = fresh.samples
    pv, pw = twin_free_run(res.theta, res.delay_packets, s[:, 0], s[:, 4], s[:, 5], s[:, 6],
                           s[:, 7])
    return r2(s[:, 4], pv), r2(s[:, 5], pw)


def test_calibrate_round_trip_lockstep(tmp_path):
    res, lines = _calibrate(tmp_path, 'cal', '--duration', '40')
    out = tmp_path / 'cal'
    assert sorted(os.listdir(out)) == ['bag', 'dropin.yaml', 'held_out.png', 'params.yaml',
                                       'path.png', 'report.json']
    assert any(ln.startswith('calibrate:   5.0 / 40 s') for ln in lines)  # progress
    import yaml
    p = yaml.safe_load((out / 'params.yaml').read_text())
    theta0 = p['/**/mrac_compensator']['ros__parameters']['theta0']
    assert p['/**/fake_kobuki']['ros__parameters']['theta'] == theta0
    assert p['/**/fake_kobuki']['ros__parameters']['command_delay'] == res.delay_packets
    rep = json.loads((out / 'report.json').read_text())
    # measured: held-out free-run R^2 v 0.9991, w 0.9990; time constants within 10 % of the
    # truth (tau_v 0.455 s, tau_w 0.444 s); the robot stayed inside the 1 m square
    held = rep['held_out']['free_run_r2']
    assert held['v'] > 0.99 and held['w'] > 0.99
    tc = rep['time_constants']
    assert tc['tau_v'] == pytest.approx(0.5 / 1.1, rel=0.1)
    assert tc['tau_w'] == pytest.approx(0.4 / 0.9, rel=0.1)
    assert rep['run']['max_abs_x'] < 0.5 and rep['run']['max_abs_y'] < 0.5
    # a fresh run (another excitation, other noise) predicted by the twin in free run
    fresh, _ = _calibrate(tmp_path, 'fresh', '--duration', '30', '--seed', '7', fake_seed=11)
    r2v, r2w = _fresh_r2(res, fresh)
    assert r2v >= 0.95 and r2w >= 0.95, (r2v, r2w)  # measured 0.9996, 0.9998
    # the theta model has no wheel integral: the creep's fit finds the plant's own time
    # constant (measured 0.455 / 0.455 s, alpha_fit 0.46 / 0.17: a first-order base fits
    # either way), no second time scale, so none is written
    assert rep['integral']['written'] is False
    assert 'integral' not in p['/**/mrac_compensator']['ros__parameters']
    dropin = yaml.safe_load((out / 'dropin.yaml').read_text())['/**/mrac_compensator']
    assert dropin['ros__parameters'] == {'theta0': pytest.approx(theta0, rel=1e-5)}
    assert rep['integral']['tau'] == pytest.approx([0.5 / 1.1, 0.4 / 0.9], rel=0.1)
    assert any('no inverse of the wheel loops' in ln and 'no second, slower time scale' in ln
               for ln in lines), lines
    print(f'fresh-run free-run R^2 of the twin: v {r2v:.4f}, w {r2w:.4f}')


def test_calibrate_identifies_the_wheel_loops_creep(tmp_path):
    """
    On the wheel-level fake base calibrate writes the creep's inverse into dropin.yaml.

    The same values as the bench's fit of a simulated calibration run without ROS
    (``identify_wheel_integral``, alpha 0.792 / 0.782, tau 1.38 / 1.46 s: ``dropin_integral``);
    over the topics, in lockstep, 60 s with the hold-out, the fit is on 70 % of the run.
    """
    import yaml

    from kobuki_mrac.core.velocity_profiles import dropin_integral
    from kobuki_mrac.core.wheel_integral import WheelIntegral
    path = tmp_path / 'wheels.yaml'
    path.write_text('fake_kobuki:\n  ros__parameters:\n    plant: wheels\n    seed: 3\n')
    from kobuki_mrac.calibrate import run
    run(_opts('--square', '1.0', '--out', str(tmp_path / 'w'), '--fake', 'lockstep',
              '--fake-params', str(path), '--duration', '60'), progress=lambda line: None)
    p = yaml.safe_load((tmp_path / 'w' / 'params.yaml').read_text())
    assert 'integral' not in p['/**/mrac_compensator']['ros__parameters']  # the paired chain's
    d = yaml.safe_load((tmp_path / 'w' / 'dropin.yaml').read_text())
    d = d['/**/mrac_compensator']['ros__parameters']
    assert d['mode'] == 'kinematic' and d['theta0'] == p['/**/mrac_compensator'][
        'ros__parameters']['theta0']
    got = WheelIntegral(**d['integral'])
    want = dropin_integral()
    # measured over the topics: alpha 0.793 / 0.780, tau 1.38 / 1.46 s (the fit's delay searched
    # around the identification's); tau is a point of a grid 6 % apart: one step of tolerance
    assert got.alpha == pytest.approx(want.alpha, abs=0.01), got
    assert got.tau == pytest.approx(want.tau, rel=0.065), got
    rep = json.loads((tmp_path / 'w' / 'report.json').read_text())
    assert rep['integral']['written'] is True and rep['integral']['reason'] is None
    # the overlay loads after config/nav2.yaml, as nav2.launch.xml loads it
    import rclpy
    from rclpy.context import Context

    from kobuki_mrac.nodes.mrac_compensator import MracCompensatorNode
    nav2 = os.path.join(os.path.dirname(__file__), '..', 'config', 'nav2.yaml')
    ctx = Context()
    rclpy.init(context=ctx, args=['--ros-args', '--params-file', nav2, '--params-file',
                                  str(tmp_path / 'w' / 'dropin.yaml')])
    try:
        node = MracCompensatorNode(context=ctx)
        try:
            assert node.config.mode == 'kinematic' and node.config.integral == got
            assert node.compensator.integral is not None
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
    assert rep['integral']['dc_gain'] == pytest.approx([1.0, 1.0], abs=0.05)


def test_calibrate_real_time(tmp_path):
    res, _ = _calibrate(tmp_path, 'rt', '--duration', '30', fake='realtime')
    assert res.held_out['v'] > 0.95 and res.held_out['w'] > 0.95, res.held_out
    # 50 Hz odometry in real time; late ticks of a loaded machine merge samples (1193 of 1550
    # measured with three other jobs on the two cores)
    assert 0.5 * 31.0 / 0.02 < len(res.samples)
    # and no sample twice: at most one per 20 ms of the recorded span
    span = res.samples[-1, 0] - res.samples[0, 0]
    assert len(res.samples) <= span / 0.02 + 2


def test_calibrate_refuses_a_run_that_does_not_excite(tmp_path):
    from kobuki_mrac.cli import UserError
    with pytest.raises(UserError, match='the v commands hardly move the robot'):
        # a square too small to drive in: the v commands stay below five encoder ticks
        _calibrate(tmp_path, 'weak', '--duration', '12', '--square', '0.3')
    assert not (tmp_path / 'weak').exists()
    assert [p for p in os.listdir(tmp_path) if p.startswith('.weak')] == []


def _zero_check(seen):
    def observe(ex, nodes):
        for _ in range(20):
            ex.spin_once(timeout_sec=0.01)
        seen.append(nodes[1].last_command)
    return observe


def test_calibrate_stale_odometry_stops_at_once_and_writes_nothing(tmp_path, monkeypatch):
    from kobuki_mrac import calibrate
    from kobuki_mrac.cli import UserError
    make = calibrate._fake_node

    def fake_that_dies(*args):
        fake = make(*args)
        start = fake.start
        fake.start = lambda steps=None: start(250)  # odometry stops after 5 s
        return fake
    monkeypatch.setattr(calibrate, '_fake_node', fake_that_dies)
    seen = []
    with pytest.raises(UserError, match='stale odometry'):
        _calibrate(tmp_path, 'stale', '--duration', '12', observe=_zero_check(seen))
    assert seen == [(0.0, 0.0)]  # the last command the base got is zero
    assert not (tmp_path / 'stale').exists()
    assert [p for p in os.listdir(tmp_path) if p.startswith('.stale')] == []


def test_calibrate_ctrl_c_stops_at_once_and_writes_nothing(tmp_path):
    seen = []

    def interrupt(line):
        if line.startswith('calibrate:   5.0'):
            raise KeyboardInterrupt
    with pytest.raises(KeyboardInterrupt):
        _calibrate(tmp_path, 'int', '--duration', '20', progress=interrupt,
                   observe=_zero_check(seen))
    assert seen == [(0.0, 0.0)]  # the last command the base got is zero
    assert not (tmp_path / 'int').exists()
    assert [p for p in os.listdir(tmp_path) if p.startswith('.int')] == []


def test_calibrate_sigterm_stops_at_once_and_writes_nothing(tmp_path):
    """SIGTERM (a service manager, ``timeout``): as Ctrl-C, zero command, nothing written."""
    import signal

    from kobuki_mrac.tools.common import Terminated
    seen = []

    def terminate(line):
        if line.startswith('calibrate:   5.0'):
            os.kill(os.getpid(), signal.SIGTERM)  # inside a callback: only a flag is set there
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(Terminated):
        _calibrate(tmp_path, 'term', '--duration', '20', progress=terminate,
                   observe=_zero_check(seen))
    assert signal.getsignal(signal.SIGTERM) is before  # the tool's handler is gone again
    assert seen == [(0.0, 0.0)]  # the last command the base got is zero
    assert not (tmp_path / 'term').exists()
    assert [p for p in os.listdir(tmp_path) if p.startswith('.term')] == []


@pytest.mark.parametrize('argv, msg', [
    (['--fake-params', 'nowhere.yaml', '--square', '1', '--out', 'x'], '--fake-params needs'),
    (['--out', 'x'], 'required: --square'),
    (['--square', '0.1', '--out', 'x'], 'side must be in'),
    (['--square', '1', '--out', 'x', '--v-max', '0.8'], "below the Kobuki's 0.7"),
    (['--square', '1', '--out', 'x', '--odom-timeout', '2'], '--odom-timeout'),
    (['--square', '1', '--out', 'x', '--hold-out', '0.9'], '--hold-out'),
    (['--square', 'nan', '--out', 'x'], 'side must be'),
])
def test_calibrate_mistakes_are_one_line(tmp_path, capsys, argv, msg):
    from kobuki_mrac.cli import main
    os.chdir(tmp_path)
    assert main(['calibrate'] + argv) == 2
    err = capsys.readouterr().err
    assert msg in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / 'x').exists()
