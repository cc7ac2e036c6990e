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
Reading and tuning a long bag stream it: the messages are never all held (tracemalloc).

Holding the deserialized messages takes about 4 times the bag's size (measured: 3.9 on a
written bag); holding the raw messages, the bag's size. Measured on the 5-minute 50 Hz bag
here (12.5 MB): ``read_series`` peaks at 0.52 of the bag's size (the code that kept a Python
tuple per message: 0.98) and ``tune --no-plots`` at 0.84 (numpy arrays over the samples,
and a few MB of fixed buffers). The bounds are 0.75 and 1.0 of the bag's size: a 2x
regression of either fails, and so would holding the messages.
"""

import contextlib
import io
import tracemalloc

import numpy as np
import pytest

from kobuki_mrac.bag import read_series
from kobuki_mrac.bag import write_series_bag
from kobuki_mrac.bag.tune import main as tune_main


@pytest.fixture(scope='module')
def long_bag(tmp_path_factory):
    n = 15000  # 5 minutes at 50 Hz, odometry and commands
    t = np.arange(n) * 0.02
    s, c = np.sin(0.7 * t), np.cos(1.3 * t)
    bag = write_series_bag(tmp_path_factory.mktemp('long') / 'bag', t, s, c, 0.01 * t, 0.3 * s,
                           0.5 * c, 0.3 * s, 0.5 * c)
    size = sum(f.stat().st_size for f in bag.rglob('*') if f.is_file())
    return bag, size


def _peak(func):
    tracemalloc.start()
    try:
        func()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_read_series_streams(long_bag):
    bag, size = long_bag
    peak = _peak(lambda: read_series(bag))
    assert peak < 0.75 * size, (peak, size)


def test_tune_streams(long_bag, tmp_path):
    bag, size = long_bag

    def tune():
        with contextlib.redirect_stdout(io.StringIO()):
            assert tune_main([str(bag), '--out', str(tmp_path / 'out'), '--no-plots']) == 0
    peak = _peak(tune)
    assert peak < 1.0 * size, (peak, size)
