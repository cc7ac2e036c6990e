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
Parameters of the nodes: declaration, validation and the map to the core's configuration.

Kept apart from the nodes (as Nav2's Regulated Pure Pursuit keeps its parameter handler) so
that each node only says what to do with a validated configuration. The pattern:

1. A node declares explicit parameters only, grouped by namespace (``tangent.*``, ``dfl.*``,
   ``mrac.*``, ``rls.*``, ``input.*``, ``limits.*``); their defaults come from the core's
   dataclasses (one source of truth) and are safe on a real TurtleBot2 (the Kobuki limits, the
   nominal Kobuki model, one lap after 5 s). There is no scenario on a node: the tools turn a
   scenario into these parameters (:func:`kobuki_mrac.presets.scenario_parameters`) and each
   preset is a YAML file under ``config/`` that states every value in force. Only the trajectory
   generator has a structural parameter declared first: ``trajectory`` (the type), which
   decides which shape parameters (``<type>.*``) exist.
2. :class:`ParameterSet` registers ``add_on_set_parameters_callback`` (validation: the proposed
   values, merged with the current ones, must build a valid core configuration; otherwise the
   whole batch is rejected with the core's reason and nothing changes) and
   ``add_post_set_parameters_callback`` (application: the node's ``apply(names)``).
3. rclpy itself rejects changes of ``read_only`` parameters, type changes and values outside a
   descriptor's ``FloatingPointRange``/``IntegerRange``, each with a reason.
4. What a descriptor cannot express, :class:`ParameterSet` checks and the descriptor's
   ``additional_constraints`` states: the allowed values of a string (``choices``) and the length
   and element range of an array (ROS ranges apply to scalars only).

Every parameter therefore has a range, a set of values, a type with a validation (bool, an
array checked element-wise and by the core), or is read-only (test_hardening_parameters.py walks
them all).

ROS parameters cannot hold ``None`` or an empty typed array, so optional values use sentinels:
``mrac.b_m = [0, 0]`` means ``b_m = a_m``; a negative time turns ``theta_change`` or a
disturbance off; ``command_timeout = 0`` and an acceleration limit of 0 mean none.
"""

import dataclasses
import math
from typing import NamedTuple

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)

from kobuki_mrac.app.compensator_loop import MracConfig, THETA_C_NAMES, THETA_NAMES
from kobuki_mrac.app.guard import GuardConfig
from kobuki_mrac.app.kinematic_loop import KinematicConfig
from kobuki_mrac.app.supervisor import SupervisorParams
from kobuki_mrac.core.base import BaseEffects, StepDisturbance, ThetaChange
from kobuki_mrac.core.dfl import DflGains, VELOCITY_SOURCES
from kobuki_mrac.core.kinematic import KinematicGains
from kobuki_mrac.core.model import KobukiLimits, Theta, theta_set
from kobuki_mrac.core.mrac import MODES, MracGains
from kobuki_mrac.core.rls import RlsGains
from kobuki_mrac.core.sim import PLANTS
from kobuki_mrac.core.trajectory import make_trajectory, TRAJECTORY_TYPES
from kobuki_mrac.core.wheels import FLOORS, PID_PRESETS, WheelPlant
from kobuki_mrac.presets import (build_wheel_plant, DRIVER_COMMAND_TIMEOUT, effects_parameters,
                                 gains_from_parameters, limits_parameters, shape_fields,
                                 wheel_plant_parameters)

__all__ = ['Spec', 'ParameterSet', 'KINEMATIC_KINDS', 'DEFAULT_PERIOD', 'DEFAULT_TRAJECTORY',
           'limits_specs', 'build_limits', 'trajectory_kind_spec', 'trajectory_specs',
           'build_trajectory', 'TrajectoryConfig', 'kinematic_specs', 'build_kinematic',
           'KinematicConfig', 'mrac_specs', 'build_mrac', 'MracConfig', 'fake_specs',
           'build_fake', 'FakeConfig', 'THETA_NAMES', 'THETA_C_NAMES', 'input_specs',
           'build_guard', 'STAMPED_SPEC_NAME']

KINEMATIC_KINDS = ('tangent', 'dfl')
#: the Kobuki reports and executes at 50 Hz [s]
DEFAULT_PERIOD = 0.02
#: the trajectory type of a node started without parameters (its shape: the class defaults,
#: the 1.5 m x 1.5 m figure eight at <= 0.53 m/s)
DEFAULT_TRAJECTORY = 'lemniscate'
#: the command type switch, as Nav2 Jazzy calls it
STAMPED_SPEC_NAME = 'enable_stamped_cmd_vel'
#: the model a node assumes without parameters
_DEFAULT_THETA = 'kobuki_nominal'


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


# --------------------------------------------------------------------------- limits, period

_LIMIT_DOC = {
    'v_max': 'Velocity limit |v| <= v_max [m/s] (.inf: none; Kobuki 0.7).',
    'w_max': 'Velocity limit |w| <= w_max [rad/s] (.inf: none; Kobuki pi).',
    'a_max': 'Linear acceleration limit [m/s^2] (0: none; kobuki_core limiter 0.5).',
    'a_min': 'Linear deceleration limit [m/s^2] (0: none; kobuki_core limiter 0.6).',
    'alpha_max': 'Angular acceleration limit [rad/s^2] (0: none; kobuki_core limiter 3.5).',
    'alpha_min': 'Angular deceleration limit [rad/s^2] (0: none; kobuki_core limiter 4.2).',
}


def limits_specs():
    """
    Return the ``limits.*`` parameters (read-only), defaults those of a Kobuki.

    Returns
    -------
    list of Spec
        ``limits.v_max``, ``limits.w_max`` and the optional acceleration limits.

    """
    specs = []
    for name, value in limits_parameters(KobukiLimits()).items():
        key = name.split('.', 1)[1]
        lo, hi = (None, None) if key in ('v_max', 'w_max') else (0.0, 1000.0)
        specs.append(Spec(name, value, _LIMIT_DOC[key], read_only=True, lo=lo, hi=hi))
    return specs


def build_limits(values):
    """
    Return the limits from the ``limits.*`` values.

    Returns
    -------
    KobukiLimits
        Validated limits (an acceleration limit of 0 is none).

    """
    kw = {}
    for f in dataclasses.fields(KobukiLimits):
        v = values[f'limits.{f.name}']
        if f.name in ('v_max', 'w_max'):
            if math.isnan(v) or v <= 0.0:
                raise ValueError(f'limits.{f.name} must be > 0 (.inf for none), got {v}')
            kw[f.name] = v
        else:
            kw[f.name] = v if v > 0.0 else None
    return KobukiLimits(**kw)


def _period_spec():
    return Spec('control_period', DEFAULT_PERIOD,
                'Control period [s] (the Kobuki reports and executes at 50 Hz: 0.02); a node '
                'that sees odometry at another rate says so (log, /diagnostics).',
                read_only=True, lo=0.001, hi=1.0)


def input_specs(compensator=False):
    """
    Return the input-check parameters (``input.*``) of the controller nodes.

    Parameters
    ----------
    compensator : bool
        Add the compensator's ``input.suspect_hold``.

    Returns
    -------
    list of Spec
        Frames, plausibility bounds, the stamp tolerance, the jump thresholds.

    """
    g = GuardConfig()
    specs = [
        Spec('input.odom_frame', g.odom_frame, 'Frame the odometry pose and the reference must '
             'be in (header.frame_id); empty: any.', read_only=True),
        Spec('input.base_frame', g.base_frame, 'Child frame the odometry must have '
             '(child_frame_id; also the frame of kinematic/cmd_vel); empty: any.',
             read_only=True),
        Spec('input.max_position', g.max_position, 'Odometry or reference with |x| or |y| '
             'beyond this is rejected [m].', lo=1.0, hi=1e7),
        Spec('input.max_speed', g.max_speed, 'Odometry, reference or u_c with |v| beyond this '
             'is rejected [m/s].', lo=0.1, hi=100.0),
        Spec('input.max_yaw_rate', g.max_yaw_rate, 'Odometry, reference or u_c with |w| beyond '
             'this is rejected [rad/s].', lo=0.1, hi=200.0),
        Spec('input.future_tolerance', g.future_tolerance, 'A stamp ahead of the clock by more '
             'than this is rejected [s]; keep it above a control period (lockstep) and the '
             "generator's preview.", lo=0.0, hi=60.0),
        Spec('input.jump_distance', g.jump_distance, 'Odometry further than this from the pose '
             'predicted from the last sample is a jump (teleport, odometry reset): rejected '
             'until the next sample confirms it [m].', lo=0.01, hi=100.0),
        Spec('input.jump_yaw', g.jump_yaw, 'Heading difference from the prediction that is a '
             'jump [rad].', lo=0.01, hi=math.pi),
    ]
    if compensator:
        specs.append(Spec('input.suspect_hold', 2.0, 'Adaptation stays frozen this long after '
                          'suspect odometry (non-finite, out of range, bad orientation, a jump) '
                          'or a rejected u_c; then the reference model restarts from the '
                          'measured velocity [s].', lo=0.0, hi=600.0))
    return specs


def build_guard(values):
    """
    Build the input-check limits from the ``input.*`` values.

    Returns
    -------
    GuardConfig
        Validated limits.

    """
    names = [f.name for f in dataclasses.fields(GuardConfig)]
    return GuardConfig(**{n: values[f'input.{n}'] for n in names})


# --------------------------------------------------------------------------- trajectory

_SHAPE_UNITS = {'radius': 'm', 'speed': 'm/s (circle: negative runs clockwise)', 'cx': 'm',
                'cy': 'm', 'phase': 'rad', 'amplitude': 'm', 'period_s': 's', 'side': 'm',
                'corner_length': 'm', 'heading': 'rad', 'x0': 'm', 'y0': 'm'}


class TrajectoryConfig(NamedTuple):
    """What the trajectory generator runs."""

    trajectory: object
    kind: str
    period_s: float
    start_delay: float
    laps: int
    preview: float


def trajectory_kind_spec():
    """Return the structural ``trajectory`` parameter (the type), declared first."""
    return Spec('trajectory', DEFAULT_TRAJECTORY,
                'Trajectory type (core.trajectory.make_trajectory); its shape comes from the '
                '<type>.* parameters, declared for this type only.', read_only=True,
                choices=TRAJECTORY_TYPES)


def trajectory_specs(kind):
    """
    Return the parameters of ``trajectory_generator`` after ``trajectory``.

    Parameters
    ----------
    kind : str
        The value of ``trajectory``.

    Returns
    -------
    list of Spec
        The shape ``<kind>.<field>`` (defaults: the core class's), the timing.

    """
    specs = [Spec(f'{kind}.{name}', float(default),
                  f'{kind} {name} [{_SHAPE_UNITS.get(name, "-")}].', read_only=True)
             for name, default in shape_fields(kind)]
    specs += [
        _period_spec(),
        Spec('start_delay', 5.0, 'Time at rest on the start pose before the trajectory starts '
             '[s] (applies at the next start or reset).', lo=0.0, hi=3600.0),
        Spec('laps', 1, 'Number of laps, then rest at the end pose (0: endless; ignored by '
             'open paths).', lo=0, hi=1000000),
        Spec('preview', 0.1, 'How far ahead of the clock samples are published [s]; the '
             'kinematic controller needs the sample after each odometry stamp.', read_only=True,
             lo=0.0, hi=5.0),
        Spec('autostart', True, 'Start at once (else rest on the start pose until the '
             'start service is called).', read_only=True),
        Spec('frame_id', 'odom', 'Frame of the reference pose.', read_only=True),
        Spec('path_step', 0.1, 'Time between the poses of trajectory/path [s].',
             read_only=True, lo=0.001, hi=10.0),
    ]
    return specs


def build_trajectory(values):
    """
    Build the trajectory and timing from the generator's parameter values.

    Returns
    -------
    TrajectoryConfig
        The trajectory object and its timing.

    """
    kind = values['trajectory']
    shape = {name: values[f'{kind}.{name}'] for name, _ in shape_fields(kind)}
    traj = make_trajectory(kind, **shape)
    return TrajectoryConfig(traj, kind, values['control_period'], values['start_delay'],
                            values['laps'], values['preview'])


# --------------------------------------------------------------------------- kinematic


def kinematic_specs():
    """
    Return the parameters of ``kinematic_controller``.

    Returns
    -------
    list of Spec
        Controller choice, gains (``tangent.*``, ``dfl.*``), limits, timing, input checks.

    """
    kg = KinematicGains()
    dg = DflGains()
    return [
        Spec('controller', 'tangent', 'Kinematic law: tangent linearization (paper, eq. '
             '(4.1)-(4.3)) or dynamic feedback linearization.', read_only=True,
             choices=KINEMATIC_KINDS),
        Spec('tangent.zeta', kg.zeta, 'tangent: damping of the scheduled poles [-].', lo=0.0,
             hi=10.0),
        Spec('tangent.b', kg.b, 'tangent: scheduling weight [rad^2/m^2].', lo=0.0, hi=1000.0),
        Spec('dfl.kp', dg.kp1, 'dfl: proportional gain on both position errors [1/s^2].',
             lo=0.0, hi=400.0),
        Spec('dfl.kd', dg.kd1, 'dfl: derivative gain on both velocity errors [1/s].', lo=0.0,
             hi=100.0),
        Spec('dfl.xi_min', dg.xi_min, 'dfl: singularity guard on the speed state [m/s].',
             lo=0.0, hi=1.0),
        Spec('dfl.velocity_source', 'measured', 'dfl: speed used in the flat-output velocity.',
             read_only=True, choices=VELOCITY_SOURCES),
        *limits_specs(),
        _period_spec(),
        Spec('reference_timeout', 0.5, 'No command while the newest reference sample is older '
             'than the odometry by more than this [s].', lo=0.001, hi=60.0),
        *input_specs(),
    ]


def build_kinematic(values):
    """
    Build the kinematic controller configuration.

    Returns
    -------
    KinematicConfig
        Validated gains and limits.

    """
    gains = KinematicGains(values['tangent.zeta'], values['tangent.b'])
    dfl = DflGains(kp1=values['dfl.kp'], kp2=values['dfl.kp'], kd1=values['dfl.kd'],
                   kd2=values['dfl.kd'], xi_min=values['dfl.xi_min'])
    return KinematicConfig(values['controller'], gains, dfl, values['dfl.velocity_source'],
                           build_limits(values), values['control_period'],
                           values['reference_timeout'], build_guard(values))


# --------------------------------------------------------------------------- mrac

_MRAC_DOC = {
    'a_m': ('Reference model poles (a_m1, a_m2) [1/s], > 0.', (0.0, 1000.0)),
    'b_m': ('Reference model input gains [1/s]; [0, 0]: b_m = a_m (unity DC gain).',
            (0.0, 1000.0)),
    'q': ('Diagonal of Q in A_m^T P + P A_m = -Q [-], > 0.', (0.0, 1e6)),
    'gamma': ('Adaptation gains, diagonal of Gamma (m1 m2 m3 m4 l1 l2 l3 l4) [-].',
              (0.0, 1e7)),
    'sigma': ('Leakage rate of the direct correction [1/s].', (0.0, 1000.0)),
    'dead_zone': ('No adaptation while |x - x_m| is below this [m/s, rad/s].', (0.0, 10.0)),
    'normalize': ('Normalize the adaptation by 1 + |u_c|^2 + |x|^2.', None),
    'delta_max': ('Projection box of the direct correction (8 values) [-], > 0.',
                  (0.0, 100.0)),
    'indirect': ('Follow the RLS estimate in theta_c^0 (combined scheme).', None),
    'freeze_on_saturation': ('Stop adapting while the command saturates (anti-windup).', None),
    'feedforward': ('Weight of the command-rate feedforward of the sampled model [-].',
                    (0.0, 1.0)),
    'handoff': ('Time constant of the hand-off of the steady correction to the firmware '
                'wheel integral (a high-pass on u_ref - u_c) [s]; 0: off.', (0.0, 100.0)),
}

_RLS_DOC = {
    'forgetting': ('Exponential forgetting factor lambda [-].', (0.5, 1.0)),
    'p0': ('Initial covariance (times the identity) [-].', (0.0, 1e6)),
    'p_max': ('Bound on the covariance trace of each channel [-].', (0.0, 1e6)),
    'min_regressor': ('Regressor norm below which a sample is skipped [-].', (0.0, 100.0)),
    'delay_steps': ('Input delay in control periods (1 on a Kobuki).', (0, 10)),
    'tau_min': ('Lower bound on the time constants theta1/theta4, theta2/theta6 [s].',
                (0.0, 100.0)),
    'tau_max': ('Upper bound on the time constants [s].', (0.0, 100.0)),
    'gain_min': ('Lower bound on the DC gains 1/theta4, 1/theta6 [-].', (0.0, 100.0)),
    'gain_max': ('Upper bound on the DC gains [-].', (0.0, 100.0)),
    'coupling_max': ('Bound on |theta3| [s m/rad^2] and |theta5| [s/m].', (0.0, 100.0)),
    'offset_max': ('Bound on the estimated input offset [m/s, rad/s]; 0: off.', (0.0, 100.0)),
    'error_dead_zone': ('No update while the one-step prediction error is below this, per '
                        'channel [m/s, rad/s]: the measurement noise level.', (0.0, 10.0)),
    'delay_max': ('Identify the input delay online among 0..delay_max periods (0: use '
                  'delay_steps only).', (0, 10)),
}

_SUPERVISOR_DOC = {
    'enabled': ('Watch the adaptation and fall back to the fixed law, then the pass-through, '
                'on evidence (kobuki_mrac.app.supervisor).', None),
    'window': ('Evidence window [s].', (0.1, 60.0)),
    'chatter_ratio': ('Command total variation over that of u_c that counts as chatter [-].',
                      (1.0, 1e6)),
    'tv_floor': ('Smallest u_c total variation per second the ratio is taken against '
                 '[m/s^2, rad/s^2].', (0.0, 100.0)),
    'saturation_max': ('Saturated fraction of the window that counts as failure [-].',
                       (0.0, 1.0)),
    'prediction_error_max': ('RMS one-step prediction error that counts as failure '
                             '[m/s, rad/s].', (0.0, 100.0)),
    'bound_fraction_max': ('Fraction of the window with a time constant or DC gain on its '
                           'bound that is reported [-].', (0.0, 1.0)),
    'recover_time': ('Clear evidence needed to return to the adaptive law [s].', (0.0, 3600.0)),
    'recover_time_max': ('Cap of the doubled recovery time [s].', (0.0, 3600.0)),
    'relapse_window': ('A failure this soon after a recovery doubles the recovery time [s].',
                       (0.0, 3600.0)),
    'max_relapses': ('Relapses in a row after which the fallback stays (latched).', (0, 100)),
    'prediction_triggers': ('Let the prediction error alone trigger a fallback (default: '
                            'reported only).', None),
    'warmup': ('Clear evidence needed before the adaptive law engages at start [s] (the '
               'pass-through until then); 0: start adaptive.', (0.0, 600.0)),
}


def _stamped_spec(what):
    return Spec(STAMPED_SPEC_NAME, False, f'{what} cmd_vel as geometry_msgs/TwistStamped '
                'instead of Twist (the switch of Nav2 Jazzy).', read_only=True)


def mrac_specs():
    """
    Return the parameters of ``mrac_compensator``.

    Returns
    -------
    list of Spec
        Mode, initial estimate, gains (``mrac.*``), RLS settings (``rls.*``), watchdog,
        input checks, limits.

    """
    g = MracGains()
    specs = [
        Spec('mode', 'mrac', 'Compensator: adaptive (mrac), fixed model following with the '
             'initial estimate (fixed), or pass u_c through (kinematic). Switching restarts the '
             'reference model from the measured velocity.', choices=MODES),
        _stamped_spec('Publish'),
        Spec('frame_id', 'base_footprint', 'header.frame_id of every TwistStamped command, '
             'the zeros of the watchdog and of the shutdown included.', read_only=True),
        Spec('theta0', [float(x) for x in theta_set(_DEFAULT_THETA).as_array()],
             'Initial model estimate theta1..theta6 (default: the nominal Kobuki).',
             read_only=True, lo=-100.0, hi=100.0),
    ]
    for f in dataclasses.fields(MracGains):
        desc, rng = _MRAC_DOC[f.name]
        val = getattr(g, f.name)
        if f.name == 'b_m':
            val = (0.0, 0.0) if val is None else val
        if isinstance(val, tuple):
            val = [float(x) for x in val]
        lo, hi = rng if rng is not None else (None, None)
        specs.append(Spec(f'mrac.{f.name}', val, desc, lo=lo, hi=hi))
    r = RlsGains()
    for f in dataclasses.fields(RlsGains):
        desc, (lo, hi) = _RLS_DOC[f.name]
        val = getattr(r, f.name)
        if isinstance(val, tuple):
            val = [float(x) for x in val]
        specs.append(Spec(f'rls.{f.name}', val, desc, lo=lo, hi=hi))
    sp = SupervisorParams()
    for f in dataclasses.fields(SupervisorParams):
        desc, rng = _SUPERVISOR_DOC[f.name]
        val = getattr(sp, f.name)
        if isinstance(val, tuple):
            val = [float(x) for x in val]
        lo, hi = rng if rng is not None else (None, None)
        specs.append(Spec(f'supervisor.{f.name}', val, desc, lo=lo, hi=hi))
    specs += [
        Spec('input_timeout', 0.3, 'Watchdog: when u_c or odom has not arrived for this long '
             '[s] (well under the 0.6 s of the driver), the adaptation freezes and a zero '
             'command goes out every control period until both are back.', lo=0.02, hi=0.6),
        *input_specs(compensator=True),
        *limits_specs(),
        _period_spec(),
    ]
    return specs


def build_mrac(values):
    """
    Build the compensator configuration.

    Returns
    -------
    MracConfig
        Validated mode, estimate, gains, RLS settings and limits.

    """
    gains, rls, supervisor = gains_from_parameters(values)
    theta0 = Theta.from_array(values['theta0'])
    return MracConfig(values['mode'], theta0, gains, rls, build_limits(values),
                      values['control_period'], values['input_timeout'], build_guard(values),
                      values['input.suspect_hold'], supervisor)


# --------------------------------------------------------------------------- fake base


class FakeConfig(NamedTuple):
    """What the fake base runs."""

    theta: Theta
    effects: BaseEffects
    limits: KobukiLimits
    schedule: tuple
    disturbances: tuple
    seed: int
    dt: float
    start: tuple
    plant: str
    wheels: WheelPlant
    events: tuple


def default_start_pose():
    """Return the start pose of the default trajectory ``(x, y, yaw)``: on it, at rest."""
    r = make_trajectory(DEFAULT_TRAJECTORY).sample(0.0)
    return [float(r.x), float(r.y), float(r.yaw)]


def fake_specs():
    """
    Return the parameters of ``fake_kobuki``.

    Returns
    -------
    list of Spec
        Plant, effects (defaults: the ideal base of the core with kobuki_node's 0.6 s timeout),
        plant change, disturbances, noise seed, start, limits, lockstep and frames.

    """
    theta = [float(x) for x in theta_set(_DEFAULT_THETA).as_array()]
    e = effects_parameters(BaseEffects.kobuki())
    w = wheel_plant_parameters(WheelPlant())
    wheel_doc = {
        'wheels.battery_voltage': ('Battery voltage [V] (4S Li-ion: 14.8 nominal, 16.8 full).',
                                   6.0, 17.0),
        'wheels.floor': ('Floor preset: hard or carpet.', None, None),
        'wheels.pid': ('Wheel PID: factory (the documented gains, proportional-dominant) or '
                       'integral (integral-dominant).', None, None),
        'wheels.pid_gains': ('Factor on the wheel PID gains [-].', 0.0, 100.0),
        'wheels.pid_rate': ('Wheel PID loop rate [Hz] (not documented: assumed 100).', 10.0,
                            2000.0),
        'wheels.speed_filter': ('Time constant of the wheel speed filter [s].', 0.0, 1.0),
        'wheels.payload': ('Payload mass [kg] and position x, y [m] at the start.', -1.0,
                           100.0),
        'wheels.payload_change.time': ('Time the payload becomes wheels.payload_change.payload '
                                       '[s] (negative: never).', -1.0, 1e6),
        'wheels.payload_change.payload': ('The payload after that time (mass, x, y).', -1.0,
                                          100.0),
    }
    wheel_specs = [Spec(name, w[name], desc, read_only=True, lo=lo, hi=hi,
                        choices=(FLOORS if name == 'wheels.floor' else
                                 PID_PRESETS if name == 'wheels.pid' else None))
                   for name, (desc, lo, hi) in wheel_doc.items()]
    return [
        Spec('plant', 'wheels', 'Simulated base: wheels (the drive train and the firmware PID, '
             'kobuki_mrac.core.wheels) or theta (the first-order model the controller assumes).',
             read_only=True, choices=PLANTS),
        *wheel_specs,
        Spec('theta', list(theta), 'True plant theta1..theta6 of the theta plant (default: the '
             'nominal Kobuki); may change while running.', lo=-100.0, hi=100.0),
        Spec('command_encoding', e['command_encoding'], 'int16 speed/radius encoding with its '
             'dead zones.'),
        Spec('accel_limiter', e['accel_limiter'], 'The kobuki_core acceleration limiter.'),
        Spec('command_timeout', e['command_timeout'], 'Stop this long after the last command '
             f'[s] (kobuki_node: {DRIVER_COMMAND_TIMEOUT}; 0: never).', lo=0.0, hi=60.0),
        Spec('command_delay', e['command_delay'], 'Command delay in control packets '
             '(Kobuki: 1).', lo=0, hi=10),
        Spec('encoders', e['encoders'], 'Odometry from quantized encoders and dead reckoning.'),
        Spec('gyro', e['gyro'], 'Yaw and yaw rate from a gyro with noise and bias.'),
        Spec('gyro_noise', e['gyro_noise'], 'Gyro white noise per sample [rad/s].', lo=0.0,
             hi=1.0),
        Spec('gyro_bias', e['gyro_bias'], 'Gyro bias [rad/s].', lo=-1.0, hi=1.0),
        Spec('velocity_noise', e['velocity_noise'], 'Standard deviation of extra noise on the '
             'measured (v, w) [m/s, rad/s].', lo=0.0, hi=1.0),
        Spec('theta_change.time', -1.0, 'Time of a change of the true plant to '
             'theta_change.theta [s] (negative: none).', read_only=True, lo=-1.0, hi=1e6),
        Spec('theta_change.theta', list(theta), 'The plant after theta_change.time.',
             read_only=True, lo=-100.0, hi=100.0),
        Spec('disturbances.time', [-1.0], 'Times of step input disturbances [s] (negative: '
             'none); one entry per step, with disturbances.dv and disturbances.dw.',
             read_only=True, lo=-1.0, hi=1e6, length=-1),
        Spec('disturbances.dv', [0.0], 'Each step added to the tracked v [m/s].',
             read_only=True, lo=-10.0, hi=10.0, length=-1),
        Spec('disturbances.dw', [0.0], 'Each step added to the tracked w [rad/s].',
             read_only=True, lo=-10.0, hi=10.0, length=-1),
        Spec('seed', 0, 'Seed of the noise generator.', read_only=True, lo=0, hi=2 ** 31 - 1),
        Spec('start_pose', default_start_pose(), 'Start pose (x, y, yaw) [m, m, rad] '
             '(default: the start of the default trajectory).', read_only=True, lo=-1e6,
             hi=1e6),
        _period_spec(),
        *limits_specs(),
        _stamped_spec('Subscribe'),
        Spec('lockstep', False, 'Own /clock: advance one period only when the chain has '
             'answered the current odometry (or after lockstep_timeout).', read_only=True),
        Spec('lockstep_timeout', 1.0, 'Lockstep: wall-clock wait for the answer before '
             'stepping anyway [s] (counted).', lo=0.001, hi=600.0),
        Spec('lockstep_autostart', True, 'Lockstep: start once lockstep_subscribers '
             'subscribe odom and cmd_vel has a publisher (else on start()).', read_only=True),
        Spec('lockstep_subscribers', 2, 'Lockstep: odom subscribers to wait for before the '
             'first step.', read_only=True, lo=0, hi=100),
        Spec('odom_frame', 'odom', 'Frame of the odometry pose.', read_only=True),
        Spec('base_frame', 'base_footprint', 'Child frame of the odometry.', read_only=True),
        Spec('wheel_left_joint_name', 'wheel_left_joint', 'Joint name.', read_only=True),
        Spec('wheel_right_joint_name', 'wheel_right_joint', 'Joint name.', read_only=True),
    ]


def build_fake(values):
    """
    Build the fake base configuration.

    Returns
    -------
    FakeConfig
        Validated plant, effects, plant change and disturbances.

    """
    timeout = values['command_timeout']
    effects = BaseEffects(
        command_encoding=values['command_encoding'], accel_limiter=values['accel_limiter'],
        command_timeout=timeout if timeout > 0.0 else None,
        command_delay=values['command_delay'], encoders=values['encoders'],
        gyro=values['gyro'], gyro_noise=values['gyro_noise'], gyro_bias=values['gyro_bias'],
        velocity_noise=tuple(values['velocity_noise']))
    theta = Theta.from_array(values['theta'])
    schedule = []
    if values['theta_change.time'] >= 0.0:
        schedule.append(ThetaChange(values['theta_change.time'],
                                    Theta.from_array(values['theta_change.theta'])))
    times, dv, dw = (values[f'disturbances.{k}'] for k in ('time', 'dv', 'dw'))
    if not len(times) == len(dv) == len(dw):
        raise ValueError(f'disturbances.time, .dv and .dw need as many values, got '
                         f'{len(times)}, {len(dv)}, {len(dw)}')
    dist = []
    for t, a, b in zip(times, dv, dw):
        if not all(math.isfinite(x) for x in (t, a, b)):
            raise ValueError(f'disturbance ({t}, {a}, {b}) is not finite')
        if t >= 0.0:
            dist.append(StepDisturbance(t, a, b))
    start = values['start_pose']
    if len(start) != 3 or not all(math.isfinite(x) for x in start):
        raise ValueError(f'start_pose needs three finite values (x, y, yaw), got {start}')
    wheels, events = build_wheel_plant(values)
    return FakeConfig(theta, effects, build_limits(values), tuple(schedule), tuple(dist),
                      values['seed'], values['control_period'], tuple(start), values['plant'],
                      wheels, events)
