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

"""The inverse of the wheel loops' creep (core/wheel_integral.py), used by the compensator."""

import math

import numpy as np
import pytest

from kobuki_mrac.app.excitation import identify_wheel_integral
from kobuki_mrac.core import velocity_profiles as vp
from kobuki_mrac.core.model import KobukiLimits, theta_set
from kobuki_mrac.core.mrac import MracCompensator
from kobuki_mrac.core.wheel_integral import (fit_wheel_integral, IntegralInverse,
                                             WheelIntegral)

DT = 0.02


def _creep_plant(u, alpha, tau, delay=1, fast=0.3):
    """Run the module's model: a fast first-order part answering alpha u + (1 - alpha) z."""
    p = math.exp(-DT / tau)
    z = y = 0.0
    out = np.zeros(len(u))
    eff = np.zeros(len(u))
    for k, x in enumerate(u):
        eff[k] = alpha * x + (1.0 - alpha) * z
        z = p * z + (1.0 - p) * x
    for k in range(len(u)):
        out[k] = y
        src = eff[k - delay] if k >= delay else 0.0
        y = fast * y + (1.0 - fast) * src
    return out


def test_model_validates_itself():
    assert not WheelIntegral().enabled
    assert WheelIntegral(alpha=(0.8, 1.0)).enabled
    for bad in ({'alpha': (0.4, 0.8)}, {'alpha': (0.8, 1.1)}, {'tau': (0.0, 1.0)},
                {'tau': (1.0, math.inf)}, {'alpha': (0.8,)}, {'alpha': (True, 0.8)},
                {'tau': 'ab'}):
        with pytest.raises(ValueError):
            WheelIntegral(**bad)
    with pytest.raises(ValueError):
        IntegralInverse(WheelIntegral(), 0.0)


def test_inverse_undoes_the_creep_exactly():
    # what the base's fast part sees of the inverse's commands is the wanted command itself
    model = WheelIntegral(alpha=(0.8, 0.75), tau=(1.3, 0.9))
    inv = IntegralInverse(model, DT)
    rng = np.random.default_rng(3)
    want = np.cumsum(rng.normal(0.0, 0.02, (500, 2)), axis=0)
    sent = []
    for u in want:
        s = inv.command(u)
        assert inv.effective(s) == pytest.approx(tuple(u), abs=1e-12)
        inv.advance(s)
        sent.append(s)
    sent = np.asarray(sent)
    for ch in (0, 1):
        p = math.exp(-DT / model.tau[ch])
        z, a = 0.0, model.alpha[ch]
        for k in range(len(want)):
            assert a * sent[k, ch] + (1.0 - a) * z == pytest.approx(want[k, ch], abs=1e-12)
            z = p * z + (1.0 - p) * sent[k, ch]
    # a step: 1 / alpha at once, back towards 1 with tau
    inv = IntegralInverse(model, DT)
    first = inv.command((1.0, 1.0))
    assert first == pytest.approx((1.25, 1.0 / 0.75))
    for _ in range(1000):
        s = inv.command((1.0, 1.0))
        inv.advance(s)
    assert s == pytest.approx((1.0, 1.0), abs=1e-6)


def test_fit_recovers_a_known_creep():
    rng = np.random.default_rng(0)
    n = 3000
    levels = np.repeat(rng.uniform(-0.3, 0.3, (n // 75, 2)), 75, axis=0)[:n]
    y = np.column_stack([_creep_plant(levels[:, 0], 0.8, 1.3),
                         _creep_plant(levels[:, 1], 0.7, 0.6)])
    y += rng.normal(0.0, 1e-4, y.shape)
    fit = fit_wheel_integral(levels, y, DT, 1)
    # the grid's spacing is 6 %: tau within a step of it, alpha to 1 %
    assert fit.model.alpha == pytest.approx((0.8, 0.7), abs=0.01)
    assert fit.model.tau == pytest.approx((1.3, 0.6), rel=0.06)
    assert fit.dc_gain == pytest.approx((1.0, 1.0), abs=0.01)
    with pytest.raises(ValueError, match='not excited'):
        fit_wheel_integral(np.column_stack([levels[:, 0], np.zeros(n)]), y, DT, 1)
    with pytest.raises(ValueError, match='samples'):
        fit_wheel_integral(levels[:20], y[:20], DT, 1)
    with pytest.raises(ValueError, match='finite'):
        bad = y.copy()
        bad[5, 0] = math.nan
        fit_wheel_integral(levels, bad, DT, 1)


def test_the_wheel_plant_creep_identified_on_a_calibration_run():
    # measured: alpha 0.792 / 0.782, tau 1.378 / 1.461 s, DC gain 0.997 / 1.003 (seed 0); the
    # drop-in preset carries these rounded (config/nav2.yaml)
    fit = identify_wheel_integral(vp.wheel_base(False, 0))
    assert fit.model.alpha == pytest.approx(vp.dropin_integral().alpha, abs=1e-3)
    assert fit.model.tau == pytest.approx(vp.dropin_integral().tau, abs=1e-3)
    assert fit.dc_gain == pytest.approx((1.0, 1.0), abs=0.01)
    # the payload changes the fast part, not the creep (measured: 0.792 / 0.786, 1.38 / 1.55)
    loaded = identify_wheel_integral(vp.wheel_base(True, 0))
    assert loaded.model.alpha == pytest.approx(fit.model.alpha, abs=0.01)
    assert loaded.model.tau == pytest.approx(fit.model.tau, rel=0.15)


def test_compensator_without_inverse_is_unchanged_and_with_it_in_limits():
    theta0 = theta_set('kobuki_nominal')
    lim = KobukiLimits()
    plain = MracCompensator(theta0, 'mrac', dt=DT)
    off = MracCompensator(theta0, 'mrac', dt=DT, integral=WheelIntegral())
    on = MracCompensator(theta0, 'kinematic', dt=DT, limits=lim, hold_unrequested=True,
                         integral=vp.dropin_integral())
    assert off.integral is None and on.integral is not None
    rng = np.random.default_rng(1)
    x = (0.0, 0.0)
    for k in range(600):
        u_c = (float(rng.uniform(-1, 1)), float(rng.uniform(-4, 4))) if k % 50 < 40 \
            else (0.0, 0.0)
        a, b = plain.update(k * DT, x, u_c), off.update(k * DT, x, u_c)
        assert (a.v_cmd, a.w_cmd) == (b.v_cmd, b.w_cmd)
        c = on.update(k * DT, x, u_c)
        assert abs(c.v_cmd) <= lim.v_max and abs(c.w_cmd) <= lim.w_max
        assert math.isfinite(c.v_cmd) and math.isfinite(c.w_cmd)
        x = (0.8 * x[0] + 0.2 * c.v_cmd, 0.8 * x[1] + 0.2 * c.w_cmd)
    # after a stop the inverse drives the small reverse that unwinds the firmware's integral
    on = MracCompensator(theta0, 'kinematic', dt=DT, hold_unrequested=True,
                         integral=vp.dropin_integral())
    for k in range(100):
        on.update(k * DT, (0.3, 0.0), (0.3, 0.0))
    out = on.update(2.0, (0.3, 0.0), (0.0, 0.0))
    assert -0.3 * 0.3 < out.v_cmd < -0.1 * 0.3 and out.w_cmd == 0.0


def test_the_inverse_behind_the_paired_chain():
    """
    The bench's creep section on kobuki-eight: the inverse takes most of the kinematic error.

    Measured (seed 0, the creep identified on the nominal base's calibration run): odometry RMS
    kinematic only 23.35 mm, behind the inverse 3.39 mm; the MRAC 7.02 mm (6.73 before its law
    took unit DC gain), behind the inverse 4.31 mm (4.59); command variation behind the inverse
    1.01 / 1.00 of the kinematic-only command's.
    Bounds: a 2x regression of either inverse row fails.
    """
    from kobuki_mrac.bench.creep import run_creep
    res = run_creep(('kobuki-eight',), family=False)
    row = res['rows'][0]
    rms = {k: v['rms'] * 1e3 for k, v in row.items() if k != 'scenario'}
    assert rms['kinematic'] == pytest.approx(23.35, abs=0.05)  # the baseline: unchanged
    assert rms['mrac'] == pytest.approx(7.05, abs=0.05)
    assert rms['kinematic_inverse'] < 2.0 * 3.39
    assert rms['mrac_inverse'] < min(2.0 * 4.14, rms['mrac'])
    inv, base = row['kinematic_inverse'], row['kinematic']
    assert inv['tv_v'] / base['tv_v'] < 1.5 and inv['tv_w'] / base['tv_w'] < 1.5
    assert res['markdown'].count('\n') == 3 and '`kobuki-eight`' in res['markdown']
    from kobuki_mrac.core.sim import SimConfig
    with pytest.raises(ValueError, match='martins'):
        SimConfig(controller='martins', integral=vp.dropin_integral())


def test_the_creep_state_survives_a_restart_of_the_reference_model():
    # a gap or a mode change restarts the reference model (resume); the firmware's integral is
    # still full then: the creep's state restarts at the measured speed, not at zero
    comp = MracCompensator(theta_set('kobuki_nominal'), 'kinematic', dt=DT,
                           integral=vp.dropin_integral())
    for k in range(300):
        comp.update(k * DT, (0.5, 0.0), (0.5, 0.0))
    before = comp.update(6.0, (0.5, 0.0), (0.5, 0.0))
    comp.resume((0.5, 0.0))
    after = comp.update(6.02, (0.5, 0.0), (0.5, 0.0))
    assert after.v_cmd == pytest.approx(before.v_cmd, abs=1e-3) == pytest.approx(0.5, abs=1e-3)
    comp.set_integral(WheelIntegral(alpha=(0.7, 0.7), tau=(1.0, 1.0)))  # a new fit, live
    assert comp.update(6.04, (0.5, 0.0), (0.5, 0.0)).v_cmd == pytest.approx(0.5, abs=1e-3)
    comp.set_integral(None)
    assert comp.integral is None
    # at rest the sensors' noise is no speed: a channel requested at zero gets no drive
    comp = MracCompensator(theta_set('kobuki_nominal'), 'kinematic', dt=DT,
                           hold_unrequested=True, integral=vp.dropin_integral())
    comp.resume((0.004, 0.001))  # an encoder tick, the gyro's bias
    out = comp.update(0.0, (0.004, 0.001), (0.3, 0.0))
    assert out.w_cmd == 0.0 and out.v_cmd == pytest.approx(0.3 / 0.792)
    with pytest.raises(ValueError, match='integer'):
        fit_wheel_integral(np.zeros((100, 2)), np.zeros((100, 2)), DT, 1.5)


def test_the_inverse_is_no_robust_law():
    """
    Over the robustness family, a creep identified on the nominal base and kept.

    Measured (20 s runs, odometry RMS): where the loop is the model's (the speed filter, the
    friction, the payload) the inverse takes the kinematic error from 20-24 mm to 2.6-3.9 mm; on
    the integral-dominant loop it is worse than nothing (15.23 -> 16.44 mm) while the MRAC
    tracks (4.66 mm), and with the PID gains x1.5 the MRAC is ahead (2.58 against 7.10 mm).
    Bounds: the ratios, with a margin of 2 on each side.
    """
    from kobuki_mrac.bench.creep import run_creep
    fam = {r['scenario']: {k: v['rms'] for k, v in r.items() if k != 'scenario'}
           for r in run_creep((), family=True, duration=20.0)['family']}
    for label in ('speed filter 20 ms', 'friction x3', 'payload 5 kg'):
        assert fam[label]['kinematic_inverse'] < fam[label]['kinematic'] / 3.0, label
    idl = fam['integral-dominant PID']
    assert idl['kinematic_inverse'] > idl['kinematic']
    assert idl['mrac'] < idl['kinematic_inverse'] / 1.7  # measured 3.5 x
    pid = fam['PID gains x1.5']
    assert pid['mrac'] < pid['kinematic_inverse'] / 1.4  # measured 2.75 x
