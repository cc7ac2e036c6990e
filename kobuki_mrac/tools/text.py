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

"""Number formatting and Markdown tables: the report and printed lines of every tool."""

import math

__all__ = ['mm', 'fmt', 'fmt_value', 'md_table']


def mm(x, digits=3, unit=''):
    """Format a length [m] in millimetres, then ``unit`` (``n/a`` when missing or not finite)."""
    return 'n/a' if x is None or not math.isfinite(x) else f'{x * 1e3:.{digits}f}{unit}'


def fmt(x, digits=3):
    """Format a number with ``digits`` decimals (``n/a`` when missing or not finite)."""
    return 'n/a' if x is None or not math.isfinite(x) else f'{x:.{digits}f}'


def fmt_value(v):
    """Format a measured value of the targets table (a float to four digits)."""
    if isinstance(v, float):
        return f'{v:.4g}'
    return str(v)


def md_table(header, rows):
    """Return a Markdown table of ``header`` and ``rows``."""
    lines = ['| ' + ' | '.join(header) + ' |', '|' + '---|' * len(header)]
    lines += ['| ' + ' | '.join(str(c) for c in r) + ' |' for r in rows]
    return '\n'.join(lines) + '\n'
