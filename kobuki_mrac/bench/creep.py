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
Section ``creep``: the inverse of the wheel loops' creep behind the paired chain, reported.

The drop-in mode's stage (:mod:`kobuki_mrac.core.wheel_integral`) also runs behind the
kinematic controller (the compensator's ``integral.*`` in the paired mode, off by default).
This section measures it on the wheel-level scenarios the way a user would get it: the creep
identified once, on a calibration run of the nominal TurtleBot2 (the calibration's excitation,
seed 0, hard floor, no payload: :func:`kobuki_mrac.app.excitation.identify_wheel_integral`),
then every scenario run with it, events and payloads included. Per scenario: kinematic only,
kinematic only behind the inverse (``mode: kinematic`` with ``integral.*``), the MRAC, the MRAC
behind the inverse; odometry-tracking RMS over the scenario's window and the commands' total
variation over the kinematic-only command's. The same four over the robustness family
(:func:`kobuki_mrac.core.scenarios.robustness_family`: the creep identified on the nominal base
kept while the delay, the firmware's gains, the speed filter, the friction and the payload
change), where the inverse's values are wrong once the firmware's gains differ. Reported, not
judged: no target of the issues names the inverse.
"""

from kobuki_mrac.app.excitation import identify_wheel_integral
from kobuki_mrac.app.simulation import simulate_supervised
from kobuki_mrac.bench.simulation import row_metrics
from kobuki_mrac.core.scenarios import get_scenario, robustness_family
from kobuki_mrac.core.sim import SimConfig, simulate
from kobuki_mrac.core.velocity_profiles import wheel_base
from kobuki_mrac.tools.text import md_table

__all__ = ['CREEP_SCENARIOS', 'CREEP_RUNS', 'run_creep', 'creep_markdown']

#: the wheel-level scenarios of the section
CREEP_SCENARIOS = ('kobuki-eight', 'kobuki-payload', 'kobuki-circle', 'kobuki-square',
                   'kobuki-eight-fast', 'fault-stall', 'fault-lift', 'fault-battery',
                   'fault-floor', 'fault-payload')
#: key -> (label, compensator mode, with the inverse)
CREEP_RUNS = {
    'kinematic': ('kinematic only', 'kinematic', False),
    'kinematic_inverse': ('kinematic only + inverse', 'kinematic', True),
    'mrac': ('MRAC', 'mrac', False),
    'mrac_inverse': ('MRAC + inverse', 'mrac', True),
}


def _runs(sc, model, seed, duration=None):
    """Return the row metrics of :data:`CREEP_RUNS` on one scenario."""
    window = sc.window if duration is None else (min(sc.window[0], duration / 3.0), duration)
    row = {}
    for key, (_, mode, inverse) in CREEP_RUNS.items():
        cfg = SimConfig(controller=mode, seed=seed, duration=duration,
                        integral=model if inverse else None)
        trace = simulate_supervised(sc, cfg) if mode == 'mrac' else simulate(sc, cfg)
        m = row_metrics(trace, window, sc.limits)
        if not (m['finite'] and m['within_limits']):
            raise AssertionError(f'{sc.name} {key}: a non-finite or out-of-limit command')
        row[key] = {'rms': m['rms'], 'tv_v': m['tv_v'], 'tv_w': m['tv_w']}
    return row


def run_creep(scenarios=CREEP_SCENARIOS, seed=0, log=None, family=True, duration=None):
    """
    Run the section.

    Parameters
    ----------
    scenarios : sequence of str
        Wheel-level scenarios.
    seed : int
        Seed of the bases' noise.
    log : callable, optional
        One line per scenario.
    family : bool
        Also run the robustness family (``kobuki-eight`` with one property of the base changed
        at a time, and the corner).
    duration : float, optional
        Override of the family's scenario duration [s] (tests).

    Returns
    -------
    dict
        ``integral`` (the identified ``alpha``, ``tau``, ``dc_gain``), ``rows`` (one per
        scenario: ``scenario`` and, per key of :data:`CREEP_RUNS`, ``rms`` [m], ``tv_v``,
        ``tv_w``), ``family`` (the same per member, ``scenario`` its label) and ``markdown``.

    """
    fit = identify_wheel_integral(wheel_base(False, 0))
    rows, fam = [], []
    for name in scenarios:
        sc = get_scenario(name)
        if sc.plant != 'wheels':
            raise ValueError(f'{name} is not a wheel-level scenario')
        rows.append({'scenario': name, **_runs(sc, fit.model, seed)})
        if log:
            log(f'creep {name}: ' + ', '.join(
                f'{k} {rows[-1][k]["rms"] * 1e3:.2f} mm' for k in CREEP_RUNS))
    for label, sc in (robustness_family() if family else ()):
        fam.append({'scenario': label, **_runs(sc, fit.model, seed, duration)})
        if log:
            log(f'creep family {label}: ' + ', '.join(
                f'{k} {fam[-1][k]["rms"] * 1e3:.2f} mm' for k in CREEP_RUNS))
    res = {'integral': fit.summary(), 'rows': rows, 'family': fam}
    res['markdown'] = creep_markdown(res)
    return res


def creep_markdown(res):
    """
    Format the section as a Markdown table.

    Parameters
    ----------
    res : dict
        From :func:`run_creep`.

    Returns
    -------
    str
        One row per scenario: odometry RMS [mm] of each run, then the total variation of
        the commands over the kinematic-only command's (v / w) for the three others; the
        family's rows after the scenarios', their labels in italics.

    """
    keys = list(CREEP_RUNS)
    header = ['scenario'] + [f'{CREEP_RUNS[k][0]} RMS [mm]' for k in keys] + [
        f'{CREEP_RUNS[k][0]} variation v / w' for k in keys[1:]]
    out = []
    rows = [(r, f'`{r["scenario"]}`') for r in res['rows']]
    rows += [(r, f'*kobuki-eight, {r["scenario"]}*') for r in res.get('family', ())]
    for r, label in rows:
        base = r['kinematic']
        cells = [label] + [f'{r[k]["rms"] * 1e3:.2f}' for k in keys]
        for k in keys[1:]:
            cells.append(f'{r[k]["tv_v"] / base["tv_v"]:.2f} / {r[k]["tv_w"] / base["tv_w"]:.2f}'
                         if base['tv_v'] > 0.0 and base['tv_w'] > 0.0 else 'n/a')
        out.append(cells)
    return md_table(header, out)
