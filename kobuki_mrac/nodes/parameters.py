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
The parameter framework of the nodes: declaration, validation as a whole, descriptors.

Each node says what its parameters are (a list of :class:`Spec`, :mod:`kobuki_mrac.nodes.params`)
and what to do with a validated configuration; this module does the rest:

1. :class:`ParameterSet` declares the parameters and registers
   ``add_on_set_parameters_callback`` (validation: the proposed values, merged with the current
   ones, must build a valid core configuration; otherwise the whole batch is rejected with the
   core's reason and nothing changes) and ``add_post_set_parameters_callback`` (application:
   the node's ``apply(names)``).
2. rclpy itself rejects changes of ``read_only`` parameters, type changes and values outside a
   descriptor's ``FloatingPointRange``/``IntegerRange``, each with a reason.
3. What a descriptor cannot express, :class:`ParameterSet` checks and the descriptor's
   ``additional_constraints`` states: the allowed values of a string (``choices``) and the length
   and element range of an array (ROS ranges apply to scalars only).
4. :func:`dataclass_specs` makes the parameters of a core dataclass whose fields document
   themselves (:func:`kobuki_mrac.core.fields.documented`: description, unit, range), so that a
   new field of the gains is a new parameter with its description and range.
"""

import dataclasses
from typing import NamedTuple

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.exceptions import (InvalidParameterException, InvalidParameterTypeException,
                              InvalidParameterValueException)

from kobuki_mrac.core.fields import field_doc

__all__ = ['Spec', 'ParameterSet', 'dataclass_specs', 'PARAMETER_ERRORS', 'undeclared']

#: what building a node raises on a parameter value it refuses (a params file's, an override's):
#: ValueError from :meth:`ParameterSet.activate` and the builders of :mod:`.params`, rclpy's own
#: on a type or a descriptor's range
PARAMETER_ERRORS = (ValueError, InvalidParameterException, InvalidParameterTypeException,
                    InvalidParameterValueException)


class Spec(NamedTuple):
    """
    One parameter: name, default (its type fixes the ROS type), description with units, flags.

    ``lo``/``hi`` give a descriptor range (inclusive) of a scalar, or the range of every element
    of an array (checked by :class:`ParameterSet`, stated in ``additional_constraints``), whose
    number of elements is ``length`` (default: that of the default value; -1: any number >= 1);
    ``choices`` a set of allowed values (checked by :class:`ParameterSet`).
    """

    name: str
    default: object
    description: str
    read_only: bool = False
    lo: float = None
    hi: float = None
    choices: tuple = None
    length: int = None


def _is_array(spec):
    return isinstance(spec.default, (list, tuple))


def _array_length(spec):
    """Return the number of elements of an array parameter (None: any number >= 1)."""
    if spec.length == -1:
        return None
    return spec.length if spec.length is not None else len(spec.default)


def _constraints(spec):
    if spec.choices:
        return f'one of: {", ".join(repr(c) for c in spec.choices)}'
    if _is_array(spec) and not (spec.default and isinstance(spec.default[0], str)):
        n = _array_length(spec)
        text = f'{n} values' if n is not None else 'one or more values'
        if spec.lo is not None:
            text += f', each in [{spec.lo:g}, {spec.hi:g}]'
        return text
    return ''


def _descriptor(spec):
    desc = spec.description
    if spec.choices:
        desc = f'{desc} One of: {", ".join(str(c) for c in spec.choices)}.'
    d = ParameterDescriptor(description=desc, read_only=spec.read_only,
                            additional_constraints=_constraints(spec))
    if (spec.lo is not None or spec.hi is not None) and not _is_array(spec):
        if isinstance(spec.default, bool):
            raise ValueError(f'{spec.name}: no range on a bool')
        if isinstance(spec.default, int):
            d.integer_range = [IntegerRange(from_value=int(spec.lo), to_value=int(spec.hi),
                                            step=1)]
        else:
            d.floating_point_range = [FloatingPointRange(from_value=float(spec.lo),
                                                         to_value=float(spec.hi), step=0.0)]
    return d


def _plain(value):
    """Return a parameter value as plain Python (arrays as lists)."""
    if isinstance(value, (str, bool, int, float)):
        return value
    return list(value)


class ParameterSet:
    """
    The declared parameters of a node, validated as a whole on every change.

    Parameters
    ----------
    node : rclpy.node.Node
        The node.
    check : callable
        ``check(values)`` raises ``ValueError`` (with the reason) when the merged values do not
        make a valid configuration.
    apply : callable
        ``apply(names)`` after a successful change of the parameters ``names``.

    """

    def __init__(self, node, check, apply):
        self._node = node
        self._check = check
        self._apply = apply
        self._specs = {}
        self.values = {}
        self._active = False

    def declare(self, specs):
        """
        Declare parameters (before :meth:`activate`).

        Returns
        -------
        dict
            Their values (overrides applied).

        """
        out = {}
        for spec in specs:
            default = spec.default
            if isinstance(default, tuple):
                default = list(default)
            if isinstance(default, list):
                if not default:
                    raise ValueError(f'{spec.name}: an array parameter needs a non-empty '
                                     'default (its element type)')
                if not isinstance(default[0], str):
                    default = [float(x) for x in default]
            p = self._node.declare_parameter(spec.name, default, _descriptor(spec))
            if p.value is None:  # an empty list in a params file: no type, no value
                raise ValueError(f'{spec.name}: no value (an empty list?)')
            self._specs[spec.name] = spec
            self.values[spec.name] = out[spec.name] = _plain(p.value)
        return out

    def activate(self):
        """
        Validate the declared values and register the callbacks.

        Raises
        ------
        ValueError
            When the initial values are invalid (the node cannot start).

        """
        for name, value in self.values.items():
            reason = self._value_error(name, value)
            if reason:
                raise ValueError(reason)
        self._check(dict(self.values))
        self._node.add_on_set_parameters_callback(self._on_set)
        self._node.add_post_set_parameters_callback(self._post_set)
        self._active = True

    def _value_error(self, name, value):
        spec = self._specs[name]
        if spec.choices is not None and value not in spec.choices:
            return (f'{name} = {value!r} is not one of '
                    f'{", ".join(repr(c) for c in spec.choices)}')
        if _is_array(spec) and not (spec.default and isinstance(spec.default[0], str)):
            n = _array_length(spec)
            if (n is not None and len(value) != n) or not value:
                return f'{name} needs {n or "one or more"} values, got {len(value)}'
            if spec.lo is not None:
                bad = [x for x in value if not spec.lo <= x <= spec.hi]
                if bad:
                    return (f'{name}: every value must be in [{spec.lo:g}, {spec.hi:g}], got '
                            f'{bad[0]!r}')
        return None

    def describe(self, names):
        """
        Return ``name = value`` of each of ``names``, sorted (the change a node logs).

        Parameters
        ----------
        names : iterable of str
            Declared parameter names.

        Returns
        -------
        str
            E.g. ``laps = 2, start_delay = 1.0``.

        """
        return ', '.join(f'{n} = {self.values[n]!r}' for n in sorted(names))

    def _on_set(self, params):
        proposed = dict(self.values)
        for p in params:
            if p.name not in self._specs:
                continue
            value = _plain(p.value)
            reason = self._value_error(p.name, value)
            if reason:
                return SetParametersResult(successful=False, reason=reason)
            proposed[p.name] = value
        try:
            self._check(proposed)
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _post_set(self, params):
        names = []
        for p in params:
            if p.name in self._specs:
                self.values[p.name] = _plain(p.value)
                names.append(p.name)
        if names:
            self._apply(names)


def dataclass_specs(prefix, instance, read_only=False, values=None):
    """
    Return the parameters ``<prefix>.<field>`` of a dataclass whose fields are documented.

    Parameters
    ----------
    prefix : str
        The namespace (``mrac``, ``rls``, ``limits``...).
    instance : object
        The dataclass instance whose values are the defaults.
    read_only : bool or collection of str
        Declare them read-only (all, or the fields named).
    values : dict, optional
        Field name -> the parameter's default where it is not the field's value (a sentinel
        for None, say).

    Returns
    -------
    list of Spec
        One per field, in field order: description and range from the field's metadata, a
        tuple as a list of floats.

    Raises
    ------
    ValueError
        When a field has no documentation.

    """
    specs = []
    for f in dataclasses.fields(instance):
        doc = field_doc(f)
        val = (values or {}).get(f.name, getattr(instance, f.name))
        if isinstance(val, tuple):
            val = [float(x) for x in val]
        ro = read_only if isinstance(read_only, bool) else f.name in read_only
        specs.append(Spec(f'{prefix}.{f.name}', val, doc.description, read_only=ro,
                          lo=doc.lo, hi=doc.hi, choices=doc.choices))
    return specs


def undeclared(node, names):
    """
    Return the names a node does not declare (rclpy ignores an override of such a name).

    Parameters
    ----------
    node : rclpy.node.Node
        A node after its construction.
    names : iterable of str
        Parameter names given to it (a params file's, overrides).

    Returns
    -------
    list of str
        Sorted; a typo such as ``mrac.gama`` would otherwise go unnoticed.

    """
    return sorted(n for n in names if not node.has_parameter(n))
