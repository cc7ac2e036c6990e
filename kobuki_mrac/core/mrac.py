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
Model reference adaptive velocity compensator of section 4, with the robust modifications.

Names (section 4; doc/paper_errata.md): the plant velocities ``x = [v, w]``; the kinematic command
``u_c = [v_c, w_c]``; the reference model ``x_m' = A_m x_m + B_m u_c``, eq. (4.4), with
``A_m = -diag(a_m1, a_m2)`` and ``B_m = diag(b_m1, b_m2)``; the control law ``u_ref = M u_c - L x``
with ``theta_c = [m1 m2 m3 m4 l1 l2 l3 l4]``; the error ``e = x - x_m``, eq. (4.6); the
regressor ``Psi`` of eq. (4.8) built with ``b1 = 1 / theta1``, ``b2 = 1 / theta2`` from the RLS
estimate ``theta_hat``; ``P`` from the Lyapunov equation ``A_m^T P + P A_m = -Q``; and the
adaptation law ``theta_c' = -Gamma Psi^T P e``.

Decisions where the paper is silent (each documented in the README):

- **Combined direct/indirect adaptation.** ``theta_c = theta_c^0(theta_hat, w) + delta``: the
  certainty-equivalence ideal parameters from the RLS estimate (:func:`ideal_controller_params`,
  with the exact state-dependent factorization of the nonlinear terms) plus a direct MRAC
  correction ``delta`` adapted by the paper's law. With ``indirect=False`` ``theta_c^0`` stays at
  the initial estimate and the scheme is the paper's (RLS used only inside ``Psi``).
- **Robust modifications** (Ioannou & Sun 1996): normalization of the adaptation by
  ``1 + |u_c|^2 + |x|^2``; sigma-modification leakage ``-sigma delta`` (towards the RLS
  certainty-equivalence value, not towards zero); projection of ``delta`` onto a box; a dead zone
  on ``|e|``; and anti-windup: adaptation stops while the command saturates, and the reference
  model is hedged by what the saturation removed, ``B_hat (u_sat - u_ref)`` (pseudo-control
  hedging, Johnson & Calise), so it does not run away from what the base can do.
- The reference model is integrated exactly over the control period (zero-order hold).
- **No positive velocity feedback.** ``l1`` and ``l4`` are projected onto ``>= 0`` with
  ``m1 - l1`` and ``m4 - l4`` (the closed loop's DC gain) kept. A base estimated faster than the
  reference model would need ``l < 0``: positive feedback that slows it down to the model. On
  the wheel plant a stiff wheel loop (PID gains x1.5) is fitted by a first-order model with a
  time constant at its lower bound, and that positive feedback, delayed by a packet, chattered
  (command variation 8 x the kinematic command's). With ``unit_dc_gain`` ``m - l b_m / a_m``
  is kept instead (that law's steady state).
- **A base with integral action** (``unit_dc_gain``, the default): the law leaves the steady
  state to the base's own wheel loops, ``u = u_c`` there, instead of inverting the fitted
  first-order model's DC gain and couplings (:func:`ideal_law`).

Modes: ``mrac`` (the adaptive scheme), ``fixed`` (``theta_c = theta_c^0(theta0, w)``, no
adaptation: a non-adaptive model-following controller), ``kinematic`` (``u_ref = u_c``), ``l1``
(L1 adaptive control, Hovakimyan & Cao 2010: :mod:`kobuki_mrac.core.l1`; the same reference
model, estimator, limits and hedging).
"""

from collections import deque
from dataclasses import dataclass, fields
import math
import operator
from typing import NamedTuple

import numpy as np

from kobuki_mrac.core.fields import documented, number_pair
from kobuki_mrac.core.l1 import L1Gains, L1Law
from kobuki_mrac.core.model import accel_limit, KobukiLimits, saturate, Theta, zoh_ideal_tuple
from kobuki_mrac.core.rls import make_estimator, RlsGains
from kobuki_mrac.core.wheel_integral import IntegralInverse

__all__ = ['MODES', 'MracGains', 'CompensatorOutput', 'MracCompensator', 'ideal_law',
           'lyapunov_p', 'PAPER_GAINS']

MODES = ('mrac', 'fixed', 'kinematic', 'l1')


@dataclass(frozen=True)
class MracGains:
    """
    Gains of the compensator.

    Attributes
    ----------
    a_m : tuple of float
        Reference model poles ``(a_m1, a_m2)`` [1/s], > 0. Default 12: with the command-rate
        feedforward the model adds no lag on a ramp, so the poles only set how fast a mismatch
        is corrected; 20 (the paper preset) asks more than a base with a one-packet delay and a
        stiff wheel loop can give (measured on the wheel plant: see the README).
    b_m : tuple of float or None
        Reference model input gains [1/s]; None means ``b_m = a_m`` (unity DC gain).
    q : tuple of float
        Diagonal of ``Q`` > 0 in the Lyapunov equation.
    gamma : tuple of float
        Adaptation gains, the diagonal of ``Gamma`` (8 values, >= 0). Default 5: on the
        wheel plant's robustness family (delay 0-3 packets, wheel PID gains x0.5-x1.5, the
        speed filter 0-40 ms, friction x0-x3, payload 0-5 kg; RLS ``coupling_max`` 0.1) the
        40 ms speed filter was the first member to chatter with the plain law (``unit_dc_gain``
        False): command variation 1.2 x the kinematic-only command's at 5, 1.3 at 7, up to 2.0
        at 8.5 and 4.1 at 10 (the bench's limit is 3), so 5 kept a margin of about 2 on the
        gain. With the unit-DC-gain law that member stays at 1.45, 1.50, 1.55 and 1.89 x
        (kobuki-eight 7.05, 5.87, 5.28, 4.80 mm, before the warm-up held from the first command;
        kinematic only 23 mm): the margin is larger,
        and the default stays 5 until a higher gain has been through the whole bench. The
        paper preset uses 1000 (its 3 s disturbance band on its own model).
    sigma : float
        Leakage rate of ``delta`` [1/s], >= 0.
    dead_zone : float
        No adaptation while ``|e|`` is below this [m/s or rad/s], >= 0.
    normalize : bool
        Divide the adaptation by ``1 + |u_c|^2 + |x|^2``.
    delta_max : tuple of float
        Projection box: ``|delta_i| <= delta_max_i`` (8 values, > 0).
    indirect : bool
        Follow the RLS estimate in ``theta_c^0`` (combined scheme) or keep the initial one.
    freeze_on_saturation : bool
        Stop adapting while the command saturates (anti-windup).
    feedforward : float
        Weight ``c`` in [0, 1] of the command-rate feedforward ``c (u_c[k] - u_c[k-1])`` of the
        sampled reference model. On a ramp the model lags ``u_c`` by ``(1 - c) / (1 - phi)``
        periods: 0 is the paper's first-order model (``1 / a_m`` of lag), 1 none. Use 1 with
        velocities sampled at the control instants, ``(1 + phi) / 2`` (half a period of lag)
        with velocities averaged over the period, as encoder odometry gives them: the base then
        moves without lag behind ``u_c`` (on ``kobuki-eight`` with every Kobuki effect on, 1
        gives 1.29 mm RMS against odometry and ``(1 + phi) / 2`` 0.16 mm).
    handoff : float
        Time constant [s] >= 0 of the hand-off of the steady correction to the base's own
        integral: the correction ``u_ref - u_c`` passes a first-order high-pass with it, so the
        compensator shapes the transients and leaves the steady state to the firmware's wheel
        loops. 0 (the default): off, the correction is static. A Kobuki's factory wheel loop
        reaches about 80 % of a step within 40 ms and creeps to 100 % by its integral (about
        1.4 s on the wheel plant); the first-order model fits the fast part (DC gain
        ``1 / theta4`` about 0.87), so a static correction overdrives the base by ``theta4``
        once the integral has caught up (the fixed law with the identified theta, behind a
        velocity source: 2.1 x the pass-through's error on ramps). The low-pass is held while
        the limits cut the command (a stall at the limit otherwise handed over a correction
        the base never got, and the base drove backwards at -0.7 m/s after it).
    unit_dc_gain : bool
        The base's own wheel loops have integral action (a Kobuki's firmware PID): in steady
        state they reach the commanded velocity whatever the load, so the law leaves the steady
        state to them (:func:`ideal_law`): its velocity feedback ``l`` and feedforward from the
        estimate, its couplings dropped (``theta3 = theta5 = 0``) and ``m = (1 + l) b_m /
        a_m``, so that ``u = u_c`` in steady state instead of ``theta4 u_c``. True by default
        (the robot): a first-order fit of the wheel loops puts their fast part into ``1 /
        theta4`` (about 0.87) and, on a path that excites little (a circle), the couplings at
        their bounds, and the law's static inverse of that fought the firmware's integral
        (``kobuki-circle`` on the wheel plant: 2.18 mm RMS against 0.60 kinematic only; 0.07
        with it). False for a base without integral action (the paper's Pioneer model).

    """

    a_m: tuple = documented(
        (12.0, 12.0), 'Reference model poles (a_m1, a_m2) [1/s], > 0.',
        unit='1/s', lo=0.0, hi=1000.0)
    b_m: tuple = documented(
        None, 'Reference model input gains [1/s]; [0, 0]: b_m = a_m (unity DC gain).',
        unit='1/s', lo=0.0, hi=1000.0)
    q: tuple = documented(
        (1.0, 1.0), 'Diagonal of Q in A_m^T P + P A_m = -Q [-], > 0.',
        unit='-', lo=0.0, hi=1e6)
    gamma: tuple = documented(
        (5.0,) * 8, 'Adaptation gains, diagonal of Gamma (m1 m2 m3 m4 l1 l2 l3 l4) [-].',
        unit='-', lo=0.0, hi=1e7)
    sigma: float = documented(
        0.2, 'Leakage rate of the direct correction [1/s].', unit='1/s', lo=0.0, hi=1000.0)
    dead_zone: float = documented(
        0.0, 'No adaptation while |x - x_m| is below this [m/s, rad/s].',
        unit='m/s, rad/s', lo=0.0, hi=10.0)
    normalize: bool = documented(True, 'Normalize the adaptation by 1 + |u_c|^2 + |x|^2.')
    delta_max: tuple = documented(
        (2.0, 1.0, 1.0, 2.0, 2.0, 1.0, 1.0, 2.0), 'Projection box of the direct correction (8 '
        'values) [-], > 0.', unit='-', lo=0.0, hi=100.0)
    indirect: bool = documented(True, 'Follow the RLS estimate in theta_c^0 (combined scheme).')
    freeze_on_saturation: bool = documented(
        True, 'Stop adapting while the command saturates (anti-windup).')
    feedforward: float = documented(
        1.0, 'Weight of the command-rate feedforward of the sampled model [-].',
        unit='-', lo=0.0, hi=1.0)
    handoff: float = documented(
        0.0, 'Time constant of the hand-off of the steady correction to the firmware '
        'wheel integral (a high-pass on u_ref - u_c) [s]; 0: off.', unit='s', lo=0.0,
        hi=100.0)
    unit_dc_gain: bool = documented(
        True, 'The base has integral action (the firmware PID): the law leaves the steady '
        'state to it (u = u_c in steady state, no coupling cancellation).')

    @property
    def b_m_eff(self):
        """Return the reference model input gains in use (``a_m`` when ``b_m`` is None)."""
        return self.a_m if self.b_m is None else self.b_m

    def __post_init__(self):
        a_m = number_pair(self.a_m, 'a_m')
        # b_m stays None when not given, so dataclasses.replace(g, a_m=...) keeps b_m = a_m
        b_m = a_m if self.b_m is None else number_pair(self.b_m, 'b_m')
        q = number_pair(self.q, 'q')
        object.__setattr__(self, 'a_m', a_m)
        if self.b_m is not None:
            object.__setattr__(self, 'b_m', b_m)
        object.__setattr__(self, 'q', q)
        for name, vals in (('a_m', a_m), ('b_m', b_m), ('q', q)):
            if not all(math.isfinite(x) and x > 0.0 for x in vals):
                raise ValueError(f'{name} must be finite and > 0, got {vals}')
        for name in ('gamma', 'delta_max'):
            try:
                vals = tuple(float(x) for x in getattr(self, name))
            except (TypeError, ValueError):
                raise ValueError(f'{name} needs 8 numbers') from None
            if len(vals) != 8 or not all(math.isfinite(x) for x in vals):
                raise ValueError(f'{name} needs 8 finite numbers, got {vals}')
            if name == 'gamma' and min(vals) < 0.0:
                raise ValueError(f'gamma must be >= 0, got {vals}')
            if name == 'delta_max' and min(vals) <= 0.0:
                raise ValueError(f'delta_max must be > 0, got {vals}')
            object.__setattr__(self, name, vals)
        if not (isinstance(self.feedforward, (int, float)) and 0.0 <= self.feedforward <= 1.0):
            raise ValueError(f'feedforward must be in [0, 1], got {self.feedforward!r}')
        for name in ('sigma', 'dead_zone', 'handoff'):
            val = getattr(self, name)
            if not isinstance(val, (int, float)) or not math.isfinite(val) or val < 0.0:
                raise ValueError(f'{name} must be finite and >= 0, got {val!r}')
        for f in fields(self):
            if f.name in ('normalize', 'indirect', 'freeze_on_saturation', 'unit_dc_gain'):
                if not isinstance(getattr(self, f.name), bool):
                    raise ValueError(f'{f.name} must be a bool')


#: the paper reproduction's gains (section 5 on the Pioneer's theta model, no delay): fast
#: reference model and high adaptation gain. Not for a robot: on the wheel plant they chatter.
PAPER_GAINS = MracGains(a_m=(20.0, 20.0), gamma=(1000.0,) * 8, unit_dc_gain=False)


def ideal_law(th, gains, w, dt):
    """
    Return the certainty-equivalence parameters of the law for an estimate.

    Parameters
    ----------
    th : tuple of float
        ``(theta1, ..., theta6)``, the estimate (or the fixed model).
    gains : MracGains
        Reference model; with ``unit_dc_gain`` (see :class:`MracGains`) the law of a base with
        integral action: the velocity feedback ``l`` and the feedforward's ``beta`` of the
        estimate without its couplings (``theta3 = theta5 = 0``), and ``m = (1 + l) b_m /
        a_m``, so that on a base of unit DC gain the steady state is the reference model's
        (``u = x = b_m / a_m u_c``; for an estimate with ``theta4 = theta6 = 1`` and no
        coupling, ``theta3 = theta5 = 0``, the law is the plain one). The ``l1`` mode's nominal
        law is its own (linear part only); its fallback to ``fixed`` uses this one.
    w : float
        Measured angular velocity [rad/s] (the coupling terms' operating point).
    dt : float
        Control period [s].

    Returns
    -------
    tuple
        ``(theta_c, beta1, beta2)`` as :func:`kobuki_mrac.core.model.zoh_ideal_tuple` returns.

    """
    if not gains.unit_dc_gain:
        return zoh_ideal_tuple(th, gains.a_m, gains.b_m_eff, w, dt)
    (a1, a2), (b1, b2) = gains.a_m, gains.b_m_eff
    tc, beta1, beta2 = zoh_ideal_tuple((th[0], th[1], 0.0, th[3], 0.0, th[5]), gains.a_m,
                                       gains.b_m_eff, 0.0, dt)
    _, m2, m3, _, l1, l2, l3, l4 = tc
    return ((1.0 + l1) * b1 / a1, m2, m3, (1.0 + l4) * b2 / a2, l1, l2, l3, l4), beta1, beta2


def lyapunov_p(a_m, q):
    """
    Solve ``A_m^T P + P A_m = -Q`` for ``A_m = -diag(a_m)``, ``Q = diag(q)``.

    Both matrices are diagonal, so is ``P``: ``P = diag(q / (2 a_m))`` in closed form (bit for
    bit what scipy's ``solve_continuous_lyapunov(A_m^T, -Q)`` returns; a test checks both, and
    the nodes need not load scipy.linalg for it).

    Parameters
    ----------
    a_m, q : sequence of float
        Diagonals of ``-A_m`` and ``Q`` (> 0).

    Returns
    -------
    numpy.ndarray
        ``P``, symmetric positive definite.

    """
    a = np.asarray(a_m, dtype=float)
    return np.diag(np.asarray(q, dtype=float) / (2.0 * a))


def _saturated_within(hist, lag):
    """Tell whether a command of the last ``lag`` steps of ``hist`` was saturated."""
    for i in range(1, lag + 1):
        if hist[-i][3]:
            return True
    return False


class CompensatorOutput(NamedTuple):
    """
    One step of the compensator.

    Attributes
    ----------
    v_cmd, w_cmd : float
        Command for the base, inside the limits.
    v_m, w_m : float
        Reference model state at this step.
    theta_hat : tuple of float
        Model estimate (6).
    theta_c : tuple of float
        Controller parameters (8) used for this command.
    saturated : bool
        The command was cut to the limits.
    adapting : bool
        ``delta`` was adapted this step.
    excitation : tuple of float
        RLS excitation of the v and w channels (``nan`` when not computed).

    """

    v_cmd: float
    w_cmd: float
    v_m: float
    w_m: float
    theta_hat: tuple
    theta_c: tuple
    saturated: bool
    adapting: bool
    excitation: tuple


class MracCompensator:
    """
    The dynamic compensator between the kinematic controller and the base.

    Parameters
    ----------
    theta0 : Theta
        Initial model estimate (also the model of the ``fixed`` mode).
    mode : str
        ``mrac``, ``fixed``, ``kinematic`` or ``l1``.
    gains : MracGains, optional
        Adaptation gains.
    rls : RlsGains, optional
        Estimator settings.
    limits : KobukiLimits, optional
        Command limits (velocity; acceleration when set).
    dt : float
        Control period [s].
    excitation_every : int
        Compute the excitation measure every this many steps (it costs an eigenvalue problem).
    hold_unrequested : bool
        Send zero on a channel whose ``u_c`` is exactly zero (the drop-in mode behind a velocity
        source; off in the paired mode). The firmware's wheel loops already hold a zero there;
        the compensator would only turn sensor noise into motion (encoder ticks, gyro noise and
        bias), and the int16 command encoding makes a small ``w`` beside a ``v`` at least
        ``v / 32.767`` rad/s (its radius saturation). The estimator is told the zero that was
        sent; the reference model follows the zero request.
    l1 : L1Gains, optional
        Settings of the ``l1`` mode (:mod:`kobuki_mrac.core.l1`).
    integral : WheelIntegral, optional
        The creep of the firmware wheel loops' integral, inverted between the law and the
        limits (:mod:`kobuki_mrac.core.wheel_integral`); None or ``alpha = 1``: no inverse.
        The law, its reference model's hedging and the estimator see the command the base's
        fast part answers (``alpha u + (1 - alpha) z``), the limits the command sent. With
        ``hold_unrequested`` the inverse still acts on a channel requested at zero: after a
        stop it sends the reverse drive that unwinds the firmware's integral.

    """

    def __init__(self, theta0, mode='mrac', gains=None, rls=None, limits=None, dt=0.02,
                 excitation_every=25, hold_unrequested=False, l1=None, integral=None):
        if mode not in MODES:
            raise ValueError(f'unknown mode {mode!r}; known: {", ".join(MODES)}')
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f'dt must be > 0, got {dt!r}')
        self.mode = mode
        self.dt = float(dt)
        self.theta0 = theta0
        self.limits = limits if limits is not None else KobukiLimits()
        self.rls = make_estimator(theta0, dt, rls if rls is not None else RlsGains())
        self.excitation_every = int(excitation_every)
        self.hold_unrequested = bool(hold_unrequested)
        self.l1 = L1Law(l1 if l1 is not None else L1Gains(), self.dt)
        self.integral = None
        self.set_integral(integral)
        self.set_gains(gains if gains is not None else MracGains())
        self.reset()

    def set_integral(self, model):
        """
        Set (or remove) the inverse of the wheel loops' creep, keeping the creep's state.

        A new inverse in place of one keeps its state (the firmware's integral did not change);
        the first one starts at the last measured speed (at rest: empty).

        Parameters
        ----------
        model : WheelIntegral or None
            The creep; None or ``alpha = 1`` on both channels: no inverse.

        """
        old = self.integral
        self.integral = IntegralInverse(model, self.dt) \
            if model is not None and model.enabled else None
        if self.integral is not None:  # the firmware's integral does not empty on a change
            if old is not None:
                self.integral.z = list(old.z)
            elif getattr(self, '_last', None) is not None:
                self.integral.start_at(self._last[0])

    def set_gains(self, gains):
        """
        Apply new gains while running (the state is kept; the model poles change smoothly).

        Parameters
        ----------
        gains : MracGains
            New gains.

        """
        self.gains = gains
        p = lyapunov_p(gains.a_m, gains.q)
        self._p = (float(p[0, 0]), float(p[0, 1]), float(p[1, 1]))
        self._phi = tuple(math.exp(-a * self.dt) for a in gains.a_m)
        # command-rate feedforward c (u_c[k] - u_c[k-1]): on a ramp the model lags u_c by
        # (1 - c) / (1 - phi) periods, none at c = 1 (module doc)
        self._ff = (gains.feedforward, gains.feedforward)
        self._g = tuple((1.0 - p) * b / a for p, a, b in zip(self._phi, gains.a_m, gains.b_m_eff))
        # hand-off of the steady correction to the base's integral: a high-pass on u_ref - u_c
        self._handoff = math.exp(-self.dt / gains.handoff) if gains.handoff > 0.0 else None
        # what the l >= 0 projection moves into m per unit of l (the law's steady state kept)
        self._dc_ratio = (tuple(b / a for a, b in zip(gains.a_m, gains.b_m_eff))
                          if gains.unit_dc_gain else (1.0, 1.0))

    def set_l1_gains(self, l1_gains):
        """
        Apply new settings of the ``l1`` mode while running (the estimate is kept).

        Parameters
        ----------
        l1_gains : L1Gains
            New settings.

        """
        self.l1.set_gains(l1_gains)

    def set_rls_gains(self, rls_gains):
        """
        Apply new estimator settings (in place when the delay and offset settings agree).

        Otherwise a new estimator starts from the current estimate.

        Parameters
        ----------
        rls_gains : RlsGains
            New settings.

        """
        g = self.rls.gains
        if (rls_gains.delay_steps, rls_gains.delay_max, rls_gains.offset_max) == \
                (g.delay_steps, g.delay_max, g.offset_max):
            self.rls.retune(rls_gains)  # what was learnt is kept
            return
        theta = self.rls.theta
        self.rls = make_estimator(theta, self.dt, rls_gains)
        if hasattr(self, '_hist'):
            self._hist = deque(self._hist, maxlen=1 + self._delay_max())

    def reset(self, x0=(0.0, 0.0), theta0=None):
        """
        Restart: the reference model from the measured velocities, no correction, fresh RLS.

        Parameters
        ----------
        x0 : sequence of float
            Measured ``[v, w]`` to start the reference model from (no jump on resume).
        theta0 : Theta, optional
            New initial estimate (default: keep the current one).

        """
        if theta0 is not None:
            self.theta0 = theta0
        self._theta0_t = tuple(self.theta0.as_array().tolist())
        self.rls.reset(self.theta0)
        self.resume(x0)
        self.delta = [0.0] * 8
        self._frozen = False
        self._fallback = None   # theta tuple of the fixed law while the supervisor falls back
        self._pass_through = False
        self._exc = (math.nan, math.nan)
        self._k = 0

    def resume(self, x0):
        """
        Restart the reference model from measured velocities, keeping what was learnt.

        Parameters
        ----------
        x0 : sequence of float
            Measured ``[v, w]``.

        """
        self.x_m = [float(x0[0]), float(x0[1])]
        self._last = None  # (x, u_c, u_sent, saturated) of the previous step
        # the same for the last 1 + d steps: the error now answers the parameters used
        # 1 + d steps ago, d the input delay (the RLS's delay_steps)
        self._hist = deque(maxlen=1 + self._delay_max())
        self._u_sent = (0.0, 0.0)
        self._u_eff = (0.0, 0.0)  # what the base's fast part answers of it (the estimator's)
        if self.integral is not None:
            # the firmware's integral holds what keeps the base at its speed: in a steady state
            # the creep's state is the speed (a gap, a mode change: not an empty integral);
            # a base at rest (sensor noise) starts empty
            self.integral.start_at(x0)
        self._handoff_lp = [0.0, 0.0]  # low-pass of the correction (what the base took over)
        self._sat_run = 0  # consecutive saturated commands
        self.l1.reset()
        # no regression sample across the gap (the previous sample may be seconds old)
        self.rls.interrupt()

    def _delay_max(self):
        g = self.rls.gains
        return max(g.delay_steps, g.delay_max)

    def freeze(self, flag=True):
        """
        Freeze (or release) all adaptation, e.g. on stale or suspect inputs.

        Parameters
        ----------
        flag : bool
            True to freeze.

        """
        self._frozen = bool(flag)

    @property
    def frozen(self):
        """Return True while adaptation is frozen."""
        return self._frozen

    def fall_back(self, theta=None, pass_through=False):
        """
        Stop using the adaptive law: the fixed law on ``theta``, or the pass-through.

        The estimator keeps running (so that the evidence can clear); the direct correction
        ``delta`` is dropped. Called by the adaptation supervisor
        (:mod:`kobuki_mrac.app.supervisor`).

        Parameters
        ----------
        theta : Theta or sequence of float, optional
            The model of the fixed law (the last good estimate); None keeps the one in use.
        pass_through : bool
            Send ``u_c`` as it is (the second level of the fallback; through the inverse of the
            wheel loops' creep when one is set).

        """
        if theta is not None:
            self._fallback = tuple(float(x) for x in (
                theta.as_array() if hasattr(theta, 'as_array') else theta))
        elif self._fallback is None:
            self._fallback = self.rls.theta_tuple
        self._pass_through = bool(pass_through)
        self.delta = [0.0] * 8

    def resume_adaptation(self, theta=None):
        """
        Return to the adaptive law, ``delta`` from zero.

        Parameters
        ----------
        theta : Theta or sequence of float, optional
            Restart the estimator from this estimate (default: go on from the current one).

        """
        if theta is not None:
            self.rls.reset(theta if hasattr(theta, 'as_array') else Theta.from_array(theta))
        self._fallback = None
        self._pass_through = False
        self.delta = [0.0] * 8
        self._hist.clear()

    @property
    def fallback(self):
        """Return ``None`` (adaptive), ``'fixed'`` or ``'pass_through'``."""
        if self._pass_through:
            return 'pass_through'
        return None if self._fallback is None else 'fixed'

    def update(self, t, x, u_c):
        """
        Compute the base command for one control period.

        Parameters
        ----------
        t : float
            Time [s].
        x : sequence of float
            Measured ``[v, w]``.
        u_c : sequence of float
            Kinematic command ``[v_c, w_c]``.

        Returns
        -------
        CompensatorOutput
            The command (finite, inside the limits) and the adaptation state.

        """
        g = self.gains
        v, w = float(x[0]), float(x[1])
        vc, wc = float(u_c[0]), float(u_c[1])
        isfinite = math.isfinite
        if not (isfinite(v) and isfinite(w) and isfinite(vc) and isfinite(wc)):
            raise ValueError('non-finite input to the compensator')
        mode = self.mode
        l1_law = mode == 'l1'
        uses_rls = mode == 'mrac' or (l1_law and self.l1.gains.nominal == 'rls')
        adapt = uses_rls and not self._frozen
        # the l1 mode's nominal model learns nothing while the command saturates (a stall
        # would teach it a 5 s time constant; the MRAC has the supervisor for that)
        if adapt and self._last is not None and not (
                l1_law and self._sat_run
                and self._sat_run * self.dt >= self.l1.gains.freeze_after):
            self.rls.update(t, (v, w), self._u_eff)
        rls_t = self.rls.theta_tuple
        fb = self._fallback
        if fb is not None:
            th = fb
        else:
            th = rls_t if ((mode == 'mrac' and g.indirect) or (l1_law and uses_rls)) \
                else self._theta0_t
        direct = mode == 'mrac' and fb is None and not self._pass_through
        l1_law = l1_law and fb is None and not self._pass_through
        vm, wm = self.x_m
        e1, e2 = v - vm, w - wm
        adapting = False
        d = self.delta
        rls = self.rls
        lag = 1 + getattr(rls, 'delay', rls.gains.delay_steps)
        hist = self._hist
        old = hist[-lag] if len(hist) >= lag else None
        if adapt and direct and old is not None and max(abs(e1), abs(e2)) > g.dead_zone \
                and not (g.freeze_on_saturation and _saturated_within(hist, lag)):
            (pv, pw), (pvc, pwc) = old[0], old[1]
            b1 = 1.0 / rls_t[0]
            b2 = 1.0 / rls_t[1]
            p11, p12, p22 = self._p
            pe1 = p11 * e1 + p12 * e2
            pe2 = p12 * e1 + p22 * e2
            grad = (b1 * pvc * pe1, b1 * pwc * pe1, b2 * pvc * pe2, b2 * pwc * pe2,
                    -b1 * pv * pe1, -b1 * pw * pe1, -b2 * pv * pe2, -b2 * pw * pe2)
            norm = 1.0 + (pvc * pvc + pwc * pwc + pv * pv + pw * pw if g.normalize else 0.0)
            step = self.dt / norm
            ls = 1.0 - self.dt * g.sigma
            gam = g.gamma
            new = [ls * di - step * gi * ri for di, gi, ri in zip(d, gam, grad)]
            if all(map(isfinite, new)):  # an overflow must not poison delta
                dm = g.delta_max
                for i in range(8):
                    # min(max(new, -dm), dm)
                    di, hi = new[i], dm[i]
                    if -hi > di:
                        di = -hi
                    d[i] = hi if hi < di else di
                adapting = True
        p1, p2 = self._phi
        g1, g2 = self._g
        if self._last is None:
            du1 = du2 = 0.0
        else:
            du1, du2 = vc - self._last[1][0], wc - self._last[1][1]
        c1, c2 = self._ff
        passing = self.mode == 'kinematic' or self._pass_through
        if mode == 'l1':  # its own feedforward weight, in the law and the reference model
            c1, c2 = self.l1.gains.feedforward
        if l1_law:
            # nominal part on the reference model's state (no measured velocity in it), the
            # uncertainty estimate from the last period through the low-pass C (core.l1)
            # the linear part of the model only: the coupling terms are in sigma (a nominal
            # coupling the predictor does not have would bias the steady state by it)
            theta_c, beta1, beta2 = zoh_ideal_tuple(th, g.a_m, g.b_m_eff, 0.0, self.dt)
            if not self._frozen and self._last is not None and len(hist) >= lag:
                adapting = self.l1.adapt((v, w), self._last[0], hist[-lag][2], th)
            eta1, eta2 = self.l1.filtered()
            m1, _, _, m4, l1_, _, _, l4 = theta_c
            u1 = m1 * vc - l1_ * vm + c1 * du1 / beta1 - eta1
            u2 = m4 * wc - l4 * wm + c2 * du2 / beta2 - eta2
            if self.hold_unrequested:
                if vc == 0.0:
                    u1 = 0.0
                    self.l1.eta[0] = 0.0
                if wc == 0.0:
                    u2 = 0.0
                    self.l1.eta[1] = 0.0
        else:
            theta_c, beta1, beta2 = ideal_law(th, g, w, self.dt)
        if passing:
            u1, u2 = vc, wc
        elif not l1_law:
            if direct:
                m1, m2, m3, m4, l1, l2, l3, l4 = map(operator.add, theta_c, d)
            else:
                m1, m2, m3, m4, l1, l2, l3, l4 = theta_c
            # no positive velocity feedback (projection onto l1, l4 >= 0, the steady state
            # kept: m - l for the plain law, m - l b_m / a_m for unit_dc_gain, whose m is
            # (1 + l) b_m / a_m): a plant estimated faster than the reference model would
            # otherwise be slowed down to it by positive feedback, which a delay turns into
            # chatter
            r1, r2 = self._dc_ratio
            if l1 < 0.0:
                m1, l1 = m1 - l1 * r1, 0.0
            if l4 < 0.0:
                m4, l4 = m4 - l4 * r2, 0.0
            theta_c = (m1, m2, m3, m4, l1, l2, l3, l4)
            d1, d2 = self.rls.offset if direct else (0.0, 0.0)
            u1 = m1 * vc + m2 * wc - l1 * v - l2 * w + c1 * du1 / beta1 - d1
            u2 = m3 * vc + m4 * wc - l3 * v - l4 * w + c2 * du2 / beta2 - d2
            if self._handoff is not None:  # the low-pass advances below, unless saturated
                lp = self._handoff_lp
                u1, u2 = u1 - lp[0], u2 - lp[1]
            if self.hold_unrequested:  # no drive on a channel nobody asked to move
                if vc == 0.0:
                    u1 = 0.0
                    self._handoff_lp[0] = 0.0
                if wc == 0.0:
                    u2 = 0.0
                    self._handoff_lp[1] = 0.0
        if not (isfinite(u1) and isfinite(u2)):
            u1, u2 = 0.0, 0.0
        inv = self.integral
        if inv is not None:  # the law's command is what the fast part should see
            ue1, ue2 = u1, u2
            u1, u2 = inv.command((u1, u2))
        lim = self.limits
        if lim.a_max is not None or lim.a_min is not None or lim.alpha_max is not None \
                or lim.alpha_min is not None:
            # into the velocity limits first: a rate-limited step from a command at its bound
            # must not be scaled back by more than the rate limit allows
            q1, q2, _ = saturate(u1, u2, lim)
            s1, s2 = accel_limit(q1, q2, self._u_sent[0], self._u_sent[1], lim, self.dt)
        else:
            s1, s2 = u1, u2
        s1, s2, scale = saturate(s1, s2, lim)
        saturated = scale > 1.0 or s1 != u1 or s2 != u2
        sent = (s1, s2)
        if inv is not None:  # from here on in the fast part's terms
            s1, s2 = inv.effective(sent)
            u1, u2 = ue1, ue2
            inv.advance(sent)
        if self._handoff is not None and not passing and not l1_law and not saturated:
            # the hand-off's low-pass of the correction k = u - u_c + lp, held while the limits
            # cut the command (conditional integration: a stall, or a rate-limited ramp, would
            # otherwise hand over a correction the base never got, and subtract it afterwards)
            a, lp = self._handoff, self._handoff_lp
            lp[0] = a * lp[0] + (1.0 - a) * (u1 - vc + lp[0])
            lp[1] = a * lp[1] + (1.0 - a) * (u2 - wc + lp[1])
        # reference model, exact over the period, hedged by what the limits removed: the
        # command cut by (s - u) moves the plant by beta (s - u) less at the next sample
        if passing:
            h1, h2 = s1 - u1, s2 - u2
        else:
            h1, h2 = beta1 * (s1 - u1) / g1, beta2 * (s2 - u2) / g2
        self.x_m = [p1 * vm + g1 * (vc + h1) + c1 * du1,
                    p2 * wm + g2 * (wc + h2) + c2 * du2]
        self._sat_run = self._sat_run + 1 if saturated else 0
        self._last = ((v, w), (vc, wc), (s1, s2), saturated)
        self._hist.append(self._last)
        self._u_sent = sent
        self._u_eff = (s1, s2)
        self._k += 1
        if self.excitation_every > 0 and self._k % self.excitation_every == 0:
            self._exc = self.rls.excitation()
        return CompensatorOutput(sent[0], sent[1], vm, wm, rls_t if uses_rls else self._theta0_t,
                                 theta_c, saturated, adapting, self._exc)
