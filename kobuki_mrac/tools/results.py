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

"""A run's outputs: its trace, metrics and figures, written atomically into one folder."""

import os

from kobuki_mrac.core.metrics import tracking_metrics
from kobuki_mrac.tools.common import output_dir
from kobuki_mrac.tools.common import UserError
from kobuki_mrac.tools.common import write_json

__all__ = ['clip_window', 'write_results']


def clip_window(window, t_end):
    """
    Clip a metrics window to a run that ended at ``t_end``.

    Parameters
    ----------
    window : tuple of float
        ``(t0, t1)`` [s].
    t_end : float
        Last time of the run [s].

    Returns
    -------
    tuple of float
        The window inside the run; the whole run when it ended before the window began.

    """
    if t_end <= window[0]:
        return (0.0, t_end)
    return (window[0], min(window[1], t_end))


def write_results(trace, scenario, out, plots=True, overwrite=False, extra=None, inputs=()):
    """
    Write a trace, its metrics and its figures into an output folder, atomically.

    Parameters
    ----------
    trace : Trace
        A run (from the simulator or recorded over topics).
    scenario : Scenario
        Its scenario (window, description).
    out : str
        Output folder.
    plots : bool
        Write the figures.
    overwrite : bool
        Replace a non-empty output folder.
    extra : callable, optional
        Called with the temporary folder to add more files before it is moved into place.
    inputs : sequence of str
        Paths the run read or wrote besides (refused inside ``out``:
        :func:`kobuki_mrac.tools.common.check_output`).

    Returns
    -------
    dict
        The metrics (window clipped to the trace).

    """
    if len(trace) < 2:
        raise UserError('the run recorded fewer than two control periods: nothing to write')
    metrics = tracking_metrics(trace, clip_window(scenario.window, trace['t'][-1]))
    with output_dir(out, overwrite, inputs) as tmp:
        trace.to_csv(os.path.join(tmp, 'trace.csv'))
        write_json(os.path.join(tmp, 'metrics.json'),
                   {'scenario': scenario.name, 'description': scenario.description,
                    'meta': trace.meta, 'metrics': metrics})
        if plots:
            from kobuki_mrac.plots import plot_trace
            plot_trace(trace, tmp)
        if extra is not None:
            extra(tmp)
    return metrics
