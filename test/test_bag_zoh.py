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
The zero-order-hold step map of ``tune``: its shortcuts give the bits of the plain formulas.

``kernel_sum`` weighs a step over which one command is held by ``1 - a_k`` (the ``a_k`` of
``predict``) instead of ``exp(-0 / tau) - exp(-dt / tau)``; ``predict`` evaluates
``a y0 + (1 - a) p1 coup / p2 + S / p2`` in place and takes the step terms from its caller.
Both are compared, bit for bit, with the formulas evaluated piece by piece over every piece
(as the code did before), on grids with commands changing inside intervals, held over whole
ones, timeouts and gaps.
"""

import numpy as np
import pytest

from kobuki_mrac.bag import zoh


def _grid(seed, delay, timeout):
    rng = np.random.default_rng(seed)
    n = 400
    t = np.cumsum(rng.choice([0.02, 0.02, 0.02, 0.019, 0.7], n)) + 3.0
    # commands on the odometry grid (held over whole intervals) and between samples
    cmd_t = np.sort(np.concatenate([t[rng.random(n) < 0.5], rng.uniform(t[0], t[-1], 60)]))
    cmd_v, cmd_w = rng.normal(0, 0.3, len(cmd_t)), rng.normal(0, 1.0, len(cmd_t))
    return t, zoh.build_grid(t, cmd_t, cmd_v, cmd_w, delay, timeout, 0.5)


def _plain_kernel_sum(grid, c, tau):
    # as the code did before: every piece, exponents -rem and -(rem + length)
    w = np.exp(-grid.rem / tau)
    w -= np.exp(-(grid.rem + grid.length) / tau)
    w *= np.ascontiguousarray(grid.u[:, c])
    return np.bincount(grid.owner, weights=w, minlength=len(grid.k))


@pytest.mark.parametrize('seed,delay,timeout', [(0, 0.0, None), (1, 0.04, None),
                                                (2, 0.013, 0.3), (3, 0.06, 0.05)])
def test_step_map_shortcuts_give_the_bits_of_the_plain_formulas(seed, delay, timeout):
    t, grid = _grid(seed, delay, timeout)
    held = len(grid.whole)
    assert 0 < held < len(grid.k)  # both kinds of step are there
    rng = np.random.default_rng(seed + 10)
    y0 = rng.normal(0, 0.3, len(grid.k))
    coup = rng.normal(0, 0.1, len(grid.k))
    for c in (0, 1):
        for p in ((0.3, 0.01, 1.0), (0.05, -0.2, 1.7), (2.0, 0.0, 0.4)):
            tau = p[0] / p[2]
            ks = _plain_kernel_sum(grid, c, tau)
            assert zoh.kernel_sum(grid, c, tau).tobytes() == ks.tobytes()
            a = np.exp(-grid.dt / tau)
            plain = a * y0 + (1.0 - a) * p[1] * coup / p[2] + ks / p[2]
            assert zoh.predict(p, grid, c, y0, coup).tobytes() == plain.tobytes()
            terms = zoh.step_terms(grid, c, tau)
            assert zoh.predict(p, grid, c, y0, coup, terms).tobytes() == plain.tobytes()


def test_an_empty_grid_predicts_nothing():
    t = np.arange(5) * 0.02
    grid = zoh.build_grid(t, np.array([10.0]), np.array([0.1]), np.array([0.2]), 0.0, None,
                          0.5)
    assert len(grid.k) == 0
    assert zoh.kernel_sum(grid, 0, 0.3).shape == (0,)
    assert zoh.predict((0.3, 0.0, 1.0), grid, 0, np.zeros(0), np.zeros(0)).shape == (0,)
