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
Section ``latency``: odometry -> ``cmd_vel`` through the node executables and two bare relays.

``kinematic_controller`` and ``mrac_compensator`` (separate processes) against two relay
processes (Odometry -> TwistStamped -> Twist, same QoS) twice: on the executor the node processes
spin on (:func:`kobuki_mrac.nodes.runner.make_executor`, the EventsExecutor: like for like) and on
rclpy's default Python executor; all three paths measured interleaved in the same run. For a
missed target, the nodes' callbacks timed in one process (:func:`latency_breakdown`) and every
process profiled.
"""

import os
import sys
import time

import numpy as np

from kobuki_mrac.bench.processes import start_process, stop_processes
from kobuki_mrac.bench.profiling import process_profile, profile_top
from kobuki_mrac.bench.ros import default_domain_id, relay_node_class
from kobuki_mrac.bench.text import fmt
from kobuki_mrac.core.scenarios import get_scenario
from kobuki_mrac.core.sim import make_base

__all__ = ['run_latency', 'latency_breakdown']


#: the relay pairs of a latency run: result key -> (namespace, KOBUKI_MRAC_RELAY_EXECUTOR)
RELAYS = {'relay_events': ('/bench_relay_events', 'events'),
          'relay': ('/bench_relay', 'default')}


def _percentiles_ms(ns):
    if len(ns) == 0:
        return {'n': 0, 'median_ms': None, 'p90_ms': None, 'p99_ms': None, 'mean_ms': None,
                'max_ms': None}
    ms = np.asarray(ns, dtype=float) / 1e6
    return {'n': int(ms.size), 'median_ms': float(np.median(ms)),
            'p90_ms': float(np.percentile(ms, 90)), 'p99_ms': float(np.percentile(ms, 99)),
            'mean_ms': float(np.mean(ms)), 'max_ms': float(np.max(ms))}


def _ratio(a, b):
    return a / b if a is not None and b else None


def run_latency(seconds=30.0, domain_id=None, rate=50.0, warmup=1.0, timeout=0.5,
                connect_timeout=60.0, profile_dir=None, log=None):
    """
    Measure odometry -> ``cmd_vel`` through the node executables and through bare relays.

    Six processes on their own ROS_DOMAIN_ID: ``kinematic_controller`` and
    ``mrac_compensator`` in namespace ``/bench_chain`` (they spin on
    :func:`kobuki_mrac.nodes.runner.make_executor`, as every node executable), two relays on the
    same executor in ``/bench_relay_events`` (``KOBUKI_MRAC_RELAY_EXECUTOR=events``) and two on
    rclpy's default SingleThreadedExecutor in ``/bench_relay`` (:data:`RELAYS`). This process
    drives the three paths at ``rate``: each period it publishes one ``odom`` to one
    namespace, waits for the one ``cmd_vel`` that answers it, then does the same for the
    others (the order rotates). The chain is closed over a ``KobukiBase`` on ``kobuki-eight``
    (the reference samples are published ``0.2 s`` ahead on ``trajectory/reference``), so the
    controllers see a realistic run. The latency is from just before ``publish`` to the
    ``cmd_vel`` callback (``time.perf_counter_ns``).

    Parameters
    ----------
    seconds : float
        Measured time (after ``warmup``).
    domain_id : int, optional
        ROS_DOMAIN_ID (default derived from the pid, or ``KOBUKI_MRAC_BENCH_DOMAIN_ID``).
    rate : float
        Odometry rate [Hz].
    warmup : float
        Seconds not counted at the start.
    timeout : float
        An answer later than this [s] counts as lost.
    connect_timeout : float
        Wall-clock limit for discovery [s].
    profile_dir : str, optional
        Run every process under cProfile (:func:`profiled_node_main`) and summarize the
        profiles (``processes``); the latencies of such a run are inflated by the profiler. The
        profiled node processes spin on the EventsExecutor, as unprofiled.
    log : callable, optional
        Progress messages.

    Returns
    -------
    dict
        ``chain``, ``relay_events`` (the relays on the nodes' executor) and ``relay`` (on the
        default executor): ``n``, ``median_ms``, ``p90_ms``, ``p99_ms``, ``mean_ms``,
        ``max_ms``, ``lost``; ``<key>_samples_ms`` of each; ``ratio``, ``ratio_p90``,
        ``ratio_p99`` (chain / ``relay``) and ``ratio_events``, ``ratio_events_p90``,
        ``ratio_events_p99`` (chain / ``relay_events``, like for like).

    """
    import rclpy
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    from kobuki_mrac.nodes import qos
    from kobuki_mrac.nodes.convert import odometry_message, reference_message

    domain = default_domain_id() if domain_id is None else int(domain_id)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONUNBUFFERED='1')
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    py = sys.executable
    chain_ns = '/bench_chain'
    namespaces = dict({'chain': chain_ns}, **{k: ns for k, (ns, _) in RELAYS.items()})
    keys = tuple(namespaces)
    targets = [('kinematic_controller', 'kobuki_mrac.nodes.kinematic_controller', chain_ns,
                'events', ['-p', 'scenario:=kobuki-eight']),
               ('mrac_compensator', 'kobuki_mrac.nodes.mrac_compensator', chain_ns, 'events',
                ['-p', 'scenario:=kobuki-eight'])]
    for key, (ns, kind) in RELAYS.items():
        suffix = key[len('relay'):]
        targets += [(f'relay_odom{suffix}', 'relay:odom', ns, kind, []),
                    (f'relay_command{suffix}', 'relay:command', ns, kind, [])]
    cmds, prof_files = [], {}
    for name, target, ns, kind, extra in targets:
        ros = ['--ros-args', '-r', f'__ns:={ns}'] + extra
        penv = dict(env)
        penv.pop('KOBUKI_MRAC_RELAY_EXECUTOR', None)
        if kind == 'events':
            penv['KOBUKI_MRAC_RELAY_EXECUTOR'] = 'events'
        if profile_dir is not None:
            prof_files[name] = os.path.join(profile_dir, f'{name}.prof')
            cmds.append(([py, '-m', 'kobuki_mrac.bench', '--profile-node', target,
                          prof_files[name]] + ros, penv))
        elif target.startswith('relay:'):
            cmds.append(([py, '-m', 'kobuki_mrac.bench', '--relay', target[6:]] + ros, penv))
        else:
            cmds.append(([py, '-m', target] + ros, penv))
    procs = []
    ctx = Context()
    node = executor = None
    try:
        for c, penv in cmds:
            procs.append(start_process(c, penv))
        rclpy.init(context=ctx, domain_id=domain)
        node = rclpy.create_node('bench_latency_driver', context=ctx)
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(node)
        rx = {key: [] for key in keys}

        def on_cmd(key):
            def cb(msg):
                rx[key].append((time.perf_counter_ns(), msg.linear.x, msg.angular.z))
            return cb
        pubs = {key: node.create_publisher(Odometry, f'{ns}/odom', qos.qos_for(qos.ODOMETRY))
                for key, ns in namespaces.items()}
        ref_pub = node.create_publisher(Odometry, f'{chain_ns}/trajectory/reference',
                                        qos.qos_for(qos.REFERENCE))
        subs = {key: node.create_subscription(Twist, f'{ns}/cmd_vel', on_cmd(key),
                                              qos.qos_for(qos.COMMAND))
                for key, ns in namespaces.items()}
        # discovery: every publisher sees its subscribers, every cmd_vel has its publisher
        deadline = time.monotonic() + connect_timeout
        while not (pubs['chain'].get_subscription_count() >= 2
                   and all(pubs[k].get_subscription_count() >= 1 for k in RELAYS)
                   and ref_pub.get_subscription_count() >= 1
                   and all(subs[k].get_publisher_count() >= 1 for k in keys)):
            dead = [p for p in procs if p.poll() is not None]
            if dead:
                err = dead[0].stderr.read().decode(errors='replace').strip().splitlines()
                raise RuntimeError(f'{" ".join(dead[0].args[:3])} exited with '
                                   f'{dead[0].returncode}: {err[-1] if err else "no output"}')
            if time.monotonic() > deadline:
                raise RuntimeError(f'latency nodes not connected within {connect_timeout} s')
            executor.spin_once(timeout_sec=0.05)
        time.sleep(0.5)  # let the remaining endpoint matches settle
        executor.spin_once(timeout_sec=0.0)

        sc = get_scenario('kobuki-eight')
        dt = 1.0 / rate
        traj = sc.trajectory()
        s0 = sc.start_state()
        base = make_base(sc)
        base.reset(s0)
        preview = max(1, int(round(0.2 / dt)))
        t0_ns = node.get_clock().now().nanoseconds
        period_ns = int(round(dt * 1e9))
        next_ref = 0
        lat = {key: [] for key in keys}
        lost = dict.fromkeys(keys, 0)
        n_warm = int(round(warmup * rate))
        n_total = n_warm + int(round(seconds * rate))
        wall0 = time.perf_counter()

        def measure(key, msg):
            before = len(rx[key])
            t_pub = time.perf_counter_ns()
            pubs[key].publish(msg)
            limit = t_pub + int(timeout * 1e9)
            while len(rx[key]) == before:
                left = (limit - time.perf_counter_ns()) / 1e9
                if left <= 0.0:
                    return None
                executor.spin_once(timeout_sec=left)
            t_rx, v, w = rx[key][before]
            return t_rx - t_pub, v, w

        for k in range(n_total):
            stamp = t0_ns + k * period_ns
            while next_ref <= k + preview:
                r = traj.sample(next_ref * dt)
                ref_pub.publish(reference_message(t0_ns + next_ref * period_ns, 'odom', r))
                next_ref += 1
            m = base.measure()
            odom = odometry_message(stamp, 'odom', 'base_footprint', m.x, m.y, m.yaw, m.v, m.w)
            for key in keys[k % len(keys):] + keys[:k % len(keys)]:
                got = measure(key, odom)
                if got is None:
                    lost[key] += int(k >= n_warm)
                    # a late answer must not be taken for the next one: drain, then go on
                    drain = time.monotonic() + timeout
                    while time.monotonic() < drain:
                        executor.spin_once(timeout_sec=0.01)
                    continue
                if k >= n_warm:
                    lat[key].append(got[0])
                if key == 'chain':
                    base.command(k * dt, got[1], got[2])
            base.step(dt)
            wait = wall0 + (k + 1) * dt - time.perf_counter()  # pace at `rate`
            if wait > 0.0:
                time.sleep(wait)
        for key in rx:
            del rx[key][:]
    finally:
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=ctx)
        stop_processes(procs)
    out = {'domain_id': domain, 'rate_hz': rate, 'seconds': seconds, 'warmup': warmup,
           'timeout': timeout}
    if profile_dir is not None:
        out['processes'] = {}
        for name, path in prof_files.items():
            try:
                out['processes'][name] = process_profile(path, n_total)
            except (OSError, TypeError, EOFError) as exc:
                out['processes'][name] = {'error': f'no profile ({exc})'}
    for key in keys:
        out[key] = dict(_percentiles_ms(lat[key]), lost=lost[key])
        out[key + '_samples_ms'] = [x / 1e6 for x in lat[key]]
    for suffix, key in (('', 'relay'), ('_events', 'relay_events')):
        for q, stat in (('', 'median_ms'), ('_p90', 'p90_ms'), ('_p99', 'p99_ms')):
            out[f'ratio{suffix}{q}'] = _ratio(out['chain'][stat], out[key][stat])
    if log:
        log(f'latency: chain median {fmt(out["chain"]["median_ms"], 3)} ms; relays on the '
            f'same executor {fmt(out["relay_events"]["median_ms"], 3)} ms (ratio '
            f'{fmt(out["ratio_events"], 2)}, p99 {fmt(out["ratio_events_p99"], 2)}); on the '
            f'default executor {fmt(out["relay"]["median_ms"], 3)} ms (ratio '
            f'{fmt(out["ratio"], 2)})')
    return out


def latency_breakdown(domain, n=500):
    """
    Time the callbacks of the two nodes and of the relays in this process (no middleware hop).

    The node callbacks are called directly with the messages the latency run sends, as their
    subscriptions hand them over: the kinematic controller's odometry callback (core law and
    two publishes), the compensator's odometry and ``u_c`` callbacks (core MRAC step and five
    publishes), serialized (they subscribe ``raw`` and read the bytes,
    :mod:`kobuki_mrac.nodes.cdr`: the reading is in their time); the relays' callbacks with the
    Python messages (rclpy builds them before the callback: about 70 us for an ``Odometry``, 35
    us for a ``TwistStamped``, not in their time).

    Returns
    -------
    dict
        ``callbacks_us`` (median per callback), ``chain_us`` and ``relay_us`` (sums on the path
        odom -> cmd_vel), ``profile`` (:func:`profile_top` of the node callbacks).

    """
    import rclpy
    from rclpy.context import Context
    from rclpy.serialization import serialize_message

    from kobuki_mrac.nodes.convert import (odometry_message, reference_message,
                                           twist_stamped_message)
    from kobuki_mrac.nodes.kinematic_controller import KinematicControllerNode
    from kobuki_mrac.nodes.mrac_compensator import MracCompensatorNode
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    nodes = []
    try:
        kw = {'context': ctx, 'namespace': '/bench_breakdown'}
        kin = KinematicControllerNode(**kw)
        nodes.append(kin)
        comp = MracCompensatorNode(**kw)
        nodes.append(comp)
        r_odom = relay_node_class('odom')(**kw)
        nodes.append(r_odom)
        r_cmd = relay_node_class('command')(**kw)
        nodes.append(r_cmd)
        traj = get_scenario('kobuki-eight').trajectory()
        period = 20_000_000
        t0 = 1_000_000_000_000
        for j in range(12):  # the preview before the first odometry
            kin._on_reference(serialize_message(reference_message(t0 + j * period, 'odom',
                                                                  traj.sample(j * 0.02))))
        clock = time.perf_counter_ns
        names = ('kinematic_controller odom', 'mrac_compensator odom',
                 'mrac_compensator u_c', 'relay odom -> TwistStamped',
                 'relay TwistStamped -> Twist', 'kinematic_controller reference (off the path)')
        ns = {k: [] for k in names}
        msgs = []  # built beforehand: the sender's work is not the nodes'
        for k in range(2 * n):
            stamp = t0 + k * period
            r = traj.sample(k * 0.02)
            odom = odometry_message(stamp, 'odom', 'base_footprint', r.x, r.y, r.yaw, r.v,
                                    r.w)
            msgs.append((stamp, serialize_message(reference_message(
                stamp + 12 * period, 'odom', traj.sample((k + 12) * 0.02))),
                odom, serialize_message(odom)))

        def loop(first, count, record):
            for stamp, ref, odom, odom_raw in msgs[first:first + count]:  # stamps go forward
                z = clock()
                kin._on_reference(ref)
                a = clock()
                kin._on_odom(odom_raw)
                b = clock()
                comp._on_odom(odom_raw)
                c = clock()
                out = kin.last_output
                uc = twist_stamped_message(stamp, 'base_footprint', out.v_c, out.w_c)
                uc_raw = serialize_message(uc)
                d = clock()
                comp._on_command(uc_raw)
                e = clock()
                r_odom._cb(odom)
                f = clock()
                r_cmd._cb(uc)
                g = clock()
                if record:
                    for key, dt_ns in zip(names, (b - a, c - b, e - d, f - e, g - f, a - z)):
                        ns[key].append(dt_ns)
        loop(0, n, True)
        med = {k: float(np.median(v)) / 1e3 for k, v in ns.items()}
        prof = profile_top(lambda: loop(n, n, False))
    finally:
        for nd in nodes:
            nd.destroy_node()
        rclpy.try_shutdown(context=ctx)
    return {'n': n, 'callbacks_us': med, 'chain_us': sum(med[k] for k in names[:3]),
            'relay_us': sum(med[k] for k in names[3:5]), 'profile': prof}
