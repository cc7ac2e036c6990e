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
Tests of the Martins et al. 2008 adaptive dynamic compensator (kobuki_mrac.core.martins).

Interface and safety of the output, the ideal law, adaptation toward the truth after the
payload of ``kobuki-payload``, and the comparison with the kinematic-only controller.
"""

import dataclasses
import math

import numpy as np
import pytest

from kobuki_mrac.bench.simulation import simulate_controller
from kobuki_mrac.core.base import BaseEffects
from kobuki_mrac.core.martins import MartinsCompensator, MartinsGains
from kobuki_mrac.core.metrics import tracking_metrics
from kobuki_mrac.core.model import KobukiLimits, rk4_step, theta_set, velocity_dynamics
from kobuki_mrac.core.mrac import CompensatorOutput
from kobuki_mrac.core.scenarios import get_scenario
from kobuki_mrac.core.sim import SimConfig, simulate

DT = 0.02
KOBUKI = theta_set('kobuki_nominal')


def _random_run(comp, theta_plant, n, seed=0):
    """Drive a velocity-dynamics plant through the compensator with random held u_c."""
    rng = np.random.default_rng(seed)
    x = [0.0, 0.0]
    rows, hold, u_c = [], 0, (0.0, 0.0)
    for k in range(n):
        if hold <= 0:
            u_c = (rng.uniform(-0.9, 0.9), rng.uniform(-4.0, 4.0))  # beyond the limits too
            hold = int(rng.integers(5, 40))
        hold -= 1
        o = comp.update(k * DT, x, u_c)
        rows.append(o)
        x = rk4_step(velocity_dynamics, k * DT, x, (o.v_cmd, o.w_cmd), theta_plant, DT, 4)
    return rows


def test_output_is_finite_and_inside_the_limits():
    """
    Check every command is finite and inside the limits, with steps beyond the limits.

    The estimate must stay finite and inside the projection box; ``theta_c`` is NaN by
    definition (no MRAC parameters) and ``v_m, w_m`` echo ``u_c``.
    """
    lim = KobukiLimits()
    g = MartinsGains()
    comp = MartinsCompensator(KOBUKI.scaled((1.5, 0.5, 1.0, 1.4, 1.0, 0.6)), None, lim, DT)
    for o in _random_run(comp, KOBUKI, 3000):
        assert isinstance(o, CompensatorOutput)
        assert lim.within(o.v_cmd, o.w_cmd)
        assert np.all(np.isfinite(o.theta_hat))
        assert np.all(o.theta_hat >= np.array(g.theta_min) - 1e-12)
        assert np.all(o.theta_hat <= np.array(g.theta_max) + 1e-12)
        assert np.all(np.isnan(o.theta_c)) and len(o.theta_c) == 8
    o = comp.update(0.0, (0.1, 0.2), (0.3, -0.4))
    assert (o.v_m, o.w_m) == (0.3, -0.4)


def test_ideal_estimate_gives_the_design_error_dynamics():
    """
    Check that with theta_hat = theta the velocity error decays at k4 (frozen adaptation).

    The plant is the theta model itself (RK4); the only deviation from ``e' = -k4 e`` is the
    command held over each 20 ms period. After 0.5 s (k4 t = 4) the error of the continuous law
    is e^-4 = 1.8 % of the initial one; we allow 5 % for the sampling.
    """
    comp = MartinsCompensator(KOBUKI, MartinsGains(k=(8.0, 8.0)), KobukiLimits.unlimited(), DT)
    comp.freeze(True)
    x = [0.0, 0.0]
    u_c = (0.3, 1.0)
    for k in range(25):
        o = comp.update(k * DT, x, u_c)
        x = rk4_step(velocity_dynamics, k * DT, x, (o.v_cmd, o.w_cmd), KOBUKI, DT, 20)
    assert abs(u_c[0] - x[0]) < 0.05 * u_c[0]
    assert abs(u_c[1] - x[1]) < 0.05 * u_c[1]
    np.testing.assert_array_equal(o.theta_hat, KOBUKI.as_array())  # frozen


def test_freeze_and_reset():
    """Check frozen adaptation keeps the estimate; reset returns to theta0 and releases."""
    theta0 = KOBUKI.scaled((1.3, 0.8, 1.0, 1.0, 1.0, 1.0))
    comp = MartinsCompensator(theta0)
    comp.freeze(True)
    assert comp.frozen
    rows = _random_run(comp, KOBUKI, 200)
    assert not any(o.adapting for o in rows)
    comp.freeze(False)
    rows = _random_run(comp, KOBUKI, 200)
    assert any(o.adapting for o in rows)
    assert not np.allclose(comp.theta.as_array(), theta0.as_array())
    comp.reset()
    np.testing.assert_array_equal(comp.theta.as_array(), theta0.as_array())
    assert not comp.frozen


def test_non_finite_input_is_rejected():
    """Check a non-finite measurement or command raises instead of producing a command."""
    comp = MartinsCompensator(KOBUKI)
    with pytest.raises(ValueError):
        comp.update(0.0, (math.nan, 0.0), (0.1, 0.0))
    with pytest.raises(ValueError):
        comp.update(0.0, (0.0, 0.0), (0.1, math.inf))


@pytest.mark.parametrize('kw', [{'k': (0.0, 1.0)}, {'gamma': (1.0,) * 5},
                                {'gamma': (-1.0,) + (1.0,) * 5}, {'sigma': -0.1},
                                {'theta_min': (0.0, 0.01, -1.0, 0.05, -1.0, 0.05)},
                                {'theta_max': (0.001, 5.0, 1.0, 5.0, 1.0, 5.0)},
                                {'normalize': 1}, {'feedforward': 0}])
def test_gains_validate_themselves(kw):
    """Check invalid gains raise ValueError."""
    with pytest.raises(ValueError):
        MartinsGains(**kw)


def _theta_scenario(name):
    """Return the scenario on the theta plant with ideal sensing (Martins' own model)."""
    return dataclasses.replace(get_scenario(name), plant='theta', effects=BaseEffects())


def test_adapts_toward_the_truth_on_kobuki_payload():
    """
    Check the estimate moves from theta0 toward the payload plant on ``kobuki-payload``.

    The payload takes theta1 from 0.25 to 0.6 s and theta2 from 0.25 to 0.5 s at t = 20 s
    (the estimate starts at 0.325 and 0.2). A gradient law on a figure eight is not guaranteed
    to converge exactly, so the test asks for most of the way: at the end theta1_hat and
    theta2_hat are within 20 % of the new truth, and each error is at most a quarter of the
    error of theta0 against the new truth (0.275 s and 0.3 s). Measured: 0.559 and 0.494.
    """
    sc = _theta_scenario('kobuki-payload')
    tr = simulate(sc, SimConfig(controller='martins'))
    true = sc.theta_true_at(sc.duration)
    end = tr.data[-1]
    th1, th2 = end[tr.columns.index('theta_hat_1')], end[tr.columns.index('theta_hat_2')]
    assert abs(th1 - true.theta1) < 0.2 * true.theta1
    assert abs(th2 - true.theta2) < 0.2 * true.theta2
    assert abs(th1 - true.theta1) < 0.25 * abs(sc.theta0.theta1 - true.theta1)
    assert abs(th2 - true.theta2) < 0.25 * abs(sc.theta0.theta2 - true.theta2)
    assert np.all(np.isfinite(tr.data[:, :23]))


@pytest.mark.parametrize('name', ['kobuki-eight', 'kobuki-payload'])
def test_beats_kinematic_only(name):
    """
    Check Martins tracks better than the kinematic-only controller (RMS over the window).

    Kinematic-only is 43 mm (eight) and 122 mm (payload): the compensator must be at least
    five times better (it is about 2 mm and below).
    """
    sc = _theta_scenario(name)
    rms = {c: tracking_metrics(simulate_controller(sc, c), sc.window)['rms_position']
           for c in ('kinematic', 'martins')}
    assert rms['martins'] < 0.2 * rms['kinematic'], rms
