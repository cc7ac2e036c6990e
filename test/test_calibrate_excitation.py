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

"""ROS-free tests of the calibration excitation, its geofence and the held-out checks."""

import math

import numpy as np
import pytest

from kobuki_mrac.app.calibration import r2, refusal, twin_free_run
from kobuki_mrac.app.excitation import ExcitationPlanner, ExcitationPolicy, Geofence
from kobuki_mrac.core.base import BaseEffects, KobukiBase
from kobuki_mrac.core.model import Theta, theta_set
from kobuki_mrac.core.velocity_profiles import payload_theta


def _run(policy, theta, seed=0, start=(0.3, -0.2, 0.7)):
    base = KobukiBase(theta, effects=BaseEffects.kobuki(), seed=seed)
    base.reset(start + (0.0, 0.0))
    m = base.measure()
    fence = Geofence(m.x, m.y, m.yaw, policy.side / 2.0)
    pl = ExcitationPlanner(policy, fence)
    rows = []
    for _ in range(int(policy.duration / 0.02) + 500):
        m = base.measure()
        gt = base.ground_truth
        c = pl.command(m.t, m.x, m.y, m.yaw, m.v)
        rows.append((m.t, *fence.local(gt.x, gt.y), c.v, c.w, float(c.done)))
        base.command(m.t, c.v, c.w)
        base.step(0.02)
        if c.done:
            break
    return np.array(rows), pl


def test_policy_validates_itself_and_stays_below_the_kobuki():
    ExcitationPolicy()
    for kw in ({'side': 0.2}, {'side': math.nan}, {'margin': 0.5}, {'v_max': 0.7},
               {'w_max': math.pi}, {'accel': 0.5}, {'alpha': 3.5}, {'duration': 5.0},
               {'seed': -1}, {'seed': 1.5}, {'v_max': True}, {'lag': 0.0}):
        with pytest.raises(ValueError):
            ExcitationPolicy(**kw)


def test_geofence_is_in_the_start_frame():
    f = Geofence(1.0, 2.0, math.pi / 2, 0.5)
    assert f.local(1.0, 2.4) == pytest.approx((0.4, 0.0))
    assert f.inside(1.0, 2.4) and not f.inside(1.0, 2.4, margin=0.2)
    assert not f.inside(1.6, 2.0)


@pytest.mark.parametrize('side', [0.3, 0.5, 1.0, 2.0])
@pytest.mark.parametrize('plant', ['nominal', 'payload', 'slow'])
def test_the_excitation_stays_inside_the_square(side, plant):
    theta = {'nominal': theta_set('kobuki_nominal'),
             'payload': payload_theta(theta_set('kobuki_nominal')),
             'slow': Theta(1.0, 1.0, 0.0, 1.0, 0.0, 1.0)}[plant]
    for seed in (0, 1, 2):
        pol = ExcitationPolicy(side=side, seed=seed)
        rows, pl = _run(pol, theta, seed)
        # true position: measured worst 0.05 of 0.15 (0.3 m square), 0.15 of 0.25, 0.41 of
        # 0.5, 0.87 of 1.0 over these plants (time constants 0.25 to 1 s) and 8 seeds
        assert np.max(np.abs(rows[:, 1:3])) < side / 2.0
        assert rows[-1, 5] == 1.0  # ramped to a stop at the end
        assert np.all(np.abs(rows[:, 3]) <= pol.v_max) and np.all(np.abs(rows[:, 4]) <= pol.w_max)
        dv, dw = np.abs(np.diff(rows[:, 3])), np.abs(np.diff(rows[:, 4]))
        assert np.all(dv <= pol.accel * 0.02 + 1e-12) and np.all(dw <= pol.alpha * 0.02 + 1e-12)


def test_the_excitation_is_rich_and_deterministic():
    pol = ExcitationPolicy(side=1.0)
    rows, pl = _run(pol, theta_set('kobuki_nominal'))
    again, _ = _run(pol, theta_set('kobuki_nominal'))
    np.testing.assert_array_equal(rows, again)
    assert min(pl.counts[k] for k in ('spin', 'line', 'arc')) >= 3
    assert np.std(rows[:, 3]) > 0.04 and np.std(rows[:, 4]) > 0.4  # measured 0.12, 0.54
    assert np.mean(rows[:, 3] > 0.05) > 0.1 and np.mean(rows[:, 3] < -0.05) > 0.1


def test_twin_free_run_reproduces_the_plant_that_made_the_data():
    theta = Theta(0.5, 0.4, -0.01, 1.1, 0.02, 0.9)
    pol = ExcitationPolicy(side=1.0, duration=20.0)
    base = KobukiBase(theta, effects=BaseEffects(command_delay=1))
    m = base.measure()
    pl = ExcitationPlanner(pol, Geofence(m.x, m.y, m.yaw, 0.5))
    rows = []
    for _ in range(1000):
        m = base.measure()
        c = pl.command(m.t, m.x, m.y, m.yaw, m.v)
        rows.append((m.t, m.v, m.w, c.v, c.w))
        base.command(m.t, c.v, c.w)
        base.step(0.02)
    t, v, w, vc, wc = np.array(rows).T
    pv, pw = twin_free_run(theta, 1, t, v, w, vc, wc)
    assert r2(v, pv) == pytest.approx(1.0, abs=1e-9) and r2(w, pw) == pytest.approx(1.0, abs=1e-9)
    pv, pw = twin_free_run(theta, 0, t, v, w, vc, wc)  # the wrong delay shows
    assert r2(v, pv) < 0.9999  # measured 0.99944 (ramped commands: a small miss, still one)
    assert math.isnan(r2([1.0, 1.0], [1.0, 1.0]))


def test_refusal_names_the_reason():
    good = {'identified': True, 'verdict': 'good', 'command_std': 0.1}
    ok = {'v': dict(good), 'w': dict(good, command_std=0.5)}
    assert refusal(ok, {'v': 0.99, 'w': 0.98}) is None
    why = refusal({'v': {'identified': False, 'verdict': 'none: at rest'}, 'w': good},
                  {'v': 0.99, 'w': 0.99})
    assert why.startswith('the v channel is not excited enough (none: at rest)')
    why = refusal({'v': good, 'w': dict(good, verdict='poor: the command hardly changes')},
                  {'v': 0.99, 'w': 0.99})
    assert 'w channel' in why and '--w-max' in why
    why = refusal({'v': dict(good, command_std=0.002), 'w': dict(good, command_std=0.5)},
                  {'v': 0.99, 'w': 0.99})
    assert 'hardly move' in why
    why = refusal(ok, {'v': 0.5, 'w': math.nan})
    assert 'held-out' in why and '0.500' in why
    why = refusal(ok, {'v': 0.99, 'w': 0.99}, {'v': 0.1, 'w': 0.01})
    assert 'held-out part of the run hardly moves the w channel' in why


def test_ramps_keep_their_rate_at_another_odometry_rate():
    pol = ExcitationPolicy(side=2.0)
    pl = ExcitationPlanner(pol, Geofence(0.0, 0.0, 0.0, 1.0))
    cmds = [pl.command(k * 0.1, 0.0, 0.0, 0.0) for k in range(100)]  # 10 Hz odometry
    dv = np.abs(np.diff([c.v for c in cmds]))
    dw = np.abs(np.diff([c.w for c in cmds]))
    assert dv.max() <= pol.accel * 0.1 + 1e-12 and dw.max() <= pol.alpha * 0.1 + 1e-12
    assert dw.max() > pol.alpha * 0.05  # and they do ramp at that rate, not 5x slower
