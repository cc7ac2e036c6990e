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

"""The velocity-tracking benchmark of the drop-in mode (kobuki_mrac.core.velocity_profiles)."""

import math

import numpy as np
import pytest

from kobuki_mrac.core import velocity_profiles as vp
from kobuki_mrac.core.base import BaseEffects, KobukiBase
from kobuki_mrac.core.model import KobukiLimits, theta_set

#: measured (seed 0, KobukiBase with every Kobuki effect): MRAC / pass-through per channel. The
#: drop-in settings are the wheel-level base's (config/nav2.yaml): on the theta model, which has
#: no wheel integral to hand the steady correction off to and whose couplings no wheel loop
#: rejects, they cost (the robot file's feedforward 0.909, no hand-off, every channel driven:
#: nav2-ramps with payload 0.14 / 0.13, rotate-in-place with payload 0.36 / 0.09)
MEASURED = {
    ('nav2-ramps', False): (0.38, 0.45), ('nav2-ramps', True): (0.33, 0.31),
    ('rotate-in-place', False): (1.00, 0.47), ('rotate-in-place', True): (1.07, 0.30),
    ('stop-and-go', False): (0.39, 1.00), ('stop-and-go', True): (0.30, 1.00),
    ('teleop-steps', False): (0.73, 0.82), ('teleop-steps', True): (0.72, 0.79),
}


#: measured on the wheel-level base with config/nav2.yaml and calibrate's dropin.yaml (the
#: inverse of the wheel loops' creep, no adaptive law), compensator / pass-through (v, w): under 1
#: on every channel (never worse), the targets met but on the teleop steps (the floor is above)
MEASURED_WHEELS = {
    ('nav2-ramps', False): (0.249, 0.373), ('nav2-ramps', True): (0.216, 0.262),
    ('rotate-in-place', False): (0.840, 0.261), ('rotate-in-place', True): (0.953, 0.198),
    ('stop-and-go', False): (0.205, 1.0), ('stop-and-go', True): (0.185, 1.0),
    ('teleop-steps', False): (0.818, 0.903), ('teleop-steps', True): (0.870, 0.908),
}
#: ... and config/nav2.yaml alone, before a calibration (the MRAC with the hand-off, no
#: inverse; the ``preset`` column): never worse, every target missed, behind the inverse on every
#: requested channel
PRESET_WHEELS = {
    ('nav2-ramps', False): (0.811, 0.565), ('nav2-ramps', True): (0.824, 0.533),
    ('rotate-in-place', False): (0.912, 0.577), ('rotate-in-place', True): (0.995, 0.553),
    ('stop-and-go', False): (0.813, 1.0), ('stop-and-go', True): (0.822, 1.0),
    ('teleop-steps', False): (0.976, 0.939), ('teleop-steps', True): (0.952, 0.961),
}
#: ... and the oracle (WheelOracle: the true base's state, one request ahead) on the requested
#: channels (its unrequested ones are no bound: its v corrections stir w)
ORACLE_WHEELS = {
    ('nav2-ramps', False): (0.379, 0.196), ('nav2-ramps', True): (0.217, 0.133),
    ('rotate-in-place', False): (None, 0.123), ('rotate-in-place', True): (None, 0.105),
    ('stop-and-go', False): (0.202, None), ('stop-and-go', True): (0.183, None),
    ('teleop-steps', False): (0.528, 0.589), ('teleop-steps', True): (0.656, 0.743),
}


@pytest.fixture(scope='module')
def results():
    """Run the benchmark on the theta plant (the controller's model: the law's own numbers)."""
    return vp.benchmark(plant='theta')


@pytest.fixture(scope='module')
def wheel_results():
    """Run the benchmark on the wheel-level base, nav2.yaml calibrated (the README's table)."""
    return vp.benchmark(mode=vp.CALIBRATED_MODE, integral=vp.dropin_integral())


def test_wheel_plant_numbers_are_what_was_measured(wheel_results):
    """
    Check the wheel-level base: never worse than the pass-through, targets met but teleop.

    Bounds: 1.5x the measured ratios on requested channels (a 2x regression fails), the
    targets themselves where they were met, and the rule (<= 1) everywhere; the unrequested
    channels measured 0.84, 0.95 (v while rotating in place: the command is zero, the rest is
    the encoder resolution and the wheel loops' tick dither) and 1.00 (w on stop-and-go: the
    gyro's noise and bias, no command). config/nav2.yaml alone (the MRAC): within 1.5x of its
    measured ratios, never worse than the pass-through, behind the inverse on every requested
    channel.
    """
    assert [(r.profile, r.payload) for r in wheel_results] == list(MEASURED_WHEELS)
    for r in wheel_results:
        meas = MEASURED_WHEELS[(r.profile, r.payload)]
        for got, m, req in zip(r.ratio, meas, r.requested):
            assert got <= 1.0, (r.profile, r.payload, r.ratio)
            if req:
                assert got <= 1.5 * m, (r.profile, r.payload, r.ratio)
        assert r.status == ('MISS' if r.profile == 'teleop-steps' else 'PASS'), r
        for got, m, alone, req in zip(r.ratio_preset, PRESET_WHEELS[(r.profile, r.payload)],
                                      r.ratio, r.requested):
            assert got == pytest.approx(m, rel=0.5) and got <= 1.0
            if req:
                assert got > alone


def test_wheel_oracle_bounds_and_the_floor(wheel_results):
    """
    The oracle reaches the ramps' targets, not the teleop steps'; the floor says why.

    The floor (a perfect base behind a compensator that does not predict the requests) is the
    requests' own: on teleop-steps 0.634 / 0.559 of the pass-through without payload, 0.576 /
    0.517 with it, over the targets (0.5, 0.3) whatever the compensator; the oracle, one
    request ahead on the true base, measured 0.53 / 0.59 and 0.66 / 0.74 there.
    """
    for r in wheel_results:
        for got, m in zip(r.ratio_oracle, ORACLE_WHEELS[(r.profile, r.payload)]):
            if m is not None:
                assert got <= 1.5 * m, (r.profile, r.payload, r.ratio_oracle)
        if r.profile in ('nav2-ramps', 'stop-and-go', 'rotate-in-place'):
            assert all(o <= r.target for o, q in zip(r.ratio_oracle, r.requested) if q)
        else:
            assert all(o > r.target for o in r.ratio_oracle)
            assert all(f > r.target for f in r.ratio_floor)
    floor = {(r.profile, r.payload): r.ratio_floor for r in wheel_results}
    assert floor[('teleop-steps', False)] == pytest.approx((0.634, 0.559), abs=5e-4)
    assert floor[('teleop-steps', True)] == pytest.approx((0.5755, 0.517), abs=2e-4)


def test_request_floor_is_one_sample_of_each_change():
    p = vp.Profile('x', (0.0, 0.1), (0.0, 0.3), (0.0, -1.0), 0.2)
    # held at 50 Hz over 0..0.2 s: 11 samples, one change of 0.3 / -1.0 among 10 differences
    fv, fw = vp.request_floor(p)
    assert fv == pytest.approx(0.3 / math.sqrt(10)) and fw == pytest.approx(1.0 / math.sqrt(10))


def test_profiles_are_like_nav2_and_teleop():
    ps = vp.profiles()
    assert list(ps) == list(vp.PROFILE_NAMES)
    for name, p in ps.items():
        dt = np.diff(p.t)
        assert p.rate == pytest.approx(10.0 if name == 'teleop-steps' else 20.0)
        assert np.allclose(dt, dt[0])
        assert max(np.abs(p.v)) <= 0.45 + 1e-12 and max(np.abs(p.w)) <= 1.5 + 1e-12
        assert p.v[-1] == 0.0 and p.w[-1] == 0.0
        if name != 'teleop-steps':  # ramps within a velocity smoother's limits
            assert np.max(np.abs(np.diff(p.v)) / dt) <= 0.4 + 1e-9
            assert np.max(np.abs(np.diff(p.w)) / dt) <= 2.0 + 1e-9
    assert not any(ps['rotate-in-place'].v) and not any(ps['stop-and-go'].w)
    steps = np.abs(np.diff(ps['teleop-steps'].v))
    assert steps.max() >= 0.3  # steps, not ramps
    assert vp.profiles(0) == vp.profiles(0) and vp.profiles(1) != vp.profiles(0)


def test_profile_validates_itself():
    with pytest.raises(ValueError):
        vp.Profile('x', (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), 1.0)
    with pytest.raises(ValueError):
        vp.Profile('x', (0.0,), (math.nan,), (0.0,), 1.0)
    with pytest.raises(ValueError):
        vp.Profile('x', (0.0, 1.0), (0.0, 0.0), (0.0, 0.0), 1.0)


def test_held_request_and_the_metric():
    p = vp.Profile('x', (0.1, 0.2), (1.0, 2.0), (-1.0, 0.5), 1.0)
    v, w = vp.held_request(p, [0.0, 0.1, 0.15, 0.2, 0.9])
    assert list(v) == [0.0, 1.0, 1.0, 2.0, 2.0] and list(w) == [0.0, -1.0, -1.0, 0.5, 0.5]
    t = np.arange(10) * 0.02
    req = np.sin(t)
    run = vp.TrackRun(t, req, -req, np.r_[0.0, req[:-1]], np.r_[0.0, -req[:-1]], req, req)
    assert vp.tracking_rms(run, 1) == (0.0, 0.0)  # exactly one packet late: no error
    assert vp.tracking_rms(run, 0)[0] > 0.0


def test_payload_theta():
    th = vp.payload_theta(theta_set('kobuki_nominal'))
    assert th.theta1 == pytest.approx(0.6) and th.theta2 == pytest.approx(0.5)


def test_benchmark_numbers(results):
    assert [(r.profile, r.payload) for r in results] == list(MEASURED)
    for r in results:
        meas = MEASURED[(r.profile, r.payload)]
        for got, m, req in zip(r.ratio, meas, r.requested):
            # a 2x regression fails: bounds 1.5x the measured ratio (never above pass-through
            # on a requested channel)
            assert got <= 1.5 * m, (r.profile, r.payload, r.ratio)
            if req:
                assert got < 1.0
        rule = all((x <= r.target) if q else (x <= 1.0) for x, q in zip(r.ratio, r.requested))
        assert r.status == ('PASS' if rule else 'MISS')
    status = {(r.profile, r.payload): r.status for r in results}
    # clear cases (the unrequested channels of stop-and-go and of rotate-in-place without
    # payload are never commanded: exactly the pass-through's, ratio 1)
    assert status[('nav2-ramps', False)] == status[('stop-and-go', True)] == 'PASS'
    assert status[('nav2-ramps', True)] == 'MISS'  # 0.33 / 0.31 against 0.3
    assert status[('teleop-steps', False)] == status[('teleop-steps', True)] == 'MISS'
    assert status[('rotate-in-place', True)] == 'MISS'  # v, unrequested: the theta3 coupling
    for r in results:
        # the oracle (true plant inverted, saturated) bounds what the limits leave possible
        assert all(o <= 1.0 + 1e-9 for o in r.ratio_oracle)
    steps = [r for r in results if r.profile == 'teleop-steps']
    assert all(r.ratio_oracle[0] > 0.5 for r in steps)  # steps: infeasible at 0.7 m/s


def test_bench_section_and_table(results):
    sec = vp.bench_section(results)
    assert len(sec['targets']) == 8
    assert {t['status'] for t in sec['targets']} == {'PASS', 'MISS'}
    assert sec['markdown'].count('\n') == 9
    assert '* / 0.' in sec['markdown'] and '* |' in sec['markdown']  # unrequested channels


def test_benchmark_takes_any_base():
    def ideal(theta, seed):
        return KobukiBase(theta, KobukiLimits(), BaseEffects(command_delay=1), seed=seed)
    res = vp.benchmark(ideal, names=('nav2-ramps',), payloads=(True,), plant='theta')
    # measured 0.41 (v): the drop-in settings hand the steady correction off to a wheel
    # integral this first-order base does not have
    assert len(res) == 1 and res[0].ratio[0] < 1.5 * 0.41


@pytest.mark.parametrize('plant', ['theta', 'wheels'])
def test_predict_is_the_drive_stepped_and_leaves_the_base_alone(plant):
    """The oracle's prediction: what stepping a fork of the base gives, the base unchanged."""
    from kobuki_mrac.core.wheels import WheelBase
    base = (KobukiBase(theta_set('kobuki_nominal')) if plant == 'theta'
            else WheelBase(effects=BaseEffects()))
    for k in range(20):  # somewhere in motion
        base.command(base.t, 0.2, 0.5)
        base.step(0.02)
    before = list(base.s)
    cmds = [(0.3, -0.4), (0.1, 0.2), (0.0, 1.0)]
    pred = base.predict(base.t, cmds, 0.02)
    assert base.s == before
    fork = base.fork()
    for (v, w), row in zip(cmds, pred):
        travel = 0.5 * (fork.s[5] + fork.s[6])
        fork.command(fork.t, v, w)
        fork.step(0.02)
        assert row[0] == pytest.approx((0.5 * (fork.s[5] + fork.s[6]) - travel) / 0.02,
                                       rel=1e-12, abs=1e-12)
        assert row[1] == pytest.approx(fork.s[4], rel=1e-12, abs=1e-12)
    assert base.s == before and fork.s != before


def test_the_nominal_creep_on_other_wheel_loops():
    """
    The bench's mismatch table: why config/nav2.yaml ships without the inverse.

    Measured: the nominal base's creep on the integral-dominant loop 1.30 / 1.45 on nav2-ramps
    (worse than the pass-through), on PID gains x0.5 0.46 / 0.44; the own fits of those two
    loops have a tau at the grid's end (refused), PID gains x1.5's is accepted (0.38 / 0.59).
    """
    from kobuki_mrac.app.excitation import identify_wheel_integral
    from kobuki_mrac.bench.velocity import run_mismatch
    rows = {r['loop']: r for r in run_mismatch(identify_wheel_integral(vp.wheel_base(False, 0)))[
        'rows']}
    idl = rows['integral-dominant PID']
    assert min(idl['nominal']['nav2-ramps']) > 1.0 and idl['own'] is None
    assert 'end of the searched' in idl['own_refused']
    assert max(rows['PID gains x0.5']['nominal']['nav2-ramps']) < 0.5 * 1.5
    assert rows['PID gains x0.5']['own'] is None
    x15 = rows['PID gains x1.5']
    assert x15['own_refused'] is None
    assert all(o < n for o, n in zip(x15['own']['nav2-ramps'], x15['nominal']['nav2-ramps']))
