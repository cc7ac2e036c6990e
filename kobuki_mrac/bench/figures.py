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

"""The PNG figures of the bench (tracking, step responses, Monte-Carlo, latency)."""

import math
import os

import numpy as np

from kobuki_mrac.bench.simulation import CONTROLLERS
from kobuki_mrac.bench.text import fmt

__all__ = ['write_figures']


def _save(plt, fig, folder, name):
    """Lay out, write ``folder/name`` and close a figure; return ``name``."""
    fig.tight_layout()
    fig.savefig(os.path.join(folder, name), dpi=110)
    plt.close(fig)
    return name


def write_figures(results, folder):
    """
    Write the PNG figures of the sections in ``results`` into ``folder``.

    Parameters
    ----------
    results : dict
        What :func:`kobuki_mrac.bench.cli.run_bench` returns.
    folder : str
        An existing folder.

    Returns
    -------
    list of str
        The names of the files written.

    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    written = []
    rows = [r for r in results.get('tracking') or [] if r['plant'] == 'wheels']
    if rows:
        fig, ax = plt.subplots(figsize=(11, 4.5))
        keys = list(rows[0]['controllers'])
        width = 0.8 / len(keys)
        for j, k in enumerate(keys):
            vals = [max(r['controllers'][k]['rms'] * 1e3, 1e-3) for r in rows]
            ax.bar(np.arange(len(rows)) + (j - (len(keys) - 1) / 2) * width, vals, width,
                   label=CONTROLLERS.get(k, k))
        ax.set_yscale('log')
        ax.set_xticks(np.arange(len(rows)))
        ax.set_xticklabels([r['scenario'] for r in rows], rotation=20, fontsize=8)
        ax.set_ylabel('odometry RMS position error [mm] (log)')
        ax.set_title('Tracking on the wheel plant, every sensing effect on')
        ax.legend(fontsize=8, ncol=3)
        ax.grid(True, axis='y', which='both', alpha=0.3)
        written.append(_save(plt, fig, folder, 'tracking_rms.png'))
    steps = results.get('step_responses')
    if steps:
        fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
        for ax, ch, unit in ((axes[0], 'v', '0.3 m/s'), (axes[1], 'w', '1.5 rad/s')):
            for r in steps:
                if r['channel'] == ch:
                    ax.plot(r['t'], r['y'], label=r['config'])
            ax.axhline(1.0, color='k', lw=0.5)
            ax.set_xlabel('t [s]')
            ax.set_title(f'{ch} step of {unit} (normalised)')
            ax.grid(True, alpha=0.3)
        axes[0].set_ylabel('velocity / command')
        axes[0].legend(fontsize=8)
        fig.suptitle('Wheel plant: factory PID (proportional-dominant, 1 s integral time)')
        written.append(_save(plt, fig, folder, 'plant_steps.png'))
    mc = results.get('montecarlo_wheels') or results.get('montecarlo')
    if mc:
        fig, ax = plt.subplots(figsize=(7, 4.5))
        labels, data = [], []
        for c, s in mc['controllers'].items():
            vals = [r * 1e3 for r in s['rms'] if math.isfinite(r)]
            labels.append(f'{CONTROLLERS.get(c, c)}\n{s["failures"]} failed')
            data.append(vals if vals else [math.nan])
        ax.boxplot(data)
        ax.set_xticks(range(1, len(labels) + 1))
        ax.set_xticklabels(labels, fontsize=8)
        ax.axhline(mc['fail_rms'] * 1e3, color='r', ls='--', lw=1, label='failure threshold')
        ax.set_yscale('log')
        ax.set_ylabel('RMS position error [mm]')
        ax.set_title(f'Monte-Carlo on {mc["scenario"]}: {mc["runs"]} random {mc["kind"]} '
                     'plants')
        ax.legend(fontsize=8)
        ax.grid(True, axis='y', which='both', alpha=0.3)
        written.append(_save(plt, fig, folder, 'montecarlo_rms.png'))
    lat = results.get('latency')
    if lat and 'error' not in lat and lat['chain']['n'] and lat['relay']['n']:
        fig, ax = plt.subplots(figsize=(7, 4.5))
        both = lat['chain_samples_ms'] + lat['relay_samples_ms']
        hi = float(np.percentile(both, 99.5))
        bins = np.linspace(0.0, hi, 60)
        for key, label in (('chain', 'kinematic_controller + mrac_compensator'),
                           ('relay', 'two bare relays')):
            ax.hist(np.clip(lat[key + '_samples_ms'], 0.0, hi), bins=bins, alpha=0.6,
                    label=f'{label} (median {lat[key]["median_ms"]:.3f} ms)')
        ax.set_xlabel('odom -> cmd_vel [ms] (clipped at p99.5)')
        ax.set_ylabel('messages')
        ax.set_title(f'Latency, ratio of medians {fmt(lat["ratio"], 2)}')
        ax.legend(fontsize=8)
        written.append(_save(plt, fig, folder, 'latency_hist.png'))
    return written
