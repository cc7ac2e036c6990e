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
The Kobuki base as the controller sees it: the PID-closed theta model plus what the real base does.

:class:`KobukiBase` is the plant of the offline simulator and of the ``fake_kobuki`` node, so the
two can be compared with every effect on or off. Effects (:class:`BaseEffects`), each switchable:

- the driver's command encoding: ``(v, w)`` becomes ``(speed [mm/s], radius [mm])`` as int16
  (kobuki_core ``DiffDrive::velocityCommand``): pure rotation when ``|v| < 1e-4`` or
  ``|radius| <= 1 mm``, straight when ``|w| < 1e-4``, radius saturated at 32.767 m, values
  truncated to whole millimetres; the firmware turns it back into wheel speeds;
- kobuki_core's optional acceleration limiter (+0.5/-0.6 m/s^2, +3.5/-4.2 rad/s^2);
- the 0.6 s command timeout (the base stops when no command arrives);
- a command delay in 20 ms packets (one on a Kobuki: a command is executed from the next
  packet on);
- odometry from quantized encoders (2578.33 ticks/rev, 0.035 m wheels, 0.230 m apart) and
  dead reckoning, with yaw and yaw rate from a gyro with white noise and a constant bias;
- seeded Gaussian noise on the measured velocities;
- parameter schedules (a payload put on at some time) and step input disturbances added to the
  velocities the PID tracks (the paper's section 5 second run).
"""

import copy
from dataclasses import dataclass, field, fields
import math
from typing import NamedTuple, Optional

import numpy as np

from kobuki_mrac.core.model import (accel_limit, KobukiGeometry, KobukiLimits, Theta,
                                    wrap_angle)

__all__ = ['BaseEffects', 'StepDisturbance', 'ThetaChange', 'Odometry', 'KobukiBase',
           'encode_command', 'decode_command', 'scheduled_theta', 'EFFECT_PRESETS']

#: the named sets of base effects: ``none`` (``BaseEffects()``, the ideal theta model) and
#: ``kobuki`` (``BaseEffects.kobuki()``, every effect of a real Kobuki)
EFFECT_PRESETS = ('none', 'kobuki')


def encode_command(v, w, wheel_separation=0.230):
    """
    Encode a velocity command as the Kobuki's int16 ``(speed, radius)`` pair.

    Follows kobuki_core's ``DiffDrive::velocityCommand``; ``speed`` is the speed of the outer
    wheel [mm/s] (of both wheels on a pure rotation), ``radius`` [mm], 0 for straight, 1 for a
    pure rotation.

    Parameters
    ----------
    v, w : float
        Command [m/s], [rad/s].
    wheel_separation : float
        [m].

    Returns
    -------
    tuple of int
        ``(speed, radius)``.

    """
    eps = 1e-4
    half = 1000.0 * wheel_separation / 2.0
    if abs(w) < eps:
        radius, speed = 0.0, 1000.0 * v
    else:
        radius = v * 1000.0 / w
        if abs(v) < eps or abs(radius) <= 1.0:
            speed, radius = half * w, 1.0
        elif radius > 0.0:
            speed = (radius + half) * w
        else:
            speed = (radius - half) * w

    def _i16(x):
        # clamp before the conversion: int(inf) raises OverflowError
        return int(math.trunc(max(-32768.0, min(32767.0, x))))
    return _i16(speed), _i16(radius)


def decode_command(speed, radius, wheel_separation=0.230):
    """
    Decode an int16 ``(speed, radius)`` pair into what the firmware executes.

    Parameters
    ----------
    speed, radius : int
        As produced by :func:`encode_command`.
    wheel_separation : float
        [m].

    Returns
    -------
    tuple of float
        ``(v, w)`` [m/s, rad/s].

    """
    half = 1000.0 * wheel_separation / 2.0
    if radius == 0:
        return speed / 1000.0, 0.0
    if radius == 1:
        return 0.0, speed / half
    w = speed / (radius + half) if radius > 0 else speed / (radius - half)
    return w * radius / 1000.0, w


@dataclass(frozen=True)
class StepDisturbance:
    """A step ``(dv, dw)`` added to the plant input from time ``t`` on [s, m/s, rad/s]."""

    t: float
    dv: float = 0.0
    dw: float = 0.0


@dataclass(frozen=True)
class ThetaChange:
    """The true plant becomes ``theta`` at time ``t`` (payload, floor, wear)."""

    t: float
    theta: Theta


def scheduled_theta(theta, schedule, t):
    """
    Return the parameters in force at time ``t`` under a schedule of changes.

    Parameters
    ----------
    theta : Theta
        Parameters before the first change.
    schedule : sequence of ThetaChange
        Changes, in any order.
    t : float
        Time [s].

    Returns
    -------
    Theta
        Those of the latest change at or before ``t`` (``theta`` when none).

    """
    past = [c for c in schedule if c.t <= t]
    return max(past, key=lambda c: c.t).theta if past else theta


@dataclass(frozen=True)
class BaseEffects:
    """
    Which non-ideal effects of a real Kobuki to simulate (all off: the ideal theta model).

    Attributes
    ----------
    command_encoding : bool
        int16 speed/radius encoding with its dead zones.
    accel_limiter : bool
        kobuki_core's acceleration limiter (limits from ``KobukiLimits.kobuki_accel()``).
    command_timeout : float or None
        Stop after this long without a command [s] (Kobuki: 0.6), None for never.
    command_delay : int
        Delay in control packets before a command is executed (Kobuki: 1).
    encoders : bool
        Odometry from quantized wheel encoders and dead reckoning.
    gyro : bool
        Yaw and yaw rate from a gyro with noise and bias.
    gyro_noise : float
        Gyro white noise per sample [rad/s].
    gyro_bias : float
        Gyro bias [rad/s].
    velocity_noise : tuple of float
        Standard deviation of extra Gaussian noise on measured ``(v, w)``.

    """

    command_encoding: bool = False
    accel_limiter: bool = False
    command_timeout: Optional[float] = None
    command_delay: int = 0
    encoders: bool = False
    gyro: bool = False
    gyro_noise: float = 0.002
    gyro_bias: float = 0.001
    velocity_noise: tuple = (0.0, 0.0)

    def __post_init__(self):
        for name in ('command_encoding', 'accel_limiter', 'encoders', 'gyro'):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f'effect {name} must be a bool')
        if self.command_timeout is not None and not (
                math.isfinite(self.command_timeout) and self.command_timeout > 0.0):
            raise ValueError(f'command_timeout must be > 0 or None, got {self.command_timeout}')
        if int(self.command_delay) != self.command_delay or not 0 <= self.command_delay <= 10:
            raise ValueError(f'command_delay must be an integer in [0, 10], got '
                             f'{self.command_delay!r}')
        noise = tuple(float(x) for x in self.velocity_noise)
        if len(noise) != 2 or not all(math.isfinite(x) and x >= 0.0 for x in noise):
            raise ValueError(f'velocity_noise needs two values >= 0, got {self.velocity_noise}')
        object.__setattr__(self, 'velocity_noise', noise)
        for name in ('gyro_noise', 'gyro_bias'):
            if not math.isfinite(getattr(self, name)) or (
                    name == 'gyro_noise' and getattr(self, name) < 0.0):
                raise ValueError(f'{name} must be finite (noise >= 0)')

    @classmethod
    def kobuki(cls, **overrides):
        """
        Return every effect of a real Kobuki switched on.

        Parameters
        ----------
        **overrides
            Fields to change.

        Returns
        -------
        BaseEffects
            Encoding, 0.6 s timeout, one-packet delay, encoders, gyro.

        """
        d = {'command_encoding': True, 'accel_limiter': False, 'command_timeout': 0.6,
             'command_delay': 1, 'encoders': True, 'gyro': True}
        d.update(overrides)
        return cls(**d)

    def as_dict(self):
        """Return the fields as a plain dict."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


class Odometry(NamedTuple):
    """What the base reports: the ``odom`` message's pose and twist."""

    t: float
    x: float
    y: float
    yaw: float
    v: float
    w: float


def _dyn_wheels(t, s, u, theta):
    """Robot dynamics plus the two wheels' travel (for the encoders), ``b`` in ``u[2]``."""
    v, w = s[3], s[4]
    dv = (theta.theta3 * w * w - theta.theta4 * v + u[0]) / theta.theta1
    dw = (-theta.theta5 * v * w - theta.theta6 * w + u[1]) / theta.theta2
    hb = 0.5 * u[2]
    return (v * math.cos(s[2]), v * math.sin(s[2]), w, dv, dw, v + hb * w, v - hb * w)


def _rk4_wheels(s, u, theta, dt, substeps):
    """Classical RK4 of :func:`_dyn_wheels`, unrolled (``rk4_step`` gives the same numbers)."""
    h = dt / substeps
    x, y, yaw, v, w, sr, sl = s
    a3, a4, a1 = theta.theta3, theta.theta4, 1.0 / theta.theta1
    a5, a6, a2 = theta.theta5, theta.theta6, 1.0 / theta.theta2
    u0, u1, hb = u[0], u[1], 0.5 * u[2]
    cos, sin = math.cos, math.sin

    def f(yw, vv, ww):
        return (vv * cos(yw), vv * sin(yw), ww, (a3 * ww * ww - a4 * vv + u0) * a1,
                (-a5 * vv * ww - a6 * ww + u1) * a2, vv + hb * ww, vv - hb * ww)
    for _ in range(substeps):
        k1 = f(yaw, v, w)
        k2 = f(yaw + 0.5 * h * k1[2], v + 0.5 * h * k1[3], w + 0.5 * h * k1[4])
        k3 = f(yaw + 0.5 * h * k2[2], v + 0.5 * h * k2[3], w + 0.5 * h * k2[4])
        k4 = f(yaw + h * k3[2], v + h * k3[3], w + h * k3[4])
        c = h / 6.0
        x += c * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
        y += c * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
        yaw += c * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2])
        v += c * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3])
        w += c * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4])
        sr += c * (k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5])
        sl += c * (k1[6] + 2.0 * k2[6] + 2.0 * k3[6] + k4[6])
    return [x, y, yaw, v, w, sr, sl]


@dataclass
class _Command:
    t: float
    v: float
    w: float


@dataclass
class KobukiBase:
    """
    Simulated Kobuki: the plant of the simulator and of ``fake_kobuki``.

    Use: ``reset(s0)``; each period ``command(t, v, w)`` when a command arrives, then
    ``step(t, dt)`` and ``measure()``.

    Parameters
    ----------
    theta : Theta
        True model parameters at t = 0.
    limits : KobukiLimits
        The base's own velocity limits (the firmware clamps to them).
    effects : BaseEffects
        Non-ideal effects.
    schedule : sequence of ThetaChange
        Parameter changes over time.
    disturbances : sequence of StepDisturbance
        Input disturbances.
    geometry : KobukiGeometry
        Wheels and encoders.
    seed : int
        Seed of the noise generator.
    substeps : int
        RK4 substeps per step.

    """

    theta: Theta
    limits: KobukiLimits = field(default_factory=KobukiLimits)
    effects: BaseEffects = field(default_factory=BaseEffects)
    schedule: tuple = ()
    disturbances: tuple = ()
    geometry: KobukiGeometry = field(default_factory=KobukiGeometry)
    seed: int = 0
    substeps: int = 2

    def __post_init__(self):
        self.schedule = tuple(sorted(self.schedule, key=lambda c: c.t))
        self.disturbances = tuple(self.disturbances)
        self._accel = KobukiLimits.kobuki_accel()
        self.reset()

    def reset(self, s0=(0.0, 0.0, 0.0, 0.0, 0.0), t0=0.0):
        """
        Put the base at a state and restart its clock, noise and odometry.

        Parameters
        ----------
        s0 : sequence of float
            ``[x, y, yaw, v, w]``.
        t0 : float
            Time [s].

        """
        self._rng = np.random.default_rng(self.seed)
        self.s = [float(z) for z in s0] + [0.0, 0.0]
        self.t = float(t0)
        self._pending = []
        self._last_cmd = None
        self._active = (0.0, 0.0)  # what the PID currently tracks
        self._limited = (0.0, 0.0)
        self._odom = [self.s[0], self.s[1], self.s[2]]
        self._ticks = (0, 0)
        self._gyro_yaw = self.s[2]
        self._meas = Odometry(self.t, self.s[0], self.s[1], self.s[2], self.s[3], self.s[4])
        self.n_commands = 0
        self.n_timeouts = 0

    @property
    def ground_truth(self):
        """Return the true ``Odometry`` (pose and velocities) now."""
        s = self.s
        return Odometry(self.t, s[0], s[1], wrap_angle(s[2]), s[3], s[4])

    def theta_at(self, t):
        """
        Return the true parameters at time ``t``.

        Returns
        -------
        Theta
            After the last scheduled change at or before ``t``.

        """
        return scheduled_theta(self.theta, self.schedule, t)

    def disturbance_at(self, t):
        """
        Sum of the step disturbances active at time ``t``.

        Returns
        -------
        tuple of float
            ``(dv, dw)``.

        """
        dv = dw = 0.0
        for d in self.disturbances:
            if d.t <= t:
                dv += d.dv
                dw += d.dw
        return dv, dw

    def command(self, t, v, w):
        """
        Take a velocity command as ``cmd_vel`` delivers it (non-finite ones are ignored).

        Parameters
        ----------
        t : float
            Time of arrival [s].
        v, w : float
            Command [m/s, rad/s].

        Returns
        -------
        bool
            False when the command was rejected (non-finite).

        """
        if not (math.isfinite(v) and math.isfinite(w)):
            return False
        e = self.effects
        if e.command_encoding:
            v, w = decode_command(*encode_command(v, w, self.geometry.wheel_separation),
                                  self.geometry.wheel_separation)
        v = min(max(v, -self.limits.v_max), self.limits.v_max)
        w = min(max(w, -self.limits.w_max), self.limits.w_max)
        self._pending.append(_Command(float(t), v, w))
        self.n_commands += 1
        return True

    def _select(self, t, dt):
        """Pick the command executed from ``t`` (delay, timeout, accel limiter)."""
        e = self.effects
        # a command is executed `command_delay` packets after the packet it arrived in
        if self._pending:
            cut = t - e.command_delay * dt + 1e-9
            n = 0
            for c in self._pending:  # arrival order: a prefix is ready
                if c.t > cut:
                    break
                n += 1
            if n:
                self._last_cmd = self._pending[n - 1]
                del self._pending[:n]
        target = (0.0, 0.0)
        if self._last_cmd is not None:
            target = (self._last_cmd.v, self._last_cmd.w)
            if e.command_timeout is not None and \
                    t - self._last_cmd.t > e.command_timeout + e.command_delay * dt + 1e-9:
                if target != (0.0, 0.0):
                    self.n_timeouts += 1
                self._last_cmd = None
                target = (0.0, 0.0)
        if e.accel_limiter:
            target = accel_limit(target[0], target[1], self._limited[0], self._limited[1],
                                 self._accel, dt)
        self._limited = target
        return target

    def step(self, dt):
        """
        Advance the base by ``dt`` with the command it is executing (zero-order hold).

        Parameters
        ----------
        dt : float
            Step [s] (one 20 ms packet on a Kobuki).

        Returns
        -------
        Odometry
            The measurement at the end of the step (as :meth:`measure`).

        """
        t = self.t
        u = self._select(t, dt)
        self._active = u
        dv, dw = self.disturbance_at(t)
        self._advance(t, (u[0] + dv, u[1] + dw), dt)
        self.t = t + dt
        self._meas = self._measure(dt)
        return self._meas

    def _advance(self, t, u, dt):
        """
        Integrate the drive over ``[t, t + dt]`` with the command ``u`` the PID tracks.

        The theta model here; :class:`kobuki_mrac.core.wheels.WheelBase` overrides it with the
        wheel-level physics. Updates ``self.s = [x, y, yaw, v, w, right travel, left travel]``.

        Parameters
        ----------
        t : float
            Start of the step [s].
        u : tuple of float
            ``(v, w)`` the base's PID tracks, disturbances included.
        dt : float
            Step [s].

        """
        ui = (u[0], u[1], self.geometry.wheel_separation)
        self.s = _rk4_wheels(self.s, ui, self.theta_at(t), dt, self.substeps)

    #: the attributes (lists) that hold the drive's state, copied by :meth:`fork`
    _DRIVE_STATE = ('s',)

    def fork(self):
        """
        Return an independent copy of the base (state, pending commands, noise generator).

        Commanding and stepping the copy leaves this base as it is (an oracle's prediction).

        Returns
        -------
        KobukiBase
            Of the same class, in the same state.

        """
        fork = copy.copy(self)
        for name in self._DRIVE_STATE:
            setattr(fork, name, list(getattr(self, name)))
        fork._pending = list(self._pending)
        fork._odom = list(self._odom)
        fork._rng = copy.deepcopy(self._rng)
        return fork

    def predict(self, t, commands, dt):
        """
        Return the drive's response to commands executed one per period, leaving the base as is.

        The commands are what the drive executes (after the command path: delay, encoding and
        limits are the caller's), from ``t`` on, one per period; the disturbances in force are
        added as :meth:`step` adds them. An oracle's prediction (it reads the true state).

        Parameters
        ----------
        t : float
            Start [s] (the base's time).
        commands : sequence of tuple
            ``(v, w)`` executed during each period.
        dt : float
            Period [s].

        Returns
        -------
        numpy.ndarray
            One row per period: the mean forward speed over it (what the encoders report,
            unquantized) and the yaw rate at its end (what the gyro reads, without noise or
            bias).

        """
        fork = copy.copy(self)
        for name in self._DRIVE_STATE:
            setattr(fork, name, list(getattr(self, name)))
        out = np.empty((len(commands), 2))
        for j, u in enumerate(commands):
            tj = t + j * dt
            travel = 0.5 * (fork.s[5] + fork.s[6])
            dv, dw = fork.disturbance_at(tj)
            fork._advance(tj, (u[0] + dv, u[1] + dw), dt)
            out[j] = ((0.5 * (fork.s[5] + fork.s[6]) - travel) / dt, fork.s[4])
        return out

    @property
    def wheel_travel(self):
        """Return the (left, right) wheel travel since the reset [m]."""
        return self.s[6], self.s[5]

    @property
    def executing(self):
        """Return the command ``(v, w)`` the base's PID tracked during the last step."""
        return self._active

    def measure(self):
        """
        Return the odometry the base reports now.

        Returns
        -------
        Odometry
            Pose and velocities as measured (encoders, gyro, noise as configured).

        """
        return self._meas

    def _measure(self, dt):
        e = self.effects
        s = self.s
        g = self.geometry
        v, w = s[3], s[4]
        if e.encoders:
            mpt = g.metres_per_tick
            ticks = (math.floor(s[5] / mpt), math.floor(s[6] / mpt))
            dr = (ticks[0] - self._ticks[0]) * mpt
            dl = (ticks[1] - self._ticks[1]) * mpt
            self._ticks = ticks
            v = 0.5 * (dr + dl) / dt
            w = (dr - dl) / (g.wheel_separation * dt)
        if e.gyro:
            w = s[4] + e.gyro_bias + e.gyro_noise * float(self._rng.standard_normal())
        nv, nw = e.velocity_noise
        if nv > 0.0:
            v += nv * float(self._rng.standard_normal())
        if nw > 0.0:
            w += nw * float(self._rng.standard_normal())
        if e.encoders or e.gyro:
            # dead reckoning with the measured velocities (midpoint heading)
            yaw0 = self._odom[2]
            yaw1 = yaw0 + w * dt
            ym = 0.5 * (yaw0 + yaw1)
            self._odom = [self._odom[0] + v * dt * math.cos(ym),
                          self._odom[1] + v * dt * math.sin(ym), yaw1]
            x, y, yaw = self._odom
        else:
            x, y, yaw = s[0], s[1], s[2]
        return Odometry(self.t, x, y, wrap_angle(yaw), v, w)
