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
Robot model of section 3: unicycle kinematics and the PID-closed velocity dynamics.

The state of the base is ``s = [x, y, yaw, v, w]`` (position in m, yaw in rad, linear velocity
in m/s, angular velocity in rad/s); its input is the velocity command ``u = [v_ref, w_ref]`` that
the Kobuki's own wheel PID loops track. The velocity dynamics (De La Cruz & Carelli 2006, Martins
et al. 2008; paper section 3) are

    v' = (theta3 / theta1) w^2 - (theta4 / theta1) v + v_ref / theta1
    w' = -(theta5 / theta2) v w - (theta6 / theta2) w + w_ref / theta2

``theta1`` and ``theta2`` act as time constants [s], ``theta4`` and ``theta6`` as inverse DC gains
[-], ``theta3`` [s m / rad^2] and ``theta5`` [s / m] are proportional to the distance of the
centre of mass ahead of the axle and vanish for a symmetric base.
"""

from dataclasses import dataclass, fields
import math
from typing import NamedTuple, Optional

import numpy as np

from kobuki_mrac.core.angles import wrap_angle  # noqa: F401 (part of this module's API)
from kobuki_mrac.core.fields import documented
from kobuki_mrac.core.names import lookup

__all__ = [
    'Theta', 'KobukiGeometry', 'KobukiLimits', 'THETA_SET_NAMES', 'theta_set',
    'velocity_dynamics', 'unicycle', 'robot_dynamics', 'rk4_step', 'jacobian',
    'equilibria', 'sdc_matrices', 'ideal_controller_params', 'saturate', 'wrap_angle',
    'Equilibrium', 'accel_limit', 'ideal_controller_params_zoh', 'zoh_ideal_tuple',
]


@dataclass(frozen=True)
class Theta:
    """
    The six parameters of the PID-closed velocity dynamics (paper section 3).

    Attributes
    ----------
    theta1 : float
        Linear time constant [s], > 0.
    theta2 : float
        Angular time constant [s], > 0.
    theta3 : float
        Centripetal coupling in the v channel [s m / rad^2] (centre of mass offset).
    theta4 : float
        Inverse DC gain of the v channel [-], > 0 (1 = the PID reaches the command).
    theta5 : float
        Coupling v w in the w channel [s / m] (centre of mass offset).
    theta6 : float
        Inverse DC gain of the w channel [-], > 0.

    """

    theta1: float
    theta2: float
    theta3: float
    theta4: float
    theta5: float
    theta6: float

    def __post_init__(self):
        for f in fields(self):
            val = getattr(self, f.name)
            if not isinstance(val, (int, float)) or not math.isfinite(val):
                raise ValueError(f'{f.name} must be a finite number, got {val!r}')
            object.__setattr__(self, f.name, float(val))
        for name in ('theta1', 'theta2', 'theta4', 'theta6'):
            if getattr(self, name) <= 0.0:
                raise ValueError(f'{name} must be > 0, got {getattr(self, name)}')

    def as_array(self):
        """
        Return the parameters as an array.

        Returns
        -------
        numpy.ndarray
            ``[theta1, ..., theta6]``, shape (6,).

        """
        return np.array([self.theta1, self.theta2, self.theta3,
                         self.theta4, self.theta5, self.theta6])

    @classmethod
    def from_array(cls, a):
        """
        Build from a sequence of six numbers.

        Parameters
        ----------
        a : sequence of float
            ``[theta1, ..., theta6]``.

        Returns
        -------
        Theta
            The validated parameter set.

        """
        vals = [float(x) for x in a]
        if len(vals) != 6:
            raise ValueError(f'theta needs 6 values, got {len(vals)}')
        return cls(*vals)

    def scaled(self, factors):
        """
        Return a copy with each parameter multiplied by a factor.

        Parameters
        ----------
        factors : sequence of float
            Six multipliers.

        Returns
        -------
        Theta
            ``theta_i * factors_i``.

        """
        return Theta.from_array(self.as_array() * np.asarray(factors, dtype=float))

    def replace(self, **changes):
        """
        Return a copy with some parameters replaced.

        Returns
        -------
        Theta
            The new parameter set.

        """
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        d.update(changes)
        return Theta(**d)

    def time_constants(self):
        """
        Time constants and DC gains the parameters imply near rest.

        Returns
        -------
        dict
            ``tau_v = theta1 / theta4`` [s], ``tau_w = theta2 / theta6`` [s],
            ``gain_v = 1 / theta4``, ``gain_w = 1 / theta6``.

        """
        return {'tau_v': self.theta1 / self.theta4, 'tau_w': self.theta2 / self.theta6,
                'gain_v': 1.0 / self.theta4, 'gain_w': 1.0 / self.theta6}


def _theta_sets():
    # A function, not a module-level dict: no mutable module state.
    return {
        # ASSUMPTION until identified on a real Kobuki (no theta has been published for it):
        # 0.25 s time constants, unity DC gains, centre of mass on the axle. Identify
        # yours with `kobuki_mrac tune BAG`.
        'kobuki_nominal': Theta(0.25, 0.25, 0.0, 1.0, 0.0, 1.0),
        # Pioneer 3-DX, identified by Martins et al. 2008 (Control Engineering Practice 16).
        'pioneer3dx': Theta(0.2604, 0.2509, -0.000499, 0.9965, 0.00263, 1.0768),
    }


THETA_SET_NAMES = ('kobuki_nominal', 'pioneer3dx')


def theta_set(name):
    """
    Return a named parameter set.

    Parameters
    ----------
    name : str
        ``'kobuki_nominal'`` (an assumption: 0.25 s time constants, unity gains, no centre of
        mass offset; no identified set exists for a Kobuki) or ``'pioneer3dx'`` (Martins et al.
        2008).

    Returns
    -------
    Theta
        The parameter set.

    """
    return lookup(_theta_sets(), name, 'theta set')


@dataclass(frozen=True)
class KobukiGeometry:
    """
    Kobuki wheel geometry and encoder resolution (Kobuki documentation).

    Attributes
    ----------
    wheel_radius : float
        [m].
    wheel_separation : float
        Distance between the wheel contact points [m].
    ticks_per_rev : float
        Encoder ticks per wheel revolution.

    """

    wheel_radius: float = 0.035
    wheel_separation: float = 0.230
    ticks_per_rev: float = 2578.33

    def __post_init__(self):
        for f in fields(self):
            val = getattr(self, f.name)
            if not math.isfinite(val) or val <= 0.0:
                raise ValueError(f'{f.name} must be finite and > 0, got {val!r}')

    @property
    def metres_per_tick(self):
        """Return the wheel travel per encoder tick [m]."""
        return 2.0 * math.pi * self.wheel_radius / self.ticks_per_rev


@dataclass(frozen=True)
class KobukiLimits:
    """
    Velocity and optional acceleration limits of the base.

    Attributes
    ----------
    v_max : float
        Maximum |v| [m/s] (Kobuki: 0.7).
    w_max : float
        Maximum |w| [rad/s] (Kobuki: pi).
    a_max, a_min : float or None
        Linear acceleration and deceleration limits [m/s^2] (kobuki_core's optional limiter:
        0.5 and 0.6), None for none.
    alpha_max, alpha_min : float or None
        Angular acceleration and deceleration limits [rad/s^2] (3.5 and 4.2), None for none.

    """

    v_max: float = documented(
        0.7, 'Velocity limit |v| <= v_max [m/s] (.inf: none; Kobuki 0.7).', unit='m/s',
        lo=1e-3, hi=math.inf)
    w_max: float = documented(
        math.pi, 'Velocity limit |w| <= w_max [rad/s] (.inf: none; Kobuki pi).', unit='rad/s',
        lo=1e-3, hi=math.inf)
    a_max: Optional[float] = documented(
        None, 'Linear acceleration limit [m/s^2] (0: none; kobuki_core limiter 0.5).',
        unit='m/s^2', lo=0.0, hi=1000.0)
    a_min: Optional[float] = documented(
        None, 'Linear deceleration limit [m/s^2] (0: none; kobuki_core limiter 0.6).',
        unit='m/s^2', lo=0.0, hi=1000.0)
    alpha_max: Optional[float] = documented(
        None, 'Angular acceleration limit [rad/s^2] (0: none; kobuki_core limiter 3.5).',
        unit='rad/s^2', lo=0.0, hi=1000.0)
    alpha_min: Optional[float] = documented(
        None, 'Angular deceleration limit [rad/s^2] (0: none; kobuki_core limiter 4.2).',
        unit='rad/s^2', lo=0.0, hi=1000.0)

    def __post_init__(self):
        for f in fields(self):
            val = getattr(self, f.name)
            if val is None and f.name not in ('v_max', 'w_max'):
                continue
            if not isinstance(val, (int, float)) or math.isnan(val) or val <= 0.0:
                raise ValueError(f'limit {f.name} must be > 0, got {val!r}')

    @classmethod
    def unlimited(cls):
        """
        Return limits that never bind (the paper's simulations).

        Returns
        -------
        KobukiLimits
            Infinite velocity limits, no acceleration limits.

        """
        return cls(v_max=math.inf, w_max=math.inf)

    @classmethod
    def kobuki_accel(cls):
        """
        Return the Kobuki limits with kobuki_core's acceleration limiter.

        Returns
        -------
        KobukiLimits
            0.7 m/s, pi rad/s, +0.5/-0.6 m/s^2, +3.5/-4.2 rad/s^2.

        """
        return cls(a_max=0.5, a_min=0.6, alpha_max=3.5, alpha_min=4.2)

    def within(self, v, w, tol=1e-9):
        """
        Tell whether a command is inside the velocity limits.

        Returns
        -------
        bool
            True when finite and |v| <= v_max and |w| <= w_max (with a tolerance).

        """
        return (math.isfinite(v) and math.isfinite(w)
                and abs(v) <= self.v_max + tol and abs(w) <= self.w_max + tol)


def saturate(v, w, limits):
    """
    Scale a velocity command into the limits, keeping its curvature.

    Both components are divided by the same factor ``max(1, |v| / v_max, |w| / w_max)``, so the
    robot follows the same arc, only slower. A non-finite input gives ``(0, 0)``.

    Parameters
    ----------
    v, w : float
        Command [m/s], [rad/s].
    limits : KobukiLimits
        Velocity limits.

    Returns
    -------
    tuple of float
        ``(v, w, scale)`` with ``scale >= 1`` the factor applied (1 when inside).

    """
    if not (math.isfinite(v) and math.isfinite(w)):
        return 0.0, 0.0, math.inf
    s = max(1.0, abs(v) / limits.v_max, abs(w) / limits.w_max)
    if s > 1.0:
        v = v / s
        w = w / s
        # guard against rounding just past the bound
        v = min(max(v, -limits.v_max), limits.v_max)
        w = min(max(w, -limits.w_max), limits.w_max)
    return v, w, s


def _rate_limit(new, old, up, down, dt):
    if up is None and down is None:
        return new
    # speeding up (|value| grows in the same direction) uses `up`, slowing down uses `down`
    growing = (new - old) * (old if old != 0.0 else new) > 0.0
    lim = up if growing else down
    if lim is None:
        return new
    step = lim * dt
    return min(max(new, old - step), old + step)


def accel_limit(v, w, v_prev, w_prev, limits, dt):
    """
    Limit the change of a command to the acceleration limits, as kobuki_core's limiter does.

    Parameters
    ----------
    v, w : float
        New command [m/s], [rad/s].
    v_prev, w_prev : float
        Previous command.
    limits : KobukiLimits
        ``a_max``/``a_min`` and ``alpha_max``/``alpha_min`` (None: no limit).
    dt : float
        Time since the previous command [s].

    Returns
    -------
    tuple of float
        ``(v, w)`` limited.

    """
    return (_rate_limit(v, v_prev, limits.a_max, limits.a_min, dt),
            _rate_limit(w, w_prev, limits.alpha_max, limits.alpha_min, dt))


def velocity_dynamics(t, x, u, theta):
    """
    Velocity dynamics of section 3 (the model above eq. (3.17)).

    Parameters
    ----------
    t : float
        Time [s] (unused: the model is time invariant).
    x : sequence of float
        ``[v, w]``.
    u : sequence of float
        ``[v_ref, w_ref]``, the command the base's PID tracks.
    theta : Theta
        Model parameters.

    Returns
    -------
    tuple of float
        ``(v', w')``.

    """
    v, w = x[0], x[1]
    dv = (theta.theta3 * w * w - theta.theta4 * v + u[0]) / theta.theta1
    dw = (-theta.theta5 * v * w - theta.theta6 * w + u[1]) / theta.theta2
    return dv, dw


def unicycle(t, q, u, params=None):
    """
    Unicycle kinematics, eq. (3.2).

    Parameters
    ----------
    t : float
        Time [s] (unused).
    q : sequence of float
        ``[x, y, yaw]``.
    u : sequence of float
        ``[v, w]``.
    params : None
        Unused; kept for the ``(t, x, u, params)`` convention.

    Returns
    -------
    tuple of float
        ``(x', y', yaw')``.

    """
    return u[0] * math.cos(q[2]), u[0] * math.sin(q[2]), u[1]


def robot_dynamics(t, s, u, theta):
    """
    Full model: unicycle kinematics driven by the velocity dynamics.

    Parameters
    ----------
    t : float
        Time [s].
    s : sequence of float
        ``[x, y, yaw, v, w]``.
    u : sequence of float
        ``[v_ref, w_ref]``.
    theta : Theta
        Model parameters.

    Returns
    -------
    tuple of float
        ``(x', y', yaw', v', w')``.

    """
    v, w = s[3], s[4]
    dv = (theta.theta3 * w * w - theta.theta4 * v + u[0]) / theta.theta1
    dw = (-theta.theta5 * v * w - theta.theta6 * w + u[1]) / theta.theta2
    return v * math.cos(s[2]), v * math.sin(s[2]), w, dv, dw


def rk4_step(f, t, s, u, params, dt, substeps=1):
    """
    Integrate ``s' = f(t, s, u, params)`` over ``dt`` with ``u`` held (zero-order hold).

    Parameters
    ----------
    f : callable
        Right-hand side ``f(t, s, u, params) -> sequence``.
    t : float
        Start time [s].
    s : sequence of float
        State at ``t``.
    u : sequence of float
        Input, held constant over the step.
    params : object
        Passed to ``f``.
    dt : float
        Step [s].
    substeps : int
        Number of classical Runge-Kutta 4 substeps.

    Returns
    -------
    list of float
        State at ``t + dt``.

    """
    h = dt / substeps
    s = list(s)
    n = len(s)
    for i in range(substeps):
        ti = t + i * h
        k1 = f(ti, s, u, params)
        s2 = [s[j] + 0.5 * h * k1[j] for j in range(n)]
        k2 = f(ti + 0.5 * h, s2, u, params)
        s3 = [s[j] + 0.5 * h * k2[j] for j in range(n)]
        k3 = f(ti + 0.5 * h, s3, u, params)
        s4 = [s[j] + h * k3[j] for j in range(n)]
        k4 = f(ti + h, s4, u, params)
        s = [s[j] + h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]) for j in range(n)]
    return s


def jacobian(x, theta):
    """
    Jacobian of the zero-input velocity dynamics, eq. (3.18).

    Parameters
    ----------
    x : sequence of float
        Operating point ``[v, w]``.
    theta : Theta
        Model parameters.

    Returns
    -------
    numpy.ndarray
        2x2 matrix ``d f / d x`` at ``x``.

    """
    v, w = x[0], x[1]
    t1, t2, t3, t4, t5, t6 = theta.as_array()
    return np.array([[-t4 / t1, 2.0 * t3 / t1 * w],
                     [-t5 / t2 * w, -t5 / t2 * v - t6 / t2]])


class Equilibrium(NamedTuple):
    """An equilibrium ``(v, w)`` of the zero-input velocity dynamics."""

    v: float
    w: float


def equilibria(theta):
    """
    Equilibria of the zero-input velocity dynamics (section 3, corrected).

    The origin always is one. When ``-theta4 theta6 / (theta3 theta5) > 0`` two more exist at
    ``v = -theta6 / theta5``, ``w = +-sqrt(-theta4 theta6 / (theta3 theta5))``; the paper's
    ``v = -theta6 / theta2`` is a typo (doc/paper_errata.md). For a Kobuki (theta3, theta5 ~ 0)
    they lie far outside the operating range.

    Parameters
    ----------
    theta : Theta
        Model parameters.

    Returns
    -------
    list of Equilibrium
        The origin first.

    """
    out = [Equilibrium(0.0, 0.0)]
    t3, t4, t5, t6 = theta.theta3, theta.theta4, theta.theta5, theta.theta6
    if t3 != 0.0 and t5 != 0.0:
        r = -t4 * t6 / (t3 * t5)
        if r > 0.0:
            v = -t6 / t5
            out.append(Equilibrium(v, math.sqrt(r)))
            out.append(Equilibrium(v, -math.sqrt(r)))
    return out


def sdc_matrices(x, theta):
    """
    State-dependent coefficient form ``f(x) = A(x) x`` and input matrix ``B``.

    Our decision on a point the paper leaves open ("linearize at the origin or at the operating
    point", doc/paper_errata.md): the drift of the velocity dynamics factors exactly as

        A(x) = [[-theta4 / theta1,  theta3 w / theta1],
                [-theta5 w / theta2, -theta6 / theta2]],   B = diag(1 / theta1, 1 / theta2),

    which equals the Jacobian (3.18) at the origin and is exact, not a local approximation,
    everywhere else. The ideal MRAC parameters computed from it give perfect model following on
    the nonlinear plant.

    Parameters
    ----------
    x : sequence of float
        ``[v, w]``.
    theta : Theta
        Model parameters.

    Returns
    -------
    tuple of numpy.ndarray
        ``(A, B)``, each 2x2.

    """
    w = x[1]
    t1, t2, t3, t4, t5, t6 = theta.as_array()
    a = np.array([[-t4 / t1, t3 * w / t1], [-t5 * w / t2, -t6 / t2]])
    b = np.diag([1.0 / t1, 1.0 / t2])
    return a, b


def ideal_controller_params(theta, a_m, b_m, w=0.0):
    """
    Ideal MRAC parameters ``theta_c^0`` for perfect model following (section 4).

    With ``u_ref = M u_c - L x``, ``A_CL = A - B L = A_m`` and ``B_CL = B M = B_m`` give
    ``m1 = b_m1 / b1, m2 = m3 = 0, m4 = b_m2 / b2, l1 = (a1 + a_m1) / b1, l2 = a2 / b1,
    l3 = a3 / b2, l4 = (a4 + a_m2) / b2`` with ``b1 = 1 / theta1``, ``b2 = 1 / theta2`` and
    ``a1..a4`` from :func:`sdc_matrices` at the current ``w`` (so ``l2 = theta3 w``,
    ``l3 = -theta5 w``; both vanish for a symmetric base).

    Parameters
    ----------
    theta : Theta
        Model parameters (true, or the current estimate).
    a_m : sequence of float
        ``[a_m1, a_m2]`` > 0, the reference model poles [1/s].
    b_m : sequence of float
        ``[b_m1, b_m2]``, the reference model input gains [1/s].
    w : float
        Current angular velocity [rad/s].

    Returns
    -------
    numpy.ndarray
        ``theta_c = [m1, m2, m3, m4, l1, l2, l3, l4]``.

    """
    t1, t2, t3, t4, t5, t6 = theta.theta1, theta.theta2, theta.theta3, theta.theta4, \
        theta.theta5, theta.theta6
    return np.array([b_m[0] * t1, 0.0, 0.0, b_m[1] * t2,
                     a_m[0] * t1 - t4, t3 * w, -t5 * w, a_m[1] * t2 - t6])


def ideal_controller_params_zoh(theta, a_m, b_m, w, dt):
    """
    Ideal MRAC parameters for a command held over each control period (zero-order hold).

    The sampled-data version of :func:`ideal_controller_params`: with the plant and the
    reference model both integrated exactly over ``dt`` (``v[k+1] = alpha v[k] + beta u[k]``,
    ``alpha = exp(-dt theta4 / theta1)``, ``beta = (1 - alpha) / theta4``;
    ``v_m[k+1] = phi v_m[k] + (1 - phi) (b_m1 / a_m1) v_c[k]``, ``phi = exp(-a_m1 dt)``) the
    model is matched exactly at the samples by ``l1 = (alpha - phi) / beta`` and
    ``m1 = (1 - phi) (b_m1 / a_m1) / beta`` (likewise ``m4``, ``l4``); ``l2 = theta3 w``,
    ``l3 = -theta5 w`` as in the continuous case. As ``dt -> 0`` these tend to the paper's
    ``m1 = b_m1 theta1``, ``l1 = a_m1 theta1 - theta4``; at 50 Hz with a fast reference model
    (``a_m dt`` near 1) the continuous values would miss the model by tens of percent.

    Parameters
    ----------
    theta : Theta
        Model parameters.
    a_m, b_m : sequence of float
        Reference model poles and gains [1/s].
    w : float
        Current angular velocity [rad/s].
    dt : float
        Control period [s].

    Returns
    -------
    numpy.ndarray
        ``theta_c = [m1, m2, m3, m4, l1, l2, l3, l4]``.

    """
    return np.array(zoh_ideal_tuple((theta.theta1, theta.theta2, theta.theta3, theta.theta4,
                                     theta.theta5, theta.theta6), a_m, b_m, w, dt)[0])


def zoh_ideal_tuple(th, a_m, b_m, w, dt):
    """
    Compute :func:`ideal_controller_params_zoh` on plain tuples (the control loop's fast path).

    Parameters
    ----------
    th : tuple of float
        ``(theta1, ..., theta6)``.
    a_m, b_m : sequence of float
        Reference model poles and gains [1/s].
    w : float
        Current angular velocity [rad/s].
    dt : float
        Control period [s].

    Returns
    -------
    tuple
        ``(theta_c, beta_v, beta_w)``: the 8 parameters as a tuple and the input gains of the
        sampled plant.

    """
    t1, t2, t3, t4, t5, t6 = th
    av = math.exp(-dt * t4 / t1)
    bv = (1.0 - av) / t4
    aw = math.exp(-dt * t6 / t2)
    bw = (1.0 - aw) / t6
    p1 = math.exp(-a_m[0] * dt)
    p2 = math.exp(-a_m[1] * dt)
    return ((1.0 - p1) * b_m[0] / a_m[0] / bv, 0.0, 0.0, (1.0 - p2) * b_m[1] / a_m[1] / bw,
            (av - p1) / bv, t3 * w, -t5 * w, (aw - p2) / bw), bv, bw
