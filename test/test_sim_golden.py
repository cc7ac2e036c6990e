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
The offline simulator gives the golden traces to the bit (``test/data/sim_golden.json``).

A speed change of the simulator's code (the plants, the laws, the estimator, the trace rows)
must not change one bit of a trace: the file was recorded by ``test/_sim_golden.py`` from the
code before it was made faster. The comparison is exact (the SHA-256 of the trace's bytes and
every 250th row): no tolerance, the closed loop would carry any difference on. The traces use
libm (exp, log, sin, cos, tanh, sqrt) and numpy's generator; the file was recorded with glibc
2.36 on an AMD EPYC. A libm that rounds one result otherwise would fail here too: the message
gives the first stored row that differs and by how much, to tell such a last-bit difference
from a change of the code (rewrite the file on that platform only after checking the former).
"""

import json

import numpy as np
import pytest

from _sim_golden import CASES, digest, EVERY, GOLDEN, run_case  # noqa: I100

_GOLDEN = json.loads(GOLDEN.read_text())


def test_the_file_has_every_case():
    assert sorted(_GOLDEN) == sorted(name for name, _, _, _ in CASES)


@pytest.mark.parametrize('name, scenario, supervised, config', CASES,
                         ids=[c[0] for c in CASES])
def test_the_trace_is_the_golden_one_to_the_bit(name, scenario, supervised, config):
    want = _GOLDEN[name]
    data = run_case(scenario, supervised, config)
    assert list(data.shape) == want['shape']
    for k in sorted(want['rows'], key=int):
        row = np.array(want['rows'][k])
        got = data[int(k)]
        same = row.tobytes() == got.tobytes()
        assert same, (f'{name}: row {k} (every {EVERY}th) differs first, by up to '
                      f'{np.nanmax(np.abs(got - row)):.3g} in column '
                      f'{int(np.nanargmax(np.abs(got - row)))}')
    assert digest(data) == want['sha256'], f'{name}: a row between the stored ones differs'
