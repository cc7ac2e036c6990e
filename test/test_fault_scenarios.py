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
The fault scenarios (core.scenarios.FAULT_SCENARIOS) in closed loop with the supervisor.

Each scenario runs once per session (functools.lru_cache) with simulate_supervised, the full
60 s, controller 'mrac' and, for comparison, 'kinematic'. Tracking is judged on what the
controller sees: the odometry position error ``|(x_odom, y_odom) - (x_ref, y_ref)|`` (after a
lift the true pose is off by the wheel travel counted in the air: measured 0.27 m, which no
controller can see).

Pre-fault level: the largest odometry error over [10 s, first plant event) of the same run
and controller ([10, 20) s for fault-battery, whose ramp spans the run): the start transient
is over by 10 s and the trajectory has shown its curvature peaks. Tracking is back when the
error stays below twice that level: the error is then of the healthy loop's own size, whatever
the controller (measured levels: mrac 7.2-8.8 mm, kinematic 33-36 mm).
"""

import functools
import math

import numpy as np
import pytest

from kobuki_mrac.app.simulation import simulate_supervised
from kobuki_mrac.core.model import KobukiLimits
from kobuki_mrac.core.mrac import ideal_law, MracGains
from kobuki_mrac.core.scenarios import FAULT_SCENARIOS, get_scenario
from kobuki_mrac.core.sim import SimConfig

from _mrac_bounds import check_estimates_bounded  # noqa: I100

CONTROLLERS = ('mrac', 'kinematic')
#: the first plant event of each scenario (fault-battery: its ramp starts at 0)
FIRST_EVENT = {'fault-stall': 25.0, 'fault-lift': 25.0, 'fault-battery': None,
               'fault-floor': 30.0, 'fault-payload': 20.0}


@functools.lru_cache(maxsize=None)
def _run(name, controller):
    return simulate_supervised(get_scenario(name), SimConfig(controller=controller))


def _mask(tr, t0, t1=math.inf):
    t = tr['t']
    return (t >= t0 - 1e-9) & (t < t1 - 1e-9)


def _odom_error(tr):
    return np.hypot(tr['x_ref'] - tr['x_odom'], tr['y_ref'] - tr['y_odom'])


def _pre_fault(name, tr):
    return _mask(tr, 10.0, FIRST_EVENT[name] or 20.0)


def _recovery(name, tr):
    """Return (threshold, time after the fault end from which the error stays below it)."""
    sc = get_scenario(name)
    err = _odom_error(tr)
    thr = 2.0 * float(np.max(err[_pre_fault(name, tr)]))
    t, t_end = tr['t'], sc.fault[1]
    above = np.nonzero((t >= t_end - 1e-9) & (err >= thr))[0]
    if len(above) == 0:
        return thr, 0.0
    if above[-1] == len(t) - 1:
        return thr, math.inf
    return thr, float(t[above[-1] + 1] - t_end)


def test_fault_scenarios_are_the_five_documented():
    """Check the scenario list and that each one's fault interval lies inside its run."""
    assert FAULT_SCENARIOS == ('fault-stall', 'fault-lift', 'fault-battery', 'fault-floor',
                               'fault-payload')
    for name in FAULT_SCENARIOS:
        sc = get_scenario(name)
        assert sc.plant == 'wheels' and sc.fault is not None
        assert 0.0 <= sc.fault[0] <= sc.fault[1] <= sc.duration


@pytest.mark.parametrize('controller', CONTROLLERS)
@pytest.mark.parametrize('name', FAULT_SCENARIOS)
def test_commands_finite_and_within_limits(name, controller):
    """
    Check every row: the whole trace finite, every command inside KobukiLimits().

    The stall really disturbs the loop (the reference runs on for 2 s): the largest odometry
    error from its start to 5 s after its end measured 725 / 736 mm (mrac / kinematic),
    asserted > 10 x the pre-fault level (7.9 / 34.7 mm). The other faults hardly show in the
    position (measured maxima over the same interval: lift 12.9 / 28.4 mm, floor 7.8 / 34.8
    mm, payload 7.6 / 35.1 mm): the wheel PID and the adaptation absorb them.
    """
    tr = _run(name, controller)
    assert np.all(np.isfinite(tr.data))
    lim = KobukiLimits()
    assert all(lim.within(v, w) for v, w in zip(tr['v_cmd'], tr['w_cmd']))
    if name == 'fault-stall':
        err = _odom_error(tr)
        level = np.max(err[_pre_fault(name, tr)])
        assert np.max(err[_mask(tr, 25.0, 32.0)]) > 10.0 * level


def _theta_hat(tr):
    return np.array([tr[f'theta_hat_{i}'] for i in range(1, 7)])


@pytest.mark.parametrize('name', FAULT_SCENARIOS)
def test_estimates_inside_the_projection_set(name):
    """
    Check every estimate against the RLS projection set (rls._project, default RlsGains).

    tau = theta1 / theta4 and theta2 / theta6 in [tau_min, tau_max] = [0.02, 5] s, the DC
    gains 1 / theta4, 1 / theta6 in [0.2, 5], |theta3|, |theta5| <= 0.5 (relative tolerance
    1e-9). The controller parameters follow: with beta >= (1 - exp(-dt / tau_max)) gain_min
    the certainty-equivalence m1, m4 are at most (1 - phi) / beta (413) and l1, l4 at most
    max|alpha - phi| / beta (408), l2, l3 at most coupling_max max|w|, m2 = m3 = 0, each plus
    its delta_max. Measured: fault-stall reaches the time-constant bound 5 s on both channels
    during the stall (the wheels do not move under a command) and m1 = 267, l1 = 262; the
    other scenarios stay below 0.1 s and |theta_c| < 4.6.
    """
    check_estimates_bounded(_run(name, 'mrac'), get_scenario(name).dt)


def _states(tr):
    """Supervisor state per row, from the trace's event list (warm-up before the first)."""
    state = np.array(['warmup'] * len(tr), dtype=object)
    for t_ev, s, _ in tr.meta['supervisor']['events']:
        state[tr['t'] >= t_ev + 1e-9] = s
    return state


@pytest.mark.parametrize('name', FAULT_SCENARIOS)
def test_no_adaptation_windup(name):
    """
    Check the direct correction and the estimates across the fault.

    delta = theta_c - theta_c^0(theta_hat, w_odom) on every row the adaptive law is in use
    (from the supervisor's events): |delta_i| <= delta_max_i for m2, m3, l2, l3; for the
    pairs (m1, l1), (m4, l4) the l >= 0 projection moves l into m (by l b_m / a_m with
    unit_dc_gain; b_m = a_m here), so |d(m - l)| <= delta_max_m + delta_max_l and l >= 0.
    Asserted tighter: every component within 0.5 of its box (measured, with the unit-DC-gain
    law, at most 0.27 of the box, on l3 / l4, so that a 2x regression fails; with the plain
    law 1.01 of 2 on l4 in fault-stall; a correction driven to its box by wind-up fails).

    Estimates back in a plausible range: over [55, 60] s each time constant within [0.5, 2]
    x its median over the pre-fault interval, each DC gain within 15 % (measured ratios: tau
    0.65-1.20, gains 0.87-1.02, the 0.87 fault-battery's w channel at 13.2 V; fault-stall's
    tau came back to 0.82-1.05 x). The plant after each fault is the pre-fault one (stall, lift,
    payload off) or close to it (hard floor vs carpet, a 13.2 V battery with the PID
    compensating): a factor 2 on a time constant is what a wind-up would not respect.
    """
    tr = _run(name, 'mrac')
    mg = MracGains()
    dt = get_scenario(name).dt
    th = _theta_hat(tr).T
    c = np.array([tr[f'theta_c_{i}'] for i in range(1, 9)]).T
    rows = np.nonzero(_states(tr) == 'adaptive')[0]
    assert len(rows) > 0.5 * len(tr)
    dm = np.array(mg.delta_max)
    worst = np.zeros(8)
    for k in rows:
        ideal = np.array(ideal_law(tuple(th[k]), mg, tr['w_odom'][k], dt)[0])
        d = c[k] - ideal
        dml = ((c[k][0] - c[k][4]) - (ideal[0] - ideal[4]),
               (c[k][3] - c[k][7]) - (ideal[3] - ideal[7]))
        frac = np.abs(np.array([dml[0], d[1], d[2], dml[1]])) / np.array(
            [dm[0] + dm[4], dm[1], dm[2], dm[3] + dm[7]])
        worst[:4] = np.maximum(worst[:4], frac)
        worst[4:] = np.maximum(worst[4:], np.abs(d[[0, 4, 3, 7]]) / dm[[0, 4, 3, 7]])
        assert c[k][4] >= 0.0 and c[k][7] >= 0.0
        assert abs(d[5]) <= dm[5] * (1 + 1e-9) and abs(d[6]) <= dm[6] * (1 + 1e-9)
    assert np.all(worst[:4] <= 1.0 + 1e-9)
    assert np.all(worst <= 0.5)
    tau = np.column_stack([th[:, 0] / th[:, 3], th[:, 1] / th[:, 5]])
    gain = np.column_stack([1.0 / th[:, 3], 1.0 / th[:, 5]])
    pre, end = _pre_fault(name, tr), _mask(tr, 55.0)
    r_tau = tau[end] / np.median(tau[pre], axis=0)
    r_gain = gain[end] / np.median(gain[pre], axis=0)
    assert np.all((r_tau >= 0.5) & (r_tau <= 2.0))
    assert np.all(np.abs(r_gain - 1.0) <= 0.15)


@pytest.mark.parametrize('controller', CONTROLLERS)
@pytest.mark.parametrize('name', FAULT_SCENARIOS)
def test_tracking_is_back_within_5_s(name, controller):
    """
    Check that from the fault end + 5 s on the odometry error stays below 2 x pre-fault level.

    Measured recovery times (error below the threshold for good, after the fault end), mrac /
    kinematic: fault-stall 2.64 / 2.30 s, fault-lift 0 / 0 s, fault-floor 0 / 0 s,
    fault-payload 0 / 0 s (the error never leaves twice the healthy level); fault-battery's
    ramp spans the run, so its check is on [20, 60] s (max 15.4 / 38.5 mm, each below twice
    its pre-fault maximum). With the plain law the mrac recovery from the stall took 5.30 s
    (the supervisor's return to the adaptive law kicked the command from 0.33 to 0.67 m/s).
    """
    tr = _run(name, controller)
    err = _odom_error(tr)
    thr = 2.0 * float(np.max(err[_pre_fault(name, tr)]))
    if FIRST_EVENT[name] is None:
        assert np.max(err[_mask(tr, 20.0)]) < thr
        return
    thr, t_rec = _recovery(name, tr)
    assert t_rec <= 5.0, f'{name} {controller}: back after {t_rec:.2f} s (threshold ' \
                         f'{thr * 1e3:.1f} mm)'
