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
The four nodes in one process, a trace recorder and a runner: the ROS twin of core.sim.

:func:`build_chain` and :func:`run_chain` do over topics what
:func:`kobuki_mrac.core.sim.simulate` does in a loop::

    rclpy.init()
    chain = build_chain('kobuki-eight', controller='mrac', seed=0, lockstep=True)
    try:
        trace = run_chain(chain, duration=60.0)
    finally:
        chain.destroy()
        rclpy.try_shutdown()

In lockstep the run is deterministic (two runs with the same arguments give the same trace, byte
for byte) and as fast as the executor can pass the messages: every value depends on message
stamps only (:mod:`.sync`), the base advances only when the command for its current odometry is
in (:mod:`.fake_kobuki`), the reference samples sit on a fixed stamp grid
(:mod:`.trajectory_generator`), and :func:`run_chain` starts the base only once every publisher
in the process is matched with every subscription of its topic (no message is lost to
discovery; the reference topic is transient local besides). With ``start_delay = 0`` (the
default here) the trace has the rows of ``simulate(get_scenario(name), SimConfig(...))``.

The recorder builds the columns of :data:`kobuki_mrac.core.sim.TRACE_COLUMNS` from the topics: true
state from ``fake_kobuki/ground_truth``, the ``*_odom`` columns from ``odom``, the reference the
controller used (same :class:`kobuki_mrac.app.sync.ReferenceBuffer` lookup), ``u_c`` and ``e1..e3``
from ``kinematic/*``, ``v_m, w_m`` from ``mrac/reference_model`` and, paired with it by order,
``theta_hat``, ``theta_c``, ``saturated``, ``adapting`` from ``mrac/*``; the command from
``cmd_vel`` (by stamp with ``stamped``, else by order). One row per odometry stamp with every
column present; ``t`` counts from the first odometry stamp (``k * dt`` on the grid).
"""

import time
from typing import NamedTuple

from geometry_msgs.msg import Twist, TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry
import numpy as np
import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Float64MultiArray

from kobuki_mrac.app import sync
from kobuki_mrac.app import topics
from kobuki_mrac.app.columns import ColumnLog
from kobuki_mrac.core.scenarios import get_scenario
from kobuki_mrac.core.sim import Trace, TRACE_COLUMNS
from kobuki_mrac.nodes import cdr
from kobuki_mrac.nodes import qos
from kobuki_mrac.nodes.fake_kobuki import FakeKobuki
from kobuki_mrac.nodes.kinematic_controller import KinematicControllerNode
from kobuki_mrac.nodes.mrac_compensator import MracCompensatorNode
from kobuki_mrac.nodes.params import STAMPED_SPEC_NAME
from kobuki_mrac.nodes.runner import make_executor, Pacer
from kobuki_mrac.nodes.trajectory_generator import TrajectoryGenerator
from kobuki_mrac.presets import DEFAULT_SCENARIO, scenario_parameters

__all__ = ['Chain', 'TraceRecorder', 'build_chain', 'chain_parameters', 'wait_connected',
           'run_chain', 'make_executor', 'NODE_KEYS']

NODE_KEYS = ('trajectory_generator', 'kinematic_controller', 'mrac_compensator', 'fake_kobuki')
_IGNORED_TOPICS = ('/rosout', '/parameter_events')
#: wall time the lockstep chain spins on its start time before the first step [s]
_SETTLE = 0.2
#: longest wall time [s] the lockstep run spins without checking its stop and deadline
_TURN = 0.05
#: reference samples the recorder pairs with the odometry (all of any run)
_REFERENCE_CAPACITY = 10_000_000
#: the values the recorder keeps per message of each topic (of the arrays: their length)
_WIDTHS = (('odometry', 5), ('ground_truth', 5), ('reference', 5), ('u_c', 2), ('error', 3),
           ('model', 2), ('theta_hat', sum(c.startswith('theta_hat_') for c in TRACE_COLUMNS)),
           ('theta_c', sum(c.startswith('theta_c_') for c in TRACE_COLUMNS)), ('status', 2),
           ('cmd', 2))
#: the reader of each message type the recorder takes (cdr.py)
_READERS = {Odometry: cdr.odometry_reader, TwistStamped: cdr.stamped_twist_reader,
            Twist: cdr.twist_reader, Vector3Stamped: cdr.vector3_stamped_reader,
            Float64MultiArray: cdr.array_reader}


class TraceRecorder(Node):
    """
    Subscribe the chain's topics and build a core ``Trace`` from them.

    What arrives is kept compact and off the heap: one :class:`kobuki_mrac.app.columns.ColumnLog`
    per topic (a stamp and the few numbers the trace takes from each message), whose full blocks
    go to a temporary file, so the resident size stays flat however long the run; the pairing
    of the topics is done once, by :meth:`complete_stamps` and :meth:`trace`. A message stored
    twice under one stamp counts with its last copy, as the controller's own buffers do.

    Parameters
    ----------
    stamped : bool
        ``cmd_vel`` is TwistStamped (matched by stamp) instead of Twist (matched by order).
    block_rows : int
        Rows of each topic kept in memory before they are moved to the temporary file.
    **kwargs
        Passed to ``rclpy.node.Node`` (``node_name`` defaults to ``trace_recorder``).

    """

    def __init__(self, stamped=True, block_rows=1024, **kwargs):
        kwargs.setdefault('node_name', 'trace_recorder')
        super().__init__(**kwargs)
        self._stamped = stamped
        self._widths = dict(_WIDTHS)
        self._logs = {k: ColumnLog(w, block_rows) for k, w in _WIDTHS}
        #: per array topic, the positions of the messages of the wrong length
        self._malformed = {'theta_hat': [], 'theta_c': [], 'status': []}
        self._refs = (None, None)  # (samples replayed, their ReferenceBuffer)
        q = qos.record_qos()
        # raw: the numbers are read from the serialized bytes, no Python message built (cdr.py)
        self._readers = []
        self._subscribe(Odometry, topics.ODOM, self._store_odom, 'odometry', q)
        self._subscribe(Odometry, topics.GROUND_TRUTH, self._store_odom, 'ground_truth', q)
        self._subscribe(Odometry, topics.REFERENCE, self._store_odom, 'reference',
                        qos.record_qos(latched=True))
        self._subscribe(TwistStamped, topics.KINEMATIC_CMD_VEL, self._store_twist, 'u_c', q)
        self._subscribe(Vector3Stamped, topics.TRACKING_ERROR, self._store_vector, 'error', q)
        self._subscribe(TwistStamped, topics.REFERENCE_MODEL, self._store_twist, 'model', q)
        for key, topic in (('theta_hat', topics.THETA_HAT), ('theta_c', topics.THETA_C),
                           ('status', topics.STATUS)):
            self._subscribe(Float64MultiArray, topic, self._store_array, key, q)
        self._subscribe(TwistStamped if stamped else Twist, topics.CMD_VEL, self._store_twist,
                        'cmd', q)

    def _subscribe(self, msg_type, topic, store, key, q):
        reader = _READERS[msg_type]()
        self._readers.append(reader)
        self.create_subscription(msg_type, topic, store(key, reader), q, raw=True)

    @property
    def deserialized(self):
        """Return the messages taken that were deserialized by rclpy (not plain CDR)."""
        return sum(r.deserialized for r in self._readers)

    def _store_odom(self, key, read):
        append = self._logs[key].append

        def cb(data):
            o = read(data)
            append(o.stamp_ns, (o.x, o.y, o.yaw, o.v, o.w))
        return cb

    def _store_twist(self, key, read):
        append = self._logs[key].append
        if read.msg_type is Twist:  # a Twist (cmd_vel by order) has no stamp: 0 is stored
            def cb(data):
                append(0, read(data))
            return cb

        def cb_stamped(data):
            u = read(data)
            append(u.stamp_ns, (u.v, u.w))
        return cb_stamped

    def _store_vector(self, key, read):
        append = self._logs[key].append

        def cb(data):
            stamp, *xyz = read(data)
            append(stamp, xyz)
        return cb

    def _store_array(self, key, read):
        append, bad, width = self._logs[key].append, self._malformed[key], self._widths[key]
        log = self._logs[key]
        # status: the first two values (saturated, adapting) are the trace's
        exact = key != 'status'

        def cb(raw):
            data = read(raw)
            n = len(data)
            if n == width:
                append(0, data)
            elif n > width and not exact:
                append(0, data[:width])
            else:  # kept in its place (the pairing is by order); trace() refuses to use it
                bad.append(len(log))
                append(0, (float('nan'),) * width)
        return cb

    def destroy_node(self):
        """Destroy the node and delete the recorder's temporary files."""
        super().destroy_node()
        for log in self._logs.values():
            log.close()

    def _references(self):
        """Return the reference samples as the controller's buffer holds them (cached)."""
        log = self._logs['reference']
        n, buf = self._refs
        if n != len(log):
            stamps, values = log.arrays()
            buf = sync.ReferenceBuffer(capacity=_REFERENCE_CAPACITY)
            for s, v in zip(stamps.tolist(), values.tolist()):
                buf.add(s, tuple(v))
            self._refs = (len(stamps), buf)
        return buf

    def _pairing(self):
        """
        Return the complete odometry stamps and where each column's values are.

        Returns
        -------
        tuple
            ``(stamps, at, values, refs)``: the sorted complete stamps (int64); per log the
            row of each stamp (``at``) and the log's values; the reference buffer.

        """
        values = {}
        last = {}
        for key, log in self._logs.items():
            stamps, values[key] = log.arrays()
            if key not in ('theta_hat', 'theta_c', 'status') and (
                    key != 'cmd' or self._stamped):
                last[key] = _last_by_stamp(stamps)
        odom, at_odom = last['odometry']
        at = {'odometry': at_odom}
        keep = np.ones(len(odom), dtype=bool)
        by_stamp = ('ground_truth', 'u_c', 'error', 'model') + (('cmd',) * self._stamped)
        for key in by_stamp:
            found, at[key] = _rows_at(*last[key], odom)
            keep &= found
        i = at['model']
        n_paired = min(len(values[k]) for k in ('theta_hat', 'theta_c', 'status'))
        keep &= i < n_paired
        if not self._stamped:
            keep &= i < len(values['cmd'])
            at['cmd'] = i
        for key in ('theta_hat', 'theta_c', 'status'):
            at[key] = i
        refs = self._references()
        # lookup() is neither WAIT nor EMPTY: a sample stamped after the query is in
        keep &= odom < refs.newest_stamp if len(refs) else False
        return odom[keep], {k: v[keep] for k, v in at.items()}, values, refs

    def complete_stamps(self):
        """Return the sorted odometry stamps for which every column is in."""
        return self._pairing()[0].tolist()

    def trace(self, meta=None, period=None):
        """
        Return what was recorded as a core trace.

        Parameters
        ----------
        meta : dict, optional
            Stored in ``Trace.meta``.
        period : float, optional
            Control period [s]: on its grid ``t = k * period``, as core.sim writes it (else
            ``t`` is the stamp difference in seconds).

        Returns
        -------
        kobuki_mrac.core.sim.Trace
            One row per complete odometry stamp, columns :data:`TRACE_COLUMNS`.

        Raises
        ------
        ValueError
            A row would take an array message of the wrong length.

        """
        stamps, at, values, refs = self._pairing()
        for key, bad in self._malformed.items():
            used = np.intersect1d(np.asarray(bad, dtype=np.int64), at[key])
            if used.size:
                raise ValueError(f'{key} message {int(used[0])} has not '
                                 f'{self._widths[key]} values')
        stamps = stamps.tolist()
        t0 = stamps[0] if stamps else 0
        period_ns = int(round(period * 1e9)) if period else None
        head = np.empty((len(stamps), 6))
        for r, s in enumerate(stamps):
            k, rem = divmod(s - t0, period_ns) if period_ns else (0, 1)
            _, ref = refs.lookup(s)
            head[r] = (k * period if rem == 0 else (s - t0) * 1e-9, ref.x, ref.y, ref.yaw, ref.v,
                       ref.w)

        def col(key):
            return values[key][at[key]]

        rows = np.hstack([head[:, :1], col('ground_truth'), head[:, 1:], col('u_c'), col('model'),
                          col('cmd'), col('theta_hat'), col('theta_c'), col('error'),
                          col('odometry'), col('status')])
        return Trace(rows, TRACE_COLUMNS, dict(meta or {}))


def _last_by_stamp(stamps):
    """Return the sorted distinct stamps and the position of the last row of each."""
    order = np.argsort(stamps, kind='stable')
    ordered = stamps[order]
    last = np.ones(len(ordered), dtype=bool)
    last[:-1] = ordered[1:] != ordered[:-1]
    return ordered[last], order[last]


def _rows_at(keys, rows, queries):
    """Return (found, row) of each query stamp among the sorted distinct ``keys``."""
    pos = np.minimum(np.searchsorted(keys, queries), max(len(keys) - 1, 0))
    if not len(keys):
        return np.zeros(len(queries), dtype=bool), np.zeros(len(queries), dtype=np.int64)
    return keys[pos] == queries, rows[pos]


class Chain(NamedTuple):
    """The nodes of one chain and their context."""

    generator: TrajectoryGenerator
    controller: KinematicControllerNode
    compensator: MracCompensatorNode
    base: FakeKobuki
    recorder: TraceRecorder
    context: object
    meta: dict

    @property
    def nodes(self):
        """Return every node, the recorder last (None left out)."""
        return [n for n in (self.generator, self.controller, self.compensator, self.base,
                            self.recorder) if n is not None]

    def destroy(self):
        """Destroy every node (the compensator sends its zero command first)."""
        for n in self.nodes:
            n.destroy_node()


def _parameters(values):
    return [Parameter(k, value=v) for k, v in values.items()]


def chain_parameters(scenario=DEFAULT_SCENARIO, controller='mrac', kinematic='tangent', seed=0,
                     lockstep=True, stamped=True, namespace=''):
    """
    Return the explicit parameters of the four nodes that run a scenario as a chain.

    The scenario's parameters (:func:`kobuki_mrac.presets.scenario_parameters`) and the wiring
    of the chain: ``use_sim_time`` and the base's ``lockstep``, the command type, and in
    lockstep reliable odometry subscriptions (a QoS override: a lost message would cost a
    lockstep timeout).

    Returns
    -------
    dict
        Node key (:data:`NODE_KEYS`) -> ``{parameter: value}``.

    """
    sc = get_scenario(scenario) if isinstance(scenario, str) else scenario
    per_node = scenario_parameters(sc, controller, kinematic, seed)
    ns = '/' + namespace.strip('/') if namespace.strip('/') else ''
    reliable_odom = {f'qos_overrides.{ns}/odom.subscription.reliability': 'reliable'}
    for key in NODE_KEYS[:3]:
        per_node[key]['use_sim_time'] = bool(lockstep)
    for key in ('kinematic_controller', 'mrac_compensator'):
        if lockstep:
            per_node[key].update(reliable_odom)
    for key in ('mrac_compensator', 'fake_kobuki'):
        per_node[key][STAMPED_SPEC_NAME] = bool(stamped)
    per_node['fake_kobuki'].update({'lockstep': bool(lockstep), 'lockstep_autostart': False})
    return per_node


def build_chain(scenario=DEFAULT_SCENARIO, controller='mrac', kinematic='tangent', seed=0,
                lockstep=True, stamped=True, record=True, context=None, namespace='',
                overrides=None, parameters=None, fake=True):
    """
    Build the four nodes (or three, without the fake base) and a recorder in this process.

    Parameters
    ----------
    scenario : str or Scenario
        Scenario (core.scenarios), turned into explicit parameters of every node by
        :func:`chain_parameters`.
    controller : str
        Compensator ``mode``: ``mrac``, ``fixed`` or ``kinematic``.
    kinematic : str
        Kinematic law: ``tangent`` or ``dfl``.
    seed : int
        Noise seed of the base.
    lockstep : bool
        The base owns ``/clock``; every node runs on it (``use_sim_time``).
    stamped : bool
        ``cmd_vel`` as TwistStamped (the base matches the answer by stamp).
    record : bool
        Add a :class:`TraceRecorder`.
    context : rclpy.context.Context, optional
        An initialized context (default: the global one).
    namespace : str
        Namespace of all nodes.
    overrides : dict, optional
        Extra parameters per node, keyed by :data:`NODE_KEYS`: ``{'fake_kobuki': {'seed': 4}}``;
        they beat those of the scenario (the trajectory generator's ``start_delay`` is 0
        there).
    parameters : dict, optional
        The parameters per node instead of :func:`chain_parameters` (``bringup`` passes them
        without the values a parameter file sets).
    fake : bool
        Build the fake base (else a real robot's ``odom`` stands in for the ground truth).

    Returns
    -------
    Chain
        The nodes, not yet spinning.

    """
    overrides = dict(overrides or {})
    unknown = set(overrides) - set(NODE_KEYS)
    if unknown:
        raise ValueError(f'unknown node keys {sorted(unknown)}; known: {", ".join(NODE_KEYS)}')
    if parameters is None:
        parameters = chain_parameters(scenario, controller, kinematic, seed, lockstep, stamped,
                                      namespace)
    per_node = {key: dict(parameters.get(key, {})) for key in NODE_KEYS}
    for key, extra in overrides.items():
        per_node[key].update(extra)
    kw = {'context': context, 'namespace': namespace}
    made = []
    try:
        for key, cls in (('trajectory_generator', TrajectoryGenerator),
                         ('kinematic_controller', KinematicControllerNode),
                         ('mrac_compensator', MracCompensatorNode),
                         ('fake_kobuki', FakeKobuki)):
            if key == 'fake_kobuki' and not fake:
                made.append(None)
                continue
            made.append(cls(parameter_overrides=_parameters(per_node[key]), **kw))
        # what is in force (a parameter file may have set it): the recorder follows
        stamped = made[2].get_parameter(STAMPED_SPEC_NAME).value
        rec = None
        if record:
            rec_args = None if fake else ['--ros-args', '-r',
                                          f'{topics.GROUND_TRUTH}:={topics.ODOM}']
            # the recorder reads stamps only: off /clock (one message fewer taken per period)
            rec = TraceRecorder(stamped=stamped, cli_args=rec_args, **kw)
    except BaseException:
        for n in made:
            if n is not None:
                n.destroy_node()
        raise
    meta = {'scenario': getattr(scenario, 'name', scenario), 'controller': controller,
            'kinematic': kinematic, 'seed': int(seed), 'lockstep': bool(lockstep),
            'stamped': bool(stamped), 'overrides': overrides}
    return Chain(*made, rec, context, meta)


def _connections(nodes):
    subs = {}
    for n in nodes:
        for s in n.subscriptions:
            subs[s.topic_name] = subs.get(s.topic_name, 0) + 1
    pending = []
    for n in nodes:
        for p in n.publishers:
            if p.topic_name in _IGNORED_TOPICS:
                continue
            want = subs.get(p.topic_name, 0)
            if p.get_subscription_count() < want:
                pending.append((p.topic_name, p.get_subscription_count(), want))
    return pending


def _clock_pending(chain):
    """Return the nodes on ``use_sim_time`` whose clock is not set yet (lockstep)."""
    if chain.base is None or not chain.base.lockstep:
        return []
    return [n.get_name() for n in chain.nodes if n is not chain.base
            and n.get_parameter('use_sim_time').value and n.get_clock().now().nanoseconds == 0]


def wait_connected(chain, executor, timeout=10.0):
    """
    Spin until every publisher of the chain sees every chain subscription of its topic.

    In lockstep also until every node on ``use_sim_time`` has its clock set (the base holds
    ``/clock`` at its start time before the first step), so that no input looks a second old.

    Raises
    ------
    TimeoutError
        With the topics still unmatched.

    """
    deadline = time.monotonic() + timeout
    while True:
        pending = _connections(chain.nodes) + _clock_pending(chain)
        if not pending:
            if chain.base is not None and chain.base.lockstep:
                # the clocks just went from unset to the start time: let the timers due at
                # that time run (the generator anchors its grid and publishes its first
                # samples, the watchdogs see nothing yet) before the first odometry
                settle = time.monotonic() + _SETTLE
                while time.monotonic() < settle:
                    executor.spin_once(timeout_sec=0.01)
            return
        if time.monotonic() > deadline:
            raise TimeoutError(f'chain not connected after {timeout} s: {pending}')
        executor.spin_once(timeout_sec=0.01)


def run_chain(chain, duration, executor=None, timeout=None, should_stop=None):
    """
    Run a chain for ``duration`` seconds of (simulated, or wall without lockstep) time.

    Parameters
    ----------
    chain : Chain
        From :func:`build_chain` (with a recorder).
    duration : float
        Simulated time [s]; in lockstep the trace has ``round(duration / dt) + 1`` rows.
    executor : rclpy.executors.Executor, optional
        Default: :func:`make_executor` on the chain's context.
    timeout : float, optional
        Wall-clock limit [s] (default: generous) after which ``TimeoutError`` is raised.
    should_stop : callable, optional
        Polled between two spins; the run ends early when it returns True (Ctrl-C).

    Returns
    -------
    kobuki_mrac.core.sim.Trace
        The recorded trace; ``meta`` adds ``real_time_factor``, ``lockstep_timeouts``,
        ``wall_time``.

    """
    if chain.recorder is None:
        raise ValueError('run_chain needs a chain built with record=True')
    own = executor is None
    if own:
        executor = make_executor(chain.context)
    for n in chain.nodes:
        executor.add_node(n)
    base = chain.base
    try:
        wait_connected(chain, executor)
        t_wall = time.monotonic()
        if base.lockstep:
            steps = int(round(duration / base.dt)) + 1
            limit = timeout if timeout is not None else 60.0 + 10.0 * duration
            deadline = t_wall + limit
            base.start(steps)
            # the callbacks served back to back until the base is done, in turns of _TURN s
            # (the stop and deadline checks); then the recorder's last rows
            pacer = Pacer(chain.recorder, base.done, _TURN)
            try:
                while not (should_stop is not None and should_stop()):
                    if time.monotonic() > deadline:
                        raise TimeoutError(f'lockstep run not done after {limit} s: {base.k} '
                                           f'of {steps} steps')
                    if not base.finished:
                        pacer.spin(executor)
                    elif (len(chain.recorder.complete_stamps()) >= steps
                          or time.monotonic() > base._wall_stop + 2.0):
                        break  # (after 2 s the last rows will not complete)
                    else:
                        executor.spin_once(timeout_sec=_TURN)
            finally:
                pacer.destroy()
        else:
            end = t_wall + duration
            while time.monotonic() < end and not (should_stop is not None and should_stop()):
                executor.spin_once(timeout_sec=0.05)
        wall = time.monotonic() - t_wall
    finally:
        for n in chain.nodes:
            executor.remove_node(n)
        if own:
            executor.shutdown()
    meta = dict(chain.meta, duration=duration, wall_time=wall,
                real_time_factor=base.real_time_factor if base.lockstep else 1.0,
                lockstep_timeouts=base.counters.get('lockstep_timeouts', 0), dt=base.dt)
    return chain.recorder.trace(meta, base.dt)


def main(args=None):
    """Run a lockstep chain and print its tracking metrics (a smoke test)."""
    import argparse

    from kobuki_mrac.core.metrics import tracking_metrics
    from kobuki_mrac.core.scenarios import get_scenario

    ap = argparse.ArgumentParser(description='Run a lockstep chain, print its metrics.')
    ap.add_argument('--scenario', default=DEFAULT_SCENARIO)
    ap.add_argument('--controller', default='mrac')
    ap.add_argument('--kinematic', default='tangent')
    ap.add_argument('--duration', type=float, default=None)
    ap.add_argument('--seed', type=int, default=0)
    a = ap.parse_args(args)
    sc = get_scenario(a.scenario)
    rclpy.init()
    chain = build_chain(a.scenario, a.controller, a.kinematic, a.seed)
    try:
        tr = run_chain(chain, a.duration or sc.duration)
    finally:
        chain.destroy()
        rclpy.try_shutdown()
    print(tracking_metrics(tr, sc.window), {k: tr.meta[k] for k in (
        'real_time_factor', 'lockstep_timeouts', 'wall_time')})
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
