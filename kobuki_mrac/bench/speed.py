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
Section ``speed``: real-time factors of the lockstep node chain and the offline simulator.

The lockstep chain's control period is set against its physical limit: one round of three bare
relays in a ring (:func:`run_ring`) on the same executor in the same process, the three DDS hops
of one period (odometry to the kinematic controller, its command to the compensator, the
compensator's command to the base), measured before and after the chain in the same run.
"""

import os
import time
from types import SimpleNamespace

import numpy as np

from kobuki_mrac.app.simulation import simulate_supervised
from kobuki_mrac.bench.ros import default_domain_id, ring_node_classes
from kobuki_mrac.bench.text import fmt
from kobuki_mrac.core.metrics import tracking_metrics
from kobuki_mrac.core.scenarios import get_scenario
from kobuki_mrac.core.sim import PLANTS, SimConfig

__all__ = ['run_lockstep', 'run_ring', 'run_speed']

#: the lockstep chain's scenario (its plant is what the fake base uses by default: wheels)
LOCKSTEP_SCENARIO = 'kobuki-eight'


def run_lockstep(duration, domain):
    """Run the lockstep node chain (``kobuki-eight``, mrac) for ``duration`` simulated s."""
    import rclpy
    from rclpy.context import Context

    from kobuki_mrac.nodes.chain import build_chain, run_chain
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    try:
        chain = build_chain(LOCKSTEP_SCENARIO, controller='mrac', seed=0, lockstep=True,
                            context=ctx)
        try:
            tr = run_chain(chain, duration)
        finally:
            chain.destroy()
    finally:
        rclpy.try_shutdown(context=ctx)
    return tr


def run_ring(rounds, domain, warmup=50, stall=1.0):
    """
    Time rounds of three bare relays in a ring, in this process, on the chain's executor.

    The relays (:func:`kobuki_mrac.bench.ros.ring_node_classes`) spin on
    :func:`kobuki_mrac.nodes.runner.make_executor` as :func:`run_chain` spins the lockstep
    chain (:class:`kobuki_mrac.nodes.runner.Pacer`: the callbacks back to back, in turns of at
    most 0.05 s), with the chain's message types and QoS: one round is the physical limit of
    one lockstep control period.

    Parameters
    ----------
    rounds : int
        Timed rounds (after ``warmup``).
    domain : int
        ROS_DOMAIN_ID.
    warmup : int
        Rounds not counted at the start.
    stall : float
        A round not done within this [s] counts as a stall and the ring is kicked again.

    Returns
    -------
    dict
        ``rounds``, ``wall_time`` [s], ``round_us`` (wall time per round), ``stalls``.

    """
    import rclpy
    from rclpy.context import Context

    from kobuki_mrac.nodes.chain import wait_connected
    from kobuki_mrac.nodes.runner import make_executor, Pacer
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    nodes, executor = [], None
    try:
        base_cls, kin_cls, cmd_cls = ring_node_classes()
        kw = {'context': ctx, 'namespace': '/bench_ring'}
        base = base_cls(rounds, max(1, int(warmup)), **kw)
        nodes = [base, kin_cls(**kw), cmd_cls(**kw)]
        executor = make_executor(ctx)
        for n in nodes:
            executor.add_node(n)
        # every publisher matched with its subscription (what wait_connected checks in a chain)
        wait_connected(SimpleNamespace(nodes=nodes, base=None), executor, timeout=30.0)
        stalls = 0
        pacer = Pacer(base, base.done, 0.05)
        base.kick()
        last, t_last = 0, time.monotonic()
        while not pacer.spin(executor):
            now = time.monotonic()
            if base.count != last:
                last, t_last = base.count, now
            elif now - t_last > stall:  # a lost message: the ring would wait forever
                stalls += 1
                base.kick()
                t_last = now
        wall = base.wall_time
    finally:
        if executor is not None:
            executor.shutdown()
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown(context=ctx)
    n = base.rounds - base.warmup
    return {'rounds': n, 'wall_time': wall, 'round_us': wall / n * 1e6, 'stalls': stalls}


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
        ``lockstep_timeouts``, ``rms_position``, ``period_us`` (wall time of one control
        period, ``dt / real_time_factor``), ``ring`` (:func:`run_ring` before and after the
        chain, as many rounds as the chain has periods), ``ring_round_us`` (their mean) and
        ``period_ratio`` (``period_us / ring_round_us``); or ``available: False`` and the
        reason;
        ``offline``: ``real_time_factor`` (median), ``wall_times``, ``duration``.

    """
    out = {'offline': {}}
    sc = get_scenario('kobuki-eight')
    for plant in PLANTS:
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
    steps = int(round(lockstep_duration / sc.dt)) + 1
    rings = [run_ring(steps, domain)]
    tr = run_lockstep(lockstep_duration, domain)
    rings.append(run_ring(steps, domain))
    m = tr.meta
    rtf = m.get('real_time_factor')
    period = m['dt'] / rtf * 1e6 if rtf else None
    ring = float(np.mean([r['round_us'] for r in rings]))
    window = (min(sc.window[0], lockstep_duration / 3.0), lockstep_duration)
    out['lockstep'] = {'available': True, 'scenario': LOCKSTEP_SCENARIO, 'plant': sc.plant,
                       'duration': lockstep_duration, 'real_time_factor': rtf,
                       'wall_time': m.get('wall_time'), 'rows': len(tr),
                       'lockstep_timeouts': m.get('lockstep_timeouts'),
                       'rms_position': tracking_metrics(tr, window)['rms_position'],
                       'period_us': period, 'ring': rings, 'ring_round_us': ring,
                       'period_ratio': period / ring if period is not None else None}
    if log:
        log(f'lockstep chain: {fmt(rtf, 1)} x real time, {fmt(period, 0)} us per control '
            f'period; ring of three bare relays {fmt(ring, 0)} us per round (ratio '
            f'{fmt(out["lockstep"]["period_ratio"], 2)})')
    return out
