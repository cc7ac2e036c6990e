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

#: measured (seed 0, KobukiBase with every Kobuki effect): MRAC / pass-through per channel
MEASURED = {
    ('nav2-ramps', False): (0.35, 0.15), ('nav2-ramps', True): (0.14, 0.13),
    ('rotate-in-place', False): (17.15, 0.14), ('rotate-in-place', True): (0.25, 0.09),
    ('stop-and-go', False): (0.32, 1.00), ('stop-and-go', True): (0.10, 0.96),
    ('teleop-steps', False): (0.72, 0.71), ('teleop-steps', True): (0.71, 0.68),
}


#: measured on the wheel-level base (the default of the benchmark): the drop-in compensator
#: does not beat the pass-through there (the README and the issue notes say so)
MEASURED_WHEELS = {
    ('nav2-ramps', False): (1.14, 1.30), ('nav2-ramps', True): (0.92, 0.75),
    ('teleop-steps', False): (0.97, 1.13), ('teleop-steps', True): (0.96, 1.01),
}


@pytest.fixture(scope='module')
def results():
    """Run the benchmark on the theta plant (the controller's model: the law's own numbers)."""
    return vp.benchmark(plant='theta')


def test_wheel_plant_numbers_are_what_was_measured():
    """
    Check the wheel-level base: every row a MISS today, ratios as measured (1.5x fails).

    Measured ratios MRAC / pass-through (v, w) in MEASURED_WHEELS; none under the targets.
    """
    res = vp.benchmark(names=('nav2-ramps', 'teleop-steps'))
    for r in res:
        meas = MEASURED_WHEELS[(r.profile, r.payload)]
        for got, m in zip(r.ratio, meas):
            assert got <= 1.5 * m, (r.profile, r.payload, r.ratio)
        assert r.status == 'MISS'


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
    # clear cases (stop-and-go without payload sits at w ratio 1.00: either side of the rule)
    assert status[('nav2-ramps', False)] == status[('nav2-ramps', True)] == 'PASS'
    assert status[('stop-and-go', True)] == status[('rotate-in-place', True)] == 'PASS'
    assert status[('teleop-steps', False)] == status[('teleop-steps', True)] == 'MISS'
    assert status[('rotate-in-place', False)] == 'MISS'  # the unrequested v channel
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
    assert len(res) == 1 and res[0].ratio[0] < 0.3
