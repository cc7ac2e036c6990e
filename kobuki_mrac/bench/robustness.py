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

"""Section ``robustness``: the MRAC against kinematic only over the wheel-plant family."""

from kobuki_mrac.bench.simulation import row_metrics, simulate_controller
from kobuki_mrac.bench.targets import TARGETS
from kobuki_mrac.core.scenarios import robustness_family

__all__ = ['run_robustness']


def run_robustness(seed=0, log=None, duration=None):
    """
    Run the MRAC and the kinematic-only loop over :func:`robustness_family`.

    Parameters
    ----------
    seed : int
        Seed of the sensing noise.
    log : callable, optional
        Progress messages.
    duration : float, optional
        Override of the scenario duration [s] (tests).

    Returns
    -------
    list of dict
        Per member: ``member``, ``kinematic``, ``mrac`` and ``l1`` row metrics (odometry RMS,
        command variation, ...), ``tv_ratio`` (v, w: MRAC over kinematic), ``ok`` (no chatter:
        both ratios <= ``TARGETS['tv_ratio']`` of :mod:`kobuki_mrac.bench.targets`, and RMS <=
        kinematic); ``l1_tv_ratio`` and ``l1_ok`` the same for the L1 mode (reported, not
        judged: the MRAC is the default).

    """
    out = []
    for label, sc in robustness_family():
        window = sc.window if duration is None else (min(sc.window[0], duration / 3.0),
                                                     duration)
        kin = row_metrics(simulate_controller(sc, 'kinematic', seed, duration), window,
                          sc.limits)
        row = {'member': label, 'kinematic': kin}
        for key in ('mrac', 'l1'):
            m = row_metrics(simulate_controller(sc, key, seed, duration), window, sc.limits)
            ratio = (m['tv_v'] / max(kin['tv_v'], 1e-9), m['tv_w'] / max(kin['tv_w'], 1e-9))
            ok = m['rms'] <= kin['rms'] and max(ratio) <= TARGETS['tv_ratio'] \
                and m['finite'] and m['within_limits']
            pre = '' if key == 'mrac' else 'l1_'
            row.update({key: m, f'{pre}tv_ratio': list(ratio), f'{pre}ok': bool(ok)})
        out.append(row)
        ours, ratio = row['mrac'], row['tv_ratio']
        if log:
            log(f'robustness {label}: MRAC {ours["rms"] * 1e3:.2f} mm vs kinematic '
                f'{kin["rms"] * 1e3:.2f} mm, command variation {ratio[0]:.2f} x / '
                f'{ratio[1]:.2f} x, fallbacks {ours["fallbacks"]}')
    return out
