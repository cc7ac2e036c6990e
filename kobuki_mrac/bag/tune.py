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
Identify ``theta`` from a recorded bag: ``kobuki_mrac tune BAG --out DIR``.

The bag's command and odometry series (:func:`kobuki_mrac.bag.series.read_series`) are fitted
by :func:`kobuki_mrac.bag.identify.identify` (the method, the input delay and the command
timeout are described there) and run through the online estimator
(:func:`kobuki_mrac.bag.identify.run_rls`).

Outputs: ``params.yaml`` (``mrac_compensator.theta0`` and ``fake_kobuki.theta`` plus
``command_delay`` in 20 ms packets when a delay was found, so the fake base is a digital twin
of the recorded robot), ``report.json``, and figures ``fit_v.png``, ``fit_w.png``, ``rls.png``
(:mod:`kobuki_mrac.bag.figures`).
"""

import datetime
import math
import os
import sys

from kobuki_mrac.bag.figures import fit_figures
from kobuki_mrac.bag.identify import DELAY_MAX
from kobuki_mrac.bag.identify import identify
from kobuki_mrac.bag.identify import run_rls
from kobuki_mrac.bag.series import read_series
from kobuki_mrac.bag.zoh import CHANNELS
from kobuki_mrac.tools.common import output_dir
from kobuki_mrac.tools.common import tool_main
from kobuki_mrac.tools.common import ToolParser
from kobuki_mrac.tools.common import write_json
from kobuki_mrac.tools.text import fmt

__all__ = ['main', 'build_parser', 'run', 'params_yaml', 'Progress', 'PACKET']

#: Command period of a Kobuki (one packet) [s], the unit of ``command_delay``.
PACKET = 0.02


class Progress:
    """
    A one-line progress display on stderr (only when enabled).

    Parameters
    ----------
    enabled : bool
        Show anything at all.
    stream : file, optional
        Default ``sys.stderr``.

    """

    def __init__(self, enabled, stream=None):
        self.enabled = bool(enabled)
        self.stream = stream or sys.stderr
        self._stage = ''
        self._shown = False

    def stage(self, name):
        """Start a named stage."""
        self._stage = name
        self(0.0)

    def __call__(self, frac):
        """Show the fraction done of the current stage."""
        if not self.enabled:
            return
        self.stream.write(f'\rkobuki_mrac tune: {self._stage:<28s} {100.0 * frac:5.1f} %')
        self.stream.flush()
        self._shown = True

    def done(self):
        """End the line."""
        if self.enabled and self._shown:
            self.stream.write('\n')
            self.stream.flush()
            self._shown = False


def _timeout_arg(text):
    if text.lower() in ('none', 'off'):
        return None
    if text.lower() == 'auto':
        return 'auto'
    val = float(text)
    if not (math.isfinite(val) and val > 0):
        raise ValueError
    return val


_timeout_arg.__name__ = 'timeout (seconds, none or auto)'


def _delay_arg(text):
    if text.lower() == 'auto':
        return 'auto'
    val = int(text)
    if not 0 <= val <= 50:
        raise ValueError
    return val


_delay_arg.__name__ = 'delay (0..50 samples or auto)'


def build_parser():
    """
    Build the parser of ``kobuki_mrac tune``.

    Returns
    -------
    argparse.ArgumentParser
        The parser.

    """
    p = ToolParser(prog='kobuki_mrac tune',
                   description='Identify theta (and the input delay) from a bag.')
    p.add_argument('bag', help='rosbag2 folder, metadata.yaml, .db3, .mcap or ROS 1 .bag')
    p.add_argument('--cmd-topic', default=None, help='command topic (default: detected)')
    p.add_argument('--odom-topic', default=None, help='odometry topic (default: detected)')
    p.add_argument('--start', type=float, default=None,
                   help='window start [s from bag start] (default: the start)')
    p.add_argument('--end', type=float, default=None,
                   help='window end [s from bag start] (default: the end)')
    p.add_argument('--timeout', type=_timeout_arg, default='auto',
                   help="command timeout [s], 'none' or 'auto' (default)")
    p.add_argument('--delay', type=_delay_arg, default='auto',
                   help=f"input delay [odometry samples], 0..50, or 'auto' (default: searched "
                   f'in 0..{DELAY_MAX})')
    p.add_argument('--out', required=True, help='output folder')
    p.add_argument('--overwrite', action='store_true', help='replace a non-empty --out')
    p.add_argument('--progress', action='store_true',
                   help='show progress on stderr even when it is not a terminal')
    p.add_argument('--no-plots', action='store_true', help='skip the figures')
    return p


def _r(x, digits=6):
    return float(f'{float(x):.{digits}g}')


def _clock_dict(c):
    if c is None:
        return None
    return {'n': c.n, 'median_offset': c.median, 'spread': c.spread, 'drift': c.drift,
            'offset_min': c.offset_min, 'offset_max': c.offset_max, 'sim_time': c.sim_time,
            'flagged': c.flagged, 'consistent': c.consistent}


def _topic_dict(choice, stats):
    return {'name': choice.name, 'type': choice.msgtype, 'count': choice.count,
            'reason': choice.reason, 'kept': stats.kept, 'rate': stats.rate,
            'median_dt': stats.median_dt, 'max_gap': stats.max_gap}


def params_yaml(theta, delay_packets, source='', tool='kobuki_mrac tune'):
    """
    Format the ROS parameter file of the tuned nodes.

    Parameters
    ----------
    theta : Theta
        Identified parameters.
    delay_packets : int
        Command delay in 20 ms packets (written for ``fake_kobuki``).
    source : str
        Written into the header comment (the bag).
    tool : str
        The tool named there.

    Returns
    -------
    str
        YAML text.

    """
    import yaml
    vals = [_r(x) for x in theta.as_array()]
    # the twin is a theta plant (fake_kobuki's default is the wheel plant) with its delay; the
    # values are a copy: no YAML alias, which rcl's parser rejects
    fake = {'plant': 'theta', 'theta': list(vals), 'command_delay': int(delay_packets)}
    # /**/: the file applies to the nodes in any namespace (a launch file's namespace:=robot1)
    data = {'/**/mrac_compensator': {'ros__parameters': {'theta0': vals}},
            '/**/fake_kobuki': {'ros__parameters': fake}}
    stamp = datetime.datetime.now().isoformat(timespec='seconds')
    head = f'# Identified by `{tool}` from {source} on {stamp}\n'
    return head + yaml.safe_dump(data, default_flow_style=None, sort_keys=False)


def run(opts, progress):
    """
    Run ``tune`` with parsed options.

    Parameters
    ----------
    opts : argparse.Namespace
        From :func:`build_parser`.
    progress : Progress
        Progress display.

    Returns
    -------
    dict
        The report.

    """
    with output_dir(opts.out, opts.overwrite, inputs=(opts.bag,)) as tmp:
        progress.stage('reading the bag')
        series = read_series(opts.bag, cmd_topic=opts.cmd_topic, odom_topic=opts.odom_topic,
                             start=opts.start, end=opts.end, progress=progress)
        print(f'bag: {opts.bag} ({series.bag_format}, {series.storage}, '
              f'{series.duration:.1f} s, definitions {series.definitions})')
        for role, ch, st in (('commands', series.cmd_topic, series.cmd_stats),
                             ('odometry', series.odom_topic, series.odom_stats)):
            print(f'{role}: {ch.name} [{ch.msgtype}], {st.kept} messages at {st.rate:.1f} Hz '
                  f'({ch.reason})')
        clock = series.odom_clock
        if clock.n:
            print(f'odometry clock: header - receive median {clock.median:+.3f} s (spread '
                  f'{clock.spread:.3f} s); time base: {series.odom_time_base}')
        progress.stage('fitting theta')
        ident = identify(series, delay=opts.delay, timeout=opts.timeout, progress=progress)
        progress.stage('running the RLS estimator')
        rls = run_rls(series, ident.dt_median, ident.delay_steps, ident.timeout,
                      progress=progress)
        progress(1.0)
        if not opts.no_plots:
            progress.stage('drawing figures')
            fit_figures(ident, rls, tmp, title=f'{os.path.basename(str(opts.bag))}: ')
            progress(1.0)
        progress.done()
        theta = ident.theta
        packets = int(round(ident.delay / PACKET))
        with open(os.path.join(tmp, 'params.yaml'), 'w') as f:
            f.write(params_yaml(theta, packets, os.path.abspath(str(opts.bag))))
        warnings = list(series.warnings) + list(ident.warnings)
        report = {
            'bag': os.path.abspath(str(opts.bag)),
            'format': {'bag_format': series.bag_format, 'storage': series.storage,
                       'version': series.version, 'definitions': series.definitions},
            'duration': series.duration, 'window': list(series.window),
            'topics': {'cmd': _topic_dict(series.cmd_topic, series.cmd_stats),
                       'odom': _topic_dict(series.odom_topic, series.odom_stats)},
            'clock': {'odom_time_base': series.odom_time_base,
                      'odom': _clock_dict(series.odom_clock),
                      'cmd': _clock_dict(series.cmd_clock)},
            'clock_offset': series.odom_clock.median,
            'dt_median': ident.dt_median,
            'theta': [float(x) for x in theta.as_array()],
            'theta_named': {f'theta{i + 1}': float(x) for i, x in enumerate(theta.as_array())},
            'theta_initial_arx': [float(x) for x in ident.initial.as_array()],
            'time_constants': theta.time_constants(),
            'delay': {'steps': ident.delay_steps, 'seconds': ident.delay,
                      'command_delay_packets': packets,
                      'mode': 'auto' if opts.delay == 'auto' else 'given'},
            'timeout': {'seconds': ident.timeout, 'reason': ident.timeout_reason},
            'candidates': ident.candidates,
            'fit': ident.channels,
            'rls': {'final': rls['final'], 'n_updates': rls['n_updates'], 'dt': rls['dt'],
                    'resampled': rls['resampled']},
            'method': 'exact ZOH one-step map on the odometry grid, soft-L1 least squares',
            'warnings': warnings,
        }
        write_json(os.path.join(tmp, 'report.json'), report)

    tc = theta.time_constants()
    print(f'timeout: {ident.timeout if ident.timeout is not None else "none"} '
          f'({ident.timeout_reason})')
    print(f'delay: {ident.delay_steps} samples = {ident.delay * 1e3:.1f} ms '
          f'({"auto" if opts.delay == "auto" else "given"})')
    print('theta: ' + ', '.join(f'{x:.5g}' for x in theta.as_array()))
    print(f'  tau_v {tc["tau_v"]:.4f} s, gain_v {tc["gain_v"]:.4f}; '
          f'tau_w {tc["tau_w"]:.4f} s, gain_w {tc["gain_w"]:.4f}')
    for ch in CHANNELS:
        f = ident.channels[ch]
        print(f'  {ch}: one-step R^2 {fmt(f["one_step"]["r2"], 4)} NRMSE '
              f'{fmt(f["one_step"]["nrmse"], 4)}; free-run R^2 {fmt(f["free_run"]["r2"], 4)} '
              f'NRMSE {fmt(f["free_run"]["nrmse"], 4)}; excitation '
              f'{fmt(f["excitation"]["sigma_min_core"], 3)} ({f["verdict"]})')
    print('RLS final: ' + ', '.join(f'{x:.4g}' for x in rls['final']))
    for w in warnings:
        print(f'warning: {w}')
    print(os.path.abspath(opts.out))
    return report


def main(args):
    """
    Run ``kobuki_mrac tune``.

    Parameters
    ----------
    args : argparse.Namespace or list of str
        The CLI namespace with ``rest`` (the remaining argv), or the argv list itself.

    Returns
    -------
    int
        0 done, 2 a user's mistake (bad bag, bad option; one line on stderr, nothing written).

    """

    def run_with_progress(opts):
        progress = Progress(opts.progress or sys.stderr.isatty())
        try:
            run(opts, progress)
        except BaseException:
            progress.done()  # end the progress line before the error line
            raise
    return tool_main(args, build_parser, run_with_progress)
