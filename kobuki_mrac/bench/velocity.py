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

from kobuki_mrac.core.velocity_profiles import bench_section

__all__ = ['run_velocity']


def run_velocity(log=None):
    """
    Run the velocity-tracking benchmark (:func:`kobuki_mrac.core.velocity_profiles.benchmark`).

    Parameters
    ----------
    log : callable, optional
        Progress messages: one line per target.

    Returns
    -------
    dict
        ``targets``, ``results`` and ``markdown`` of
        :func:`kobuki_mrac.core.velocity_profiles.bench_section`.

    """
    res = bench_section()
    if log:
        for t in res['targets']:
            log(f'{t["target"]}: {t["value"]} {t["status"]}')
    return res
