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
The ``l1`` mode of the compensator (core.l1, Hovakimyan & Cao 2010) on the wheel plant.

Bounds from the measured values (default L1Gains, seed 0, every Kobuki effect on, plain
simulate: the supervisor watches the ``mrac`` mode only) with a margin of 1.5 on the RMS, so
that a 2 x regression fails: kobuki-eight odometry RMS 9.35 mm (MRAC 7.02, kinematic only
23.35), command variation 1.02 / 1.22 x the kinematic-only command's (v / w); kobuki-square 2.48
mm (MRAC 5.12, kinematic only 13.72), variation 2.10 / 1.23 x (the bench's limit is 3).
"""

import functools
import math

import numpy as np
import pytest

from kobuki_mrac.bench.simulation import row_metrics
from kobuki_mrac.core.l1 import L1Gains, L1Law
from kobuki_mrac.core.model import KobukiLimits, theta_set
from kobuki_mrac.core.mrac import MODES, MracCompensator
from kobuki_mrac.core.scenarios import get_scenario
from kobuki_mrac.core.sim import CONTROLLERS, SimConfig, simulate

DT = 0.02


@functools.lru_cache(maxsize=None)
def _metrics(name, controller):
    sc = get_scenario(name)
    tr = simulate(sc, SimConfig(controller=controller))
    return tr, row_metrics(tr, sc.window, sc.limits)


def test_mode_is_selectable():
    """Check that ``l1`` is a mode of the compensator and a controller of the simulator."""
    assert 'l1' in MODES and 'l1' in CONTROLLERS
    assert MODES[:3] == ('mrac', 'fixed', 'kinematic')  # the default stays the first
    assert MracCompensator(theta_set('kobuki_nominal')).mode == 'mrac'


@pytest.mark.parametrize('kwargs', [
    {'omega_c': (0.0, 1.0)}, {'omega_c': (math.inf, 1.0)}, {'omega_c': (1.0,)},
    {'sigma_max': (-1.0, 1.0)}, {'feedforward': (1.5, 0.0)}, {'feedforward': (True, 0.0)},
    {'feedforward': 0.5}, {'nominal': 'prior'}, {'freeze_after': -1.0}, {'freeze_after': True}])
def test_gains_validate(kwargs):
    """Check that L1Gains refuses out-of-range settings."""
    with pytest.raises(ValueError):
        L1Gains(**kwargs)


def test_estimate_exact_on_the_nominal_plant():
    """
    Check the piecewise-constant law on the nominal model plus a constant ``sigma``.

    The estimate is ``sigma`` after one period; the low-pass approaches it at ``omega_c``; a
    non-finite measurement leaves the estimate as it was.
    """
    th = tuple(theta_set('kobuki_nominal').as_array().tolist())
    law = L1Law(L1Gains(omega_c=(5.0, 5.0)), DT)
    t1, t2, _, t4, _, t6 = th
    av, aw = math.exp(-DT * t4 / t1), math.exp(-DT * t6 / t2)
    sigma, u, x = (0.05, -0.2), (0.3, 0.5), (0.1, 0.2)
    x1 = (av * x[0] + (1.0 - av) / t4 * (u[0] + sigma[0]),
          aw * x[1] + (1.0 - aw) / t6 * (u[1] + sigma[1]))
    assert law.adapt(x1, x, u, th)
    np.testing.assert_allclose(law.sigma_hat, sigma, rtol=1e-12, atol=1e-15)
    for _ in range(50):  # 1 s at 5 rad/s: 1 - exp(-5)
        eta = law.filtered()
    np.testing.assert_allclose(eta, np.array(sigma) * (1.0 - math.exp(-5.0)), rtol=1e-9)
    assert not law.adapt((math.nan, 0.0), x, u, th)
    np.testing.assert_allclose(law.sigma_hat, sigma, rtol=1e-12)  # kept


@pytest.mark.parametrize('name', ['fault-stall', 'fault-lift'])
def test_fault_finite_and_within_limits(name):
    """Check every row of a fault scenario in the l1 mode: finite, commands inside the limits."""
    tr, m = _metrics(name, 'l1')
    assert np.all(np.isfinite(tr.data))
    lim = KobukiLimits()
    assert all(lim.within(v, w) for v, w in zip(tr['v_cmd'], tr['w_cmd']))
    assert m['finite'] and m['within_limits']


def test_stall_recovery():
    """
    Check that the estimator does not learn the stall: back within 2 cm <= 10 s after it.

    Measured 6.8 s (32.7 s when the RLS learns through the saturation, ``freeze_after`` never
    reached), margin 1.5.
    """
    from kobuki_mrac.bench.tracking import recovery_time
    tr, _ = _metrics('fault-stall', 'l1')
    assert recovery_time(tr, get_scenario('fault-stall').fault[1]) <= 10.0


@pytest.mark.parametrize('name, rms_max, tv_max', [
    ('kobuki-eight', 14.0e-3, 2.0), ('kobuki-square', 3.7e-3, 3.0)])
def test_tracking_on_the_wheel_plant(name, rms_max, tv_max):
    """
    Check the odometry RMS and the command variation on the wheel plant.

    RMS within 1.5 x the measured value and below kinematic only; the command variation of v
    and w at most ``tv_max`` x the kinematic-only command's (measured: see the module doc).
    """
    _, m = _metrics(name, 'l1')
    _, k = _metrics(name, 'kinematic')
    assert m['rms'] <= rms_max, m['rms']
    assert m['rms'] < k['rms']
    assert m['tv_v'] <= tv_max * k['tv_v'] and m['tv_w'] <= tv_max * k['tv_w'], \
        (m['tv_v'] / k['tv_v'], m['tv_w'] / k['tv_w'])


def test_hold_unrequested_and_freeze():
    """Check that a zero request gives a zero command and that freeze holds the estimate."""
    comp = MracCompensator(theta_set('kobuki_nominal'), 'l1', hold_unrequested=True)
    for k in range(20):
        o = comp.update(k * DT, (0.1, 0.3), (0.0, 0.5))
        assert o.v_cmd == 0.0
    comp.freeze()
    s = list(comp.l1.sigma_hat)
    for k in range(20, 40):
        o = comp.update(k * DT, (0.2, 0.1), (0.2, 0.5))
        assert not o.adapting
    assert comp.l1.sigma_hat == s


def test_node_parameters_select_and_retune_the_mode():
    """
    Check the compensator node's path: ``mode`` l1 and ``l1.*`` parameters reach the core.

    ``build_mrac`` on the node's defaults with ``mode: l1`` and a bandwidth, then a
    reconfiguration of the bandwidth while running (the estimate is kept).
    """
    from kobuki_mrac.app.compensator_loop import CompensatorLoop
    from kobuki_mrac.app.telemetry import Counters
    from kobuki_mrac.nodes.params import build_mrac, mrac_specs

    values = {sp.name: sp.default for sp in mrac_specs()}
    assert values['mode'] == 'mrac' and values['l1.nominal'] == 'rls'
    assert values['l1.omega_c'] == [0.5, 2.0] and values['l1.feedforward'] == [0.0, 1.0]
    values.update({'mode': 'l1', 'l1.omega_c': [1.0, 3.0]})
    cfg = build_mrac(values)
    assert cfg.mode == 'l1' and cfg.l1 == L1Gains(omega_c=(1.0, 3.0))
    lp = CompensatorLoop(cfg, Counters())
    assert lp.compensator.mode == 'l1' and lp.compensator.l1.gains.omega_c == (1.0, 3.0)
    lp.compensator.l1.sigma_hat = [0.01, 0.02]
    lp.reconfigure(cfg._replace(l1=L1Gains(omega_c=(2.0, 2.0))), 0)
    assert lp.compensator.l1.gains.omega_c == (2.0, 2.0)
    assert lp.compensator.l1.sigma_hat == [0.01, 0.02]
    with pytest.raises(ValueError):
        build_mrac(dict(values, **{'l1.nominal': 'prior'}))
