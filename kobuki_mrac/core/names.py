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

"""The lookup of a preset, scenario or parameter set in its table by name."""

__all__ = ['lookup']


def lookup(table, name, what):
    """
    Return ``table[name]``; an unknown name is a ValueError that lists the known ones.

    Parameters
    ----------
    table : dict
        The entries by name, in the order the error lists them.
    name : str
        The name asked for.
    what : str
        What an entry is, for the error (``'floor'``, ``'PID preset'``).

    Returns
    -------
    object
        The entry.

    Raises
    ------
    ValueError
        ``unknown <what> '<name>'; known: <the names of table>``.

    """
    if name not in table:
        raise ValueError(f'unknown {what} {name!r}; known: {", ".join(table)}')
    return table[name]
