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
Trajectory tracking by dynamic feedback linearization (the ``dfl`` kinematic controller).

Oriolo, De Luca, Vendittelli, "WMR control via dynamic feedback linearization: design,
implementation, and experimental validation", IEEE TCST 10(6), 2002 (the paper's "future
work"). The unicycle ``x' = v cos(yaw)``, ``y' = v sin(yaw)``, ``yaw' = w`` is extended with
one integrator, the compensator state ``xi`` (the linear velocity made a state)::

    xi' = u1 cos(yaw) + u2 sin(yaw),    v = xi,    w = (u2 cos(yaw) - u1 sin(yaw)) / xi

so that the flat outputs obey ``x'' = u1``, ``y'' = u2`` (two double integrators). They are
made to track the reference by a PD law with feedforward of the reference acceleration::

    r1 = x_r'' + kp1 (x_r - x) + kd1 (x_r' - x'),    x' = xi cos(yaw)
    r2 = y_r'' + kp2 (y_r - y) + kd2 (y_r' - y'),    y' = xi sin(yaw)

and ``(u1, u2) = (r1, r2)``. In the robot frame this is a tangential acceleration
``a_t = r1 cos(yaw) + r2 sin(yaw)`` (drives ``xi``) and a normal acceleration
``a_n = r2 cos(yaw) - r1 sin(yaw)`` (made by turning, ``w = a_n / xi``). The position error of
each axis then obeys ``e'' + kd e' + kp e = 0`` exactly, whatever the trajectory.

Velocity estimate (``velocity_source``). The paper computes ``x'``, ``y'`` from the
compensator state, ``xi cos(yaw)``, ``xi sin(yaw)``, with the measured yaw (``'xi'``: no velocity
measurement is needed, exact on a plant that executes its command). The default, ``'measured'``,
uses the measured ``v = x[0]`` when :meth:`DflController.update` gets ``x`` (odometry gives it),
and ``xi`` otherwise. Then the ``kd`` term sees the robot's real speed and ``xi``, an integrator
of the demanded acceleration, absorbs the lag and any DC-gain error of the velocity loop below.
Driving the 0.25 s ``kobuki_nominal`` velocity dynamics directly (no MRAC), the lemniscate
``Lemniscate(0.75, 20)`` is tracked with an RMS error of 14 mm (``'measured'``) against 35 mm
(``'xi'``; tangent law: 44 mm), and with kobuki_core's acceleration limiter added on the base
14 mm against 140-250 mm. Behind the MRAC both are below 0.1 mm. Its price:
on an ideal plant the odometry speed is the mean over the last period, half a period old, which
costs about 1 mm on the same lemniscate (first order in ``dt``), and in a one-axis linear
analysis with a lag ``tau`` the loop is less damped (:class:`DflController`).

Discrete implementation. The command is held for one control period ``dt``. Over the period the
continuous compensator's ``xi`` ramps from ``xi_k`` to ``xi_k + a_t dt`` (exact for a held
``a_t``), so the held linear velocity is its mean ``v_c = xi_k + a_t dt / 2`` and
``w_c = a_n / v_c``, which makes the held normal acceleration ``v_c w_c`` equal to ``a_n``; the
state then advances ``xi_{k+1} = xi_k + a_t dt``. To make the hold second order in ``dt``,
``(a_t, a_n)`` are evaluated in the middle of the period: the feedforward ``(x_r'', y_r'')`` is
extrapolated half a period from the last two reference samples (a finite-difference jerk; none
after :meth:`DflController.reset` or a gap in time) and ``r`` is resolved on the heading the
robot will have half a period ahead (a second pass with the first pass's turn rate). With
``velocity_source='xi'`` the remaining error on a perfect plant is about 11 um RMS on the
lemniscate at 50 Hz and scales with ``dt^2`` (without these two steps it was 0.5 mm).

Singularity. The paper (section III) notes that the dynamic compensator is singular at
``xi = v = 0``, when the unicycle is not rolling, and that this singularity is structural for
nonholonomic systems; for trajectory tracking the law is well defined along a persistent
reference (one whose speed never vanishes) provided the compensator state is initialised away
from zero, which is what the paper does for its tracking runs instead of starting it at rest. A
robot starting at rest, or a reference that stops, meets it. Our guard replaces the divisor of
``w = a_n / v_c`` by ``sign * max(|v_c|, xi_min, |r| / w_cap)`` (``|r|`` the norm of the
demanded acceleration; ``w_cap`` defaults to the limits' ``w_max``). ``sign`` is that of
``v_c`` when ``|v_c| >= xi_min``; inside the band ``|v_c| < xi_min`` it is the sign of the
reference speed (of ``xi`` when the reference is at rest, +1, forwards, when both are zero).
The two bounds do different jobs:

* ``xi_min`` (default 0.05 m/s) removes the division by zero: ``|w_c| <= |a_n| / xi_min``;
* ``|r| / w_cap`` bounds the turn rate, ``|w_c| <= w_cap``: at low speed or far from the
  reference the robot turns towards the demanded acceleration at ``w_cap sin(angle)`` while it
  accelerates with ``a_t = |r| cos(angle)``. Without it the DFL's implicit heading gain
  ``|r| / xi`` is unbounded near rest, and against a lagging turn rate it hunts between
  ``+-w_max`` while the curvature-keeping saturation pins ``v`` (and ``xi``) near zero: a robot
  started at rest behind the lemniscate never got going.

Only the divisor is guarded: the state ``xi`` and the command ``v_c`` are left alone, so a
robot at rest on a reference at rest stays exactly at rest (no creep at ``xi_min``), and a
robot at rest with a moving reference gets ``a_t`` from the PD law (``kd v_r`` and the growing
position error), which drives ``xi`` away from zero within a few periods. While the guard is on,
the normal acceleration is smaller than demanded (the linearization does not hold; it is never
infinite). In steady tracking of the package's trajectories it is off. ``guard_active`` and
``guard_count`` of :class:`DflController` tell whether and how often it was used. A switch to the
tangent law near zero speed was not chosen: its gains vanish with the reference speed and the
switch would need a bumpless transfer of ``xi``.

Limits and anti-windup. ``xi' = a_t`` is clipped to the limits' linear acceleration bounds
(``a_max`` when ``|xi|`` grows, ``a_min`` when it shrinks; none by default) so that ``xi`` can
follow a base with kobuki_core's limiter. ``(v_c, w_c)`` is scaled into the limits keeping its
curvature (:func:`kobuki_mrac.core.model.saturate`); when it is scaled, ``xi_{k+1}`` is set to
the linear velocity actually commanded, so the compensator never runs ahead of the command; in
all cases ``xi`` is clipped to ``[-v_cap, v_cap]``, ``v_cap = min(v_max, xi_max)``. The angular
acceleration limits are left to the base. A non-finite input gives the command ``(0, 0)`` and
``xi = 0``.
"""

from dataclasses import dataclass, replace
import math
from typing import Optional

from kobuki_mrac.core.kinematic import KinematicOutput, tracking_error
from kobuki_mrac.core.model import KobukiLimits, saturate

__all__ = ['DflGains', 'DflController', 'flat_acceleration', 'resolve', 'VELOCITY_SOURCES']

#: where the flat-output velocity ``(x', y')`` comes from
VELOCITY_SOURCES = ('xi', 'measured')


@dataclass(frozen=True)
class DflGains:
    """
    Gains of the dynamic feedback linearization law.

    The flat-output errors ``e_x = x_r - x`` and ``e_y = y_r - y`` obey
    ``e'' + kd e' + kp e = 0`` per axis, so each axis has the characteristic polynomial
    ``s^2 + kd s + kp``, natural frequency ``sqrt(kp)`` and damping ``kd / (2 sqrt(kp))``. The
    defaults ``kp = 4``, ``kd = 4`` put a double pole at -2 rad/s (critically damped, no
    overshoot of the error): a position bandwidth half of the 4 rad/s of the Kobuki velocity
    loop (0.25 s time constant, ``kobuki_nominal``) and 50 times slower than the 50 Hz control
    rate; a 0.1 m error asks for 0.4 m/s^2, inside kobuki_core's 0.5 m/s^2 limiter.

    Attributes
    ----------
    kp1, kp2 : float
        Proportional gains on the x and y position errors [1/s^2], > 0.
    kd1, kd2 : float
        Derivative gains on the x and y velocity errors [1/s], > 0.
    xi_min : float
        Singularity guard [m/s], > 0: the divisor of ``w = a_n / xi`` is at least ``xi_min`` in
        magnitude.
    xi_max : float or None
        Optional cap on ``|xi|`` and on the commanded ``|v|`` [m/s], > ``xi_min``; None for the
        limits' ``v_max`` only.
    w_cap : float or None
        Turn-rate guard [rad/s], > 0: the divisor is at least ``|r| / w_cap``, so
        ``|w_c| <= w_cap``; None for the limits' ``w_max`` (``inf``: no bound).

    """

    kp1: float = 4.0
    kp2: float = 4.0
    kd1: float = 4.0
    kd2: float = 4.0
    xi_min: float = 0.05
    xi_max: Optional[float] = None
    w_cap: Optional[float] = None

    def __post_init__(self):
        for name in ('kp1', 'kp2', 'kd1', 'kd2', 'xi_min'):
            val = getattr(self, name)
            if (isinstance(val, bool) or not isinstance(val, (int, float))
                    or not math.isfinite(val) or val <= 0.0):
                raise ValueError(f'DFL gain {name} must be finite and > 0, got {val!r}')
            object.__setattr__(self, name, float(val))
        if self.xi_max is not None:
            val = self.xi_max
            if (isinstance(val, bool) or not isinstance(val, (int, float)) or math.isnan(val)
                    or val <= self.xi_min):
                raise ValueError(f'DFL xi_max must be > xi_min ({self.xi_min}) or None, '
                                 f'got {val!r}')
            object.__setattr__(self, 'xi_max', float(val))
        if self.w_cap is not None:
            val = self.w_cap
            if (isinstance(val, bool) or not isinstance(val, (int, float)) or math.isnan(val)
                    or val <= 0.0):
                raise ValueError(f'DFL w_cap must be > 0 or None, got {val!r}')
            object.__setattr__(self, 'w_cap', float(val))

    @classmethod
    def from_poles(cls, omega, zeta=1.0, **kwargs):
        """
        Build gains from the closed-loop poles of each axis.

        Parameters
        ----------
        omega : float
            Natural frequency [rad/s], > 0.
        zeta : float
            Damping [-], > 0 (1: critically damped).
        **kwargs
            Other fields (``xi_min``, ``xi_max``, ``w_cap``).

        Returns
        -------
        DflGains
            ``kp = omega^2``, ``kd = 2 zeta omega`` on both axes.

        """
        for name, val in (('omega', omega), ('zeta', zeta)):
            if not isinstance(val, (int, float)) or not math.isfinite(val) or val <= 0.0:
                raise ValueError(f'{name} must be finite and > 0, got {val!r}')
        kp = float(omega) ** 2
        kd = 2.0 * float(zeta) * float(omega)
        return cls(kp1=kp, kp2=kp, kd1=kd, kd2=kd, **kwargs)


def flat_acceleration(q, v, ref, gains, feedforward=None):
    """
    Return the flat-output acceleration demanded by the PD law with feedforward.

    Parameters
    ----------
    q : sequence of float
        Robot pose ``[x, y, yaw]``.
    v : float
        Linear velocity used for ``x' = v cos(yaw)``, ``y' = v sin(yaw)`` [m/s].
    ref : RefSample
        Reference (uses x, y, xd, yd and, without ``feedforward``, xdd, ydd).
    gains : DflGains
        PD gains.
    feedforward : tuple of float, optional
        ``(x_r'', y_r'')`` to use instead of ``(ref.xdd, ref.ydd)`` [m/s^2].

    Returns
    -------
    tuple of float
        ``(r1, r2)`` in the world frame [m/s^2].

    """
    xdd, ydd = (ref.xdd, ref.ydd) if feedforward is None else feedforward
    c, s = math.cos(q[2]), math.sin(q[2])
    r1 = xdd + gains.kp1 * (ref.x - q[0]) + gains.kd1 * (ref.xd - v * c)
    r2 = ydd + gains.kp2 * (ref.y - q[1]) + gains.kd2 * (ref.yd - v * s)
    return r1, r2


def resolve(r1, r2, yaw):
    """
    Resolve a world-frame acceleration along and across a heading.

    Parameters
    ----------
    r1, r2 : float
        Acceleration in the world frame [m/s^2].
    yaw : float
        Heading [rad].

    Returns
    -------
    tuple of float
        ``(a_t, a_n)``: tangential (drives ``xi``) and normal (``xi w``) components [m/s^2].

    """
    c, s = math.cos(yaw), math.sin(yaw)
    return r1 * c + r2 * s, r2 * c - r1 * s


class DflController:
    """
    Dynamic feedback linearization tracking controller with a singularity guard.

    Same interface as :class:`kobuki_mrac.core.kinematic.KinematicController`. The compensator
    state ``xi`` is the linear velocity the controller commands; it is integrated over the
    control period ``dt`` at every :meth:`update`, so call it exactly once per period. After an
    update, ``guard_active`` tells whether the singularity guard replaced the divisor
    ``v_c`` and ``guard_count`` counts such updates since :meth:`reset`.

    In front of a velocity loop with lag ``tau`` (one axis, linear) the characteristic polynomial
    is ``tau s^3 + s^2 + kd s + kp`` with ``velocity_source='measured'`` and
    ``tau s^3 + (1 + tau kd) s^2 + kd s + kp`` with ``'xi'``; for ``tau = 0.25 s`` and the
    default gains the dominant poles have damping 0.38 and 0.69 respectively (both stable;
    Routh: ``kd > tau kp`` for ``'measured'``). ``'measured'`` nevertheless tracks better on the
    lagging plant because ``xi`` then integrates the real speed error (module docstring).

    Parameters
    ----------
    gains : DflGains, optional
        PD gains and guard; defaults of :class:`DflGains`.
    limits : KobukiLimits, optional
        Velocity limits applied to the output (curvature kept); ``KobukiLimits()`` by default.
    dt : float
        Control period [s], > 0 (the Kobuki's 50 Hz: 0.02).
    velocity_source : str
        ``'measured'`` (default: ``x' = v cos(yaw)`` with ``v = x[0]`` when :meth:`update` gets
        ``x``, else ``xi``) or ``'xi'`` (the paper's choice: always ``x' = xi cos(yaw)``).

    """

    def __init__(self, gains=None, limits=None, dt=0.02, velocity_source='measured'):
        self.gains = gains if gains is not None else DflGains()
        self.limits = limits if limits is not None else KobukiLimits()
        if not isinstance(dt, (int, float)) or not math.isfinite(dt) or dt <= 0.0:
            raise ValueError(f'DFL control period dt must be finite and > 0, got {dt!r}')
        if velocity_source not in VELOCITY_SOURCES:
            raise ValueError(f'unknown velocity_source {velocity_source!r}; known: '
                             f'{", ".join(VELOCITY_SOURCES)}')
        self.dt = float(dt)
        self.velocity_source = velocity_source
        v_cap = self.limits.v_max
        if self.gains.xi_max is not None:
            v_cap = min(v_cap, self.gains.xi_max)
        self._v_cap = v_cap
        self._out_limits = replace(self.limits, v_max=v_cap)
        self._w_cap = self.gains.w_cap if self.gains.w_cap is not None else self.limits.w_max
        self._xi = 0.0
        self._ff_prev = None
        self.guard_active = False
        self.guard_count = 0

    @property
    def xi(self):
        """Compensator state: the linear velocity at the next update [m/s]."""
        return self._xi

    def _clip(self, v):
        """Clip a speed to the speed cap."""
        return min(max(v, -self._v_cap), self._v_cap)

    def reset(self, q0=None, x0=None):
        """
        Reset the compensator.

        Parameters
        ----------
        q0 : sequence of float, optional
            Initial pose (unused: the law needs no pose memory).
        x0 : sequence of float, optional
            Measured initial ``[v, w]``; ``xi`` starts at ``x0[0]`` (clipped to the speed cap),
            at 0 (rest) when not given.

        """
        xi = 0.0
        if x0 is not None:
            xi = float(x0[0])
            if not math.isfinite(xi):
                raise ValueError(f'initial linear velocity must be finite, got {xi!r}')
        self._xi = self._clip(xi)
        self._ff_prev = None
        self.guard_active = False
        self.guard_count = 0

    def _sign(self, ref_v):
        """Return the direction of motion used inside the guard band."""
        if ref_v > 0.0:
            return 1.0
        if ref_v < 0.0:
            return -1.0
        return -1.0 if self._xi < 0.0 else 1.0

    def update(self, t, q, ref, x=None):
        """
        Compute the command for one control period and advance the compensator by ``dt``.

        Parameters
        ----------
        t : float
            Time [s] (the law is time invariant; the reference carries the time).
        q : sequence of float
            Measured pose ``[x, y, yaw]``.
        ref : RefSample
            Reference at ``t`` (uses x, y, yaw, v, xd, yd, xdd, ydd).
        x : sequence of float, optional
            Measured ``[v, w]``; ``v`` is used with ``velocity_source='measured'``.

        Returns
        -------
        KinematicOutput
            The saturated command ``(v_c, w_c)``, the eq. (4.1) errors ``e1, e2, e3`` (for
            reporting) and whether the command was scaled into the limits.

        """
        e1, e2, e3 = tracking_error(q, ref)
        xi = self._xi
        dt = self.dt
        v_fb = xi
        if self.velocity_source == 'measured' and x is not None:
            v_fb = float(x[0])
        r1, r2 = flat_acceleration(q, v_fb, ref, self.gains, self._feedforward(ref))
        # First pass at the measured heading, second at the heading the robot will have in the
        # middle of the period (turning at the first pass's saturated rate).
        r_norm = math.hypot(r1, r2)
        a_t, a_n = resolve(r1, r2, q[2])
        a_t = self._accel_clip(xi, a_t)
        _, w_1, _ = saturate(*self._command(xi, a_t, a_n, r_norm, ref.v)[:2], self._out_limits)
        a_t, a_n = resolve(r1, r2, q[2] + 0.5 * w_1 * dt)
        a_t = self._accel_clip(xi, a_t)
        v_c, w_c, self.guard_active = self._command(xi, a_t, a_n, r_norm, ref.v)
        if self.guard_active:
            self.guard_count += 1
        v_s, w_s, scale = saturate(v_c, w_c, self._out_limits)
        saturated = scale > 1.0
        if saturated:
            xi_next = v_s  # anti-windup: the compensator follows the command actually sent
        else:
            xi_next = xi + a_t * dt
        self._xi = self._clip(xi_next) if math.isfinite(xi_next) else 0.0
        return KinematicOutput(v_s, w_s, e1, e2, e3, saturated)

    def _accel_clip(self, xi, a_t):
        """Clip the compensator input ``xi' = a_t`` to the limits' linear acceleration bounds."""
        # speeding up (|xi| grows) uses a_max, slowing down a_min, as model.accel_limit does
        growing = a_t * (xi if xi != 0.0 else a_t) > 0.0
        lim = self.limits.a_max if growing else self.limits.a_min
        if lim is None or not math.isfinite(a_t):
            return a_t
        return min(max(a_t, -lim), lim)

    def _command(self, xi, a_t, a_n, r_norm, ref_v):
        """Return the held ``(v_c, w_c)`` and whether the guard replaced the divisor ``v_c``."""
        v_c = xi + 0.5 * a_t * self.dt
        if not math.isfinite(v_c):
            return v_c, v_c, False  # saturate() turns it into (0, 0)
        mag = max(self.gains.xi_min, r_norm / self._w_cap)
        if abs(v_c) >= mag:
            return v_c, a_n / v_c, False
        if abs(v_c) >= self.gains.xi_min:
            sign = 1.0 if v_c > 0.0 else -1.0
        else:
            sign = self._sign(ref_v)
        return v_c, a_n / (sign * mag), True

    def _feedforward(self, ref):
        """Extrapolate the reference acceleration to the middle of the period."""
        xdd, ydd = ref.xdd, ref.ydd
        prev, self._ff_prev = self._ff_prev, (ref.t, xdd, ydd)
        if prev is None:
            return xdd, ydd
        h = ref.t - prev[0]
        if not (0.0 < h <= 2.5 * self.dt):
            return xdd, ydd  # first sample after a gap or a jump in time: no extrapolation
        k = 0.5 * self.dt / h
        return xdd + k * (xdd - prev[1]), ydd + k * (ydd - prev[2])
