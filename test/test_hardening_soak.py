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
Hardening, item 5: the adaptation stays inside its projection sets over a long, hostile run.

The core soak is one hour of ``kobuki-circle`` (a circle: not persistently exciting) with every
Kobuki effect, velocity noise, the Kobuki limits and input disturbances that drive the command
into saturation for minutes; every one of its 180001 periods is checked: the estimate inside
the RLS projection set, the direct correction ``delta = theta_c - theta_c^0(theta_hat, w)``
inside its box, the command finite and inside the limits, no numpy/Python warning. The chain
soak runs the lockstep node chain on the same kind of run for 12000 periods (about 22 s of wall
time) and checks the same at every period on the live objects, plus memory and log counts.
Resident memory is printed at the start and the end of each (run with ``-s`` to see it).
"""

import dataclasses
import math
import warnings

import numpy as np
import psutil
import pytest
from test_nodes_ros import ctx  # noqa: F401 (the fixture: an rclpy context of its own)

from kobuki_mrac.core.base import BaseEffects, StepDisturbance
from kobuki_mrac.core.mrac import ideal_law, MracGains
from kobuki_mrac.core.rls import RlsGains
from kobuki_mrac.core.scenarios import get_scenario
from kobuki_mrac.core.sim import SimConfig, simulate

#: allowed growth of the resident memory over a soak [MB] (generous: the point is "flat")
MEMORY_BOUND_MB = 50.0


def _rss_mb():
    return psutil.Process().memory_info().rss / 1e6


def _projection_violations(theta_hat, g, tol=1e-9):
    """Count the rows of an (n, 6) array outside the RLS projection set of ``g``."""
    t = np.asarray(theta_hat)
    bad = ~np.isfinite(t).all(axis=1)
    for tc, inv in ((t[:, 0] / t[:, 3], t[:, 3]), (t[:, 1] / t[:, 5], t[:, 5])):
        bad |= (tc < g.tau_min * (1 - tol)) | (tc > g.tau_max * (1 + tol))
        bad |= (inv < 1.0 / g.gain_max * (1 - tol)) | (inv > 1.0 / g.gain_min * (1 + tol))
    bad |= (np.abs(t[:, 2]) > g.coupling_max + tol) | (np.abs(t[:, 4]) > g.coupling_max + tol)
    return int(bad.sum())


def test_one_hour_core_soak_stays_in_the_projection_sets():
    rss0 = _rss_mb()
    base = get_scenario('kobuki-circle')
    # a permanent push, a long angular disturbance beyond what pi rad/s can cancel (saturation
    # for 5 min), then a linear one beyond 0.7 m/s; each removed again
    dist = (StepDisturbance(300.0, dv=0.05, dw=-0.1),
            StepDisturbance(900.0, dw=-3.5), StepDisturbance(1200.0, dw=3.5),
            StepDisturbance(2400.0, dv=-0.5), StepDisturbance(2700.0, dv=0.5))
    sc = dataclasses.replace(base, duration=3600.0, window=(3000.0, 3600.0), disturbances=dist)
    rls = RlsGains(delay_steps=1)
    mg = MracGains()
    # the core's boundedness over an hour, on the theta plant (on the wheel plant the
    # unsupervised law is still 0.30 m off in the last 10 minutes after these disturbances:
    # measured, reported in the issue notes, not covered here)
    cfg = SimConfig(controller='mrac', seed=7, rls_gains=rls, mrac_gains=mg, plant='theta',
                    effects=BaseEffects.kobuki(velocity_noise=(0.01, 0.02)))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always')
        trace = simulate(sc, cfg)
    rss1 = _rss_mb()
    n = len(trace)
    print(f'core soak: {n} periods (3600 s); RSS {rss0:.1f} MB at the start, {rss1:.1f} MB at '
          f'the end ({trace.data.nbytes / 1e6:.1f} MB of it the trace)')
    assert n == 180001
    assert not caught, [str(w.message) for w in caught[:5]]
    assert np.isfinite(trace.data).all()
    v, w = trace['v_cmd'], trace['w_cmd']
    assert np.abs(v).max() <= sc.limits.v_max and np.abs(w).max() <= sc.limits.w_max
    sat = trace['saturated'].astype(bool)
    t = trace['t']
    # the disturbances really drove the command into its limits, for minutes
    assert sat[(t > 900.0) & (t < 1200.0)].mean() > 0.5
    assert sat[(t > 2400.0) & (t < 2700.0)].mean() > 0.5
    theta_hat = np.column_stack([trace[f'theta_hat_{i}'] for i in range(1, 7)])
    theta_c = np.column_stack([trace[f'theta_c_{i}'] for i in range(1, 9)])
    assert _projection_violations(theta_hat, rls) == 0
    # delta = theta_c - theta_c^0(theta_hat, measured w): inside the projection box every period
    dt = sc.dt
    w_odom = trace['w_odom']
    worst = np.zeros(8)
    # the projection onto l1, l4 >= 0 (no positive velocity feedback) moves theta_c off
    # theta_c^0 + delta where it acts: there l1 (or l4) is exactly 0; elsewhere the box holds
    assert (theta_c[:, 4] >= 0.0).all() and (theta_c[:, 7] >= 0.0).all()
    free = (theta_c[:, 4] > 0.0) & (theta_c[:, 7] > 0.0)
    assert free.mean() > 0.1, free.mean()  # measured 0.22 (on the circle the base is faster
    # than the reference model: the projection acts most of the time)
    for k in np.nonzero(free)[0]:
        c0 = ideal_law(tuple(theta_hat[k]), mg, w_odom[k], dt)[0]
        worst = np.maximum(worst, np.abs(theta_c[k] - c0))
    assert (worst <= np.asarray(mg.delta_max) + 1e-9).all(), (worst, mg.delta_max)
    print('core soak: largest |delta| / delta_max per parameter',
          np.round(worst / np.asarray(mg.delta_max), 3).tolist(), '; saturated fraction',
          round(float(sat.mean()), 3))
    # after the disturbances are gone it tracks again (last 10 minutes; the odometry pose, what
    # the controller acts on: the true pose drifts away with the gyro bias over an hour)
    e = np.hypot(trace['x_odom'] - trace['x_ref'], trace['y_odom'] - trace['y_ref'])
    seg = [math.sqrt(float(np.mean(e[(t >= a) & (t < a + 600.0)] ** 2)))
           for a in range(0, 3600, 600)]
    print('core soak: RMS odometry tracking error per 10 min [mm]',
          [round(x * 1e3, 1) for x in seg])
    # bounded, not good: on a circle with noise the estimate wanders inside its projection set
    # (tens of mm; see the hardening report), and no divergence
    assert seg[-1] < 0.15
    assert rss1 - rss0 - trace.data.nbytes / 1e6 < MEMORY_BOUND_MB


@pytest.mark.ros
def test_lockstep_chain_soak_memory_flat_and_no_warning_storm(ctx):  # noqa: F811
    from geometry_msgs.msg import TwistStamped
    from rclpy.node import Node
    from test_nodes_ros import _executor, _kobuki, _spin_until

    from kobuki_mrac.nodes.chain import build_chain, wait_connected
    steps, warm = 12000, 500
    chain = build_chain('kobuki-circle', 'mrac', seed=3, record=False, context=ctx, overrides={
        'fake_kobuki': {**_kobuki(), 'velocity_noise': [0.01, 0.02],
                        'disturbances.time': [60.0], 'disturbances.dv': [-0.05],
                        'disturbances.dw': [0.3]},
        'mrac_compensator': {'rls.delay_steps': 1}})
    h = Node('harness', context=ctx)
    seen = {'n': 0, 'bad': 0}
    comp = chain.compensator
    lim = comp.config.limits

    def on_cmd(m):
        seen['n'] += 1
        seen['bad'] += not lim.within(m.twist.linear.x, m.twist.angular.z, tol=0.0)
    h.create_subscription(TwistStamped, 'cmd_vel', on_cmd, 100)
    ex = _executor(ctx, *chain.nodes, h)
    base, kin, gen = chain.base, chain.controller, chain.generator
    core = comp.compensator
    rls = comp.config.rls
    dmax = comp.config.gains.delta_max
    worst = [0.0] * 8
    outside = 0
    rss0 = None
    try:
        wait_connected(chain, ex)
        base.start(steps)
        _spin_until(ex, lambda: base.k >= warm, timeout=60.0)
        rss0 = _rss_mb()
        last_k = base.k
        while not base.finished:
            ex.spin_once(timeout_sec=0.05)
            if base.k != last_k:
                last_k = base.k
                worst = [max(a, abs(d) / m) for a, d, m in zip(worst, core.delta, dmax)]
                outside += _projection_violations([core.rls.theta_tuple], rls)
            assert base.real_time_factor is None or base.sim_time < 60.0 or \
                base.real_time_factor > 0.5  # not stuck
        _spin_until(ex, lambda: seen['n'] >= steps - 1, timeout=30.0)
        rss1 = _rss_mb()
        counters = {'base': dict(base.counters), 'kinematic': dict(kin.counters),
                    'compensator': dict(comp.counters), 'generator': dict(gen.counters)}
        logs = {k: c.get('log_warnings', 0) + c.get('log_errors', 0)
                for k, c in counters.items()}
        print(f'chain soak: {steps} periods ({steps * base.dt:.0f} s simulated, real-time factor '
              f'{base.real_time_factor:.1f}); RSS {rss0:.1f} MB after {warm} periods, '
              f'{rss1:.1f} MB at the end; throttled log lines {logs}; largest |delta| / '
              f'delta_max {max(worst):.3f}; saturated {comp.counters.get("saturated", 0)}')
        assert outside == 0 and max(worst) <= 1.0 + 1e-9
        assert seen['bad'] == 0 and seen['n'] >= steps - 1
        assert base.counters.get('lockstep_timeouts', 0) == 0
        assert comp.counters.get('bad_command', 0) == 0
        assert kin.counters.get('bad_command', 0) == 0
        assert not any(k.endswith('_rejected') for c in counters.values() for k in c)
        assert sum(logs.values()) <= 5, counters  # no storm: nothing to warn about here
        assert rss1 - rss0 < MEMORY_BOUND_MB
    finally:
        chain.destroy()
        h.destroy_node()
        ex.shutdown()
