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
The ``kobuki_mrac`` command line.

``kobuki_mrac scenarios`` lists the scenarios; ``kobuki_mrac sim`` runs one offline and writes
``trace.csv``, ``metrics.json`` and figures; ``kobuki_mrac paper`` reproduces section 5;
``kobuki_mrac table`` regenerates the README's results table; ``kobuki_mrac demo`` is what
``scripts/demo`` runs. The ROS and bag commands (``bringup``, ``tune``, ``replay``,
``tune-gains``, ``bench``) load their modules only when called, so the offline commands need
no ROS install.

A user's mistake (unknown scenario, bad value, missing file) is a
:class:`~kobuki_mrac.tools.common.UserError`: it ends with one line on stderr and exit code 2;
any other exception is a bug and keeps its traceback. Output is written to a temporary folder
next to the target and moved into place only when complete.
"""

import argparse
import importlib
import os
import sys

from kobuki_mrac.core.files import atomic_write
from kobuki_mrac.tools.common import check_output
from kobuki_mrac.tools.common import default_run_dir
from kobuki_mrac.tools.common import interrupt_status
from kobuki_mrac.tools.common import output_dir
from kobuki_mrac.tools.common import seed_arg
from kobuki_mrac.tools.common import terminate_as_interrupt
from kobuki_mrac.tools.common import user_checked
from kobuki_mrac.tools.common import user_scenario
from kobuki_mrac.tools.common import UserError
from kobuki_mrac.tools.common import write_json
from kobuki_mrac.tools.results import write_results

__all__ = ['main']


class _Parser(argparse.ArgumentParser):
    """An argument parser that reports a mistake in one line (no usage), exit code 2."""

    def error(self, message):
        """Print ``prog: error: message`` and exit with 2."""
        self.exit(2, f'{self.prog}: error: {message}\n')


def _sim_config(args):
    from kobuki_mrac.core.base import BaseEffects
    from kobuki_mrac.core.sim import SimConfig
    effects = None
    if getattr(args, 'effects', 'scenario') == 'kobuki':
        effects = BaseEffects.kobuki()
    elif getattr(args, 'effects', 'scenario') == 'none':
        effects = BaseEffects()
    plant = getattr(args, 'plant', 'scenario')
    return user_checked(SimConfig, controller=args.controller, kinematic=args.kinematic_controller,
                        duration=args.duration, seed=args.seed, effects=effects,
                        plant=None if plant == 'scenario' else plant)


def run_sim(scenario_name, config, out, plots=True, overwrite=False):
    """
    Simulate a scenario and write its trace, metrics and figures.

    Parameters
    ----------
    scenario_name : str
        Scenario.
    config : SimConfig
        Controller and overrides.
    out : str
        Output folder.
    plots : bool
        Write the figures.
    overwrite : bool
        Replace a non-empty output folder.

    Returns
    -------
    dict
        The metrics.

    """
    from kobuki_mrac.app.simulation import simulate_supervised
    sc = user_scenario(scenario_name)
    check_output(out, overwrite)   # before the run, not after it
    trace = simulate_supervised(sc, config)
    return write_results(trace, sc, out, plots, overwrite)


def _cmd_scenarios(args):
    from kobuki_mrac.core.scenarios import get_scenario, scenario_names
    for name in scenario_names():
        sc = get_scenario(name)
        print(f'{name:20s} {sc.duration:6.0f} s  {sc.description}')
    return 0


def _cmd_sim(args):
    cfg = _sim_config(args)
    m = run_sim(args.scenario, cfg, args.out, not args.no_plots, args.overwrite)
    plant = cfg.plant or user_scenario(args.scenario).plant
    print(f'{args.scenario} / {args.controller} ({args.kinematic_controller} law, {plant} '
          f'plant): RMS position error {m["rms_position"] * 100:.3f}'
          f' cm over t in [{m["window"][0]:g}, {m["window"][1]:g}] s, max '
          f'{m["max_position"] * 100:.3f} cm')
    print(os.path.abspath(args.out))
    return 0


def _cmd_paper(args):
    from kobuki_mrac.core.sim import SimConfig
    out = args.out or default_run_dir('paper')
    with output_dir(out, args.overwrite) as tmp:
        for name in ('paper-circle', 'paper-disturbance'):
            m = run_sim(name, SimConfig(controller='mrac', seed=args.seed),
                        os.path.join(tmp, name))
            print(f'{name}: RMS position error {m["rms_position"]:.3g} m over '
                  f't in [{m["window"][0]:g}, {m["window"][1]:g}] s; final theta_hat '
                  f'{[round(x, 4) for x in m["final_theta_hat"]]}')
    print(os.path.abspath(out))
    return 0


def _cmd_table(args):
    from kobuki_mrac.bench.report import tracking_markdown
    from kobuki_mrac.bench.tracking import run_tracking, tracking_scenarios
    names = [n for n in tracking_scenarios() if not n.startswith('fault-')] + \
        ['paper-disturbance']
    if args.out is not None:  # before the run, not after it
        if not args.out.strip():
            raise UserError('--out: empty path (give the Markdown file to write)')
        if os.path.isdir(args.out):
            raise UserError(f'--out {args.out} is a folder: give the Markdown file to write')
    rows = run_tracking(names, seed=args.seed)
    md = ('Generated by `kobuki_mrac table` (the tracking section of `kobuki_mrac bench`; '
          'the fault scenarios are in the bench report).\n\n' + tracking_markdown(rows))
    if args.out:
        with atomic_write(args.out) as f:
            f.write(md)
        write_json(os.path.splitext(args.out)[0] + '.json', rows)
    if args.readme:
        _replace_block(args.readme, 'results-table', md)
    print(md, end='')
    return 0


def _replace_block(path, name, text):
    """Replace the text between ``<!-- name:start -->`` and ``<!-- name:end -->``."""
    try:
        with open(path) as f:
            doc = f.read()
    except OSError as exc:
        raise UserError(f'cannot read {path}: {exc.strerror}') from None
    start, end = f'<!-- {name}:start -->', f'<!-- {name}:end -->'
    if start not in doc or end not in doc:
        raise UserError(f'{path} has no {start} ... {end} block')
    head, rest = doc.split(start, 1)
    _, tail = rest.split(end, 1)
    with atomic_write(path, keep_mode=True) as f:   # the file keeps its mode
        f.write(head + start + '\n' + text + end + tail)


def _cmd_demo(args):
    try:
        bringup = importlib.import_module('kobuki_mrac.bringup')
        importlib.import_module('rclpy')
    except ImportError as exc:
        print(f'(node chain not runnable here: {exc}; running the offline paper reproduction)')
        args.out = args.out or default_run_dir('demo')
        return _cmd_paper(args)
    return bringup.demo(args)


def _delegate(module, func):
    def run(args):
        try:
            mod = importlib.import_module(module)
        except ImportError as exc:
            raise UserError(f'this command needs {module}: {exc}') from None
        return getattr(mod, func)(args)
    return run


#: subcommands whose modules parse their own arguments: name -> (module, function, help)
_DELEGATED = {
    'bringup': ('kobuki_mrac.bringup', 'main', 'start the node chain (fake base or a robot)'),
    'tune': ('kobuki_mrac.bag.tune', 'main', 'identify theta from a bag'),
    'replay': ('kobuki_mrac.bag.replay', 'main', 'replay a bag through the controllers'),
    'tune-gains': ('kobuki_mrac.tools.tune_gains', 'main', 'tune gains on an identified twin'),
    'bench': ('kobuki_mrac.bench.cli', 'main', 'run the benchmarks'),
    'calibrate': ('kobuki_mrac.calibrate', 'main', 'identify the robot on the robot'),
}


def _add_sim_args(p):
    from kobuki_mrac.core.sim import CONTROLLERS, KINEMATIC_CONTROLLERS
    p.add_argument('--controller', choices=CONTROLLERS, default='mrac',
                   help='compensator: mrac (default), fixed, kinematic, l1 (L1 adaptive '
                   'control) or martins (the Martins et al. 2008 baseline)')
    p.add_argument('--kinematic-controller', choices=KINEMATIC_CONTROLLERS, default='tangent',
                   help='kinematic law: tangent (the paper, default) or dfl')
    p.add_argument('--duration', type=float, default=None,
                   help="simulated time [s] (default: the scenario's); the metrics are taken over "
                   "the scenario's window, clipped to the run (the whole run when it ends before "
                   'the window starts)')
    p.add_argument('--seed', type=seed_arg, default=0, help='noise seed (default 0)')


def _add_paper_args(p):
    # demo runs the paper reproduction where the node chain cannot run: the same options
    p.add_argument('--out', default=None, help='output folder (default runs/<stamp>-<command>)')
    p.add_argument('--seed', type=seed_arg, default=0, help='noise seed (default 0)')
    p.add_argument('--overwrite', action='store_true', help='replace a non-empty --out')


def build_parser():
    """
    Build the argument parser.

    Returns
    -------
    argparse.ArgumentParser
        The parser with every subcommand.

    """
    from kobuki_mrac.core.base import EFFECT_PRESETS
    from kobuki_mrac.core.sim import PLANTS
    parser = _Parser(prog='kobuki_mrac', description=__doc__.split('\n\n')[0].replace('``', '`'))
    sub = parser.add_subparsers(dest='command', required=True)
    sub.add_parser('scenarios', help='list the scenarios',
                   description='List the scenarios: name, duration, description.'
                   ).set_defaults(func=_cmd_scenarios)

    p = sub.add_parser('sim', help='simulate a scenario offline',
                       description="Simulate a scenario offline (the nodes' control step, no "
                       'ROS) and write trace.csv, metrics.json and the figures.')
    p.add_argument('--scenario', required=True, help='a name of `kobuki_mrac scenarios`')
    _add_sim_args(p)
    p.add_argument('--effects', choices=('scenario',) + EFFECT_PRESETS, default='scenario',
                   help='base effects: as the scenario says (default), none, or every Kobuki '
                   'effect (the acceleration limiter stays off)')
    p.add_argument('--plant', choices=('scenario',) + PLANTS, default='scenario',
                   help='simulated base: as the scenario says (default; the wheel plant on '
                   'the Kobuki scenarios), wheels, or theta (the model the controller assumes)')
    p.add_argument('--out', required=True, help='output folder')
    p.add_argument('--no-plots', action='store_true', help='skip the figures')
    p.add_argument('--overwrite', action='store_true', help='replace a non-empty --out')
    p.set_defaults(func=_cmd_sim)

    p = sub.add_parser('paper', help="reproduce the paper's section 5",
                       description="Reproduce the paper's section 5 (paper-circle, "
                       'paper-disturbance) with figures.')
    _add_paper_args(p)
    p.set_defaults(func=_cmd_paper)

    p = sub.add_parser('table', help="regenerate the README's results table")
    p.add_argument('--out', default=None, help='Markdown file (a .json beside it)')
    p.add_argument('--seed', type=seed_arg, default=0, help='noise seed (default 0)')
    p.add_argument('--readme', default=None,
                   help='also replace the results-table block of this Markdown file')
    p.set_defaults(func=_cmd_table)

    p = sub.add_parser('demo', help='what scripts/demo runs',
                       description='What scripts/demo runs: the node chain in lockstep on the '
                       'fake Kobuki, recorded, then tuned from its bag (the paper reproduction '
                       'where rclpy is missing).')
    _add_paper_args(p)
    p.set_defaults(func=_cmd_demo)

    for name, (module, func, helptext) in _DELEGATED.items():
        p = sub.add_parser(name, help=helptext, add_help=False)
        p.add_argument('rest', nargs=argparse.REMAINDER)
        p.set_defaults(func=_delegate(module, func))
    return parser


def main(argv=None):
    """
    Run the command line.

    Parameters
    ----------
    argv : list of str, optional
        Arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit code: 0 done, 2 a user's mistake, 1 a failure, 130 Ctrl-C, 143 SIGTERM (both as
        Ctrl-C: a tool that keeps what it did, ``bringup``, exits 0), 141 a closed stdout.

    """
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in _DELEGATED:
        # the subcommand parses its own options (argparse.REMAINDER stops at an option)
        args = argparse.Namespace(func=_delegate(*_DELEGATED[argv[0]][:2]), rest=argv[1:],
                                  command=argv[0])
    else:
        args = parser.parse_args(argv)
    # SIGTERM unwinds as Ctrl-C does (no half-written output); the caller's handler after
    restore = terminate_as_interrupt()
    try:
        return args.func(args)
    except UserError as exc:  # anything else is a bug: its traceback is kept
        print(f'kobuki_mrac: error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        print('kobuki_mrac: interrupted', file=sys.stderr)
        return interrupt_status(exc)
    except BrokenPipeError:
        # the reader went away (`kobuki_mrac scenarios | head -2`): no traceback, and none
        # either when Python flushes stdout at exit (the Python docs' recipe)
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141
    finally:
        restore()


if __name__ == '__main__':
    sys.exit(main())
