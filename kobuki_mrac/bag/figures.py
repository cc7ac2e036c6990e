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
The figures of ``kobuki_mrac tune``: ``fit_v.png``, ``fit_w.png`` and ``rls.png``.

A long bag has far more samples than a figure has pixels: each line is drawn through the
smallest and the largest sample of each of :data:`BUCKETS` runs of samples (and a gap where a
run has one), which looks the same at the figure's resolution and keeps drawing time bounded.
Most of the rest of the drawing time is artists: the figures are drawn on Agg without pyplot,
``fit_w.png`` reuses the figure of ``fit_v.png`` with new data, and each y axis has about four
intervals.
"""

import os

import numpy as np

__all__ = ['fit_figures', 'envelope', 'BUCKETS']

#: Runs of samples per line (about one per pixel column of the 11-inch, 100 dpi figures).
BUCKETS = 1000
# zlib level 1: faster to write than the default 6, the files about 1.1x larger
_PNG = {'compress_level': 1}
# Fixed margins (a tight layout costs a third of the drawing time), fitted to the labels.
_MARGINS_FIT = {'left': 0.07, 'right': 0.985, 'top': 0.95, 'bottom': 0.08, 'hspace': 0.08}
_MARGINS_RLS = {'left': 0.07, 'right': 0.985, 'top': 0.93, 'bottom': 0.07, 'wspace': 0.2,
                'hspace': 0.1}


def envelope(t, y, buckets=BUCKETS):
    """
    Keep the first NaN, the minimum and the maximum of each of ``buckets`` runs of samples.

    Parameters
    ----------
    t, y : numpy.ndarray
        Times and values (NaN = no value).
    buckets : int
        Number of runs.

    Returns
    -------
    tuple of numpy.ndarray
        ``(t, y)`` at the kept samples, in time order (all of them when there are at most
        ``3 * buckets``).

    """
    n = len(y)
    if n <= 3 * buckets:
        return t, y
    size = -(-n // buckets)
    yy = np.concatenate([y, np.full(size * buckets - n, np.nan)]).reshape(buckets, size)
    nan = np.isnan(yy)
    base = np.arange(buckets) * size
    keep = [base + np.where(nan, np.inf, yy).argmin(axis=1),
            base + np.where(nan, -np.inf, yy).argmax(axis=1),
            (base + nan.argmax(axis=1))[nan.any(axis=1)]]
    idx = np.unique(np.concatenate(keep))
    idx = idx[idx < n]
    return t[idx], y[idx]


def fit_figures(ident, rls, folder, title=''):
    """
    Write ``fit_v.png``, ``fit_w.png`` and ``rls.png``.

    Parameters
    ----------
    ident : Identification
        From :func:`identify`.
    rls : dict
        From :func:`run_rls`.
    folder : str
        Output folder.
    title : str
        Figure title prefix.

    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    a = ident.series
    t0 = a['t'][0]
    t = a['t'] - t0

    def new_figure(figsize):
        fig = Figure(figsize=figsize)
        FigureCanvasAgg(fig)
        return fig

    def y_ticks(ax):
        # four y intervals are enough to read a level; every tick is an artist to draw
        ax.locator_params(axis='y', nbins=4)
        ax.grid(True, alpha=0.3)

    # one figure for both channels: the second takes the first's artists with new data
    fig = new_figure((11, 6.5))
    axes = fig.subplots(2, 1, sharex=True, gridspec_kw={'height_ratios': [3, 1]})
    lines = None
    for ch, unit in (('v', 'm/s'), ('w', 'rad/s')):
        data = [(t, a[f'{ch}_cmd']), (t, a[ch]), (t, a[f'{ch}_1step']), (t, a[f'{ch}_free']),
                (t, a[f'{ch}_1step'] - a[ch]), (t, a[f'{ch}_free'] - a[ch])]
        data = [envelope(x, y) for x, y in data]
        ax = axes[0]
        if lines is None:
            lines = [ax.step(*data[0], where='post', color='0.6', lw=0.8,
                             label='command (held)')[0],
                     ax.plot(*data[1], 'k', lw=1.0, label='measured')[0],
                     ax.plot(*data[2], 'C0', lw=0.8, label='one-step prediction')[0],
                     ax.plot(*data[3], 'C3', lw=0.8, label='free-run simulation')[0],
                     axes[1].plot(*data[4], 'C0', lw=0.6, label='one-step error')[0],
                     axes[1].plot(*data[5], 'C3', lw=0.6, label='free-run error')[0]]
            ax.legend(loc='upper right', fontsize=8)
            y_ticks(ax)
            axes[1].set_xlabel('t [s] from the first odometry sample')
            axes[1].legend(loc='upper right', fontsize=8)
            y_ticks(axes[1])
            fig.subplots_adjust(**_MARGINS_FIT)
        else:
            for ln, xy in zip(lines, data):
                ln.set_data(*xy)
            for x in axes:
                x.relim()
                x.autoscale_view()
        f = ident.channels[ch]
        ax.set_title(f'{title}{ch}: one-step R^2 {f["one_step"]["r2"]:.3f}, free-run R^2 '
                     f'{f["free_run"]["r2"]:.3f} (delay {ident.delay_steps} samples)')
        ax.set_ylabel(f'{ch} [{unit}]')
        axes[1].set_ylabel(f'error [{unit}]')
        fig.savefig(os.path.join(folder, f'fit_{ch}.png'), dpi=100, pil_kwargs=_PNG)

    def line(ax, x, y, *args, **kwargs):
        return ax.plot(*envelope(x, y), *args, **kwargs)

    fig = new_figure((11, 7.5))
    axes = fig.subplots(3, 2, sharex=True)
    tr = rls['t'] - t0
    batch = ident.theta.as_array()
    for i, ax in enumerate(axes.T.ravel()):
        line(ax, tr, rls['theta'][:, i], 'C0', lw=1.0, label='RLS (online)')
        ax.axhline(batch[i], color='C3', ls='--', lw=1.0, label='batch fit')
        ax.set_ylabel(f'theta{i + 1}')
        y_ticks(ax)
    axes[0, 0].legend(fontsize=8)
    axes[-1, 0].set_xlabel('t [s]')
    axes[-1, 1].set_xlabel('t [s]')
    fig.suptitle(f'{title}RLS estimates over the bag (from kobuki_nominal, dt '
                 f'{rls["dt"] * 1e3:.1f} ms)')
    fig.subplots_adjust(**_MARGINS_RLS)
    fig.savefig(os.path.join(folder, 'rls.png'), dpi=100, pil_kwargs=_PNG)
