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
L1 adaptive velocity compensation (Hovakimyan & Cao 2010), the ``l1`` mode of the compensator.

N. Hovakimyan and C. Cao, *L1 Adaptive Control Theory: Guaranteed Robustness with Fast
Adaptation*, SIAM 2010: a state predictor, a fast adaptive law for the lumped uncertainty and a
low-pass filter ``C(s)`` on the control, which decouples the adaptation rate (here one sample:
the estimate is exact after one period) from the robustness (set by the filter's bandwidth).

Per channel ``i`` (``v``, ``w``) the nominal plant is the theta model's linear part sampled
with a zero-order hold over the control period ``T`` and with the input delay ``d`` periods
(:func:`kobuki_mrac.core.model.zoh_ideal_tuple`; ``theta1, theta4`` for ``v``, ``theta2, theta6``
for ``w``)::

    x[k+1] = a x[k] + b (u[k-d] + sigma[k]),  a = exp(-T theta4 / theta1), b = (1 - a) / theta4

with ``sigma`` the lumped uncertainty in command units (model error, the coupling terms
``theta3 w^2`` and ``-theta5 v w``, friction, payload, the wheel loop's creep).

- **State predictor and piecewise-constant adaptive law** (Hovakimyan & Cao, section 3.3):
  ``x_hat[k+1] = a x[k] + b (u[k-d] + sigma_hat[k])``, ``sigma_hat = -Phi^-1 x_tilde`` with
  ``Phi = b`` and ``x_tilde = x_hat - x`` at each sample. The book's law
  ``-Phi^-1 e^{A_m T} x_tilde`` keeps the predictor's own state and its estimate converges to
  ``e^{A_m T} sigma`` (0.72 sigma here, exact only as ``T -> 0``); the predictor here restarts
  from the measurement at each sample, which makes the estimate exact after one period. It is
  projected onto ``|sigma_hat| <= sigma_max``.
- **Control law**: ``u = u_nom - C(z) sigma_hat`` with ``C`` a first-order low-pass of
  bandwidth ``omega_c`` (``eta[k] = c eta[k-1] + (1 - c) sigma_hat[k]``, ``c = exp(-omega_c
  T)``), and ``u_nom`` the nominal model-following part: the command that makes the nominal
  model follow the reference model of the MRAC (eq. 4.4, with its command-rate feedforward),
  evaluated on the reference model's state ``x_m`` rather than on the measured ``x``, and with
  the linear part of the model only (the coupling terms are part of ``sigma``: a nominal
  coupling the predictor does not have biased the steady state by it, 3.8 mm on
  ``kobuki-circle`` against 0.2 mm without, measured over 150 s). The
  measured velocities reach the command only through ``C`` (the base's encoder dither is what
  made the MRAC's direct feedback chatter on the wheel plant).
- **Nominal model**: the RLS estimate (``nominal='rls'``, the default) or the initial estimate
  (``'theta0'``). The estimate's time constant is what keeps ``sigma`` small: the scenarios'
  prior (0.325 s) is 4 x slower than the wheel plant's fast part, and ``1 / b`` (the gain of the
  measurement noise into ``sigma_hat``) is 4 x larger with it.
- **Saturation**: the estimate is computed from the command that was sent (after the limits), so
  the adaptation does not wind up; the reference model is hedged as in the MRAC; the RLS stops
  learning during a sustained saturation (``freeze_after``); the command is brought into the
  velocity limits before the acceleration limiter (so that a rate-limited step from a command at
  its bound is not scaled back by more than the rate limit allows).
"""

from dataclasses import dataclass
import math

from kobuki_mrac.core.fields import documented
from kobuki_mrac.core.rls import arx_of

__all__ = ['NOMINALS', 'L1Gains', 'L1Law']

#: the nominal models of the predictor: the RLS estimate or the initial estimate
NOMINALS = ('rls', 'theta0')


@dataclass(frozen=True)
class L1Gains:
    """
    Settings of the L1 mode.

    Attributes
    ----------
    omega_c : tuple of float
        Bandwidths ``(v, w)`` of the low-pass filter ``C`` [rad/s], > 0. It sets the robustness
        (the delay margin) and how much of the base's speed dither reaches the command.
    sigma_max : tuple of float
        Projection bound on the uncertainty estimate ``(v, w)`` [m/s, rad/s], > 0.
    feedforward : tuple of float
        Weights ``(v, w)`` in [0, 1] of the command-rate feedforward of the reference model in
        this mode (the MRAC's is ``MracGains.feedforward``). It turns the kinematic command's
        jitter into command variation (``c du_c / b``, ``1 / b`` about 4.5 on the wheel plant).
    freeze_after : float
        The RLS (the nominal model with ``nominal='rls'``) stops learning once the command has
        been cut by the limits for this long [s], and learns again from the first unsaturated
        command. On ``fault-stall`` (wheels blocked for 2 s) the estimator otherwise learns a
        5 s time constant and the odometry error stays at 40-50 mm for the 30 s after the stall
        (back within 2 cm after 32.7 s; with 0.2 s: 6.8 s). The MRAC has the adaptation
        supervisor for that; this mode does not use it. Measured (``kobuki-eight`` RMS, stall
        recovery): never 9.35 mm, 32.7 s; on any saturation 11.3 mm, 7.0 s (the start
        transient's 0.36 s of saturation is where the estimator learns the base from); 0.1 s
        9.85 mm, 6.8 s; 0.2 s (the default) 9.35 mm, 6.8 s; 0.4 s 9.35 mm, 7.2 s.
    nominal : str
        ``rls`` (the estimator's estimate) or ``theta0`` (the initial estimate).

    """

    omega_c: tuple = documented(
        (0.5, 2.0), 'Bandwidth of the low-pass filter C of the L1 law (v, w) [rad/s], > 0.',
        unit='rad/s', lo=0.0, hi=1000.0)
    sigma_max: tuple = documented(
        (0.5, 2.0), 'Projection bound on the L1 uncertainty estimate (v, w) [m/s, rad/s].',
        unit='m/s, rad/s', lo=0.0, hi=100.0)
    feedforward: tuple = documented(
        (0.0, 1.0), 'Weights (v, w) of the command-rate feedforward of the reference model in '
        'the l1 mode [-].', unit='-', lo=0.0, hi=1.0)
    freeze_after: float = documented(
        0.2, 'The nominal model (RLS) stops learning once the command has saturated for this '
        'long [s].', unit='s', lo=0.0, hi=1e6)
    nominal: str = documented('rls', 'Nominal model of the L1 predictor: rls or theta0.',
                              choices=NOMINALS)

    def __post_init__(self):
        for name in ('omega_c', 'sigma_max'):
            try:
                a, b = (float(x) for x in getattr(self, name))
            except (TypeError, ValueError):
                raise ValueError(f'{name} needs two numbers') from None
            if not all(math.isfinite(x) and x > 0.0 for x in (a, b)):
                raise ValueError(f'{name} must be finite and > 0, got {(a, b)}')
            object.__setattr__(self, name, (a, b))
        try:
            ff = tuple(float(x) for x in self.feedforward)
        except (TypeError, ValueError):
            raise ValueError('feedforward needs two numbers') from None
        if len(ff) != 2 or not all(0.0 <= x <= 1.0 for x in ff) \
                or any(isinstance(x, bool) for x in self.feedforward):
            raise ValueError(f'feedforward must be two numbers in [0, 1], got {ff!r}')
        object.__setattr__(self, 'feedforward', ff)
        fa = self.freeze_after
        if isinstance(fa, bool) or not isinstance(fa, (int, float)) or not fa >= 0.0:
            raise ValueError(f'freeze_after must be >= 0, got {fa!r}')
        if self.nominal not in NOMINALS:
            raise ValueError(f'nominal must be one of {", ".join(NOMINALS)}, '
                             f'got {self.nominal!r}')


class L1Law:
    """
    State of the L1 law: the uncertainty estimate and its filtered value, per channel.

    Parameters
    ----------
    gains : L1Gains
        Settings.
    dt : float
        Control period [s].

    """

    def __init__(self, gains, dt):
        self.dt = float(dt)
        self.set_gains(gains)
        self.reset()

    def set_gains(self, gains):
        """Apply new settings (the state is kept)."""
        self.gains = gains
        self._c = tuple(math.exp(-w * self.dt) for w in gains.omega_c)

    def reset(self):
        """Forget the estimate."""
        self.sigma_hat = [0.0, 0.0]
        self.eta = [0.0, 0.0]

    def adapt(self, x, x_prev, u_acted, th):
        """
        Update the uncertainty estimate from one period (the piecewise-constant law).

        Parameters
        ----------
        x, x_prev : tuple of float
            Measured ``[v, w]`` now and one period ago.
        u_acted : tuple of float
            The command that drove the base over that period (sent ``d`` periods before it).
        th : tuple of float
            Nominal ``theta1..theta6``.

        Returns
        -------
        bool
            True when the estimate was updated (it is kept on a non-finite value).

        """
        (av, bv, _), (aw, bw, _) = arx_of(th, self.dt)
        # sigma_hat = -Phi^-1 (x_hat - x), x_hat = a x_prev + b u_acted
        s1 = (x[0] - av * x_prev[0]) / bv - u_acted[0]
        s2 = (x[1] - aw * x_prev[1]) / bw - u_acted[1]
        if not (math.isfinite(s1) and math.isfinite(s2)):
            return False
        m1, m2 = self.gains.sigma_max
        self.sigma_hat = [min(max(s1, -m1), m1), min(max(s2, -m2), m2)]
        return True

    def filtered(self):
        """
        Advance the low-pass ``C`` by one period and return ``C(z) sigma_hat``.

        Returns
        -------
        tuple of float
            ``(eta_v, eta_w)``.

        """
        c1, c2 = self._c
        e, s = self.eta, self.sigma_hat
        e[0] = c1 * e[0] + (1.0 - c1) * s[0]
        e[1] = c2 * e[1] + (1.0 - c2) * s[1]
        return e[0], e[1]
