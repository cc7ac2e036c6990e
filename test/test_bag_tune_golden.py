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
``kobuki_mrac tune`` gives the golden outputs (theta, delay, R^2, every report number).

The golden file was recorded by ``test/_tune_golden.py`` before the bag tools were made
faster and restructured; numbers must agree to 1e-12 (relative, 1e-15 absolute), strings and
the printed lines exactly.
"""

import copy
import json
import math

import pytest

from _bags import needs_bags  # noqa: I100
from _tune_golden import GOLDEN, make_cases, rls_settings, tune_outputs  # noqa: I100

_GOLDEN = json.loads(GOLDEN.read_text())
_RLS_SETTINGS = _GOLDEN.pop('_rls_settings')
_RECORDED = ('turtlebot3', 'epuck', 'raspimouse')


def _compare(got, want):
    """Differences; without the estimator's numbers when its settings changed."""
    if rls_settings() != _RLS_SETTINGS:
        for out in (got, want):
            out['report'].pop('rls')
            out['stdout'] = [ln for ln in out['stdout'] if not ln.startswith('RLS final')]
    return _diff(got, want)


def _diff(a, b, where=''):
    """List where two JSON values differ (numbers to 1e-12 relative)."""
    if isinstance(a, dict) and isinstance(b, dict):
        if set(a) != set(b):
            return [f'{where}: keys {sorted(set(a) ^ set(b))}']
        return [d for k in a for d in _diff(a[k], b[k], f'{where}.{k}')]
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f'{where}: length {len(a)} != {len(b)}']
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in _diff(x, y, f'{where}[{i}]')]
    if isinstance(a, bool) or isinstance(b, bool) or not (
            isinstance(a, (int, float)) and isinstance(b, (int, float))):
        return [] if a == b else [f'{where}: {a!r} != {b!r}']
    if math.isclose(a, b, rel_tol=1e-12, abs_tol=1e-15):
        return []
    return [f'{where}: {a!r} != {b!r}']


@pytest.fixture(scope='module')
def cases(tmp_path_factory):
    return make_cases(tmp_path_factory.mktemp('golden_bags'))


@pytest.mark.parametrize('name', [n for n in _GOLDEN if n not in _RECORDED])
def test_generated_bag_matches_golden(name, cases, tmp_path):
    bag, extra = cases[name]
    got = tune_outputs(bag, extra, tmp_path / 'out')
    assert _compare(got, copy.deepcopy(_GOLDEN[name])) == []


@needs_bags
@pytest.mark.parametrize('name', _RECORDED)
def test_recorded_bag_matches_golden(name, cases, tmp_path):
    bag, extra = cases[name]
    got = tune_outputs(bag, extra, tmp_path / 'out')
    assert _compare(got, copy.deepcopy(_GOLDEN[name])) == []


def test_golden_rls_settings_are_current():
    """The estimator's defaults changed: rewrite the golden file (python test/_tune_golden.py)."""
    assert rls_settings() == _RLS_SETTINGS
