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
Unit tests of the RLS estimator (kobuki_mrac.core.rls).

The data come from the velocity dynamics integrated with rk4_step (20 substeps per 20 ms period,
so the integration error, ~(1 ms / 0.2 s)^4, is far below every tolerance) under random
piecewise-constant commands held over each control period, as on the base.
"""

import math

import numpy as np
import pytest

from kobuki_mrac.core.model import rk4_step, Theta, theta_set, velocity_dynamics
from kobuki_mrac.core.rls import arx_to_theta, RlsEstimator, RlsGains, theta_to_arx

DT = 0.02
# Made-up plant with every parameter away from the initial estimate (kobuki_nominal) and
# non-zero couplings theta3, theta5 (centre of mass off the axle).
THETA_TRUE = Theta(0.3, 0.2, 0.05, 1.1, 0.1, 0.9)
START = theta_set('kobuki_nominal')


def _data(theta, n, seed=1, delay=0, constant=False):
    """Return measured states x[0..n] and sent commands u[0..n-1]; u[k-delay] acts over k."""
    rng = np.random.default_rng(seed)
    x = [0.0, 0.0]
    xs, us = [tuple(x)], []
    u, hold = (0.3, 1.0), 0
    for k in range(n):
        if not constant and hold <= 0:
            u = (rng.uniform(-0.6, 0.6), rng.uniform(-2.5, 2.5))
            hold = int(rng.integers(5, 40))
        hold -= 1
        us.append(u)
        u_exec = us[k - delay] if k >= delay else (0.0, 0.0)
        x = rk4_step(velocity_dynamics, k * DT, x, u_exec, theta, DT, 20)
        xs.append(tuple(x))
    return xs, us


def _run(gains, xs, us, theta0=START, each=None):
    est = RlsEstimator(theta0, DT, gains)
    est.update(0.0, xs[0], (0.0, 0.0))
    for k, u in enumerate(us):
        est.update((k + 1) * DT, xs[k + 1], u)
        if each is not None:
            each(est)
    return est


def _check_recovered(theta):
    """Check theta against THETA_TRUE: 2 % on 1, 2, 4, 6 and 5e-3 absolute on 3, 5."""
    est, true = theta.as_array(), THETA_TRUE.as_array()
    for i in (0, 1, 3, 5):
        assert est[i] == pytest.approx(true[i], rel=0.02), f'theta{i + 1}'
    # The coupling regressors w^2 and v w are held over the period in the ARX form (module doc
    # of rls.py): a relative error of order dt / tau ~ 0.1 on the coupling terms only, i.e.
    # ~5e-3 on theta3 = 0.05 and theta5 = 0.1 at most (measured: < 1e-3). Ignoring the
    # coupling (estimate 0) would miss by 0.05 and 0.1.
    assert est[2] == pytest.approx(true[2], abs=5e-3), 'theta3'
    assert est[4] == pytest.approx(true[4], abs=5e-3), 'theta5'


@pytest.mark.parametrize('forgetting', [1.0, 0.995])
def test_recovers_theta_on_exciting_data(forgetting):
    """
    Check that RLS recovers a known theta within 2 % from 60 s of exciting noiseless data.

    Random commands held 0.1..0.8 s; start from kobuki_nominal (theta1 17 % and theta4 9 % off).
    """
    xs, us = _data(THETA_TRUE, 3000)
    est = _run(RlsGains(forgetting=forgetting, delay_steps=0), xs, us)  # data without delay
    _check_recovered(est.theta)
    assert est.n_updates > 2900


def test_delay_steps_recovers_theta_on_delayed_data():
    """
    Check delay_steps = 1 on data whose input acts one period late (a Kobuki packet).

    The same data fitted without the delay must miss by more than 2 % (measured: 16 % on
    theta1), so the test sees the option work.
    """
    xs, us = _data(THETA_TRUE, 3000, delay=1)
    est = _run(RlsGains(forgetting=1.0, delay_steps=1), xs, us)
    _check_recovered(est.theta)
    wrong = _run(RlsGains(forgetting=1.0, delay_steps=0), xs, us).theta.as_array()
    assert np.max(np.abs(wrong / THETA_TRUE.as_array() - 1.0)[[0, 1, 3, 5]]) > 0.02


def test_projection_keeps_estimates_in_bounds_on_garbage():
    """
    Check that every estimate stays inside the RlsGains bounds on random garbage data.

    Velocities and commands of random sign and magnitude 0.01..100; the bounds are those of the
    projection: tau = theta1 / theta4 in [tau_min, tau_max], 1 / theta4 in [gain_min, gain_max],
    |theta3| <= coupling_max (same for 2, 5, 6); 1e-9 relative for the log/exp round trip.
    """
    g = RlsGains()
    rng = np.random.default_rng(3)
    est = RlsEstimator(START, DT, g)
    tol = 1e-9
    for k in range(3000):
        x = rng.normal(scale=(1.0, 3.0)) * 10.0 ** rng.uniform(-2.0, 2.0)
        u = rng.normal(scale=(1.0, 3.0)) * 10.0 ** rng.uniform(-2.0, 2.0)
        est.update(k * DT, x, u)
        th = est.theta
        assert np.all(np.isfinite(th.as_array()))
        for tc, inv_gain, coupling in ((th.theta1, th.theta4, th.theta3),
                                       (th.theta2, th.theta6, th.theta5)):
            assert g.tau_min * (1 - tol) <= tc / inv_gain <= g.tau_max * (1 + tol)
            assert g.gain_min * (1 - tol) <= 1.0 / inv_gain <= g.gain_max * (1 + tol)
            assert abs(coupling) <= g.coupling_max * (1 + tol)
    assert est.n_updates > 2000


def _cov_traces(est):
    # The covariance is not part of the public API; read the two channels' matrices.
    return [sum(ch.cov[i][i] for i in range(ch.n)) for ch in (est._v, est._w)]


def test_covariance_bounded_without_excitation():
    """
    Check that the covariance trace stays <= p_max over 10 min of a constant command.

    Constant v_ref and w_ref (a circle): the information matrix has rank 1 and with forgetting
    0.995 the covariance would grow by 1 / 0.995 per step (e^150 in 10 min) without the bound.
    It must reach the bound (so the bound is what holds it) and never pass it (1e-9 relative:
    rounding of the rescaling).
    """
    g = RlsGains(forgetting=0.995, p_max=10.0)
    xs, us = _data(THETA_TRUE, 30000, constant=True)
    peak = [0.0]

    def each(est):
        peak[0] = max(peak[0], *_cov_traces(est))
        assert max(_cov_traces(est)) <= g.p_max * (1.0 + 1e-9)

    est = _run(g, xs, us, each=each)
    assert peak[0] >= 0.99 * g.p_max
    assert np.all(np.isfinite(est.theta.as_array()))


def test_excitation_measure():
    """
    Check that the excitation measure is larger for exciting than for constant input.

    Constant input: the regressor (x, u, coupling) is the same vector every step, the smallest
    eigenvalue is rounding (~1e-15); random steps: of order 1e-2 (measured 0.02 and 0.07).
    """
    g = RlsGains(forgetting=0.995)
    exc_pe = _run(g, *_data(THETA_TRUE, 3000)).excitation()
    exc_const = _run(g, *_data(THETA_TRUE, 3000, constant=True)).excitation()
    for rich, poor in zip(exc_pe, exc_const):
        assert rich > 1e-3
        assert abs(poor) < 1e-8
        assert rich > 1e4 * abs(poor)


def test_no_update_at_rest():
    """
    Check that samples with a tiny regressor (robot at rest, no command) are skipped.

    Below min_regressor nothing changes: the estimate stays the initial one exactly.
    """
    est = RlsEstimator(START, DT)
    for k in range(100):
        assert not est.update(k * DT, (0.001, -0.001), (0.0, 0.0))
    assert est.theta == START
    assert est.n_updates == 0


@pytest.mark.parametrize('theta', [THETA_TRUE, theta_set('pioneer3dx'), START])
@pytest.mark.parametrize('dt', [0.01, 0.02, 0.1])
def test_arx_round_trip(theta, dt):
    """
    Check arx_to_theta(theta_to_arx(theta)) == theta.

    exp/log round trip: 1e-10 relative (1e-12 absolute for theta3 = theta5 = 0).
    """
    pv, pw = theta_to_arx(theta, dt)
    assert 0.0 < pv[0] < 1.0 and pv[1] > 0.0
    back = arx_to_theta(pv, pw, dt)
    np.testing.assert_allclose(back.as_array(), theta.as_array(), rtol=1e-10, atol=1e-12)


def test_arx_matches_exact_step():
    """
    Check the ARX form of a symmetric base against the exact solution of one held period.

    v[k+1] = alpha v[k] + beta u with alpha = exp(-dt theta4 / theta1) is the exact ZOH
    solution; RK4 with 20 substeps matches it to ~1e-12.
    """
    th = THETA_TRUE.replace(theta3=0.0, theta5=0.0)
    (av, bv, _), (aw, bw, _) = theta_to_arx(th, DT)
    x1 = rk4_step(velocity_dynamics, 0.0, (0.2, -0.4), (0.5, 1.5), th, DT, 20)
    assert x1[0] == pytest.approx(av * 0.2 + bv * 0.5, abs=1e-10)
    assert x1[1] == pytest.approx(aw * -0.4 + bw * 1.5, abs=1e-10)


def test_gains_validation():
    """
    Check that RlsGains rejects invalid settings with ValueError.

    Forgetting outside (0, 1], p0 > p_max, non-integer or negative delay, min >= max bounds,
    non-finite and negative values.
    """
    for bad in ({'forgetting': 0.0}, {'forgetting': 1.01}, {'p0': 20.0, 'p_max': 10.0},
                {'delay_steps': 0.5}, {'delay_steps': -1}, {'delay_steps': 11},
                {'tau_min': 5.0, 'tau_max': 1.0}, {'gain_min': 2.0, 'gain_max': 2.0},
                {'p_max': math.nan}, {'coupling_max': 0.0}, {'offset_max': -1.0},
                {'min_regressor': -0.1}, {'p0': math.inf}, {'forgetting': '1'}):
        with pytest.raises(ValueError):
            RlsGains(**bad)
    with pytest.raises(ValueError):
        RlsEstimator(START, 0.0)
