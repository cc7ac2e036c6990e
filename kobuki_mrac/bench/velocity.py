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

from kobuki_mrac.app.excitation import identify_wheel_integral
from kobuki_mrac.core.velocity_profiles import (bench_section, benchmark, CALIBRATED_MODE,
                                                wheel_base)

__all__ = ['run_velocity']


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
        :func:`kobuki_mrac.core.velocity_profiles.bench_section`, and ``integral``: the
        identified creep (``alpha``, ``tau``, ``dc_gain`` per channel).

    """
    fit = identify_wheel_integral(wheel_base(False, 0))
    if log:
        log(f'creep identified on a calibration run: alpha {fit.model.alpha}, '
            f'tau {fit.model.tau} s, DC gain {fit.dc_gain}')
    res = bench_section(benchmark(mode=CALIBRATED_MODE, integral=fit.model))
    res['integral'] = {'alpha': list(fit.model.alpha), 'tau': list(fit.model.tau),
                       'dc_gain': list(fit.dc_gain)}
    if log:
        for t in res['targets']:
            log(f'{t["target"]}: {t["value"]} {t["status"]}')
    return res
