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
A wheel-level Kobuki: the drive train and the firmware's wheel PID, not the theta model.

:class:`WheelBase` has the interface of :class:`kobuki_mrac.core.base.KobukiBase` (the command
path and the sensing are the same code: int16 encoding, packet delay, 0.6 s timeout, optional
acceleration limiter, encoder odometry, gyro yaw and yaw rate) but replaces the first-order theta
model by what a Kobuki physically is:

- two DC motors (RP385-ST-2060) behind a 6545/132 gearbox on 0.035 m wheels 0.230 m apart,
  fed by a PWM duty from the battery voltage, with the documented current limit;
- a rigid body (the Kobuki, a TurtleBot2 structure, an optional payload with its mass,
  position and yaw inertia) on two driven wheels and casters: nonholonomic rigid-body dynamics
  with the centre of mass anywhere, so the paper's couplings (theta3, theta5) appear
  by themselves when the payload is off the axle;
- rolling resistance and caster scrub per floor (:data:`FLOORS`), gearbox Coulomb and viscous
  friction;
- the firmware's velocity PID on each wheel, on the encoder-measured wheel speed behind a
  low-pass filter, with duty saturation and anti-windup (:class:`FirmwarePid`);
- events a TurtleBot2 meets: a payload put on or taken off, a floor change, a battery voltage
  ramp, an obstacle that blocks both wheels, the robot lifted (wheels spin free).

Equations. With ``v`` the forward speed of the axle midpoint, ``w`` the yaw rate, the centre of
mass at ``(b_x, b_y)`` in the body frame, total mass ``m``, yaw inertia ``I_O`` about the axle
midpoint, wheel force ``F_i = tau_i / r`` and the wheel plus reflected rotor inertia
``J = J_wheel + N^2 J_rotor``::

    [m + 2 J / r^2        -m b_y         ] [v']   [F_R + F_L + m b_x w^2        ]
    [-m b_y       I_O + J d^2 / (2 r^2)  ] [w'] = [d/2 (F_R - F_L) - m b_x v w - M_s]

(``d`` the wheel separation, ``M_s`` the caster scrub). Each motor's current is quasi-static,
``i = (u V - K_e N omega) / R`` limited to ``+-i_max``: its electrical time constant
``L / R = 0.97 ms`` is below the integration step, so the inductance is neglected (stated here,
not hidden). The wheel torque is ``eta N K_t i`` minus the gearbox friction.

Integration. The PWM duty is held between PID updates (the firmware's own zero-order hold). Over
each mechanical substep an exponential integrator is exact for the linear part of the local
linearisation (the slope of each wheel's force at its current speed: back-EMF damping while the
current is not limited, viscous friction, the regularised Coulomb friction; the scrub) and holds
the rest (second order in the step, and stable however stiff the friction is near zero speed).
The firmware PID runs at :attr:`FirmwarePid.rate` (default 100 Hz, two updates per 20 ms
packet).

Every constant below carries its source (the Kobuki documentation: kobuki_documentation's
anatomy, conversions and specifications pages; kobuki_core's protocol for the PID gains) or the
word "assumed". What is assumed is a parameter, and the robustness tests vary it.
"""

from dataclasses import dataclass, field, fields, replace
import math
from typing import Optional

import numpy as np

from kobuki_mrac.core.base import BaseEffects, KobukiBase
from kobuki_mrac.core.model import KobukiGeometry, KobukiLimits
from kobuki_mrac.core.names import lookup

__all__ = ['G', 'Motor', 'Gearbox', 'Body', 'Payload', 'Floor', 'FLOORS', 'FirmwarePid',
           'PID_PRESETS', 'WheelPlant', 'PlantChange', 'BatteryRamp', 'Obstacle', 'Lift',
           'WheelBase', 'step_response']

#: standard gravity [m/s^2]
G = 9.80665


def _check_positive(obj, names, allow_zero=()):
    for name in names:
        val = getattr(obj, name)
        if not isinstance(val, (int, float)) or not math.isfinite(val):
            raise ValueError(f'{type(obj).__name__}.{name} must be a finite number, got {val!r}')
        if val < 0.0 or (val == 0.0 and name not in allow_zero):
            raise ValueError(f'{type(obj).__name__}.{name} must be > 0, got {val!r}')
        object.__setattr__(obj, name, float(val))


def _check_interval(obj):
    if not (math.isfinite(obj.t0) and math.isfinite(obj.t1) and obj.t1 > obj.t0):
        raise ValueError(f'{type(obj).__name__} needs t1 > t0, got {obj.t0}, {obj.t1}')


@dataclass(frozen=True)
class Motor:
    """
    One drive motor, RP385-ST-2060 (kobuki_documentation, anatomy and specifications).

    Attributes
    ----------
    resistance : float
        Armature resistance [ohm]: 1.5506, documented.
    inductance : float
        Armature inductance [H]: 1.51 mH, documented; neglected (``L / R`` = 0.97 ms is below the
        integration step), kept for the record.
    torque_constant : float
        ``K_t`` [N m / A]: 10.913 mN m/A, documented. The documented stall figures (33 mN m at
        6.1 A) imply half of it at stall: the difference is counted in the gearbox efficiency.
    speed_constant : float
        ``K_v`` [rpm / V]: 830, documented (12 V x 830 = the documented 9960 rpm no-load speed).
    current_limit : float
        [A]: the documented motor overload cut-off above 3 A, modelled as a current limit (the
        firmware's protection assumed to limit, not to latch).
    rotor_inertia : float
        [kg m^2]: 1.2e-7, assumed (not documented; a typical 385-frame rotor).

    """

    resistance: float = 1.5506
    inductance: float = 1.51e-3
    torque_constant: float = 10.913e-3
    speed_constant: float = 830.0
    current_limit: float = 3.0
    rotor_inertia: float = 1.2e-7

    def __post_init__(self):
        _check_positive(self, [f.name for f in fields(self)])

    @property
    def back_emf(self):
        """Return the back-EMF constant ``K_e = 1 / K_v`` [V s / rad]."""
        return 60.0 / (2.0 * math.pi * self.speed_constant)


@dataclass(frozen=True)
class Gearbox:
    """
    The gearbox between a motor and its wheel.

    Attributes
    ----------
    ratio : float
        ``N``: 6545/132 = 49.583, documented (stages 1:10, 22:12, 30:11, 35:12, 34:1).
    efficiency : float
        ``eta`` in (0, 1]: 0.7, assumed (five spur stages; not documented).
    coulomb_torque : float
        Coulomb friction at the wheel shaft [N m]: 0.04, assumed.
    viscous : float
        Viscous friction at the wheel shaft [N m s / rad]: 2e-4, assumed.

    """

    ratio: float = 6545.0 / 132.0
    efficiency: float = 0.7
    coulomb_torque: float = 0.04
    viscous: float = 2e-4

    def __post_init__(self):
        _check_positive(self, ['ratio', 'efficiency', 'coulomb_torque', 'viscous'],
                        allow_zero=('coulomb_torque', 'viscous'))
        if self.efficiency > 1.0:
            raise ValueError(f'Gearbox.efficiency must be <= 1, got {self.efficiency}')


@dataclass(frozen=True)
class Body:
    """
    The robot without payload: a Kobuki with a TurtleBot2 structure on top.

    Attributes
    ----------
    base_mass : float
        [kg]: 2.35, documented (Kobuki).
    base_yaw_inertia : float
        [kg m^2] about the axle midpoint: 0.036, assumed (a uniform disc of 0.176 m radius).
    top_mass : float
        [kg]: 2.6, assumed (TurtleBot2 plates and standoffs 1.0 kg, a netbook 1.2 kg, a depth
        camera 0.4 kg; the documentation gives no figure).
    top_yaw_inertia : float
        [kg m^2] about the axle midpoint: 0.03, assumed (the plates as discs, the netbook as a
        0.28 m x 0.2 m slab).
    com_x : float
        Centre of mass of base and top ahead of the axle [m]: 0, assumed (the Kobuki's axle is
        its centre).
    wheel_inertia : float
        One wheel with its hub [kg m^2]: 5e-5, assumed.

    """

    base_mass: float = 2.35
    base_yaw_inertia: float = 0.036
    top_mass: float = 2.6
    top_yaw_inertia: float = 0.03
    com_x: float = 0.0
    wheel_inertia: float = 5e-5

    def __post_init__(self):
        _check_positive(self, ['base_mass', 'base_yaw_inertia', 'top_mass', 'top_yaw_inertia',
                               'wheel_inertia'], allow_zero=('top_mass', 'top_yaw_inertia'))
        if not math.isfinite(self.com_x) or abs(self.com_x) > 0.2:
            raise ValueError(f'Body.com_x must be within 0.2 m of the axle, got {self.com_x}')


@dataclass(frozen=True)
class Payload:
    """
    A load on the robot.

    Attributes
    ----------
    mass : float
        [kg], >= 0 (the Kobuki takes 5 kg on a hard floor, 4 kg on carpet: documented).
    x, y : float
        Its centre of mass in the body frame, ahead of and left of the axle midpoint [m].
    yaw_inertia : float or None
        About its own centre of mass [kg m^2]; None: a 0.2 m cube of that mass.

    """

    mass: float = 0.0
    x: float = 0.0
    y: float = 0.0
    yaw_inertia: Optional[float] = None

    def __post_init__(self):
        _check_positive(self, ['mass'], allow_zero=('mass',))
        for name in ('x', 'y'):
            val = getattr(self, name)
            if not isinstance(val, (int, float)) or not math.isfinite(val) or abs(val) > 0.2:
                raise ValueError(f'Payload.{name} must be within 0.2 m of the axle, got {val!r}')
        if self.yaw_inertia is None:
            object.__setattr__(self, 'yaw_inertia', self.mass * 0.08 / 12.0)
        _check_positive(self, ['yaw_inertia'], allow_zero=('yaw_inertia',))


@dataclass(frozen=True)
class Floor:
    """
    What the floor resists with.

    Attributes
    ----------
    name : str
        Its name.
    rolling_resistance : float
        Rolling resistance coefficient of wheels and casters [-] (force = coefficient x weight).
    scrub : float
        Caster scrub against turning [m] (torque = scrub x weight).

    """

    name: str
    rolling_resistance: float
    scrub: float

    def __post_init__(self):
        _check_positive(self, ['rolling_resistance', 'scrub'],
                        allow_zero=('rolling_resistance', 'scrub'))


def _floors():
    return {
        # assumed: rubber wheels and plastic casters on a hard floor
        'hard': Floor('hard', 0.015, 0.002),
        # assumed: a low-pile office carpet; about 3 x the hard floor
        'carpet': Floor('carpet', 0.05, 0.008),
    }


#: floor presets by name (assumed values, see :class:`Floor`)
FLOORS = ('hard', 'carpet')


def floor(name):
    """
    Return a floor preset.

    Parameters
    ----------
    name : str
        ``hard`` or ``carpet``.

    Returns
    -------
    Floor
        The preset.

    """
    return lookup(_floors(), name, 'floor')


@dataclass(frozen=True)
class FirmwarePid:
    """
    The firmware's velocity PID on each wheel.

    The gains are in the firmware's units, as kobuki_core's Set/Get Controller Gain carry them
    (sent x 1000): factory P = 100, I = 0.1, D = 2, documented. The loop rate and the units are
    not documented; assumed here, and parameters: the error is the wheel rim speed in mm/s, the
    integral is accumulated per millisecond and the derivative taken per millisecond (what a
    1 kHz loop's per-sample sum and difference are), and the output is a PWM duty of
    ``output_scale`` per unit. So ``K_p = 1000 P s`` [duty per m/s], ``K_i = 1e6 I s``
    [duty per m] (integral time ``P / (1000 I)`` = 1 s at the factory gains) and
    ``K_d = D s`` [duty s / m]. The factory loop is proportional-dominant; ``output_scale``
    (assumed 4e-5, ``K_p`` = 4 duty per m/s) sets how stiff it is.

    Attributes
    ----------
    p, i, d : float
        Gains in firmware units, >= 0.
    rate : float
        Loop rate [Hz]: 100, assumed (the simulator runs this many updates per second).
    output_scale : float
        Duty per firmware output unit: 4e-5, assumed.
    speed_filter : float
        Time constant of the first-order filter on the encoder speed [s]: 0.01, assumed (0 for
        none).

    """

    p: float = 100.0
    i: float = 0.1
    d: float = 2.0
    rate: float = 100.0
    output_scale: float = 4e-5
    speed_filter: float = 0.01

    def __post_init__(self):
        _check_positive(self, ['p', 'i', 'd', 'rate', 'output_scale', 'speed_filter'],
                        allow_zero=('p', 'i', 'd', 'speed_filter'))
        if not 10.0 <= self.rate <= 2000.0:
            raise ValueError(f'FirmwarePid.rate must be in [10, 2000] Hz, got {self.rate}')

    @property
    def kp(self):
        """Return the proportional gain [duty per m/s]."""
        return 1000.0 * self.p * self.output_scale

    @property
    def ki(self):
        """Return the integral gain [duty per m]."""
        return 1e6 * self.i * self.output_scale

    @property
    def kd(self):
        """Return the derivative gain [duty s / m]."""
        return self.d * self.output_scale


def _pid_presets():
    return {
        # the documented factory gains under the assumed units
        'factory': FirmwarePid(),
        # assumed: a soft integral-dominant loop (K_p = 0.4, K_i = 12: a 0.12 s first-order
        # response), the kind a user-configured gain set or another firmware gives
        'integral': FirmwarePid(p=10.0, i=0.3, d=0.0),
    }


#: PID presets by name (see :func:`pid_preset`)
PID_PRESETS = ('factory', 'integral')


def pid_preset(name):
    """
    Return a PID preset.

    Parameters
    ----------
    name : str
        ``factory`` (proportional-dominant, documented gains) or ``integral``.

    Returns
    -------
    FirmwarePid
        The preset.

    """
    return lookup(_pid_presets(), name, 'PID preset')


@dataclass(frozen=True)
class WheelPlant:
    """
    Every physical parameter of the wheel-level Kobuki.

    Attributes
    ----------
    motor : Motor
        Each of the two motors.
    gearbox : Gearbox
        Each of the two gearboxes.
    body : Body
        Kobuki and TurtleBot2 structure.
    payload : Payload
        Load at t = 0.
    floor : Floor
        Floor at t = 0.
    pid : FirmwarePid
        The wheel loops.
    battery_voltage : float
        [V] at t = 0: 15.5, assumed (a 4S Li-ion pack: 14.8 V nominal, 16.8 V full, documented).
    friction_speed : float
        Speed below which Coulomb friction is regularised (``tanh(v / friction_speed)``) [m/s]:
        0.005, assumed.
    geometry : KobukiGeometry
        Wheel radius and separation, encoder ticks (documented).
    substeps : int
        Mechanical substeps per PID update.

    """

    motor: Motor = field(default_factory=Motor)
    gearbox: Gearbox = field(default_factory=Gearbox)
    body: Body = field(default_factory=Body)
    payload: Payload = field(default_factory=Payload)
    floor: Floor = field(default_factory=lambda: floor('hard'))
    pid: FirmwarePid = field(default_factory=FirmwarePid)
    battery_voltage: float = 15.5
    friction_speed: float = 0.005
    geometry: KobukiGeometry = field(default_factory=KobukiGeometry)
    substeps: int = 2

    def __post_init__(self):
        for name, cls in (('motor', Motor), ('gearbox', Gearbox), ('body', Body),
                          ('payload', Payload), ('floor', Floor), ('pid', FirmwarePid),
                          ('geometry', KobukiGeometry)):
            if not isinstance(getattr(self, name), cls):
                raise ValueError(f'WheelPlant.{name} must be a {cls.__name__}')
        _check_positive(self, ['battery_voltage', 'friction_speed'])
        if not 6.0 <= self.battery_voltage <= 17.0:
            raise ValueError(f'battery_voltage must be in [6, 17] V, got {self.battery_voltage}')
        if int(self.substeps) != self.substeps or not 1 <= self.substeps <= 50:
            raise ValueError(f'substeps must be an integer in [1, 50], got {self.substeps!r}')

    def replace(self, **changes):
        """
        Return a copy with some fields changed.

        Returns
        -------
        WheelPlant
            The new plant.

        """
        return replace(self, **changes)

    def scaled(self, pid_gains=1.0, friction=1.0):
        """
        Return the plant with its PID gains and friction multiplied (robustness family).

        Parameters
        ----------
        pid_gains : float
            Factor on P, I and D.
        friction : float
            Factor on the gearbox Coulomb friction, the rolling resistance and the scrub.

        Returns
        -------
        WheelPlant
            The scaled plant.

        """
        p = self.pid
        f = self.floor
        return replace(
            self, pid=replace(p, p=p.p * pid_gains, i=p.i * pid_gains, d=p.d * pid_gains),
            gearbox=replace(self.gearbox, coulomb_torque=self.gearbox.coulomb_torque * friction),
            floor=replace(f, rolling_resistance=f.rolling_resistance * friction,
                          scrub=f.scrub * friction))

    def duty_gain(self, voltage=None):
        """
        Return the steady rim speed per unit of duty without friction [m/s].

        Parameters
        ----------
        voltage : float, optional
            Battery voltage [V] (default: the plant's).

        Returns
        -------
        float
            ``V r / (K_e N)``.

        """
        v = self.battery_voltage if voltage is None else voltage
        return v * self.geometry.wheel_radius / (self.motor.back_emf * self.gearbox.ratio)


@dataclass(frozen=True)
class PlantChange:
    """
    From time ``t`` on, a new payload, floor or battery voltage (None keeps the current one).

    Attributes
    ----------
    t : float
        [s].
    payload : Payload or None
        The load from ``t`` on.
    floor : Floor or None
        The floor from ``t`` on.
    battery_voltage : float or None
        [V] from ``t`` on.

    """

    t: float
    payload: Optional[Payload] = None
    floor: Optional[Floor] = None
    battery_voltage: Optional[float] = None

    def __post_init__(self):
        if not math.isfinite(self.t):
            raise ValueError(f'PlantChange.t must be finite, got {self.t!r}')
        if self.battery_voltage is not None and not 6.0 <= self.battery_voltage <= 17.0:
            raise ValueError(f'battery_voltage must be in [6, 17] V, got {self.battery_voltage}')


@dataclass(frozen=True)
class BatteryRamp:
    """The battery voltage goes linearly from what it is at ``t0`` to ``v1`` at ``t1`` [s, V]."""

    t0: float
    t1: float
    v1: float

    def __post_init__(self):
        _check_interval(self)
        if not 6.0 <= self.v1 <= 17.0:
            raise ValueError(f'BatteryRamp.v1 must be in [6, 17] V, got {self.v1}')


@dataclass(frozen=True)
class Obstacle:
    """Both wheels blocked (the robot against an obstacle) from ``t0`` to ``t1`` [s]."""

    t0: float
    t1: float

    def __post_init__(self):
        _check_interval(self)


@dataclass(frozen=True)
class Lift:
    """The robot lifted off the floor from ``t0`` to ``t1`` [s]: its wheels spin free."""

    t0: float
    t1: float

    def __post_init__(self):
        _check_interval(self)


_EVENT_TYPES = (PlantChange, BatteryRamp, Obstacle, Lift)


class _Config:
    """The mechanics in force for one payload and floor (constants of the substep)."""

    __slots__ = ('k_cur', 'emf', 'r_arm', 'i_max', 'c_emf', 'c_visc', 'f_c', 'f_c_free',
                 'm_s', 'vs', 'ws', 'm', 'mbx', 'hb', 'mass', 'minv', 'j_rim', 'f_c_slope',
                 'f_c_free_slope', 'm_s_slope')

    def __init__(self, plant, payload, flr):
        mo, gb, bo, geo = plant.motor, plant.gearbox, plant.body, plant.geometry
        r, hb = geo.wheel_radius, 0.5 * geo.wheel_separation
        n = gb.ratio
        m = bo.base_mass + bo.top_mass + payload.mass
        bx = ((bo.base_mass + bo.top_mass) * bo.com_x + payload.mass * payload.x) / m
        by = payload.mass * payload.y / m
        i_o = (bo.base_yaw_inertia + bo.top_yaw_inertia + payload.yaw_inertia
               + payload.mass * (payload.x ** 2 + payload.y ** 2))
        j = bo.wheel_inertia + n * n * mo.rotor_inertia
        self.k_cur = gb.efficiency * n * mo.torque_constant / r   # rim force per ampere
        self.emf = mo.back_emf * n / r                            # motor volts per rim m/s
        self.r_arm = mo.resistance
        self.i_max = mo.current_limit
        # rim damping of one wheel through its motor current (while not limited)
        self.c_emf = self.k_cur * self.emf / mo.resistance
        self.c_visc = gb.viscous / (r * r)
        # Coulomb force of one wheel (gearbox + half the rolling resistance), and lifted
        self.f_c = gb.coulomb_torque / r + 0.5 * flr.rolling_resistance * m * G
        self.f_c_free = gb.coulomb_torque / r
        self.m_s = flr.scrub * m * G
        self.vs = plant.friction_speed
        self.ws = plant.friction_speed / hb
        self.m = m
        self.mbx = m * bx
        self.hb = hb
        mass = ((m + 2.0 * j / (r * r), -m * by), (-m * by, i_o + j * 2.0 * hb * hb / (r * r)))
        det = mass[0][0] * mass[1][1] - mass[0][1] * mass[1][0]
        self.mass = mass
        self.minv = ((mass[1][1] / det, -mass[0][1] / det), (-mass[1][0] / det, mass[0][0] / det))
        self.j_rim = j / (r * r)   # a free wheel's rim "mass" (robot lifted)
        # the friction slopes' factors at zero speed (of (1 - tanh^2) in _wheel_force, _mechanics)
        self.f_c_slope = self.f_c / self.vs
        self.f_c_free_slope = self.f_c_free / self.vs
        self.m_s_slope = self.m_s / self.ws


def _phi_functions(a, h):
    """
    Return ``(expm(a h), int_0^h expm(a s) ds)`` of a 2 x 2 matrix with real eigenvalues.

    Closed form (Sylvester's formula; its confluent limit when the eigenvalues meet), in plain
    floats: the hot path of the wheel plant.
    """
    a00, a01, a10, a11 = a
    tr = a00 + a11
    det = a00 * a11 - a01 * a10
    disc = max(0.0, 0.25 * tr * tr - det)
    sq = math.sqrt(disc)
    l1, l2 = 0.5 * tr + sq, 0.5 * tr - sq
    exp = math.exp
    if sq * h > 1e-6:
        e1, e2 = exp(l1 * h), exp(l2 * h)
        g1 = (e1 - 1.0) / l1 if abs(l1 * h) > 1e-9 else h
        g2 = (e2 - 1.0) / l2 if abs(l2 * h) > 1e-9 else h
        # f(A) = c0 I + c1 A with c1 = (f1 - f2) / (l1 - l2), c0 = f1 - c1 l1
        d = l1 - l2
        c1e, c1g = (e1 - e2) / d, (g1 - g2) / d
        c0e, c0g = e1 - c1e * l1, g1 - c1g * l1
    else:
        lam = 0.5 * tr
        e = exp(lam * h)
        if abs(lam * h) > 1e-9:
            g = (e - 1.0) / lam
            dg = (h * e - g) / lam
        else:
            g, dg = h, 0.5 * h * h
        c1e, c1g = h * e, dg
        c0e, c0g = e - c1e * lam, g - c1g * lam
    return ((c0e + c1e * a00, c1e * a01, c1e * a10, c0e + c1e * a11),
            (c0g + c1g * a00, c1g * a01, c1g * a10, c0g + c1g * a11))


class WheelBase(KobukiBase):
    """
    The wheel-level Kobuki: plant of the simulator and of ``fake_kobuki`` with ``plant: wheels``.

    Same use as :class:`KobukiBase`: ``reset(s0)``; each period ``command(t, v, w)`` when a
    command arrives, then ``step(dt)`` and ``measure()``.

    Parameters
    ----------
    plant : WheelPlant, optional
        Physical parameters (default: a TurtleBot2 on a hard floor).
    limits : KobukiLimits, optional
        The firmware's velocity limits.
    effects : BaseEffects, optional
        Command path and sensing (default: every Kobuki effect on).
    events : sequence
        :class:`PlantChange`, :class:`BatteryRamp`, :class:`Obstacle`, :class:`Lift`.
    disturbances : sequence of StepDisturbance
        Steps added to the wheel speed references.
    seed : int
        Seed of the sensing noise.

    """

    _DRIVE_STATE = ('s', '_integ', '_e_prev', '_speed', '_pid_ticks', '_free')

    def __init__(self, plant=None, limits=None, effects=None, events=(), disturbances=(),
                 seed=0):
        self.plant = plant if plant is not None else WheelPlant()
        if not isinstance(self.plant, WheelPlant):
            raise ValueError('plant must be a WheelPlant')
        for e in events:
            if not isinstance(e, _EVENT_TYPES):
                raise ValueError(f'unknown plant event {e!r}')
        self.events = tuple(events)
        # what conditions_at walks: the changes in time order, the contact events as given
        self._changes = tuple(sorted(
            (e for e in self.events if isinstance(e, (PlantChange, BatteryRamp))),
            key=lambda e: e.t if isinstance(e, PlantChange) else e.t0))
        self._contacts = tuple(e for e in self.events if isinstance(e, (Obstacle, Lift)))
        self._cache = {}
        self._steps = {}   # the PID update's constants per packet period (see _step_constants)
        super().__init__(theta=None,
                         limits=limits if limits is not None else KobukiLimits(),
                         effects=effects if effects is not None else BaseEffects.kobuki(),
                         disturbances=disturbances, geometry=self.plant.geometry, seed=seed)

    def reset(self, s0=(0.0, 0.0, 0.0, 0.0, 0.0), t0=0.0):
        """
        Put the base at a state (at rest in its wheels' loops) and restart its clock.

        Parameters
        ----------
        s0 : sequence of float
            ``[x, y, yaw, v, w]``.
        t0 : float
            Time [s].

        """
        super().reset(s0, t0)
        hb = 0.5 * self.plant.geometry.wheel_separation
        v, w = self.s[3], self.s[4]
        self._free = [0.0, 0.0]   # wheel rim speeds while lifted
        self._was_lifted = False
        self._integ = [0.0, 0.0]
        self._e_prev = [0.0, 0.0]
        self._speed = [v + hb * w, v - hb * w]  # filtered encoder speed of each wheel
        mpt = self.plant.geometry.metres_per_tick
        self._pid_ticks = [math.floor(self.s[5] / mpt), math.floor(self.s[6] / mpt)]
        self.duty = (0.0, 0.0)
        self.current = (0.0, 0.0)
        self.contact = 'floor'

    def theta_at(self, t):
        """Return None: the wheel plant has no true theta (identify one with ``tune``)."""
        return None

    def conditions_at(self, t):
        """
        Return what is in force at time ``t``.

        Returns
        -------
        tuple
            ``(payload, floor, battery_voltage, contact)`` with contact ``floor``, ``blocked``
            or ``lifted``.

        """
        p = self.plant
        payload, flr, volt = p.payload, p.floor, p.battery_voltage
        contact = 'floor'
        for e in self._changes:
            if isinstance(e, PlantChange):
                if e.t > t:
                    break
                payload = e.payload if e.payload is not None else payload
                flr = e.floor if e.floor is not None else flr
                volt = e.battery_voltage if e.battery_voltage is not None else volt
            else:
                if e.t0 > t:
                    break
                frac = min(1.0, (t - e.t0) / (e.t1 - e.t0))
                volt = volt + frac * (e.v1 - volt)
        for e in self._contacts:
            if e.t0 <= t < e.t1:
                contact = 'blocked' if isinstance(e, Obstacle) else 'lifted'
        return payload, flr, volt, contact

    def _config(self, payload, flr):
        key = (payload, flr)
        cfg = self._cache.get(key)
        if cfg is None:
            cfg = self._cache[key] = _Config(self.plant, payload, flr)
        return cfg

    def _step_constants(self, dt):
        """Return the PID updates per packet and their constants for a packet period ``dt``."""
        c = self._steps.get(dt)
        if c is None:
            p = self.plant
            pid = p.pid
            n = max(1, int(round(dt * pid.rate)))
            h = dt / n
            a_f = math.exp(-h / pid.speed_filter) if pid.speed_filter > 0.0 else 0.0
            c = self._steps[dt] = (n, h, h / p.substeps, 0.5 * p.geometry.wheel_separation,
                                   p.geometry.metres_per_tick, a_f, 1.0 - a_f, pid.kp, pid.ki,
                                   pid.kd, range(p.substeps))
        return c

    def _advance(self, t, u, dt):
        n, h, hm, hb, mpt, a_f, b_f, kp, ki, kd, substeps = self._step_constants(dt)
        refs = (u[0] + hb * u[1], u[0] - hb * u[1])
        s, pid_ticks, speed = self.s, self._pid_ticks, self._speed
        e_prev, integ_s = self._e_prev, self._integ
        floor_ = math.floor
        for k in range(n):
            payload, flr, volt, contact = self.conditions_at(t + k * h)
            cfg = self._config(payload, flr)
            duties = []
            for i in (0, 1):
                ticks = floor_(s[5 + i] / mpt)
                raw = (ticks - pid_ticks[i]) * mpt / h
                pid_ticks[i] = ticks
                sp = speed[i] = a_f * speed[i] + b_f * raw
                e = refs[i] - sp
                de = (e - e_prev[i]) / h
                e_prev[i] = e
                integ = integ_s[i] + e * h
                d = kp * e + ki * integ + kd * de
                if abs(d) > 1.0 and d * e > 0.0:
                    # anti-windup: no integration while it would push the duty further out
                    integ = integ_s[i]
                    d = kp * e + ki * integ + kd * de
                integ_s[i] = integ
                d = d if d > -1.0 else -1.0   # min(1, max(-1, d)), nan included
                duties.append(d if d < 1.0 else 1.0)
            self.duty = tuple(duties)
            for _ in substeps:
                self._mechanics(cfg, duties, volt, contact, hm, hb)

    def _mechanics(self, cfg, duties, volt, contact, h, hb):
        """
        Advance the mechanics by ``h`` with the duties held.

        An exponential integrator on the local linearisation: each wheel's rim force
        ``F_i(v_i)`` (motor current with its limit, gearbox and floor friction) is split into
        its slope ``-s_i`` at the current speed, integrated exactly with the body's mass matrix,
        and the rest, held over the step (exact for the linear parts, second order otherwise,
        and stable however stiff the friction is near zero speed).
        """
        s = self.s
        if contact == 'blocked':
            # wheels held by the obstacle: the current limit holds them, nothing moves
            self.current = tuple(max(-cfg.i_max, min(cfg.i_max, d * volt / cfg.r_arm))
                                 for d in duties)
            s[3] = s[4] = 0.0
            self._was_lifted = False
            return
        tanh = math.tanh
        if contact == 'lifted':
            if not self._was_lifted:
                self._free = [s[3] + hb * s[4], s[3] - hb * s[4]]
                self._was_lifted = True
            cur = []
            for i in (0, 1):
                vi = self._free[i]
                f, slope, i_c = self._wheel_force(cfg, duties[i], volt, vi, cfg.f_c_free,
                                                  cfg.f_c_free_slope)
                cur.append(i_c)
                lam = slope / cfg.j_rim
                a = math.exp(-lam * h)
                v1 = a * vi + (1.0 - a) / lam * (f + slope * vi) / cfg.j_rim
                s[5 + i] += 0.5 * h * (vi + v1)
                self._free[i] = v1
            self.current = tuple(cur)
            s[3] = s[4] = 0.0
            return
        v, w = s[3], s[4]
        if self._was_lifted:
            v, w = self._touchdown(cfg)
            self._was_lifted = False
        vr, vl = v + hb * w, v - hb * w
        force = self._wheel_force
        fr, sr, ir = force(cfg, duties[0], volt, vr, cfg.f_c, cfg.f_c_slope)
        fl, sl, il = force(cfg, duties[1], volt, vl, cfg.f_c, cfg.f_c_slope)
        self.current = (ir, il)
        ts = tanh(w / cfg.ws)
        m_scrub = cfg.m_s * ts
        s_scrub = cfg.m_s_slope * (1.0 - ts * ts)
        # generalized forces and their slopes in (v, w): D = [[sr + sl, hb (sr - sl)],
        # [hb (sr - sl), hb^2 (sr + sl) + s_scrub]]
        q1 = fr + fl + cfg.mbx * w * w
        q2 = hb * (fr - fl) - cfg.mbx * v * w - m_scrub
        d00 = sr + sl
        d01 = hb * (sr - sl)
        d11 = hb * hb * d00 + s_scrub
        # held part: q + D x (the slope is integrated exactly)
        r1 = q1 + d00 * v + d01 * w
        r2 = q2 + d01 * v + d11 * w
        (n00, n01), (n10, n11) = cfg.minv
        a = (-(n00 * d00 + n01 * d01), -(n00 * d01 + n01 * d11),
             -(n10 * d00 + n11 * d01), -(n10 * d01 + n11 * d11))
        (p0, p1, p2, p3), (g0, g1, g2, g3) = _phi_functions(a, h)
        b1 = n00 * r1 + n01 * r2
        b2 = n10 * r1 + n11 * r2
        v1 = p0 * v + p1 * w + g0 * b1 + g1 * b2
        w1 = p2 * v + p3 * w + g2 * b1 + g3 * b2
        vm, wm = 0.5 * (v + v1), 0.5 * (w + w1)
        yaw_m = s[2] + 0.5 * h * wm
        s[0] += h * vm * math.cos(yaw_m)
        s[1] += h * vm * math.sin(yaw_m)
        s[2] += h * wm
        s[3], s[4] = v1, w1
        s[5] += h * (vm + hb * wm)
        s[6] += h * (vm - hb * wm)

    @staticmethod
    def _wheel_force(cfg, duty, volt, vi, f_c, f_c_slope):
        """
        Rim force of one wheel, its slope ``-dF/dv`` at ``vi`` and the motor current.

        ``f_c`` is the wheel's Coulomb force, ``f_c_slope`` its ``f_c / vs`` (of the config).
        """
        i_lin = (duty * volt - cfg.emf * vi) / cfg.r_arm
        th = math.tanh(vi / cfg.vs)
        c_visc = cfg.c_visc
        slope = c_visc + f_c_slope * (1.0 - th * th)
        i_max = cfg.i_max
        if i_lin > i_max:
            i_c = i_max
        elif i_lin < -i_max:
            i_c = -i_max
        else:
            i_c = i_lin
            slope += cfg.c_emf
        return cfg.k_cur * i_c - c_visc * vi - f_c * th, slope, i_c

    def _touchdown(self, cfg):
        # the wheels' momentum is shared with the body (plastic contact)
        hb = cfg.hb
        jr = cfg.j_rim
        fr, fl = self._free
        p1 = jr * (fr + fl)
        p2 = jr * hb * (fr - fl)
        (n00, n01), (n10, n11) = cfg.minv
        return n00 * p1 + n01 * p2, n10 * p1 + n11 * p2


def step_response(plant=None, v=0.3, w=0.0, duration=1.5, dt=0.02, effects=None, events=()):
    """
    Drive the wheel plant with a step command from rest and record its velocities.

    Parameters
    ----------
    plant : WheelPlant, optional
        The plant (default: a TurtleBot2 on a hard floor).
    v, w : float
        The step [m/s, rad/s], applied at t = 0.
    duration : float
        [s].
    dt : float
        Packet period [s].
    effects : BaseEffects, optional
        Command path and sensing (default: none, the true velocities).
    events : sequence
        Plant events.

    Returns
    -------
    dict
        ``t``, true ``v`` and ``w`` (arrays), and ``t63_v``, ``t63_w`` (time to 63 % of the
        final value [s], nan when not reached) and ``overshoot_v``, ``overshoot_w`` (fraction of
        the final value).

    """
    base = WheelBase(plant, effects=effects if effects is not None else BaseEffects(),
                     events=events)
    n = int(round(duration / dt)) + 1
    t = np.arange(n) * dt
    out = np.zeros((n, 2))
    for k in range(n):
        gt = base.ground_truth
        out[k] = (gt.v, gt.w)
        base.command(t[k], v, w)
        base.step(dt)
    res = {'t': t, 'v': out[:, 0], 'w': out[:, 1]}
    for name, col, target in (('v', 0, v), ('w', 1, w)):
        if target == 0.0:
            res[f't63_{name}'] = math.nan
            res[f'overshoot_{name}'] = math.nan
            continue
        y = out[:, col] / target
        final = float(np.mean(y[-max(1, n // 10):]))
        hit = np.nonzero(y >= 0.63 * final)[0]
        res[f't63_{name}'] = float(t[hit[0]]) if len(hit) else math.nan
        res[f'overshoot_{name}'] = float(max(0.0, y.max() / final - 1.0)) if final > 0 else \
            math.nan
        res[f'final_{name}'] = final
    return res
