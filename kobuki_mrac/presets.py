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
Scenarios as explicit node parameters, and what a ROS parameter file sets (ROS-free).

The nodes take explicit parameters only (``tangent.*``, ``dfl.*``, ``mrac.*``, ``rls.*``,
``input.*``, ``limits.*`` and a few plain ones); a scenario is a tool concept. The tools
(``bringup``, the chain of :mod:`kobuki_mrac.nodes.chain`, ``bench``) turn a scenario into the
parameters of each node with :func:`scenario_parameters`, and a preset is a YAML file under
``config/`` that states every value in force.

:func:`file_parameters` reads what a ROS parameter file sets for one node (by the node-name
keys rcl matches: ``/**``, ``name``, ``/name``, ``/ns/name``, ``/**/name``, ``*`` wildcards),
flattened to the dotted parameter names, so that ``bringup`` can let the file beat its own
defaults (rclpy's ``parameter_overrides`` would otherwise beat the file).
"""

import dataclasses
import inspect
import re

from kobuki_mrac.app.supervisor import SupervisorParams
from kobuki_mrac.core.base import StepDisturbance, ThetaChange
from kobuki_mrac.core.model import KobukiLimits
from kobuki_mrac.core.mrac import MracGains
from kobuki_mrac.core.rls import RlsGains
from kobuki_mrac.core.trajectory import Circle, Lemniscate, Line, RoundedSquare
from kobuki_mrac.core.wheels import (floor, Payload, pid_preset, PID_PRESETS, PlantChange,
                                     WheelPlant)

__all__ = ['DEFAULT_SCENARIO', 'NODE_NAMES', 'TRAJECTORY_CLASSES', 'trajectory_kind',
           'shape_fields', 'trajectory_parameters', 'limits_parameters', 'effects_parameters',
           'scenario_parameters', 'flatten', 'file_parameters', 'unmatched_keys',
           'DRIVER_COMMAND_TIMEOUT',
           'wheel_plant_parameters', 'build_wheel_plant', 'gains_parameters',
           'gains_from_parameters', 'section_from_parameters']

#: the scenario the tools run by default
DEFAULT_SCENARIO = 'kobuki-eight'
#: the node names of the package (the keys of a parameter file)
NODE_NAMES = ('trajectory_generator', 'kinematic_controller', 'mrac_compensator', 'fake_kobuki')
#: kobuki_node's command timeout [s]: the driver stops the base this long after the last command
DRIVER_COMMAND_TIMEOUT = 0.6
TRAJECTORY_CLASSES = {'circle': Circle, 'lemniscate': Lemniscate,
                      'rounded_square': RoundedSquare, 'line': Line}
#: limits that are optional in the core (None): 0 in a parameter
_OPTIONAL_LIMITS = ('a_max', 'a_min', 'alpha_max', 'alpha_min')


def trajectory_kind(traj):
    """Return the type name of a core trajectory object."""
    for kind, cls in TRAJECTORY_CLASSES.items():
        if type(traj) is cls:
            return kind
    raise ValueError(f'unknown trajectory object {traj!r}')


def shape_fields(kind):
    """Return ``[(name, default), ...]`` of the shape of a trajectory type."""
    if kind not in TRAJECTORY_CLASSES:
        raise ValueError(f'unknown trajectory type {kind!r}; known: '
                         f'{", ".join(TRAJECTORY_CLASSES)}')
    sig = inspect.signature(TRAJECTORY_CLASSES[kind])
    return [(n, p.default) for n, p in sig.parameters.items()]


def trajectory_parameters(traj):
    """Return ``trajectory`` and ``<type>.<field>`` of a trajectory object."""
    kind = trajectory_kind(traj)
    out = {'trajectory': kind}
    for name, _ in shape_fields(kind):
        out[f'{kind}.{name}'] = float(getattr(traj, name))
    return out


def limits_parameters(lim):
    """Return the ``limits.*`` parameters of a :class:`KobukiLimits` (0: no such limit)."""
    out = {}
    for f in dataclasses.fields(KobukiLimits):
        val = getattr(lim, f.name)
        out[f'limits.{f.name}'] = 0.0 if val is None else float(val)
    return out


def effects_parameters(e):
    """
    Return the fake base's effect parameters of a :class:`BaseEffects`.

    A ``command_timeout`` of None (the core's ideal base) becomes kobuki_node's 0.6 s: the fake
    base stands for the driver, which always has one.
    """
    timeout = e.command_timeout if e.command_timeout is not None else DRIVER_COMMAND_TIMEOUT
    return {'command_encoding': bool(e.command_encoding),
            'accel_limiter': bool(e.accel_limiter), 'command_timeout': float(timeout),
            'command_delay': int(e.command_delay), 'encoders': bool(e.encoders),
            'gyro': bool(e.gyro), 'gyro_noise': float(e.gyro_noise),
            'gyro_bias': float(e.gyro_bias),
            'velocity_noise': [float(x) for x in e.velocity_noise]}


def _payload_list(p):
    return [float(p.mass), float(p.x), float(p.y)]


def build_wheel_plant(values):
    """
    Build the fake base's wheel plant and its payload change from its ``wheels.*`` parameters.

    Parameters
    ----------
    values : dict
        ``wheels.battery_voltage``, ``wheels.floor``, ``wheels.pid``, ``wheels.pid_gains``,
        ``wheels.pid_rate``, ``wheels.speed_filter``, ``wheels.payload`` (mass, x, y) and
        ``wheels.payload_change.time`` / ``.payload``.

    Returns
    -------
    tuple
        ``(WheelPlant, events)``; the body, motors and gearboxes are the defaults of
        :mod:`kobuki_mrac.core.wheels`.

    """
    def payload(vals, name):
        if len(vals) != 3:
            raise ValueError(f'{name} needs three values (mass [kg], x [m], y [m]), got {vals}')
        return Payload(*vals)
    pid = dataclasses.replace(pid_preset(values['wheels.pid']),
                              rate=float(values['wheels.pid_rate']),
                              speed_filter=float(values['wheels.speed_filter']))
    plant = WheelPlant(floor=floor(values['wheels.floor']), pid=pid,
                       payload=payload(values['wheels.payload'], 'wheels.payload'),
                       battery_voltage=float(values['wheels.battery_voltage']))
    if values['wheels.pid_gains'] != 1.0:
        plant = plant.scaled(pid_gains=float(values['wheels.pid_gains']))
    events = ()
    if values['wheels.payload_change.time'] >= 0.0:
        events = (PlantChange(values['wheels.payload_change.time'],
                              payload=payload(values['wheels.payload_change.payload'],
                                              'wheels.payload_change.payload')),)
    return plant, events


def wheel_plant_parameters(plant, events=()):
    """
    Return the fake base's ``wheels.*`` parameters of a wheel plant and its events.

    Parameters
    ----------
    plant : WheelPlant
        The plant.
    events : sequence
        At most one :class:`PlantChange` of the payload alone.

    Returns
    -------
    dict
        The parameters (:func:`build_wheel_plant` gives the plant back).

    Raises
    ------
    ValueError
        The plant or its events cannot be stated by those parameters (a fault scenario, a
        Monte-Carlo body): such runs are for ``sim`` and ``bench``.

    """
    kind, gains = 'factory', 1.0
    for k in PID_PRESETS:
        pre = pid_preset(k)
        g = plant.pid.p / pre.p
        if dataclasses.replace(pre, p=pre.p * g, i=pre.i * g, d=pre.d * g, rate=plant.pid.rate,
                               speed_filter=plant.pid.speed_filter) == plant.pid:
            kind, gains = k, g
            break
    out = {'wheels.battery_voltage': float(plant.battery_voltage),
           'wheels.floor': plant.floor.name, 'wheels.pid': kind, 'wheels.pid_gains': gains,
           'wheels.pid_rate': float(plant.pid.rate),
           'wheels.speed_filter': float(plant.pid.speed_filter),
           'wheels.payload': _payload_list(plant.payload),
           'wheels.payload_change.time': -1.0,
           'wheels.payload_change.payload': [0.0, 0.0, 0.0]}
    changes = list(events)
    if len(changes) > 1 or any(not isinstance(e, PlantChange) or e.floor is not None
                               or e.battery_voltage is not None or e.payload is None
                               for e in changes):
        raise ValueError('the fake base takes one payload change as its only event; fault '
                         'scenarios run in `kobuki_mrac sim` and `bench`')
    if changes:
        out['wheels.payload_change.time'] = float(changes[0].t)
        out['wheels.payload_change.payload'] = _payload_list(changes[0].payload)
    rebuilt, _ = build_wheel_plant(out)
    if rebuilt != plant:
        raise ValueError('this wheel plant cannot be stated by the fake base parameters (only '
                         'battery, floor, PID preset and gains, speed filter and payload are)')
    return out


def _theta(theta):
    return [float(x) for x in theta.as_array()]


def scenario_parameters(scenario, controller='mrac', kinematic='tangent', seed=0,
                        effects=None):
    """
    Return the parameters of every node that make the node chain run a scenario.

    Parameters
    ----------
    scenario : kobuki_mrac.core.scenarios.Scenario
        Trajectory, plant, initial estimate, limits, start, period, schedule, disturbances.
    controller : str
        Compensator ``mode``.
    kinematic : str
        Kinematic law (``controller`` of ``kinematic_controller``).
    seed : int
        Noise seed of the fake base.
    effects : BaseEffects, optional
        Kobuki effects of the fake base (default: those of the scenario).

    Returns
    -------
    dict
        Node name -> ``{parameter: value}``; the gains are left to the node defaults (those of
        the core's dataclasses), as in the offline simulator.

    """
    lim = limits_parameters(scenario.limits)
    dt = float(scenario.dt)
    changes = [c for c in scenario.schedule if isinstance(c, ThetaChange)]
    if len(changes) > 1 or len(changes) != len(scenario.schedule):
        raise ValueError(f'scenario {scenario.name}: the fake base takes one plant change')
    dist = [d for d in scenario.disturbances if isinstance(d, StepDisturbance)]
    fake = {'theta': _theta(scenario.theta_true),
            **effects_parameters(effects if effects is not None else scenario.effects),
            'theta_change.time': float(changes[0].t) if changes else -1.0,
            'theta_change.theta': _theta(changes[0].theta if changes else scenario.theta_true),
            'disturbances.time': [float(d.t) for d in dist] or [-1.0],
            'disturbances.dv': [float(d.dv) for d in dist] or [0.0],
            'disturbances.dw': [float(d.dw) for d in dist] or [0.0],
            'seed': int(seed),
            'start_pose': [float(x) for x in scenario.start_state()[:3]],
            'control_period': dt, 'plant': scenario.plant, **lim}
    if scenario.plant == 'wheels':
        fake.update(wheel_plant_parameters(scenario.wheel_plant, scenario.events))
    return {
        'trajectory_generator': {**trajectory_parameters(scenario.trajectory()),
                                 'control_period': dt, 'start_delay': 0.0, 'laps': 0},
        'kinematic_controller': {'controller': kinematic, 'control_period': dt, **lim},
        'mrac_compensator': {'mode': controller, 'theta0': _theta(scenario.theta0),
                             'control_period': dt, 'supervisor.enabled': scenario.supervised,
                             **gains_parameters(scenario.mrac_gains, scenario.rls_gains), **lim},
        'fake_kobuki': fake,
    }


def gains_parameters(mrac_gains=None, rls_gains=None):
    """
    Return the ``mrac.*`` and ``rls.*`` parameters of gains that differ from the defaults.

    Parameters
    ----------
    mrac_gains : MracGains, optional
        None: the defaults (nothing to state).
    rls_gains : RlsGains, optional
        Likewise.

    Returns
    -------
    dict
        Dotted parameter names to values.

    """
    out = {}
    for prefix, g in (('mrac', mrac_gains), ('rls', rls_gains)):
        if g is None:
            continue
        for f in dataclasses.fields(g):
            val = getattr(g, f.name)
            if f.name == 'b_m':
                val = (0.0, 0.0) if val is None else val
            out[f'{prefix}.{f.name}'] = [float(x) for x in val] if isinstance(val, tuple) \
                else val
    return out


def gains_from_parameters(values):
    """
    Build the compensator's gains from its ``mrac.*``, ``rls.*`` and ``supervisor.*`` values.

    Parameters
    ----------
    values : dict
        Dotted parameter names to values (a node's, or :func:`file_parameters` of a preset).

    Returns
    -------
    tuple
        ``(MracGains, RlsGains, SupervisorParams)``; a field the values do not state keeps
        its default.

    """
    mk = _fields_of(values, 'mrac', MracGains)
    if 'b_m' in mk and len(mk['b_m']) == 2 and all(x == 0.0 for x in mk['b_m']):
        mk['b_m'] = None
    return MracGains(**mk), section_from_parameters(values, 'rls', RlsGains), \
        section_from_parameters(values, 'supervisor', SupervisorParams)


def _fields_of(values, prefix, cls):
    """Return the fields of dataclass ``cls`` that ``values`` states as ``prefix.<field>``."""
    kw = {}
    for f in dataclasses.fields(cls):
        key = f'{prefix}.{f.name}'
        if key in values:
            v = values[key]
            kw[f.name] = tuple(v) if isinstance(v, list) else v
    return kw


def section_from_parameters(values, prefix, cls):
    """
    Build a settings dataclass from its ``<prefix>.*`` values (``l1``: ``L1Gains``, ...).

    Parameters
    ----------
    values : dict
        Dotted parameter names to values.
    prefix : str
        The namespace (``l1``, ``integral``).
    cls : type
        The dataclass (:class:`kobuki_mrac.core.l1.L1Gains`,
        :class:`kobuki_mrac.core.wheel_integral.WheelIntegral`).

    Returns
    -------
    object
        A field the values do not state keeps its default.

    """
    return cls(**_fields_of(values, prefix, cls))


def flatten(params, prefix=''):
    """Return a nested ``ros__parameters`` mapping with dotted names (``rls.forgetting``)."""
    out = {}
    for key, value in params.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            out.update(flatten(value, name + '.'))
        else:
            out[name] = value
    return out


def _key_regex(key):
    key = key if key.startswith('/') else '/' + key
    parts = []
    for token in key[1:].split('/'):
        if token == '**':
            parts.append('(/[^/]+)*')
        else:
            parts.append('/' + re.escape(token).replace(r'\*', '[^/]*'))
    return re.compile(''.join(parts) + '$')


def unmatched_keys(data, node_names, namespace=''):
    """
    Return the keys of a parameter file that apply to none of the nodes (a misspelt node name).

    Parameters
    ----------
    data : dict
        The loaded YAML of a ROS parameter file.
    node_names : sequence of str
        The nodes it is given to.
    namespace : str
        Their namespace.

    Returns
    -------
    list of str
        The keys, in the file's order (rcl matches keys as :func:`file_parameters` does).

    """
    ns = '/' + namespace.strip('/') if namespace.strip('/') else ''
    return [key for key in (data or {}) if not isinstance(key, str) or not any(
        _key_regex(key).match(f'{ns}/{name}') for name in node_names)]


def file_parameters(data, node_name, namespace=''):
    """
    Return what a parameter file sets for one node, flattened, in rcl's order of precedence.

    Parameters
    ----------
    data : dict
        The loaded YAML of a ROS parameter file.
    node_name : str
        The node's name.
    namespace : str
        The node's namespace (``''`` or ``/ns``).

    Returns
    -------
    dict
        Dotted parameter name -> value, for every key of the file matching the node (later
        keys of the file win, as in rcl).

    Raises
    ------
    ValueError
        When an entry of a matching key lacks ``ros__parameters``.

    """
    ns = '/' + namespace.strip('/') if namespace.strip('/') else ''
    fq = f'{ns}/{node_name}'
    out = {}
    for key, entry in (data or {}).items():
        if not isinstance(key, str) or not _key_regex(key).match(fq):
            continue
        if not isinstance(entry, dict) or not isinstance(entry.get('ros__parameters'), dict):
            raise ValueError(f'{key}: needs a ros__parameters mapping')
        out.update(flatten(entry['ros__parameters']))
    return out
