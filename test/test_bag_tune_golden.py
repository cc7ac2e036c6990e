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
faster and restructured; strings must agree exactly, numbers to :data:`REL_TOL` relative
(:data:`ABS_TOL` absolute), the printed lines in their text exactly and in their numbers to the
same tolerance or one unit of the last printed digit. The identification's least squares run
through LAPACK, whose kernels differ by CPU: the file was recorded on an Intel Xeon, and an AMD
EPYC reproduces it to 1.3e-5 relative at worst (the ill-conditioned coupling estimates, about
-6e-4 and -4e-9, and the 6-digit params), most numbers to 1e-9. 1e-4 keeps a margin of 8 over
that and still fails any real change of the algorithm (a 2x regression is a relative change
of 1).
"""

import copy
import json
import math
import re

import pytest

from _bags import needs_bags  # noqa: I100
from _tune_golden import GOLDEN, make_cases, rls_settings, tune_outputs  # noqa: I100

#: relative and absolute tolerance of every number (module docstring)
REL_TOL = 1e-4
ABS_TOL = 1e-12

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
    """List where two JSON values differ (numbers to REL_TOL relative)."""
    if isinstance(a, dict) and isinstance(b, dict):
        if set(a) != set(b):
            return [f'{where}: keys {sorted(set(a) ^ set(b))}']
        return [d for k in a for d in _diff(a[k], b[k], f'{where}.{k}')]
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f'{where}: length {len(a)} != {len(b)}']
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in _diff(x, y, f'{where}[{i}]')]
    if isinstance(a, str) and isinstance(b, str):
        return [] if a == b or _same_printed(a, b) else [f'{where}: {a!r} != {b!r}']
    if isinstance(a, bool) or isinstance(b, bool) or not (
            isinstance(a, (int, float)) and isinstance(b, (int, float))):
        return [] if a == b else [f'{where}: {a!r} != {b!r}']
    if math.isclose(a, b, rel_tol=REL_TOL, abs_tol=ABS_TOL):
        return []
    return [f'{where}: {a!r} != {b!r}']


_NUMBER = re.compile(r'([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)')


def _same_printed(a, b):
    """
    Tell whether two printed lines agree: the text exactly, each number to REL_TOL.

    A number printed with a few significant digits may also differ by one unit of its last
    digit (the same value on either side of a rounding boundary).
    """
    ta, tb = _NUMBER.split(a), _NUMBER.split(b)
    if len(ta) != len(tb):
        return False
    for i, (x, y) in enumerate(zip(ta, tb)):
        if i % 2 == 0 or x == y:
            if x != y:
                return False
            continue
        mant, _, exp = x.lower().partition('e')
        if '.' not in mant:
            return False  # integers (counts, delays) exactly
        unit = 10.0 ** (int(exp or 0) - len(mant.split('.')[1]))
        if not math.isclose(float(x), float(y), rel_tol=REL_TOL, abs_tol=1.01 * unit):
            return False
    return True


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


def test_printed_line_comparison_is_strict_outside_rounding():
    # one unit of the last digit (a rounding boundary) passes; text, integers and real
    # changes of a number do not
    assert _same_printed('theta: 0.23434, -0.00062852', 'theta: 0.23434, -0.00062853')
    assert _same_printed('x 1.2e-05', 'x 1.3e-05')
    assert not _same_printed('theta: 0.23434, -0.00062852', 'theta: 0.23434, -0.00062952')
    assert not _same_printed('theta: 0.23434', 'theta: 0.46868')
    assert not _same_printed('x 1.2e-05', 'x 1.4e-05')
    assert not _same_printed('delay 1', 'delay 2')
    assert not _same_printed('R2 v 0.95', 'R^2 v 0.95')
    assert not _same_printed('a 1.0', 'a 1.0 b')
