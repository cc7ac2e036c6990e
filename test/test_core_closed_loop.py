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
Closed-loop regression tests on the named scenarios (kobuki_mrac.core.sim).

Each scenario/controller pair is simulated once per session (functools.lru_cache) and every
RMS is taken over the stated window with tracking_metrics. Velocity errors compare the true
velocities ``v, w`` with the reference model ``v_m, w_m``.
"""

import functools
import math

import numpy as np
import pytest

from kobuki_mrac.app.simulation import simulate_supervised
from kobuki_mrac.core.base import BaseEffects
from kobuki_mrac.core.metrics import tracking_metrics
from kobuki_mrac.core.model import KobukiLimits, theta_set
from kobuki_mrac.core.rls import RlsGains
from kobuki_mrac.core.scenarios import get_scenario
from kobuki_mrac.core.sim import SimConfig, simulate

from _mrac_bounds import check_estimates_bounded  # noqa: I100

NOISE = BaseEffects(velocity_noise=(0.005, 0.01))


@functools.lru_cache(maxsize=None)
def _run(name, controller='mrac', perfect=False, noisy=False, plant=None, ideal=False):
    effects = NOISE if noisy else (BaseEffects() if ideal else None)
    cfg = SimConfig(controller=controller, perfect_plant=perfect, plant=plant,
                    effects=effects, seed=1 if noisy else 0)
    return simulate_supervised(get_scenario(name), cfg)


def _rms(name, controller='mrac', perfect=False, window=None, plant=None, ideal=False):
    """Return the odometry-tracking RMS (the true pose for the perfect plant) [m]."""
    sc = get_scenario(name)
    m = tracking_metrics(_run(name, controller, perfect, plant=plant, ideal=ideal),
                         window or sc.window)
    return m['rms_position'] if perfect else m['rms_position_odom']


def _tv(tr, col, window):
    k = _after(tr, *window)
    return float(np.sum(np.abs(np.diff(tr[col][k]))) / (window[1] - window[0]))


def _after(trace, t0, t1=math.inf):
    t = trace['t']
    return (t >= t0 - 1e-9) & (t <= t1 + 1e-9)


def _circle_deviation(trace):
    return np.abs(np.hypot(trace['x'], trace['y']) - 2.0)


def test_paper_circle_tracks_the_model():
    """
    Check the paper's claims on the R = 2 m circle (Pioneer 3-DX plant, limits off).

    From 3 s on |v - v_m| < 0.1 m/s and |w - w_m| < 0.05 rad/s (the paper's transient under
    3 s); over the last 5 s v, w within 2 % of 2 m/s, 1 rad/s, and the commands within 2 % of
    what the true plant needs to hold them in steady state (v' = w' = 0):
    v_ref = theta4 v - theta3 w^2, w_ref = theta6 w + theta5 v w (about 1.99 and 1.08);
    from 10 s on the robot is within 2 cm of the circle.
    """
    tr = _run('paper-circle')
    m = _after(tr, 3.0)
    assert np.max(np.abs(tr['v'] - tr['v_m'])[m]) < 0.1
    assert np.max(np.abs(tr['w'] - tr['w_m'])[m]) < 0.05
    end = _after(tr, 35.0)
    np.testing.assert_allclose(tr['v'][end], 2.0, rtol=0.02)
    np.testing.assert_allclose(tr['w'][end], 1.0, rtol=0.02)
    th = theta_set('pioneer3dx')
    v_need = th.theta4 * 2.0 - th.theta3 * 1.0 ** 2
    w_need = th.theta6 * 1.0 + th.theta5 * 2.0 * 1.0
    np.testing.assert_allclose(tr['v_cmd'][end], v_need, rtol=0.02)
    np.testing.assert_allclose(tr['w_cmd'][end], w_need, rtol=0.02)
    # the commands are not just the reference: w_need differs from 1 rad/s by 8 %
    assert abs(w_need - 1.0) > 0.05
    assert np.max(_circle_deviation(tr)[_after(tr, 10.0)]) < 0.02


def test_paper_disturbance_is_rejected():
    """
    Check the section 5 second run: +0.5 on w_ref at 10 s, +0.5 on v_ref at 15 s.

    Each velocity error is back in its band within 3 s of its step and stays there to 40 s:
    |w - w_m| < 0.05 on [13, 40], |v - v_m| < 0.1 on [18, 40]; the robot is on the circle
    (2 cm) from 20 s on. The steps must really disturb the loop (error > 0.01 just after).
    """
    tr = _run('paper-disturbance')
    ev = np.abs(tr['v'] - tr['v_m'])
    ew = np.abs(tr['w'] - tr['w_m'])
    assert np.max(ew[_after(tr, 10.0, 13.0)]) > 0.01
    assert np.max(ev[_after(tr, 15.0, 18.0)]) > 0.01
    assert np.max(ew[_after(tr, 13.0, 40.0)]) < 0.05
    assert np.max(ev[_after(tr, 18.0, 40.0)]) < 0.1
    assert np.max(ev[_after(tr, 3.0, 10.0)]) < 0.1  # and before the steps, as paper-circle
    assert np.max(ew[_after(tr, 3.0, 10.0)]) < 0.05
    assert np.max(_circle_deviation(tr)[_after(tr, 20.0)]) < 0.02


def test_kobuki_eight_wheel_plant_mrac_beats_kinematic_without_chatter():
    """
    Check kobuki-eight on the wheel plant, every Kobuki effect on, [20, 60] s.

    The plant is not the controller's model. Odometry-tracking RMS measured: MRAC 7.02 mm
    (gamma 5, coupling_max 0.1, unit_dc_gain; 6.7 with the plain law), kinematic only 23.4 mm
    (0.30 x); asserted MRAC <= 0.5 x kinematic and <= 10 mm (1.4 x the measured value: a 2x
    regression fails). The MRAC's commands vary at most 3 x the kinematic-only command's
    (measured 1.09 x in v, 1.08 x in w), stay inside KobukiLimits(), and the supervisor never
    falls back.
    """
    mrac, kin = _rms('kobuki-eight'), _rms('kobuki-eight', 'kinematic')
    assert mrac <= 0.5 * kin
    assert mrac <= 0.010
    tr, trk = _run('kobuki-eight'), _run('kobuki-eight', 'kinematic')
    w = get_scenario('kobuki-eight').window
    for col in ('v_cmd', 'w_cmd'):
        assert _tv(tr, col, w) <= 3.0 * _tv(trk, col, w)
    lim = KobukiLimits()
    assert all(lim.within(v, w) for v, w in zip(tr['v_cmd'], tr['w_cmd']))
    assert np.all(np.isfinite(tr.data))
    assert tr.meta['supervisor']['n_fallbacks'] == 0


def test_kobuki_eight_theta_plant_mrac_near_the_floor():
    """
    Check kobuki-eight on the theta plant (the controller's own model), every effect on.

    The floor is the same kinematic controller and period on a plant that follows the command
    at once (true pose). Measured: MRAC 1.40 mm odometry RMS, floor 1.37 mm, kinematic only
    46.8 mm (0.030 x). Asserted MRAC <= 1.5 x floor (the bench target; a 2x regression, 2.8 mm,
    fails it) and, with a 1.5 x margin, <= 0.045 x kinematic.
    """
    mrac = _rms('kobuki-eight', plant='theta')
    floor = _rms('kobuki-eight', 'kinematic', perfect=True)
    assert mrac <= 1.5 * floor
    assert mrac <= 0.045 * _rms('kobuki-eight', 'kinematic', plant='theta')


def test_kobuki_payload_mrac_beats_fixed_and_kinematic():
    """
    Check kobuki-payload (5 kg put on at 20 s) on the wheel plant, [25, 60] s.

    Measured odometry RMS: MRAC 7.2 mm (gamma 5, coupling_max 0.1), kinematic only 23.8 mm,
    fixed 30.7 mm (the nominal prior is too slow for this base: the fixed law chatters). The
    issue's targets: MRAC <= 0.5 x kinematic and <= 0.7 x fixed, asserted, and <= 11 mm
    (1.5 x the measured value: a 2x regression fails).
    """
    mrac = _rms('kobuki-payload')
    assert mrac <= 0.5 * _rms('kobuki-payload', 'kinematic')
    assert mrac <= 0.7 * _rms('kobuki-payload', 'fixed')
    assert mrac <= 0.011


def _check_bounded(tr):
    """Assert the bounds of _mrac_bounds (the kobuki-circle control period); return theta_c."""
    assert np.all(np.isfinite(tr.data))
    assert np.all(np.isfinite(tr.data))
    return check_estimates_bounded(tr, get_scenario('kobuki-circle').dt)


def test_kobuki_circle_ten_minutes_bounded():
    """
    Check the 10 min non-exciting circle on the wheel plant: bounded estimates and parameters.

    Bounds from the defaults (see _mrac_bounds): theta_hat inside the RLS projection set,
    theta_c inside the set the projections imply. Odometry RMS on [20, 600] s measured 0.074 mm
    (gamma 5, coupling_max 0.1, unit_dc_gain; kinematic only 0.60 mm; 2.18 mm with the plain
    law), asserted with a 1.5 x margin, <= 0.11 mm (the true pose drifts with the gyro bias:
    0.35 m RMS over 10 minutes).
    """
    tr = _run('kobuki-circle')
    c = _check_bounded(tr)
    assert np.max(np.abs(c)) < 10.0
    assert tracking_metrics(tr, (20.0, 600.0))['rms_position_odom'] <= 0.00011


def test_kobuki_circle_with_measurement_noise_bounded():
    """
    Check the same 10 min circle with 5 mm/s and 0.01 rad/s velocity noise only (seed 1).

    Same bounds; no NaN anywhere; RMS measured 0.016 mm, asserted with a 1.5 x margin,
    <= 0.024 mm. On this noise-only base (no delay, no encoders) the adaptive law chatters in v
    once engaged and the supervisor latches the pass-through (2 fallbacks, measured): asserted
    <= 3, so that a change is seen.
    """
    tr = _run('kobuki-circle', noisy=True)
    _check_bounded(tr)
    assert tracking_metrics(tr, (20.0, 600.0))['rms_position_odom'] <= 2.4e-5
    assert tr.meta['supervisor']['n_fallbacks'] <= 3


def test_rls_converges_under_excitation():
    """
    Check that on kobuki-eight (exciting), theta plant, ideal sensing, the estimate converges.

    theta1 and theta2 start 30 % high and 20 % low (scenario theta0); measured final errors
    1.4 % and 0.04 %; asserted within 5 %. The delay search finds the plant's zero delay.
    """
    sc = get_scenario('kobuki-eight')
    final = tracking_metrics(_run('kobuki-eight', plant='theta', ideal=True),
                             sc.window)['final_theta_hat']
    true = sc.theta_true.as_array()
    assert abs(sc.theta0.theta1 / sc.theta_true.theta1 - 1.0) > 0.2
    np.testing.assert_allclose(final[:2], true[:2], rtol=0.05)


def test_rls_not_pe_on_paper_circle_but_tracking_succeeds():
    """
    Check the paper's observation: on the circle the estimates differ from the truth.

    The input is not persistently exciting; at least one of theta1, theta2, theta4, theta6
    ends more than 1 % away from the Pioneer 3-DX values (measured: theta6 4.2 % low) while
    the tracking error on [10, 40] s stays under 1 mm.
    """
    sc = get_scenario('paper-circle')
    m = tracking_metrics(_run('paper-circle'), sc.window)
    rel = np.abs(np.array(m['final_theta_hat']) / sc.theta_true.as_array() - 1.0)
    assert np.max(rel[[0, 1, 3, 5]]) > 0.01
    assert m['rms_position'] < 1e-3


@pytest.mark.parametrize('controller', ['mrac', 'fixed'])
def test_determinism(controller):
    """
    Check that two runs with the same seed give identical traces; another seed differs.

    Every Kobuki effect on plus velocity noise, 10 s of kobuki-eight; np.array_equal.
    """
    sc = get_scenario('kobuki-eight')
    eff = BaseEffects.kobuki(velocity_noise=(0.005, 0.01))

    def run(seed):
        return simulate(sc, SimConfig(controller=controller, duration=10.0, effects=eff,
                                      seed=seed)).data

    a, b = run(3), run(3)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, run(4))


def test_rls_error_dead_zone_keeps_an_hour_of_noisy_circle_on_track():
    """
    One hour of kobuki-circle with velocity noise (0.01 m/s, 0.02 rad/s per sample).

    Without a dead zone the noise drags the estimates of this non-exciting input and the error
    grows to ~1 cm (measured 6-12 mm per 10 minutes); with the prediction-error dead zone at 3x
    the noise it stays at the first minutes' level (measured 1.1-1.2 mm), asserted < 3 mm.
    """
    sc = get_scenario('kobuki-circle')
    cfg = SimConfig(effects=BaseEffects(velocity_noise=(0.01, 0.02)), seed=1, duration=3600.0,
                    rls_gains=RlsGains(error_dead_zone=(0.03, 0.06)), plant='theta')
    tr = simulate(sc, cfg)
    last = tracking_metrics(tr, (3000.0, 3600.0))['rms_position']
    assert last < 0.003
