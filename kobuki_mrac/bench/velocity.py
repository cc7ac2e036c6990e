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

"""Section ``velocity``: velocity tracking of the drop-in mode, as bench targets."""

from kobuki_mrac.app.calibration import creep_refusal
from kobuki_mrac.app.excitation import identify_wheel_integral
from kobuki_mrac.core.velocity_profiles import (bench_section, benchmark, CALIBRATED_MODE,
                                                wheel_base)
from kobuki_mrac.core.wheels import pid_preset, WheelPlant
from kobuki_mrac.tools.text import md_table

__all__ = ['run_velocity', 'run_mismatch', 'MISMATCHED_LOOPS', 'MISMATCH_PROFILES']

#: wheel loops unlike the nominal one (members of the robustness family): label -> plant
MISMATCHED_LOOPS = {
    'PID gains x0.5': lambda: WheelPlant().scaled(pid_gains=0.5),
    'PID gains x1.5': lambda: WheelPlant().scaled(pid_gains=1.5),
    'integral-dominant PID': lambda: WheelPlant().replace(pid=pid_preset('integral')),
}
#: the profiles run on them (no payload)
MISMATCH_PROFILES = ('nav2-ramps', 'stop-and-go', 'rotate-in-place')


def run_velocity(log=None):
    """
    Run the velocity-tracking benchmark (:func:`kobuki_mrac.core.velocity_profiles.benchmark`).

    ``config/nav2.yaml`` with the overlay ``kobuki_mrac calibrate`` writes (``dropin.yaml``): the
    inverse of the wheel loops' creep, identified first on a calibration run of its own on the
    wheel-level base (seed 0, no payload: a robot is calibrated once, then loaded), never on
    the profiles; ``config/nav2.yaml`` alone (the MRAC) beside it.

    Parameters
    ----------
    log : callable, optional
        Progress messages: one line per target.

    Returns
    -------
    dict
        ``targets``, ``results`` and ``markdown`` of
        :func:`kobuki_mrac.core.velocity_profiles.bench_section`, ``integral``: the
        identified creep (``alpha``, ``tau``, ``dc_gain`` per channel), and ``mismatch``
        (:func:`run_mismatch`).

    """
    fit = identify_wheel_integral(wheel_base(False, 0))
    if log:
        log(f'creep identified on a calibration run: alpha {fit.model.alpha}, '
            f'tau {fit.model.tau} s, DC gain {fit.dc_gain}')
    res = bench_section(benchmark(mode=CALIBRATED_MODE, integral=fit.model))
    res['integral'] = fit.summary()
    res['mismatch'] = run_mismatch(fit, log)
    if log:
        for t in res['targets']:
            log(f'{t["target"]}: {t["value"]} {t["status"]}')
    return res


def _ratios(results):
    """Return ``{profile: (v, w)}`` of the compensator / pass-through ratios."""
    return {r.profile: [round(x, 4) for x in r.ratio] for r in results}


def run_mismatch(nominal, log=None):
    """
    Run the nominal base's creep on wheel loops unlike it, and each loop's own calibration.

    What the shipped values would do on a robot whose firmware gains differ from the model's,
    against calibrating that robot: on each of :data:`MISMATCHED_LOOPS`, the profiles of
    :data:`MISMATCH_PROFILES` behind the inverse of ``nominal``, then behind the inverse of the
    loop's own fit (a calibration run on it, judged by
    :func:`kobuki_mrac.app.calibration.creep_refusal` without the time-scale check, which needs
    the identification; a refused fit leaves ``config/nav2.yaml``'s MRAC).

    Parameters
    ----------
    nominal : kobuki_mrac.core.wheel_integral.WheelIntegralFit
        The nominal base's fit.
    log : callable, optional
        One line per loop.

    Returns
    -------
    dict
        ``rows``: per loop ``loop``, ``nominal`` and ``own`` ratios per profile (``own`` None
        when refused), ``own_fit`` (its summary) and ``own_refused`` (the reason or None);
        ``markdown``.

    """
    rows = []
    for label, make in MISMATCHED_LOOPS.items():
        plant = make()
        own = identify_wheel_integral(wheel_base(False, 0, plant))
        why = creep_refusal(own)
        run = {'loop': label, 'own_fit': own.summary(), 'own_refused': why}
        for key, model in (('nominal', nominal.model), ('own', own.model)):
            run[key] = None if (key == 'own' and why) else _ratios(benchmark(
                names=MISMATCH_PROFILES, payloads=(False,), mode=CALIBRATED_MODE,
                integral=model, wheel_plant=plant))
        rows.append(run)
        if log:
            log(f'velocity, nominal creep on {label}: {run["nominal"]}; own fit: '
                f'{run["own"] if run["own"] else why}')
    header = ['wheel loop', 'own fit alpha / tau [s]'] + [
        f'{which} {p} v / w' for which in ('nominal creep:', 'own creep:')
        for p in MISMATCH_PROFILES]
    out = []
    for r in rows:
        f = r['own_fit']
        cells = [r['loop'], f'{f["alpha"][0]:.3f}, {f["alpha"][1]:.3f} / {f["tau"][0]:.2f}, '
                 f'{f["tau"][1]:.2f}']
        for key in ('nominal', 'own'):
            for p in MISMATCH_PROFILES:
                cells.append('refused' if r[key] is None
                             else f'{r[key][p][0]:.2f} / {r[key][p][1]:.2f}')
        out.append(cells)
    return {'rows': rows, 'markdown': md_table(header, out)}
