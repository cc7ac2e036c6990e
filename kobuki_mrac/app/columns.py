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
A log of stamped rows of floats whose resident size stays bounded: the trace recorder's store.

:class:`ColumnLog` keeps the newest rows in two compact buffers (``array('q')`` for the stamps,
``array('d')`` for the values) and moves every full block of ``block_rows`` rows to a temporary
file (unlinked at once, so nothing is left behind), which the operating system's page cache
holds, not the process. :meth:`ColumnLog.arrays` reads everything back as numpy arrays, in the
order the rows were appended; the values are the float64 they were given, bit for bit.
"""

from array import array
import tempfile

import numpy as np

__all__ = ['ColumnLog']


class ColumnLog:
    """
    Rows of ``width`` floats, each with an integer stamp, appended in order.

    Parameters
    ----------
    width : int
        Values per row (> 0).
    block_rows : int
        Rows kept in memory before they are written to the temporary file (> 0).

    """

    def __init__(self, width, block_rows=1024):
        if int(width) < 1 or int(block_rows) < 1:
            raise ValueError(f'width and block_rows must be >= 1, got {width}, {block_rows}')
        self.width = int(width)
        self.block_rows = int(block_rows)
        self._stamps = array('q')
        self._values = array('d')
        self._file = None
        self._blocks = 0

    def __len__(self):
        """Return the number of rows."""
        return self._blocks * self.block_rows + len(self._stamps)

    def append(self, stamp_ns, values):
        """
        Append one row.

        Parameters
        ----------
        stamp_ns : int
            Its stamp [ns].
        values : sequence of float
            Exactly ``width`` values.

        Raises
        ------
        ValueError
            ``values`` does not have ``width`` elements (nothing is appended).

        """
        if len(values) != self.width:
            raise ValueError(f'a row of {self.width} values expected, got {len(values)}')
        stamps = self._stamps
        stamps.append(stamp_ns)
        self._values.extend(values)
        if len(stamps) == self.block_rows:
            if self._file is None:
                self._file = tempfile.TemporaryFile(prefix='kobuki_mrac_columns.')
            self._stamps.tofile(self._file)
            self._values.tofile(self._file)
            self._blocks += 1
            self._stamps = array('q')
            self._values = array('d')

    def arrays(self):
        """
        Return every row appended so far.

        Returns
        -------
        tuple of numpy.ndarray
            ``(stamps, values)``: int64 of shape ``(n,)`` and float64 of shape
            ``(n, width)``, in the order appended.

        """
        tail_s = np.frombuffer(self._stamps, dtype=np.int64)
        tail_v = np.frombuffer(self._values, dtype=np.float64).reshape(-1, self.width)
        if not self._blocks:
            return tail_s.copy(), tail_v.copy()
        self._file.flush()
        self._file.seek(0)
        block = np.dtype([('stamps', '=i8', (self.block_rows,)),
                          ('values', '=f8', (self.block_rows, self.width))])
        blocks = np.fromfile(self._file, dtype=block, count=self._blocks)
        self._file.seek(0, 2)
        return (np.concatenate([blocks['stamps'].reshape(-1), tail_s]),
                np.concatenate([blocks['values'].reshape(-1, self.width), tail_v]))

    def close(self):
        """Delete the temporary file; the log is empty afterwards."""
        if self._file is not None:
            self._file.close()
            self._file = None
        self._blocks = 0
        self._stamps = array('q')
        self._values = array('d')
