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
Golden outputs of ``kobuki_mrac tune`` (``test/data/tune_golden.json``) and how to make them.

The cases are two generated bags (made here with numpy alone, so that a change of the
simulator does not change them) and the three recorded bags, each tuned with some options.
:func:`tune_outputs` runs ``tune`` and returns everything it writes and prints that does not
depend on the paths or the clock: ``report.json`` (without ``bag``), ``params.yaml`` (without
its header comment) and the printed lines. Run ``python test/_tune_golden.py`` to rewrite the
file; the golden values were recorded from the code before the speed and structure changes
of the bag tools, which must not change them. The ``rls`` numbers (and the printed ``RLS
final`` line) also depend on the online estimator of ``kobuki_mrac.core.rls``: the file keeps
its default settings, and when they change those numbers are not compared (a separate test
says to rewrite the file, after checking that nothing but them changed).
"""

import contextlib
import io
import json
from pathlib import Path
import sys

import numpy as np
import yaml

from kobuki_mrac.bag import write_series_bag
from kobuki_mrac.bag.tune import main as tune_main
from kobuki_mrac.core.rls import RlsGains

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _bags import EPUCK, RPM, TB3  # noqa: E402, I100

GOLDEN = Path(__file__).resolve().parent / 'data' / 'tune_golden.json'


def synthetic_bag(path, duration, seed, jitter, gaps):
    """
    Write a bag of random held commands and a first-order plant with coupling (numpy only).

    Parameters
    ----------
    path : pathlib.Path
        Bag folder to create.
    duration : float
        [s].
    seed : int
        Seed.
    jitter : bool
        Odometry at random intervals of 20..45 ms (else 50 Hz), commands at 50 Hz.
    gaps : bool
        Leave out the commands of a few 1 s stretches (command gaps over the 0.6 s timeout).

    Returns
    -------
    pathlib.Path
        The bag.

    """
    rng = np.random.default_rng(seed)
    dt = 0.002
    n = int(round(duration / dt))
    tf = np.arange(n) * dt
    switch = np.cumsum(rng.uniform(0.2, 1.5, int(duration / 0.2) + 2))
    piece = np.searchsorted(switch, tf)
    cv = rng.uniform(-0.4, 0.6, len(switch) + 1)[piece]
    cw = rng.uniform(-1.5, 1.5, len(switch) + 1)[piece]
    v, w = np.zeros(n), np.zeros(n)
    for k in range(n - 1):  # 2 ms Euler steps of the theta model, taus 0.35 s and 0.22 s
        v[k + 1] = v[k] + dt * (1.1 * cv[k] - v[k] + 0.02 * w[k] * w[k]) / 0.35
        w[k + 1] = w[k] + dt * (0.95 * cw[k] - w[k] - 0.03 * v[k] * w[k]) / 0.22
    if jitter:
        t_od = np.cumsum(rng.uniform(0.02, 0.045, int(duration / 0.02)))
        t_od = t_od[t_od < tf[-1]]
    else:
        t_od = np.arange(int(duration / 0.02)) * 0.02
    i_od = np.round(t_od / dt).astype(int)
    t_cmd = np.arange(int(duration / 0.02)) * 0.02
    i_cmd = np.round(t_cmd / dt).astype(int)
    keep = np.ones(len(t_cmd), bool)
    if gaps:
        for g in rng.uniform(5.0, duration - 5.0, 4):
            keep &= ~((t_cmd > g) & (t_cmd < g + 1.0))
    yaw = np.cumsum(w) * dt
    x = np.cumsum(v * np.cos(yaw)) * dt
    y = np.cumsum(v * np.sin(yaw)) * dt
    noise = rng.normal(0.0, 1.0, (2, len(i_od))) * np.array([[0.002], [0.005]])
    return write_series_bag(path, t_od, x[i_od], y[i_od], yaw[i_od], v[i_od] + noise[0],
                            w[i_od] + noise[1], cv[i_cmd][keep], cw[i_cmd][keep],
                            cmd_t=t_cmd[keep])


def make_cases(folder):
    """
    Make the generated bags and list every case.

    Parameters
    ----------
    folder : pathlib.Path
        Where the generated bags go.

    Returns
    -------
    dict
        Case name -> (bag path, extra tune arguments).

    """
    folder = Path(folder)
    uniform = synthetic_bag(folder / 'uniform', 60.0, 11, jitter=False, gaps=False)
    jitter = synthetic_bag(folder / 'jitter', 60.0, 12, jitter=True, gaps=True)
    return {
        'uniform': (uniform, []),
        'uniform_delay2_none': (uniform, ['--delay', '2', '--timeout', 'none']),
        'uniform_window': (uniform, ['--start', '10', '--end', '40', '--delay', '12']),
        'jitter_gaps': (jitter, []),
        'jitter_timeout': (jitter, ['--timeout', '0.6', '--delay', '0']),
        'turtlebot3': (TB3, []),
        'epuck': (EPUCK, []),
        'raspimouse': (RPM, []),
    }


def tune_outputs(bag, extra, out):
    """
    Run ``tune`` without figures and collect what it writes and prints.

    Parameters
    ----------
    bag : pathlib.Path
        The bag.
    extra : list of str
        More arguments.
    out : pathlib.Path
        Output folder (must not exist).

    Returns
    -------
    dict
        ``report`` (report.json less ``bag``), ``params`` and ``stdout`` (path-free lines).

    """
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = tune_main([str(bag), '--out', str(out), '--no-plots', *extra])
    assert rc == 0
    report = json.loads((Path(out) / 'report.json').read_text())
    report.pop('bag')
    params = yaml.safe_load((Path(out) / 'params.yaml').read_text())
    lines = [ln.replace(str(bag), '<BAG>') for ln in buf.getvalue().splitlines()[:-1]]
    return {'report': report, 'params': params, 'stdout': lines}


def rls_settings():
    """Return the estimator's default settings, on which the ``rls`` numbers depend."""
    return repr(RlsGains())


def main():
    """Rewrite the golden file."""
    import tempfile
    with tempfile.TemporaryDirectory() as tmp:
        golden = {'_rls_settings': rls_settings()}
        for name, (bag, extra) in make_cases(tmp).items():
            golden[name] = tune_outputs(bag, extra, Path(tmp) / f'out_{name}')
    GOLDEN.write_text(json.dumps(golden, indent=1, sort_keys=True) + '\n')
    print(f'wrote {GOLDEN}')


if __name__ == '__main__':
    main()
