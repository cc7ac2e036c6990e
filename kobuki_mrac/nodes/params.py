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
The parameters of the four nodes and the map from their values to the core's configuration.

Kept apart from the nodes (as Nav2's Regulated Pure Pursuit keeps its parameter handler) so
that each node only says what to do with a validated configuration; the framework that declares
and validates them is :mod:`kobuki_mrac.nodes.parameters`. The pattern:

1. A node declares explicit parameters only, grouped by namespace (``tangent.*``, ``dfl.*``,
   ``mrac.*``, ``rls.*``, ``supervisor.*``, ``input.*``, ``limits.*``); their defaults come
   from the core's dataclasses (one source of truth) and are safe on a real TurtleBot2 (the
   Kobuki limits, the nominal Kobuki model, one lap after 5 s). The ``mrac.*``, ``rls.*``,
   ``supervisor.*`` and ``limits.*`` parameters are made from the fields of ``MracGains``,
   ``RlsGains``, ``SupervisorParams`` and ``KobukiLimits``, whose metadata holds each one's
   description, unit and range (:mod:`kobuki_mrac.core.fields`). There is no scenario on a
   node: the tools turn a scenario into these parameters
   (:func:`kobuki_mrac.presets.scenario_parameters`) and each preset is a YAML file under
   ``config/`` that states every value in force (``nav2.yaml``, the drop-in overlay, only what
   differs from the defaults). Only the trajectory generator has a structural
   parameter declared first: ``trajectory`` (the type), which decides which shape parameters
   (``<type>.*``) exist.
2. Every parameter has a range, a set of values, a type with a validation (bool, an array
   checked element-wise and by the core), or is read-only (test_hardening_parameters.py walks
   them all).

ROS parameters cannot hold ``None`` or an empty typed array, so optional values use sentinels:
``mrac.b_m = [0, 0]`` means ``b_m = a_m``; a negative time turns ``theta_change`` or a
disturbance off; ``command_timeout = 0`` and an acceleration limit of 0 mean none.
"""

import dataclasses
import math
from typing import NamedTuple

from kobuki_mrac.app.compensator_loop import MracConfig, THETA_C_NAMES, THETA_NAMES
from kobuki_mrac.app.guard import GuardConfig
from kobuki_mrac.app.kinematic_loop import KinematicConfig
from kobuki_mrac.app.supervisor import SupervisorParams
from kobuki_mrac.core.base import BaseEffects, StepDisturbance, ThetaChange
from kobuki_mrac.core.dfl import DflGains, VELOCITY_SOURCES
from kobuki_mrac.core.kinematic import KinematicGains
from kobuki_mrac.core.l1 import L1Gains
from kobuki_mrac.core.model import KobukiLimits, Theta, theta_set
from kobuki_mrac.core.mrac import MODES, MracGains
from kobuki_mrac.core.rls import RlsGains
from kobuki_mrac.core.sim import KINEMATIC_CONTROLLERS, PLANTS
from kobuki_mrac.core.trajectory import make_trajectory, TRAJECTORY_TYPES
from kobuki_mrac.core.wheel_integral import WheelIntegral
from kobuki_mrac.core.wheels import FLOORS, PID_PRESETS, WheelPlant
from kobuki_mrac.nodes.parameters import dataclass_specs, Spec
from kobuki_mrac.presets import (build_wheel_plant, DRIVER_COMMAND_TIMEOUT, effects_parameters,
                                 gains_from_parameters, limits_parameters,
                                 section_from_parameters, shape_fields, wheel_plant_parameters)

__all__ = ['DEFAULT_PERIOD', 'DEFAULT_TRAJECTORY',
           'limits_specs', 'build_limits', 'trajectory_kind_spec', 'trajectory_specs',
           'build_trajectory', 'TrajectoryConfig', 'kinematic_specs', 'build_kinematic',
           'KinematicConfig', 'mrac_specs', 'build_mrac', 'MracConfig', 'fake_specs',
           'build_fake', 'FakeConfig', 'THETA_NAMES', 'THETA_C_NAMES', 'input_specs',
           'build_guard', 'STAMPED_SPEC_NAME']

#: the Kobuki reports and executes at 50 Hz [s]
DEFAULT_PERIOD = 0.02
#: the trajectory type of a node started without parameters (its shape: the class defaults,
#: the 1.5 m x 1.5 m figure eight at <= 0.53 m/s)
DEFAULT_TRAJECTORY = 'lemniscate'
#: the command type switch, as Nav2 Jazzy calls it
STAMPED_SPEC_NAME = 'enable_stamped_cmd_vel'
#: the model a node assumes without parameters
_DEFAULT_THETA = 'kobuki_nominal'


# --------------------------------------------------------------------------- limits, period

def limits_specs():
    """
    Return the ``limits.*`` parameters (read-only), defaults those of a Kobuki.

    Returns
    -------
    list of Spec
        ``limits.v_max``, ``limits.w_max`` and the optional acceleration limits.

    """
    values = {name.split('.', 1)[1]: value
              for name, value in limits_parameters(KobukiLimits()).items()}
    return dataclass_specs('limits', KobukiLimits(), read_only=True, values=values)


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
    specs = dataclass_specs('input', GuardConfig(), read_only=('odom_frame', 'base_frame'))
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
#: the range stated in each shape parameter's descriptor (the core class checks the rest)
_SHAPE_RANGES = {'radius': (1e-6, 1e6), 'speed': (-100.0, 100.0), 'cx': (-1e6, 1e6),
                 'cy': (-1e6, 1e6), 'phase': (-1e3, 1e3), 'amplitude': (1e-6, 1e6),
                 'period_s': (1e-6, 1e6), 'side': (1e-6, 1e6), 'corner_length': (0.0, 1e6),
                 'heading': (-1e3, 1e3), 'x0': (-1e6, 1e6), 'y0': (-1e6, 1e6)}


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
                  f'{kind} {name} [{_SHAPE_UNITS.get(name, "-")}].', read_only=True,
                  lo=_SHAPE_RANGES.get(name, (-1e6, 1e6))[0],
                  hi=_SHAPE_RANGES.get(name, (-1e6, 1e6))[1])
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
             choices=KINEMATIC_CONTROLLERS),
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
             'initial estimate (fixed), pass u_c through (kinematic), or L1 adaptive control '
             '(l1, settings l1.*). Switching restarts the reference model from the measured '
             'velocity.', choices=MODES),
        _stamped_spec('Publish'),
        Spec('frame_id', 'base_footprint', 'header.frame_id of every TwistStamped command, '
             'the zeros of the watchdog and of the shutdown included.', read_only=True),
        Spec('theta0', [float(x) for x in theta_set(_DEFAULT_THETA).as_array()],
             'Initial model estimate theta1..theta6 (default: the nominal Kobuki).',
             read_only=True, lo=-100.0, hi=100.0),
    ]
    specs += dataclass_specs('mrac', g, values={'b_m': (0.0, 0.0)} if g.b_m is None else None)
    specs += dataclass_specs('rls', RlsGains())
    specs += dataclass_specs('l1', L1Gains())
    specs += dataclass_specs('integral', WheelIntegral())
    specs += dataclass_specs('supervisor', SupervisorParams())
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
                      values['input.suspect_hold'], supervisor,
                      section_from_parameters(values, 'l1', L1Gains),
                      section_from_parameters(values, 'integral', WheelIntegral))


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
        Plant, effects (defaults: every Kobuki effect, ``BaseEffects.kobuki()``, without the
        acceleration limiter), plant change, disturbances, noise seed, start, limits, lockstep
        and frames.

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
