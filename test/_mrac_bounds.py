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
The bounds the MRAC + RLS loop must keep on its estimates, for the closed-loop tests.

RLS projection (``rls._project``, default :class:`RlsGains`): ``tau = theta1 / theta4`` in
``[tau_min, tau_max]``, ``1 / theta4`` in ``[gain_min, gain_max]``, ``|theta3| <=
coupling_max`` (likewise theta2, theta6, theta5). ``theta_c = theta_c^0(theta_hat) + delta``
(``mrac.py``), ``|delta_i| <= delta_max_i`` (default :class:`MracGains`), with ``theta_c^0``
from ``ideal_controller_params_zoh``: ``m1 = (1 - phi) (b_m / a_m) / beta``, ``l1 = (alpha -
phi) / beta``, ``beta = (1 - alpha) gain``; over the projected set ``alpha`` is in
``[exp(-dt / tau_min), exp(-dt / tau_max)]`` and ``gain >= gain_min``, so ``beta >= beta_min
= (1 - exp(-dt / tau_max)) gain_min``; ``l2 = theta3 w``, ``l3 = -theta5 w``. With
``unit_dc_gain`` (``mrac.ideal_law``) ``m1 = (1 + l1) b_m / a_m`` and ``l2 = l3 = 0``: with
``b_m = a_m`` ``m1 - l1 = 1``, which the plain law's bounds on ``m`` and ``l`` contain.
"""

import math

import numpy as np

from kobuki_mrac.core.mrac import MracGains
from kobuki_mrac.core.rls import RlsGains


def check_estimates_bounded(tr, dt):
    """
    Assert that every estimate and controller parameter of a trace respects the bounds.

    Parameters
    ----------
    tr : kobuki_mrac.core.sim.Trace
        A run of the ``mrac`` controller (``theta_hat_*``, ``theta_c_*``, ``w_odom``).
    dt : float
        Its control period [s].

    Returns
    -------
    numpy.ndarray
        The controller parameters ``theta_c``, one row per parameter.

    """
    g, mg = RlsGains(), MracGains()
    th = np.array([tr[f'theta_hat_{i}'] for i in range(1, 7)])
    tol = 1e-9
    for tc, inv_gain, coupling in ((th[0], th[3], th[2]), (th[1], th[5], th[4])):
        assert np.all(tc / inv_gain >= g.tau_min * (1 - tol))
        assert np.all(tc / inv_gain <= g.tau_max * (1 + tol))
        assert np.all(1.0 / inv_gain >= g.gain_min * (1 - tol))
        assert np.all(1.0 / inv_gain <= g.gain_max * (1 + tol))
        assert np.all(np.abs(coupling) <= g.coupling_max * (1 + tol))
    beta_min = (1.0 - math.exp(-dt / g.tau_max)) * g.gain_min
    a_lo, a_hi = math.exp(-dt / g.tau_min), math.exp(-dt / g.tau_max)
    m_max, l_max = [], []
    for a, b in zip(mg.a_m, mg.b_m_eff):
        phi = math.exp(-a * dt)
        m_max.append((1.0 - phi) * b / a / beta_min)
        l_max.append(max(abs(a_lo - phi), abs(a_hi - phi)) / beta_min)
    c = np.array([tr[f'theta_c_{i}'] for i in range(1, 9)])
    w_max = float(np.max(np.abs(tr['w_odom'])))
    bound = np.array([m_max[0], 0.0, 0.0, m_max[1], l_max[0], g.coupling_max * w_max,
                      g.coupling_max * w_max, l_max[1]]) + np.array(mg.delta_max)
    assert np.all(np.abs(c) <= bound[:, None] * (1 + tol))
    return c
