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
Unit tests of the MRAC compensator (kobuki_mrac.core.mrac).

Lyapunov solution, the three modes, safety of the output, freeze, reset, gain validation.
"""

import math

import numpy as np
import pytest

from kobuki_mrac.core.model import (ideal_controller_params_zoh, KobukiLimits, rk4_step,
                                    Theta, theta_set, velocity_dynamics)
from kobuki_mrac.core.mrac import ideal_law, lyapunov_p, MODES, MracCompensator, MracGains

DT = 0.02
KOBUKI = theta_set('kobuki_nominal')
# the Kobuki scenarios' initial estimate (theta1 30 % high, theta2 20 % low)
KOBUKI_WRONG = KOBUKI.scaled((1.3, 0.8, 1.0, 1.0, 1.0, 1.0))


@pytest.mark.parametrize('a_m, q', [((20.0, 20.0), (1.0, 1.0)), ((5.0, 30.0), (2.0, 0.1)),
                                    ((0.5, 100.0), (10.0, 3.0))])
def test_lyapunov_p(a_m, q):
    """
    Check A_m^T P + P A_m + Q = 0 and P > 0.

    The residual of a 2x2 solve with entries of order 1..100 is rounding: 1e-12. P must be
    symmetric with positive eigenvalues, here diag(q / (2 a_m)) (scipy's sign and transpose
    convention gets either wrong otherwise: a negative definite P or a non-zero residual).
    """
    p = lyapunov_p(a_m, q)
    am = -np.diag(a_m)
    np.testing.assert_allclose(am.T @ p + p @ am + np.diag(q), 0.0, atol=1e-12)
    np.testing.assert_allclose(p, p.T, atol=1e-15)
    assert np.all(np.linalg.eigvalsh(p) > 0.0)
    np.testing.assert_allclose(p, np.diag(np.asarray(q) / (2.0 * np.asarray(a_m))), rtol=1e-12)
    # the closed form is what the general solver gives
    from scipy.linalg import solve_continuous_lyapunov
    np.testing.assert_array_equal(p, solve_continuous_lyapunov(am.T, -np.diag(q)))


def _closed_loop(comp, theta_plant, n, seed=0, x0=(0.0, 0.0)):
    """Drive a velocity-dynamics plant through the compensator with random held u_c."""
    rng = np.random.default_rng(seed)
    x = list(x0)
    comp.reset(x0)
    out, hold, u_c = [], 0, (0.0, 0.0)
    for k in range(n):
        if hold <= 0:
            u_c = (rng.uniform(-0.4, 0.4), rng.uniform(-1.5, 1.5))
            hold = int(rng.integers(10, 50))
        hold -= 1
        o = comp.update(k * DT, x, u_c)
        out.append((x[0], x[1], o.v_m, o.w_m, o.v_cmd, o.w_cmd, u_c[0], u_c[1]))
        x = rk4_step(velocity_dynamics, k * DT, x, (o.v_cmd, o.w_cmd), theta_plant, DT, 10)
    return np.array(out)


def test_kinematic_mode_passes_the_command_through():
    """
    Check mode kinematic: u_ref = u_c (inside the limits), no adaptation.

    Exact pass-through; beyond the limits the curvature-keeping saturation applies.
    """
    comp = MracCompensator(KOBUKI_WRONG, 'kinematic')
    for k, u_c in enumerate([(0.3, -0.4), (0.0, 0.0), (-0.7, 3.0)]):
        o = comp.update(k * DT, (0.1, 0.2), u_c)
        assert (o.v_cmd, o.w_cmd) == u_c
        assert not o.adapting and not o.saturated
    o = comp.update(1.0, (0.1, 0.2), (1.4, 1.0))
    assert (o.v_cmd, o.w_cmd) == pytest.approx((0.7, 0.5), abs=1e-12)
    assert o.saturated
    np.testing.assert_array_equal(o.theta_hat, KOBUKI_WRONG.as_array())


def test_fixed_mode_first_step_and_parameters():
    """
    Check mode fixed: theta_c = theta_c^0(theta0, w), u = M u_c - L x, never adapting.

    The first step has no command-rate feedforward (no previous u_c): the command is the
    certainty-equivalence law exactly (1e-12).
    """
    gains = MracGains()
    comp = MracCompensator(KOBUKI_WRONG, 'fixed', limits=KobukiLimits.unlimited())
    x, u_c = (0.2, 0.5), (0.3, 0.4)
    o = comp.update(0.0, x, u_c)
    tc = ideal_controller_params_zoh(KOBUKI_WRONG, gains.a_m, gains.b_m_eff, x[1], DT)
    np.testing.assert_allclose(o.theta_c, tc, atol=1e-12)
    m, ll = tc[:4].reshape(2, 2), tc[4:].reshape(2, 2)
    np.testing.assert_allclose((o.v_cmd, o.w_cmd), m @ u_c - ll @ x, atol=1e-12)
    rows = _closed_loop(comp, KOBUKI, 500)
    assert np.all(np.isfinite(rows))
    np.testing.assert_array_equal(comp.rls.theta.as_array(), KOBUKI_WRONG.as_array())
    assert comp.delta == [0.0] * 8


@pytest.mark.parametrize('theta', [KOBUKI, Theta(0.4, 0.15, 0.0, 1.2, 0.0, 0.8)])
def test_fixed_mode_with_exact_model_follows_the_reference_model(theta):
    """
    Check that with the true (symmetric) theta the fixed law makes the plant the model.

    Sampled-data matching is exact for a symmetric base (ideal_controller_params_zoh), with the
    feedforward included in both the command and the model: |x - x_m| stays at RK4 rounding
    (10 substeps of 2 ms on tau >= 0.15 s: ~1e-9), 1e-6 asserted. Unlimited, so nothing
    saturates. The paper's law (``unit_dc_gain`` False): the second theta has DC gains 1/1.2
    and 1/0.8, which the default law leaves to the base's integral.
    """
    comp = MracCompensator(theta, 'fixed', gains=MracGains(unit_dc_gain=False),
                           limits=KobukiLimits.unlimited())
    rows = _closed_loop(comp, theta, 1000, x0=(0.1, -0.2))
    np.testing.assert_allclose(rows[:, 0:2], rows[:, 2:4], atol=1e-6)


def test_unit_dc_gain_law_leaves_the_steady_state_to_the_base():
    """
    Check ideal_law: on a base of unit DC gain the fixed law's steady state is u = x = u_c.

    The law's model (theta4 = theta6 = 1.15 and couplings 0.05, 0.03, as a first-order fit of a
    PID-closed wheel loop gives) is not the base (KOBUKI: unit DC gain, no coupling). With
    unit_dc_gain the command settles on u_c (1e-9 after 20 s; the 0.25 s base settles to
    rounding), with the plain law 2.6 % above it (its static inverse theta4 = 1.15, less what
    its velocity feedback takes back). For theta4 = theta6 = 1 and no
    coupling both laws are the same numbers; with b_m != a_m the steady state is b_m / a_m u_c,
    also where the l >= 0 projection acts (a model faster than the reference model).
    """
    est = Theta(0.3, 0.25, 0.05, 1.15, 0.03, 1.15)
    u_c = (0.3, 0.6)
    for unit, expect in ((True, u_c), (False, None)):
        gains = MracGains(feedforward=0.0, unit_dc_gain=unit)
        comp = MracCompensator(est, 'fixed', gains=gains, limits=KobukiLimits.unlimited())
        x = np.zeros(2)
        for k in range(1000):
            o = comp.update(k * DT, x, u_c)
            x = rk4_step(velocity_dynamics, k * DT, x, (o.v_cmd, o.w_cmd), KOBUKI, DT, 10)
        if unit:
            np.testing.assert_allclose((o.v_cmd, o.w_cmd), expect, atol=1e-9)
            np.testing.assert_allclose(x, expect, atol=1e-9)
        else:
            assert x[0] - u_c[0] > 0.005, x  # measured 0.0078: 2.6 % fast
    g = MracGains()
    th = (0.3, 0.25, 0.0, 1.0, 0.0, 1.0)
    np.testing.assert_allclose(ideal_law(th, g, 0.7, DT)[0],
                               ideal_law(th, MracGains(unit_dc_gain=False), 0.7, DT)[0],
                               rtol=1e-12)
    # b_m = 5 < a_m = 12 and a model at the 0.02 s time-constant bound (l < 0, projected)
    for tau in (0.3, 0.02):
        g = MracGains(a_m=(12.0, 12.0), b_m=(5.0, 5.0), feedforward=0.0)
        fast = Theta(tau, tau, 0.0, 1.15, 0.0, 1.15)
        comp = MracCompensator(fast, 'fixed', gains=g, limits=KobukiLimits.unlimited())
        o = comp.update(0.0, u_c, u_c)  # measured = requested: the steady state's command
        x_ss = tuple(5.0 / 12.0 * u for u in u_c)
        o = comp.update(DT, x_ss, u_c)
        np.testing.assert_allclose((o.v_cmd, o.w_cmd), x_ss, atol=1e-12)


def test_mrac_adapts_and_beats_fixed_on_a_wrong_model():
    """
    Check mode mrac against fixed, both starting from the wrong theta0, on the true plant.

    Over the last 10 s of a 40 s run with exciting u_c the model-following error of mrac must
    be under a tenth of the fixed law's (fixed cannot correct a 30 % error in theta1; measured
    ratio below 1e-2), and mrac must have moved its estimate toward the truth.
    """
    lim = KobukiLimits.unlimited()
    rms = {}
    for mode in ('fixed', 'mrac'):
        comp = MracCompensator(KOBUKI_WRONG, mode, limits=lim)
        rows = _closed_loop(comp, KOBUKI, 2000, seed=3)
        err = rows[-500:, 0:2] - rows[-500:, 2:4]
        rms[mode] = float(np.sqrt(np.mean(err ** 2)))
        if mode == 'mrac':
            est = comp.rls.theta
            assert abs(est.theta1 - KOBUKI.theta1) < 0.02 * KOBUKI.theta1
            assert abs(est.theta2 - KOBUKI.theta2) < 0.02 * KOBUKI.theta2
            # theta_c = theta_c^0(theta_hat, w) + delta, both as updated within this step
            o = comp.update(40.0, rows[-1, :2], rows[-1, 6:8])
            tc0 = np.asarray(ideal_law(comp.rls.theta_tuple, comp.gains, rows[-1, 1], DT)[0])
            np.testing.assert_allclose(o.theta_c, tc0 + np.asarray(comp.delta), atol=1e-12)
    assert rms['fixed'] > 1e-3
    assert rms['mrac'] < 0.1 * rms['fixed']


@pytest.mark.parametrize('mode', MODES)
@pytest.mark.parametrize('limits', [KobukiLimits(), KobukiLimits.kobuki_accel()],
                         ids=['velocity', 'accel'])
def test_output_finite_and_within_limits(mode, limits):
    """
    Check that the command is finite and inside the limits for random, even absurd, inputs.

    Seeded random u_c of magnitude 1e-2 .. 1e300 and velocities up to 1e3, 600 steps; with the
    acceleration limiter also |delta v_cmd| <= a dt (1e-9 rounding slack).
    """
    comp = MracCompensator(KOBUKI_WRONG, mode, limits=limits)
    rng = np.random.default_rng(11)
    prev = (0.0, 0.0)
    for k in range(600):
        u_c = rng.normal(size=2) * 10.0 ** rng.integers(-2, 301)
        x = rng.normal(size=2) * 10.0 ** rng.uniform(-2.0, 3.0)
        with np.errstate(over='ignore', invalid='ignore'):
            o = comp.update(k * DT, x, u_c)
        assert math.isfinite(o.v_cmd) and math.isfinite(o.w_cmd)
        assert limits.within(o.v_cmd, o.w_cmd), (k, o.v_cmd, o.w_cmd)
        if limits.a_max is not None:
            assert abs(o.v_cmd - prev[0]) <= max(limits.a_max, limits.a_min) * DT + 1e-9
            assert abs(o.w_cmd - prev[1]) <= max(limits.alpha_max, limits.alpha_min) * DT + 1e-9
        prev = (o.v_cmd, o.w_cmd)


@pytest.mark.parametrize('theta', [KOBUKI, Theta(0.05, 0.05, 0.0, 1.0, 0.0, 1.0)],
                         ids=['kobuki', 'faster-than-the-model'])
@pytest.mark.parametrize('mode', MODES)
def test_rate_limited_step_from_the_bound_is_not_scaled_back(mode, theta):
    """
    Check that a channel the acceleration limiter holds moves by its full rate in every mode.

    From a command held at ``v_max`` (w = 0), a request far beyond both bounds: v stays at its
    bound and w rises by exactly ``alpha_max dt``. Rate limiting before the velocity limits
    gave (0.7 + a dt, alpha dt), which the curvature-keeping scale then cut to w = alpha dt x
    0.7 / (0.7 + a dt), 1.4 % less: until 2026-12-22 in the kinematic mode, and in the mrac and
    fixed modes whenever the law's velocity gain ``l1`` was projected to 0 (a plant estimated
    faster than the reference model; the mode flag and that gain shared a name).
    """
    lim = KobukiLimits(v_max=0.7, a_max=0.5, a_min=0.6, alpha_max=3.5, alpha_min=4.2)
    comp = MracCompensator(theta, mode, limits=lim)
    comp.reset((0.7, 0.0))
    comp._u_sent = (0.7, 0.0)   # the command the base executes now: at its bound
    o = comp.update(0.0, (0.7, 0.0), (50.0, 100.0))
    assert o.v_cmd == pytest.approx(0.7, abs=1e-12)
    assert o.w_cmd == pytest.approx(3.5 * DT, rel=1e-12)
    assert o.saturated


def test_non_finite_input_is_refused():
    """
    Check that NaN or inf measurements or commands raise ValueError (never a NaN command).

    The documented error for non-finite input.
    """
    comp = MracCompensator(KOBUKI, 'mrac')
    for x, u_c in (((math.nan, 0.0), (0.1, 0.1)), ((0.0, 0.0), (0.1, math.inf))):
        with pytest.raises(ValueError):
            comp.update(0.0, x, u_c)


def test_freeze_stops_adaptation():
    """
    Check that freeze() keeps delta and the estimate unchanged, and release resumes.

    Run 5 s adapting on a wrong model, freeze for 5 s of exciting data (delta and theta_hat must
    stay bit-for-bit), then release: both move again.
    """
    comp = MracCompensator(KOBUKI_WRONG, 'mrac', limits=KobukiLimits.unlimited())
    rng = np.random.default_rng(5)
    x = [0.0, 0.0]
    snap = None
    for k in range(750):
        if k == 250:
            comp.freeze(True)
            assert comp.frozen
            snap = (list(comp.delta), comp.rls.theta)
        if k == 500:
            assert comp.delta == snap[0]
            assert comp.rls.theta == snap[1]
            comp.freeze(False)
        u_c = (0.3 * math.sin(0.7 * k * DT) + rng.uniform(-0.1, 0.1), math.cos(0.5 * k * DT))
        o = comp.update(k * DT, x, u_c)
        if 250 <= k < 500:
            assert not o.adapting
        x = rk4_step(velocity_dynamics, k * DT, x, (o.v_cmd, o.w_cmd), KOBUKI, DT, 4)
    assert comp.delta != snap[0]
    assert comp.rls.theta != snap[1]


def test_reset_restarts_the_reference_model():
    """
    Check that reset(x0) starts x_m at x0, clears delta and restarts the estimate.

    The first output after a reset reports v_m, w_m = x0 exactly.
    """
    comp = MracCompensator(KOBUKI_WRONG, 'mrac', limits=KobukiLimits.unlimited())
    _closed_loop(comp, KOBUKI, 300)
    assert any(d != 0.0 for d in comp.delta)
    assert comp.rls.theta != KOBUKI_WRONG
    comp.reset((0.25, -0.5))
    assert comp.x_m == [0.25, -0.5]
    assert comp.delta == [0.0] * 8
    assert comp.rls.theta == KOBUKI_WRONG
    o = comp.update(0.0, (0.3, -0.4), (0.3, -0.4))
    assert (o.v_m, o.w_m) == (0.25, -0.5)
    comp.reset((0.0, 0.0), theta0=KOBUKI)
    assert comp.rls.theta == KOBUKI


def test_constructor_validation():
    """
    Check that the compensator rejects an unknown mode or a bad period.

    ValueError.
    """
    with pytest.raises(ValueError):
        MracCompensator(KOBUKI, 'adaptive')
    with pytest.raises(ValueError):
        MracCompensator(KOBUKI, 'mrac', dt=0.0)


@pytest.mark.parametrize('bad', [
    {'a_m': (0.0, 20.0)}, {'a_m': (-1.0, 20.0)}, {'a_m': (20.0,)}, {'a_m': (math.nan, 1.0)},
    {'b_m': (1.0, 0.0)}, {'q': (1.0, -1.0)}, {'gamma': (1.0,) * 7},
    {'gamma': (-1.0,) + (1.0,) * 7}, {'gamma': (math.inf,) * 8}, {'delta_max': (0.0,) * 8},
    {'sigma': -0.1}, {'sigma': math.nan}, {'dead_zone': -1e-3}, {'feedforward': 1.5},
    {'feedforward': -0.1}, {'normalize': 1}, {'indirect': 'yes'},
    {'freeze_on_saturation': None}, {'a_m': 'fast'},
])
def test_mrac_gains_validation(bad):
    """
    Check that MracGains rejects invalid values with ValueError.

    Each case changes one field from the defaults.
    """
    with pytest.raises(ValueError):
        MracGains(**bad)


def test_mrac_gains_defaults():
    """
    Check the defaults: b_m = a_m (unity DC gain), pairs stored as floats.

    Exact.
    """
    g = MracGains(a_m=(10, 20))
    assert g.a_m == (10.0, 20.0) and g.b_m_eff == (10.0, 20.0) and g.b_m is None
    assert len(g.gamma) == 8 and len(g.delta_max) == 8


def test_overflowing_gradient_does_not_poison_delta():
    """One absurd command must not turn delta into NaN for ever (unlimited limits)."""
    from kobuki_mrac.core.model import KobukiLimits, theta_set
    from kobuki_mrac.core.mrac import MracCompensator
    c = MracCompensator(theta_set('kobuki_nominal'), 'mrac', limits=KobukiLimits.unlimited())
    c.update(0.0, (0.0, 0.0), (1e200, 1e200))
    c.update(0.02, (0.0, 0.0), (1.0, 1.0))
    assert all(math.isfinite(d) for d in c.delta)
