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
Section ``memory``: resident size of the node processes against a bare rclpy node.

The four node executables run as separate processes in lockstep (``python -m
kobuki_mrac.nodes.<name> --ros-args --params-file FILE``, the parameters of
:func:`kobuki_mrac.nodes.chain.chain_parameters`, the base starting by itself), then the
one-process bringup (``kobuki_mrac bringup --lockstep``); a bare rclpy node (one publisher, one
subscription, a 50 Hz timer) started the same way runs beside them. Each process's ``VmRSS``
(``/proc/<pid>/status``) is read after the start and after ``sim_seconds`` of simulated time
(this process follows ``/clock``). Every process runs under ``python -X importtime``, which lists
every module it imports on stderr: the tools' imports (:data:`TOOL_IMPORTS`) must not be among
them. Where the memory goes: the resident size by mapping (``/proc/<pid>/smaps``), grouped by
package or library.
"""

import os
import sys
import tempfile
import time

from kobuki_mrac.bench.processes import start_process, stop_processes
from kobuki_mrac.bench.ros import default_domain_id
from kobuki_mrac.bench.text import fmt

__all__ = ['NODE_NAMES', 'TOOL_IMPORTS', 'BARE_NODE', 'run_memory', 'read_status',
           'rss_by_mapping', 'imported_modules']

#: the node executables, each started as ``python -m kobuki_mrac.nodes.<name>``
NODE_NAMES = ('fake_kobuki', 'mrac_compensator', 'kinematic_controller', 'trajectory_generator')
#: modules only the tools need: no node process may load them
TOOL_IMPORTS = ('scipy.optimize', 'matplotlib', 'rosbags', 'mcap')
#: the reference: a bare rclpy node (one publisher, one subscription, a 50 Hz timer)
BARE_NODE = """
import rclpy
from rclpy.node import Node
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry


class Bare(Node):
    def __init__(self):
        super().__init__('bench_bare_node')
        self.pub = self.create_publisher(Twist, 'bench_bare/cmd_vel', 10)
        self.create_subscription(Odometry, 'bench_bare/odom', lambda m: None, 10)
        self.create_timer(0.02, lambda: None)


rclpy.init()
node = Bare()
try:
    rclpy.spin(node)
except KeyboardInterrupt:
    pass
finally:
    node.destroy_node()
    rclpy.try_shutdown()
"""


def read_status(pid):
    """
    Return the resident size of a process from ``/proc/<pid>/status``.

    Parameters
    ----------
    pid : int
        The process.

    Returns
    -------
    dict
        ``rss_mb`` (VmRSS) and ``hwm_mb`` (VmHWM, the peak), in MB (10^6 bytes); None when
        the process is gone.

    """
    out = {}
    try:
        with open(f'/proc/{pid}/status') as f:
            for line in f:
                key = line.split(':', 1)[0]
                if key in ('VmRSS', 'VmHWM'):
                    out[{'VmRSS': 'rss_mb', 'VmHWM': 'hwm_mb'}[key]] = \
                        int(line.split()[1]) * 1024 / 1e6
    except OSError:
        return None
    return out if 'rss_mb' in out else None


def _mapping_label(path):
    if not path or path.startswith('[') and path != '[stack]':
        return 'anonymous (Python objects, allocator arenas)'
    for marker in ('site-packages/', 'dist-packages/'):
        if marker in path:
            return path.split(marker, 1)[1].split('/', 1)[0].split('.libs')[0] + ' (package)'
    if path.startswith('/opt/ros/'):
        return 'ROS libraries (/opt/ros)'
    if 'libpython' in path or '/bin/python' in path:
        return 'Python interpreter'
    return os.path.basename(path)


def rss_by_mapping(pid, n=8):
    """
    Return the resident size of a process by mapping, grouped by package or library.

    Parameters
    ----------
    pid : int
        The process.
    n : int
        How many groups to list (the largest).

    Returns
    -------
    list of dict
        ``mapping`` and ``rss_mb``, largest first (empty when ``/proc/<pid>/smaps`` is not
        readable).

    """
    groups = {}
    label = None
    try:
        with open(f'/proc/{pid}/smaps') as f:
            for line in f:
                head = line.split(None, 1)[0]
                if head == 'Rss:':
                    groups[label] = groups.get(label, 0) + int(line.split()[1])
                elif not head.endswith(':'):  # a mapping's header: range perms offset dev inode
                    parts = line.split(None, 5)
                    label = _mapping_label(parts[5].strip() if len(parts) > 5 else '')
    except OSError:
        return []
    rows = sorted(groups.items(), key=lambda kv: -kv[1])[:n]
    return [{'mapping': k, 'rss_mb': v * 1024 / 1e6} for k, v in rows]


def imported_modules(path):
    """
    Return the modules a process imported, from its ``python -X importtime`` stderr.

    Parameters
    ----------
    path : str
        The file the process's stderr went to.

    Returns
    -------
    set of str
        The module names.

    """
    mods = set()
    with open(path, errors='replace') as f:
        for line in f:
            if line.startswith('import time:') and '|' in line:
                name = line.rsplit('|', 1)[1].strip()
                if name and name != 'imported package':
                    mods.add(name)
    return mods


def _tool_imports(mods):
    return sorted(t for t in TOOL_IMPORTS if any(m == t or m.startswith(t + '.') for m in mods))


class _ClockWatch:
    """
    This process's view of ``/clock``: the simulated seconds of the lockstep run.

    Counted from the base's first lockstep step (``LOCKSTEP_START``), not from the first message
    seen here: under load this process may discover the clock's publisher late.
    """

    def __init__(self, domain):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rosgraph_msgs.msg import Clock

        from kobuki_mrac.nodes import qos
        from kobuki_mrac.nodes.fake_kobuki import LOCKSTEP_START
        self._start = LOCKSTEP_START * 1e-9
        self._rclpy = rclpy
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node('bench_memory_clock', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.last = None
        self.node.create_subscription(Clock, '/clock', self._cb, qos.qos_for(qos.CLOCK))

    def _cb(self, msg):
        self.last = msg.clock.sec + msg.clock.nanosec * 1e-9

    @property
    def elapsed(self):
        """Return the simulated seconds since the first lockstep step (None before a clock)."""
        return None if self.last is None else self.last - self._start

    def wait(self, sim_seconds, deadline, procs):
        """Spin until ``sim_seconds`` of simulated time or the wall ``deadline``; check procs."""
        while self.elapsed is None or self.elapsed < sim_seconds:
            for name, (p, log_path) in procs.items():
                if p.poll() is not None:
                    with open(log_path, errors='replace') as f:
                        tail = [ln for ln in f.read().splitlines()
                                if not ln.startswith('import time:')][-3:]
                    raise RuntimeError(f'memory: {name} exited with {p.returncode}: '
                                       + (' | '.join(tail) or 'no output'))
            if time.monotonic() > deadline:
                return False
            self.executor.spin_once(timeout_sec=0.05)
        return True

    def close(self):
        """Destroy the node and shut the context down."""
        self.executor.shutdown()
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)


def _measure_phase(watch, procs, bare, start_sim, sim_seconds, wall_limit):
    """Read every process at ``start_sim`` and at ``sim_seconds`` of simulated time."""
    t0 = time.monotonic()
    out = {name: {} for name in procs}
    bare_out = {}
    reached = {}
    for when, sim in (('start', start_sim), ('end', sim_seconds)):
        watch.wait(sim, t0 + wall_limit, dict(procs, bare=bare))
        reached[when] = watch.elapsed
        bare_out[when] = read_status(bare[0].pid)
        for name, (p, _) in procs.items():
            out[name][when] = read_status(p.pid)
        if when == 'end':
            for name, (p, _) in procs.items():
                out[name]['mappings'] = rss_by_mapping(p.pid)
            bare_out['mappings'] = rss_by_mapping(bare[0].pid)
    for name, d in out.items():
        for when in ('start', 'end'):
            d[f'ratio_{when}'] = d[when]['rss_mb'] / bare_out[when]['rss_mb']
    return {'processes': out, 'bare': bare_out, 'sim_time': reached,
            'wall_time': time.monotonic() - t0}


def run_memory(sim_seconds=600.0, start_sim=2.0, domain_id=None, wall_limit=None, log=None):
    """
    Measure the resident size of the node processes and of the bringup against a bare node.

    Parameters
    ----------
    sim_seconds : float
        Simulated time of lockstep running before the second reading [s].
    start_sim : float
        Simulated time before the first reading ("after start") [s].
    domain_id : int, optional
        ROS_DOMAIN_ID of the processes (default :func:`default_domain_id`).
    wall_limit : float, optional
        Wall-clock limit of each phase [s] (default ``120 + sim_seconds``); a phase cut short
        is read where it is (``sim_time`` says how far it got).
    log : callable, optional
        Progress messages.

    Returns
    -------
    dict
        ``nodes`` (the four node processes) and ``bringup`` (the one process), each with
        ``processes`` (per process ``start`` and ``end``: ``rss_mb``, ``hwm_mb``;
        ``ratio_start``, ``ratio_end`` against the bare node read at the same moment;
        ``mappings``: resident size by mapping at the end; ``modules``: how many modules it
        imported; ``tool_imports``: those of :data:`TOOL_IMPORTS` it loaded), ``bare`` (its
        readings), ``sim_time`` (simulated seconds at each reading), ``wall_time``; ``bare``:
        ``modules`` and ``tool_imports`` of the bare node; ``sim_seconds``, ``start_sim``,
        ``domain_id``.

    Raises
    ------
    RuntimeError
        A process exited before its readings.

    """
    import yaml

    from kobuki_mrac.nodes.chain import chain_parameters
    domain = default_domain_id() if domain_id is None else int(domain_id)
    limit = 120.0 + sim_seconds if wall_limit is None else float(wall_limit)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONUNBUFFERED='1')
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    py = [sys.executable, '-X', 'importtime']
    out = {'domain_id': domain, 'sim_seconds': sim_seconds, 'start_sim': start_sim,
           'scenario': 'kobuki-eight'}
    with tempfile.TemporaryDirectory(prefix='kobuki_mrac_bench_mem.') as tmp:
        per_node = chain_parameters('kobuki-eight', 'mrac', lockstep=True)
        per_node['fake_kobuki'].update(lockstep_autostart=True, lockstep_timeout=0.05)
        params = os.path.join(tmp, 'params.yaml')
        with open(params, 'w') as f:
            yaml.safe_dump({name: {'ros__parameters': p} for name, p in per_node.items()}, f)
        logs = {name: os.path.join(tmp, f'{name}.log')
                for name in ('bare',) + NODE_NAMES + ('bringup',)}
        started = []
        watch = None
        try:
            bare = (start_process(py + ['-c', BARE_NODE], env, logs['bare']), logs['bare'])
            started.append(bare[0])
            watch = _ClockWatch(domain)
            nodes = {}
            for name in NODE_NAMES:
                p = start_process(py + ['-m', f'kobuki_mrac.nodes.{name}', '--ros-args',
                                        '--params-file', params], env, logs[name])
                started.append(p)
                nodes[name] = (p, logs[name])
            if log:
                log(f'memory: four node processes in lockstep for {sim_seconds:g} s simulated')
            out['nodes'] = _measure_phase(watch, nodes, bare, start_sim, sim_seconds, limit)
            stop_processes([p for p, _ in nodes.values()], timeout=10.0)
            watch.close()  # a new subscription: none of the first run's clock is queued
            watch = None
            watch = _ClockWatch(domain)
            # still running at the second reading: the margin is simulated time, and the
            # lockstep chain runs it at 20-25 x real time (30 s were 1.3 s of wall time,
            # less than this process may need to see the clock under load); the run is
            # stopped after the reading anyway
            margin = max(600.0, sim_seconds)
            cmd = py + ['-c', 'import sys; from kobuki_mrac.cli import main; '
                        'sys.exit(main(sys.argv[1:]))', 'bringup', '--scenario',
                        'kobuki-eight', '--lockstep', '--duration', f'{sim_seconds + margin:g}',
                        '--no-plots']
            if log:
                log('memory: the one-process bringup (kobuki_mrac bringup --lockstep)')
            p = start_process(cmd, env, logs['bringup'])
            started.append(p)
            out['bringup'] = _measure_phase(watch, {'bringup': (p, logs['bringup'])}, bare,
                                            start_sim, sim_seconds, limit)
        finally:
            if watch is not None:
                watch.close()
            stop_processes(started, timeout=10.0)
        for phase in ('nodes', 'bringup'):
            for name, d in out[phase]['processes'].items():
                mods = imported_modules(logs[name])
                d['modules'] = len(mods)
                d['tool_imports'] = _tool_imports(mods)
        mods = imported_modules(logs['bare'])
        out['bare'] = {'modules': len(mods), 'tool_imports': _tool_imports(mods)}
    if log:
        b = out['nodes']['bare']
        log(f'memory: bare node {fmt(b["start"]["rss_mb"], 1)} MB; ' + ', '.join(
            f'{n} {fmt(d["start"]["rss_mb"], 1)} -> {fmt(d["end"]["rss_mb"], 1)} MB'
            for n, d in out['nodes']['processes'].items())
            + f'; bringup {fmt(out["bringup"]["processes"]["bringup"]["end"]["rss_mb"], 1)} MB')
    return out
