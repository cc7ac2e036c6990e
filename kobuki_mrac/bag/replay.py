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
Replay a bag recorded from our chain through the controllers: ``kobuki_mrac replay BAG``.

The bag needs ``odom`` and ``cmd_vel`` (read with :func:`kobuki_mrac.bag.read_series`) and
``trajectory/reference`` (``nav_msgs/msg/Odometry``: pose = reference pose, twist =
``(v_r, w_r)``). For every odometry sample the nearest earlier (or simultaneous) reference,
by receive time, becomes a :class:`~kobuki_mrac.core.trajectory.RefSample` (``dv, dw`` by
finite differences of the reference velocities, path derivatives from the unicycle); the
kinematic controller and the compensator (mode ``mrac``, ``fixed`` or ``kinematic``) run
offline on it, and what they would command is compared with what was commanded: the first
command received at or after the odometry sample and before the next one (else the command
held at the sample). Outputs ``replay.csv``, ``report.json`` (RMS and max difference per
channel) and ``replay.png``.
"""

import os

import numpy as np

from kobuki_mrac.app.supervisor import AdaptationSupervisor
from kobuki_mrac.app.topics import REFERENCE
from kobuki_mrac.bag.errors import BagError
from kobuki_mrac.bag.reader import ns_to_s
from kobuki_mrac.bag.reader import open_bag
from kobuki_mrac.bag.series import read_series
from kobuki_mrac.bag.topics import ODOM_TYPES
from kobuki_mrac.bag.topics import select_topic
from kobuki_mrac.core.angles import quaternion_to_yaw
from kobuki_mrac.core.kinematic import KinematicController
from kobuki_mrac.core.loop import ControlStep
from kobuki_mrac.core.model import KobukiLimits
from kobuki_mrac.core.model import Theta
from kobuki_mrac.core.model import theta_set
from kobuki_mrac.core.mrac import MODES
from kobuki_mrac.core.mrac import MracCompensator
from kobuki_mrac.core.trajectory import RefSample
from kobuki_mrac.tools.common import output_dir
from kobuki_mrac.tools.common import tool_main
from kobuki_mrac.tools.common import ToolParser
from kobuki_mrac.tools.common import UserError
from kobuki_mrac.tools.common import write_json

__all__ = ['main', 'read_reference', 'replay', 'REF_NAMES']

#: Preferred names of the reference topic.
REF_NAMES = (REFERENCE, 'reference')

_COLUMNS = ('t', 'x', 'y', 'yaw', 'v', 'w', 'x_ref', 'y_ref', 'yaw_ref', 'v_ref', 'w_ref',
            'v_c', 'w_c', 'e1', 'e2', 'e3', 'v_cmd_recorded', 'w_cmd_recorded',
            'v_cmd_replay', 'w_cmd_replay')
#: the command channels compared, and their units
_CHANNELS = {'v': 'm/s', 'w': 'rad/s'}


def read_reference(path, topic=None):
    """
    Read the reference topic of a bag.

    Parameters
    ----------
    path : str or os.PathLike
        The bag.
    topic : str, optional
        Topic name (default: detected, ``trajectory/reference``).

    Returns
    -------
    tuple
        ``(choice, t, stamps, arr)``: the :class:`TopicChoice`, receive times [s], header
        stamps [s] and an (n, 5) array of ``x, y, yaw, v, w``, in receive order.

    Raises
    ------
    BagError
        No reference topic (a bag not recorded from our chain), or it has no messages.

    """
    with open_bag(path) as src:
        topics = src.topics
        if topic is None and not any(
                name.lstrip('/') == pref or name.endswith('/' + pref)
                for name in topics for pref in REF_NAMES):
            raise BagError(f'no reference topic: replay needs trajectory/reference '
                           f'(nav_msgs/msg/Odometry), i.e. a bag recorded from our chain; '
                           f'{path} has none')
        choice = select_topic(topics, topic, ODOM_TYPES, REF_NAMES, 'reference')
        t_ns, rows = src.read_rows({'ref': (choice.name, choice.msgtype)})['ref']
    if not len(t_ns):
        raise BagError(f'reference topic {choice.name} has no messages')
    # rows: stamp, x, y, qx, qy, qz, qw, v, w (a zero stamp is NaN there, 0 here)
    ref = np.column_stack([rows[:, 1], rows[:, 2], quaternion_to_yaw(*rows[:, 3:7].T),
                           rows[:, 7], rows[:, 8]])
    t_s, h_s = ns_to_s(t_ns), np.nan_to_num(rows[:, 0], nan=0.0)
    order = np.argsort(t_s, kind='stable')
    return choice, t_s[order], h_s[order], ref[order]


def _ref_samples(t_ref, ref):
    """Build the RefSample fields of every reference message (derivatives by differences)."""
    v, w, yaw = ref[:, 3], ref[:, 4], ref[:, 2]
    if len(t_ref) > 1:
        dv = np.gradient(v, t_ref) if np.all(np.diff(t_ref) > 0) else np.zeros(len(v))
        dw = np.gradient(w, t_ref) if np.all(np.diff(t_ref) > 0) else np.zeros(len(w))
    else:
        dv = dw = np.zeros(len(v))
    xd, yd = v * np.cos(yaw), v * np.sin(yaw)
    xdd = dv * np.cos(yaw) - v * w * np.sin(yaw)
    ydd = dv * np.sin(yaw) + v * w * np.cos(yaw)
    return np.column_stack([ref, dv, dw, xd, yd, xdd, ydd])


def replay(path, mode='mrac', theta0=None, limits=None, ref_topic=None, cmd_topic=None,
           odom_topic=None):
    """
    Run the controllers offline over a bag from our chain.

    Parameters
    ----------
    path : str or os.PathLike
        The bag.
    mode : str
        Compensator mode: ``mrac``, ``fixed`` or ``kinematic``.
    theta0 : Theta, optional
        Initial model estimate (default kobuki_nominal).
    limits : KobukiLimits, optional
        Command limits (default Kobuki).
    ref_topic, cmd_topic, odom_topic : str, optional
        Topic names (default: detected).

    Returns
    -------
    dict
        ``columns`` (names), ``rows`` (n, len(columns)) and ``summary`` (RMS / max
        differences per channel, topics, dt).

    Raises
    ------
    BagError
        Bad bag, missing topics, or no odometry after the first reference.

    """
    if mode not in MODES:
        raise BagError(f'unknown mode {mode!r}; known: {", ".join(MODES)}')
    series = read_series(path, cmd_topic=cmd_topic, odom_topic=odom_topic)
    choice, t_recv, t_head, ref = read_reference(path, ref_topic)
    t = series.odom_t
    # A reference sample's stamp is when the robot should be there (the generator publishes
    # ahead of it), and the controller pairs it with the odometry of the same stamp: match by
    # header stamp, put on the odometry's time base; receive times only without stamps.
    head_ok = np.isfinite(series.odom_t_header)
    if np.count_nonzero(t_head) >= len(t_head) - 1 and np.any(head_ok):  # 0 may be an epoch
        shift = float(np.median(t[head_ok] - series.odom_t_header[head_ok]))
        t_ref = t_head + shift
        order = np.argsort(t_ref, kind='stable')
        t_ref, ref = t_ref[order], ref[order]
    else:
        t_ref = t_recv
    refs = _ref_samples(t_ref, ref)
    ir = np.searchsorted(t_ref, t, side='right') - 1
    use = np.flatnonzero(ir >= 0)
    if len(use) < 2:
        raise BagError('no odometry after the first reference message')
    dts = np.diff(t[use])
    # the control period; rounded to 1 us, the resolution of epoch times in float seconds
    dt = round(float(np.median(dts[dts > 0])), 6) if np.any(dts > 0) else 0.02
    # recorded command answering each odometry sample
    ct = series.cmd_t
    nxt = np.append(t[1:], np.inf)
    ic = np.searchsorted(ct, t, side='left')
    answer = (ic < len(ct)) & (ct[np.clip(ic, 0, len(ct) - 1)] < nxt)
    ih = np.searchsorted(ct, t, side='right') - 1
    pick = np.where(answer, ic, ih)
    have = pick >= 0
    rec_v = np.where(have, series.cmd_v[np.clip(pick, 0, None)], np.nan)
    rec_w = np.where(have, series.cmd_w[np.clip(pick, 0, None)], np.nan)

    theta0 = theta0 or theta_set('kobuki_nominal')
    limits = limits or KobukiLimits()
    # the node's adaptation supervisor, so that the replay computes what the node computed
    step = ControlStep(KinematicController(limits=limits),
                       MracCompensator(theta0, mode, limits=limits, dt=dt),
                       AdaptationSupervisor(dt=dt))
    k0 = use[0]
    step.reset((float(series.odom_v[k0]), float(series.odom_w[k0])))
    rows = np.full((len(use), len(_COLUMNS)), np.nan)
    for i, k in enumerate(use.tolist()):
        r = refs[ir[k]]
        sample = RefSample(float(t[k]), *(float(z) for z in r))
        q = (float(series.odom_x[k]), float(series.odom_y[k]), float(series.odom_yaw[k]))
        x = (float(series.odom_v[k]), float(series.odom_w[k]))
        ko, out = step.update(float(t[k]), q, x, sample)
        rows[i] = (t[k], q[0], q[1], q[2], x[0], x[1], r[0], r[1], r[2], r[3], r[4],
                   ko.v_c, ko.w_c, ko.e1, ko.e2, ko.e3, rec_v[k], rec_w[k], out.v_cmd,
                   out.w_cmd)
    summary = {'mode': mode, 'theta0': list(theta0.as_array()), 'dt': dt, 'samples': len(use),
               'topics': {'cmd': series.cmd_topic.name, 'odom': series.odom_topic.name,
                          'reference': choice.name},
               'warnings': list(series.warnings)}
    for ch in _CHANNELS:
        a, b = _COLUMNS.index(f'{ch}_cmd_recorded'), _COLUMNS.index(f'{ch}_cmd_replay')
        d = rows[:, b] - rows[:, a]
        d = d[np.isfinite(d)]
        summary[f'rms_diff_{ch}'] = float(np.sqrt(np.mean(d ** 2))) if len(d) else float('nan')
        summary[f'max_diff_{ch}'] = float(np.max(np.abs(d))) if len(d) else float('nan')
        rec = rows[:, a][np.isfinite(rows[:, a])]
        summary[f'rms_recorded_{ch}'] = float(np.sqrt(np.mean(rec ** 2))) if len(rec) else \
            float('nan')
    return {'columns': _COLUMNS, 'rows': rows, 'summary': summary}


def _figure(result, folder, title):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    rows = result['rows']
    t = rows[:, 0] - rows[0, 0]
    fig, axes = plt.subplots(2, 1, figsize=(11, 6), sharex=True)
    for ax, ch in zip(axes, _CHANNELS):
        a, b = _COLUMNS.index(f'{ch}_cmd_recorded'), _COLUMNS.index(f'{ch}_cmd_replay')
        unit = _CHANNELS[ch]
        ax.plot(t, rows[:, a], 'k', lw=1.0, label='recorded command')
        ax.plot(t, rows[:, b], 'C3--', lw=1.0, label=f'replayed ({result["summary"]["mode"]})')
        ax.set_ylabel(f'{ch}_cmd [{unit}]')
        ax.set_title(f'{title}{ch}: RMS difference {result["summary"][f"rms_diff_{ch}"]:.4g} '
                     f'{unit}', fontsize=10)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc='upper right')
    axes[1].set_xlabel('t [s]')
    fig.tight_layout()
    fig.savefig(os.path.join(folder, 'replay.png'), dpi=100)
    plt.close(fig)


def build_parser():
    """
    Build the parser of ``kobuki_mrac replay``.

    Returns
    -------
    argparse.ArgumentParser
        The parser.

    """
    p = ToolParser(prog='kobuki_mrac replay',
                   description='Replay a bag from our chain through the controllers offline.')
    p.add_argument('bag', help='rosbag2 folder, metadata.yaml, .db3, .mcap or ROS 1 .bag')
    p.add_argument('--out', required=True, help='output folder')
    p.add_argument('--mode', choices=MODES, default='mrac', help='compensator mode (mrac)')
    p.add_argument('--theta0', type=float, nargs=6, default=None, metavar='THETA',
                   help='initial theta (6 numbers; default kobuki_nominal)')
    p.add_argument('--ref-topic', default=None, help='reference topic (default: detected)')
    p.add_argument('--cmd-topic', default=None,
                   help='recorded command topic (default: detected)')
    p.add_argument('--odom-topic', default=None, help='odometry topic (default: detected)')
    p.add_argument('--overwrite', action='store_true', help='replace a non-empty --out')
    p.add_argument('--no-plots', action='store_true', help='skip the figures')
    return p


def _run(opts):
    try:
        theta0 = Theta.from_array(opts.theta0) if opts.theta0 else None
    except ValueError as exc:
        raise UserError(f'bad --theta0: {exc}') from None
    with output_dir(opts.out, opts.overwrite, inputs=(opts.bag,)) as tmp:
        res = replay(opts.bag, opts.mode, theta0, ref_topic=opts.ref_topic,
                     cmd_topic=opts.cmd_topic, odom_topic=opts.odom_topic)
        header = ','.join(res['columns'])
        np.savetxt(os.path.join(tmp, 'replay.csv'), res['rows'], delimiter=',',
                   header=header, comments='', fmt='%.9g')
        write_json(os.path.join(tmp, 'report.json'), res['summary'])
        if not opts.no_plots:
            _figure(res, tmp, f'{os.path.basename(str(opts.bag))}: ')
    s = res['summary']
    print(f'replay ({s["mode"]}) over {s["samples"]} odometry samples, dt {s["dt"] * 1e3:.1f} ms; '
          f'topics {s["topics"]}')
    print(f'RMS difference replayed - recorded: v {s["rms_diff_v"]:.4g} m/s '
          f'(recorded RMS {s["rms_recorded_v"]:.4g}), w {s["rms_diff_w"]:.4g} rad/s '
          f'(recorded RMS {s["rms_recorded_w"]:.4g})')
    print(os.path.abspath(opts.out))


def main(args):
    """
    Run ``kobuki_mrac replay``.

    Parameters
    ----------
    args : argparse.Namespace or list of str
        The CLI namespace with ``rest`` (the remaining argv), or the argv list itself.

    Returns
    -------
    int
        0 done, 2 a user's mistake (one line on stderr, nothing written).

    """
    return tool_main(args, build_parser, _run)
