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

"""Section ``speed``: real-time factors of the lockstep node chain and the offline simulator."""

import os
import time

import numpy as np

from kobuki_mrac.app.simulation import simulate_supervised
from kobuki_mrac.bench.ros import default_domain_id
from kobuki_mrac.bench.text import fmt
from kobuki_mrac.core.metrics import tracking_metrics
from kobuki_mrac.core.scenarios import get_scenario
from kobuki_mrac.core.sim import SimConfig

__all__ = ['run_lockstep', 'run_speed']


def run_lockstep(duration, domain):
    """Run the lockstep node chain (``kobuki-eight``, mrac) for ``duration`` simulated s."""
    import rclpy
    from rclpy.context import Context

    from kobuki_mrac.nodes.chain import build_chain, run_chain
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    try:
        chain = build_chain('kobuki-eight', controller='mrac', seed=0, lockstep=True,
                            context=ctx)
        try:
            tr = run_chain(chain, duration)
        finally:
            chain.destroy()
    finally:
        rclpy.try_shutdown(context=ctx)
    return tr


def run_speed(lockstep_duration=60.0, offline_repeats=3, domain_id=None, lockstep=True,
              log=None):
    """
    Measure the real-time factors of the lockstep node chain and of the offline simulator.

    Parameters
    ----------
    lockstep_duration : float
        Simulated seconds of the lockstep run (``kobuki-eight``, mrac).
    offline_repeats : int
        Offline runs of ``kobuki-eight`` with mrac (60 s simulated); the median counts.
    domain_id : int, optional
        ROS_DOMAIN_ID of the lockstep chain.
    lockstep : bool
        Measure the lockstep chain at all.
    log : callable, optional
        Progress messages.

    Returns
    -------
    dict
        ``lockstep``: ``real_time_factor``, ``wall_time``, ``duration``, ``rows``,
        ``lockstep_timeouts``, ``rms_position`` (or ``available: False`` and the reason);
        ``offline``: ``real_time_factor`` (median), ``wall_times``, ``duration``.

    """
    out = {'offline': {}}
    sc = get_scenario('kobuki-eight')
    for plant in ('wheels', 'theta'):
        walls = []
        for _ in range(max(1, int(offline_repeats))):
            t0 = time.perf_counter()
            simulate_supervised(sc, SimConfig(controller='mrac', plant=plant))
            walls.append(time.perf_counter() - t0)
        wall = float(np.median(walls))
        out['offline'][plant] = {'duration': sc.duration, 'wall_times': walls,
                                 'wall_time': wall, 'real_time_factor': sc.duration / wall}
        if log:
            log(f'offline simulator ({plant} plant): {sc.duration / wall:.0f} x real time')
    if not lockstep:
        out['lockstep'] = {'available': False, 'reason': 'not requested'}
        return out
    try:
        import kobuki_mrac.nodes.chain  # noqa: F401
    except ImportError as exc:
        out['lockstep'] = {'available': False, 'reason': f'not available ({exc})'}
        return out
    domain = default_domain_id() if domain_id is None else int(domain_id)
    tr = run_lockstep(lockstep_duration, domain)
    m = tr.meta
    window = (min(sc.window[0], lockstep_duration / 3.0), lockstep_duration)
    out['lockstep'] = {'available': True, 'duration': lockstep_duration,
                       'real_time_factor': m.get('real_time_factor'),
                       'wall_time': m.get('wall_time'), 'rows': len(tr),
                       'lockstep_timeouts': m.get('lockstep_timeouts'),
                       'rms_position': tracking_metrics(tr, window)['rms_position']}
    if log:
        log(f'lockstep chain: {fmt(m.get("real_time_factor"), 1)} x real time')
    return out
