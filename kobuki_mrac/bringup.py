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
``kobuki_mrac bringup``: start the node chain, run it, stop it safely, write what went over it.

Usage::

    kobuki_mrac bringup [--scenario NAME] [--controller mrac|fixed|kinematic]
                        [--kinematic-controller tangent|dfl] [--lockstep] [--duration S]
                        [--seed N] [--no-fake] [--params-file F] [--remap FROM:=TO ...]
                        [--out DIR] [--record DIR] [--overwrite]

By default the four nodes (``trajectory_generator``, ``kinematic_controller``,
``mrac_compensator`` and the simulated base ``fake_kobuki``) run in this process on one
executor, in real time; ``--lockstep`` lets the fake base own ``/clock`` and step only when the
chain has answered (deterministic, faster than real time). ``--no-fake`` leaves the base out for
a real TurtleBot2 (or another simulator): the robot's ``odom`` is then the pose of the trace;
remap the command for kobuki_node with ``--remap cmd_vel:=commands/velocity``. At the end, or on
Ctrl-C, the compensator publishes a zero command before the nodes go; a summary (RMS error,
real-time factor) is printed, and ``--out`` gets ``trace.csv``, ``metrics.json`` and the figures
built from the topics, ``--record`` a rosbag2 bag (MCAP, metadata version 9, definitions
stored) of every topic of the chain.

Parameters. The nodes take explicit parameters only: the scenario, the flags and the wiring of
the chain (lockstep, ``use_sim_time``) become the parameters of each node
(:func:`parameters`). A ``--params-file`` beats those for every value it sets, except where the
user also gave the flag for it (``--scenario`` for the scenario's values, ``--controller`` for
``mode``, ``--kinematic-controller`` for ``controller``, ``--seed`` for ``seed``,
``--lockstep`` for the lockstep wiring): rclpy's ``parameter_overrides`` would beat the file,
so a value the file sets is simply not passed.
"""

import os
import sys
import time

from kobuki_mrac.app import topics
from kobuki_mrac.tools.common import (check_output, seed_arg, tool_main, ToolParser,
                                      user_scenario, UserError)

__all__ = ['main', 'demo', 'run', 'parameters', 'make_bag_tap', 'RECORDED_TOPICS',
           'FLAG_DEFAULTS']

#: the defaults of the flags that become node parameters (None in the parser: "not given")
FLAG_DEFAULTS = {'scenario': 'kobuki-eight', 'controller': 'mrac',
                 'kinematic_controller': 'tangent', 'seed': 0}

#: topics written by ``--record``: name -> message type (``cmd_vel`` as the chain publishes it)
RECORDED_TOPICS = {
    topics.ODOM: 'nav_msgs/msg/Odometry',
    topics.CMD_VEL: 'geometry_msgs/msg/Twist',
    topics.REFERENCE: 'nav_msgs/msg/Odometry',
    topics.KINEMATIC_CMD_VEL: 'geometry_msgs/msg/TwistStamped',
    topics.TRACKING_ERROR: 'geometry_msgs/msg/Vector3Stamped',
    topics.REFERENCE_MODEL: 'geometry_msgs/msg/TwistStamped',
    topics.THETA_HAT: 'std_msgs/msg/Float64MultiArray',
    topics.THETA_C: 'std_msgs/msg/Float64MultiArray',
    topics.STATUS: 'std_msgs/msg/Float64MultiArray',
    topics.GROUND_TRUTH: 'nav_msgs/msg/Odometry',
    topics.JOINT_STATES: 'sensor_msgs/msg/JointState',
}


def _import_type(name):
    import importlib
    pkg, _, cls = name.split('/')
    return getattr(importlib.import_module(f'{pkg}.msg'), cls)


def make_bag_tap(recorder, stamped, **kwargs):
    """
    Build a node that writes every chain topic, serialized as received, into a bag.

    Parameters
    ----------
    recorder : kobuki_mrac.bag.writer.BagRecorder
        An open recorder.
    stamped : bool
        ``cmd_vel`` is TwistStamped.
    **kwargs
        Passed to ``rclpy.node.Node``.

    Returns
    -------
    rclpy.node.Node
        The node (receive times from its clock: ``/clock`` under ``use_sim_time``).

    """
    from rclpy.node import Node

    from kobuki_mrac.nodes.qos import record_qos

    class BagTap(Node):
        """Subscribe every chain topic raw and write the CDR bytes."""

        def __init__(self):
            kwargs.setdefault('node_name', 'bag_tap')
            super().__init__(**kwargs)
            for topic, mtype in RECORDED_TOPICS.items():
                if topic == topics.CMD_VEL and stamped:
                    mtype = 'geometry_msgs/msg/TwistStamped'
                recorder.add_topic(topic, mtype)
                self.create_subscription(_import_type(mtype), topic, self._writer(topic),
                                         record_qos(latched=topic == topics.REFERENCE),
                                         raw=True)

        def _writer(self, topic):
            def cb(data):
                recorder.write_raw(topic, self.get_clock().now().nanoseconds, data)
            return cb

    return BagTap()


def _parser():
    from kobuki_mrac.core.mrac import MODES
    from kobuki_mrac.core.sim import KINEMATIC_CONTROLLERS
    p = ToolParser(prog='kobuki_mrac bringup', description=__doc__.split('\n\n')[0])
    p.add_argument('--scenario', default=None,
                   help='scenario: trajectory, plant, limits, start (default kobuki-eight)')
    p.add_argument('--controller', choices=MODES, default=None,
                   help='compensator mode (default mrac)')
    p.add_argument('--kinematic-controller', choices=KINEMATIC_CONTROLLERS, default=None,
                   help='kinematic law (default tangent)')
    p.add_argument('--lockstep', action='store_true',
                   help='the fake base owns /clock (deterministic, faster than real time)')
    p.add_argument('--duration', type=float, default=None,
                   help='run time [s] (default: the scenario duration)')
    p.add_argument('--seed', type=seed_arg, default=None, help='noise seed of the fake base (0)')
    p.add_argument('--no-fake', action='store_true', help='no fake base: a real robot or sim')
    p.add_argument('--params-file', default=None,
                   help='ROS parameter file for the nodes: its values beat those of the '
                   'scenario, a flag given beats the file')
    p.add_argument('--remap', action='append', default=[], metavar='FROM:=TO',
                   help='a ROS remapping for every node, e.g. cmd_vel:=commands/velocity')
    p.add_argument('--out', default=None, help='write trace.csv, metrics.json, figures here')
    p.add_argument('--record', default=None, help='record a rosbag2 (MCAP) bag here')
    p.add_argument('--overwrite', action='store_true', help='replace a non-empty --out')
    p.add_argument('--no-plots', action='store_true', help='skip the figures')
    return p


def _check_args(opts):
    import math

    import yaml

    given = {k for k in FLAG_DEFAULTS if getattr(opts, k) is not None}
    if opts.lockstep:
        given.add('lockstep')
    opts.given = given
    for k, v in FLAG_DEFAULTS.items():
        if getattr(opts, k) is None:
            setattr(opts, k, v)
    sc = user_scenario(opts.scenario)
    opts.file_data = None
    if opts.duration is not None and not (math.isfinite(opts.duration) and opts.duration > 0):
        raise UserError(f'--duration must be > 0, got {opts.duration}')
    if opts.lockstep and opts.no_fake:
        raise UserError('--lockstep needs the fake base (it owns the clock)')
    if opts.params_file is not None:
        try:
            with open(opts.params_file) as f:
                data = yaml.safe_load(f)
        except OSError as exc:
            raise UserError(f'cannot read {opts.params_file}: {exc.strerror}') from None
        except yaml.YAMLError as exc:
            raise UserError(f'{opts.params_file} is not valid YAML: '
                            f'{str(exc).splitlines()[0]}') from None
        if not isinstance(data, dict):
            raise UserError(f'{opts.params_file} must map node names to ros__parameters')
        from kobuki_mrac.presets import file_parameters, NODE_NAMES
        for name in NODE_NAMES:
            try:
                values = file_parameters(data, name)
            except ValueError as exc:
                raise UserError(f'{opts.params_file}: {exc}') from None
            mode = values.get('input_mode', 'paired') if name == 'mrac_compensator' else None
            if mode not in (None, 'paired'):
                raise UserError(f'{opts.params_file}: input_mode {mode!r} is the drop-in '
                                'compensator behind a velocity source (nav2.launch.xml); '
                                'bringup runs the paired chain')
        opts.file_data = data
    for r in opts.remap:
        if ':=' not in r:
            raise UserError(f'--remap takes FROM:=TO, got {r!r}')
    for path in (opts.out, opts.record):
        if path is not None and os.path.exists(path) and not (
                os.path.isdir(path) and not os.listdir(path)) and not opts.overwrite:
            raise UserError(f'{path} exists and is not an empty folder')
    if opts.out is not None:
        check_output(opts.out, opts.overwrite, (opts.params_file, opts.record))
    if opts.record is not None and os.path.exists(opts.record):
        if opts.overwrite and os.path.isdir(opts.record) and os.listdir(opts.record):
            raise UserError(f'refusing to overwrite the bag folder {opts.record}')
    if opts.record is not None:  # empty or absent by now: not the current folder, no input
        check_output(opts.record, True, (opts.params_file,))
    return sc


def undeclared_lines(data, nodes):
    """
    Name what a params file sets for a node that the node does not declare (rclpy ignores it).

    Parameters
    ----------
    data : dict or None
        The loaded params file.
    nodes : sequence of rclpy.node.Node
        The nodes built with it.

    Returns
    -------
    list of str
        One line per node with such keys (a typo such as ``mrac.gama`` would go unnoticed),
        and one for the keys that name no node of the chain (``mrac_compesator``).

    """
    from kobuki_mrac.nodes.parameters import undeclared
    from kobuki_mrac.presets import file_parameters, unmatched_keys
    out = []
    if data and nodes:
        # a preset's fake_kobuki section stays unused on a robot (--no-fake): not a typo
        stray = unmatched_keys(data, [n.get_name() for n in nodes] + ['fake_kobuki'],
                               nodes[0].get_namespace())
        if stray:
            out.append(f'{", ".join(map(str, stray))} names no node of the chain '
                       f'({", ".join(n.get_name() for n in nodes)}; ignored)')
    for node in nodes if data else ():
        unknown = undeclared(node, file_parameters(data, node.get_name(), node.get_namespace()))
        if unknown:
            out.append(f'{node.get_name()} declares no {", ".join(unknown)} (ignored)')
    return out


def _prepare_record(path):
    """
    Make room for the bag folder the recorder creates (after the checks, before the run).

    Parameters
    ----------
    path : str
        The ``--record`` folder: absent, or empty (checked by :func:`_check_args`).

    Raises
    ------
    kobuki_mrac.tools.common.UserError
        Its parent folder cannot be created.

    """
    from kobuki_mrac.tools.common import UserError
    if os.path.isdir(path):
        os.rmdir(path)  # an empty folder: the recorder creates it anew
    parent = os.path.dirname(os.path.abspath(path))
    try:
        os.makedirs(parent, exist_ok=True)
    except OSError as exc:
        raise UserError(f'cannot create {parent}: {exc.strerror}') from None


def _ros_args(opts):
    args = ['--ros-args']
    if opts.params_file:
        args += ['--params-file', os.path.abspath(opts.params_file)]
    for r in opts.remap:
        args += ['-r', r]
    return args if len(args) > 1 else None


#: the node parameters each flag sets (the scenario: every value it gives)
_FLAG_KEYS = {
    'controller': {'mrac_compensator': ('mode',)},
    'kinematic_controller': {'kinematic_controller': ('controller',)},
    'seed': {'fake_kobuki': ('seed',)},
}
#: wiring of the chain that bringup needs whatever a file says (it starts the base itself)
_ALWAYS = {'fake_kobuki': ('lockstep_autostart',)}


def parameters(opts, sc):
    """
    Return the parameters passed to each node: ours, less what the params file sets.

    Parameters
    ----------
    opts : argparse.Namespace
        Checked options (``given``: the flags the user gave; ``file_data``: the loaded file).
    sc : Scenario
        The scenario.

    Returns
    -------
    dict
        Node name -> ``{parameter: value}`` for ``parameter_overrides``: the scenario's values,
        the flags and the chain's wiring, except the values the file sets for that node that
        no flag given by the user claims (the file's are applied by rcl from
        ``--params-file``).

    """
    from kobuki_mrac.nodes.chain import chain_parameters
    from kobuki_mrac.presets import file_parameters, scenario_parameters
    ours = chain_parameters(sc, opts.controller, opts.kinematic_controller, opts.seed,
                            lockstep=opts.lockstep, stamped=opts.lockstep)
    scenario_keys = scenario_parameters(sc, opts.controller, opts.kinematic_controller,
                                        opts.seed)
    out = {}
    for node, values in ours.items():
        in_file = file_parameters(opts.file_data, node) if opts.file_data else {}
        claimed = set(_ALWAYS.get(node, ()))
        for flag in opts.given:
            if flag == 'scenario':
                claimed |= set(scenario_keys[node])
            elif flag == 'lockstep':
                claimed |= set(values) - set(scenario_keys[node])
            else:
                claimed |= set(_FLAG_KEYS[flag].get(node, ()))
        for flag, keys in _FLAG_KEYS.items():
            if flag not in opts.given:
                claimed -= set(keys.get(node, ()))
        out[node] = {k: v for k, v in values.items() if k not in in_file or k in claimed}
    return out


def run(opts):
    """
    Run the chain as the options say and write its outputs.

    Parameters
    ----------
    opts : argparse.Namespace
        Parsed ``bringup`` options.

    Returns
    -------
    dict
        ``metrics`` (or None when nothing was recorded), ``trace`` and ``interrupted``.

    """
    import rclpy

    from kobuki_mrac.tools.results import clip_window, write_results
    from kobuki_mrac.nodes.chain import build_chain, make_executor, run_chain
    from kobuki_mrac.nodes.parameters import PARAMETER_ERRORS

    sc = _check_args(opts)
    if opts.record is not None:
        _prepare_record(opts.record)
    duration = opts.duration if opts.duration is not None else sc.duration
    import signal

    from rclpy.signals import SignalHandlerOptions

    context = rclpy.context.Context()
    # our own SIGINT/SIGTERM handling: a flag polled between spins, so that Ctrl-C never lands
    # inside a callback and the compensator can still publish its zero command on a live
    # context
    try:
        rclpy.init(args=_ros_args(opts), context=context,
                   signal_handler_options=SignalHandlerOptions.NO)
    except RuntimeError as exc:  # rcl's RCLError: a params file or --remap rule it cannot parse
        first = str(exc).splitlines()[0]
        why = first.split('. Error:')[0]
        if '. Error: ' in first:   # rcl's reason, without the C source locations
            why += ': ' + first.split('. Error: ', 1)[1].split(', at /')[0]
        if opts.params_file and 'params file' in why:
            raise UserError(f'{opts.params_file}: ROS cannot read it: {why}') from None
        if opts.remap and 'remap' in why:
            raise UserError(f'ROS refused the --remap rules: {why}') from None
        raise
    stop = []
    old = {sig: signal.signal(sig, lambda *_: stop.append(True))
           for sig in (signal.SIGINT, signal.SIGTERM)}
    recorder = None
    tap = None
    chain = None
    interrupted = False
    trace = None
    try:
        try:
            chain = build_chain(sc, opts.controller, opts.kinematic_controller, opts.seed,
                                lockstep=opts.lockstep, context=context,
                                parameters=parameters(opts, sc), fake=not opts.no_fake)
        except PARAMETER_ERRORS as exc:
            if opts.params_file is None:
                raise  # the tool's own parameters: a bug
            raise UserError(f'{opts.params_file}: {exc}') from None
        for line in undeclared_lines(opts.file_data,
                                     [n for n in chain.nodes if n is not chain.recorder]):
            print(f'warning: {opts.params_file}: {line}', file=sys.stderr)
        chain.meta['fake_base'] = not opts.no_fake
        if opts.record:
            from kobuki_mrac.bag.writer import BagRecorder
            recorder = BagRecorder(opts.record).start()
            from rclpy.parameter import Parameter
            sim_time = chain.generator.get_parameter('use_sim_time').value
            tap = make_bag_tap(recorder, stamped=chain.meta['stamped'], context=context,
                               parameter_overrides=[Parameter('use_sim_time', value=sim_time)])
        executor = make_executor(context)
        t0 = time.monotonic()
        try:
            if tap is not None:
                executor.add_node(tap)
            if chain.base is not None:
                trace = run_chain(chain, duration, executor=executor,
                                  should_stop=lambda: bool(stop))
            else:
                for n in chain.nodes:
                    executor.add_node(n)
                end = time.monotonic() + duration
                while time.monotonic() < end and not stop:
                    executor.spin_once(timeout_sec=0.05)
        except KeyboardInterrupt:
            stop.append(True)
        interrupted = bool(stop)
        wall = time.monotonic() - t0
        if trace is None:
            meta = dict(chain.meta, duration=duration, wall_time=wall, real_time_factor=1.0)
            trace = chain.recorder.trace(meta, chain.compensator.config.dt)
        if tap is not None:
            # the last messages still queued for the tap
            for _ in range(20):
                executor.spin_once(timeout_sec=0.01)
        executor.shutdown()
    finally:
        if chain is not None:
            chain.destroy()  # the compensator publishes its zero command first
        if tap is not None:
            tap.destroy_node()
        if recorder is not None:
            # keep what was recorded (also after Ctrl-C); a run that recorded nothing leaves
            # no bag behind
            if trace is not None and len(trace) >= 2:
                recorder.close()
            else:
                recorder.abort()
        rclpy.try_shutdown(context=context)
        for sig, handler in old.items():
            signal.signal(sig, handler)
    metrics = None
    if opts.out and len(trace) >= 2:
        metrics = write_results(trace, sc, opts.out, not opts.no_plots, opts.overwrite,
                                inputs=(opts.params_file, opts.record))
    elif len(trace) >= 2:
        from kobuki_mrac.core.metrics import tracking_metrics
        metrics = tracking_metrics(trace, clip_window(sc.window, trace['t'][-1]))
    return {'metrics': metrics, 'trace': trace, 'interrupted': interrupted}


def _summary(opts, res):
    tr = res['trace']
    m = res['metrics']
    rtf = tr.meta.get('real_time_factor')
    head = f'bringup {opts.scenario} / {opts.controller} ({opts.kinematic_controller})'
    if not getattr(opts, 'no_fake', False):
        from kobuki_mrac.core.scenarios import get_scenario
        plant = get_scenario(opts.scenario).plant
        head += (' on the wheel-level fake Kobuki (motors, gearbox, firmware PID; every Kobuki '
                 'sensing effect on)' if plant == 'wheels' else
                 " on the theta-model fake base (the controller's own model)")
    if res['interrupted']:
        head += ' [interrupted: the base was sent a zero command]'
    print(head)
    if m is None:
        print('  fewer than two complete control periods were recorded')
        return
    print(f'  {len(tr)} control periods, {tr["t"][-1]:.2f} s; real-time factor '
          f'{rtf if rtf is None else round(rtf, 1)}; lockstep timeouts '
          f'{tr.meta.get("lockstep_timeouts", 0)}')
    print(f'  RMS position error against odometry {m["rms_position_odom"] * 1000:.3f} mm over '
          f't in [{m["window"][0]:g}, {m["window"][1]:g}] s (what the controller can act on); '
          f'true pose {m["rms_position"] * 1000:.3f} mm (max {m["max_position"] * 1000:.3f} '
          'mm), gyro and encoder drift included')


def main(args):
    """
    Run ``kobuki_mrac bringup``.

    Parameters
    ----------
    args : argparse.Namespace or list of str
        The CLI namespace with ``rest``, or the argv list.

    Returns
    -------
    int
        0 done (also after Ctrl-C), 2 a user's mistake (one line).

    """
    return tool_main(args, _parser, _run_and_report, user_os_errors=False)


def _run_and_report(opts):
    res = run(opts)
    _summary(opts, res)
    for path in (opts.out, opts.record):
        if path:
            print(f'  wrote {os.path.abspath(path)}')


def demo(args):
    """
    Run the demo: the chain with the fake base on ``kobuki-eight`` in lockstep, recorded.

    The results folder holds ``trace.csv``, ``metrics.json``, the figures, the recorded bag
    (``bag/``) and the identification of the robot from that bag (``identified/``, as
    ``kobuki_mrac tune`` writes it). Its path is the last line printed.

    Parameters
    ----------
    args : argparse.Namespace
        ``out``, ``seed``, ``overwrite``.

    Returns
    -------
    int
        Exit code: 0 done (also when interrupted before anything was recorded), 1 when the run
        ended without recording a bag.

    """
    from kobuki_mrac.tools.common import default_run_dir
    out = os.path.abspath(args.out or default_run_dir('demo'))
    opts = _parser().parse_args(['--scenario', 'kobuki-eight', '--lockstep', '--seed',
                                 str(args.seed), '--out', out] +
                                (['--overwrite'] if args.overwrite else []))
    bag_dir = out + '.bag.tmp'
    opts.record = bag_dir
    res = run(opts)
    _summary(opts, res)
    if not os.path.isdir(bag_dir):
        # the recorder aborted (fewer than two control periods ran): no bag to identify from
        print('  (nothing was recorded: no bag, no identification)')
        print(out)
        return 0 if res['interrupted'] else 1
    os.makedirs(out, exist_ok=True)
    os.replace(bag_dir, os.path.join(out, 'bag'))
    from kobuki_mrac.bag import tune
    rc = tune.main([os.path.join(out, 'bag'), '--out', os.path.join(out, 'identified')])
    if rc != 0:
        print('  (identification from the recorded bag failed)')
    print(out)
    return 0
