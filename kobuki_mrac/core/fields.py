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
Dataclass fields that document themselves: description, unit and range next to the field.

The settings a node exposes as parameters (the MRAC and RLS gains, the limits, the supervisor's
thresholds) are frozen dataclasses of the core; each of their fields is made by
:func:`documented`, so that its description, SI unit and the range a node accepts stand next
to its default. The node parameters are built from this metadata
(:func:`kobuki_mrac.nodes.parameters.dataclass_specs`): a new field gets its parameter, its
description and its range in one place, and ``test_nodes_units`` fails on a field without
them.
"""

from dataclasses import field
from typing import NamedTuple

__all__ = ['FieldDoc', 'documented', 'field_doc', 'number_pair']


class FieldDoc(NamedTuple):
    """
    The documentation of one field.

    Attributes
    ----------
    description : str
        One or two sentences, the unit in brackets (``[m/s]``; ``[-]`` dimensionless).
    unit : str or None
        The SI unit as it stands in the brackets of ``description``; None for a flag.
    lo, hi : float or None
        The range a node parameter accepts (inclusive; of every element of a tuple), or None.
    choices : tuple or None
        The values a text parameter accepts, or None.

    """

    description: str
    unit: str = None
    lo: float = None
    hi: float = None
    choices: tuple = None


def documented(default, description, unit=None, lo=None, hi=None, choices=None):
    """
    Return a dataclass field with its default and its documentation (metadata ``doc``).

    Parameters
    ----------
    default : object
        The default value (immutable: a number, a tuple, None, a bool).
    description : str
        What the field is, its unit in brackets.
    unit : str, optional
        The unit, as in the brackets of ``description``.
    lo, hi : float, optional
        The range a node parameter accepts.
    choices : tuple, optional
        The values a text parameter accepts.

    Returns
    -------
    dataclasses.Field
        The field.

    """
    if (lo is None) != (hi is None):
        raise ValueError(f'{description!r}: a range needs both ends')
    if unit is not None and f'[{unit}]' not in description:
        raise ValueError(f'{description!r}: the unit [{unit}] is not in the description')
    return field(default=default,
                 metadata={'doc': FieldDoc(description, unit, lo, hi, choices)})


def field_doc(f):
    """
    Return the documentation of a field made by :func:`documented`.

    Parameters
    ----------
    f : dataclasses.Field
        The field.

    Returns
    -------
    FieldDoc
        Its documentation.

    Raises
    ------
    ValueError
        When the field has none.

    """
    doc = f.metadata.get('doc')
    if doc is None:
        raise ValueError(f'field {f.name} has no documentation (make it with documented())')
    return doc


def number_pair(val, name):
    """
    Return a field's value as two floats (a ``(v, w)`` pair of settings).

    Parameters
    ----------
    val : sequence
        Two numbers.
    name : str
        The field, for the message.

    Returns
    -------
    tuple of float
        ``(a, b)``.

    Raises
    ------
    ValueError
        Not two values convertible to float.

    """
    try:
        a, b = (float(x) for x in val)
    except (TypeError, ValueError):
        raise ValueError(f'{name} needs two numbers, got {val!r}') from None
    return a, b
