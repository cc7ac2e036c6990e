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
The creep of the firmware wheel loop's integral: its model, its inverse and its identification.

A Kobuki's firmware closes a PI(D) velocity loop on each wheel. Its proportional part answers
a command within a few packets, but only in part: the duty that the motor's back-EMF (and the
viscous friction) needs at the new speed comes from a speed error, so the speed settles at a
share ``alpha`` of the command, and the integral removes the rest slowly. With the loop's
proportional gain ``K_p``, integral time ``T_i`` and the motor's duty per speed ``k_e``
(quasi-static fast part), the speed answers the command ``u`` as

``y = (T_i s + 1) / (T_i s / alpha + 1) u = (alpha + (1 - alpha) / (tau s + 1)) u``

with ``alpha = K_p / (K_p + k_e)`` and ``tau = T_i / alpha``: a share ``alpha`` at once and
``1 - alpha`` through a first-order lag of ``tau`` (the *creep*). On the wheel-level plant
(:mod:`kobuki_mrac.core.wheels`, the factory gains) a step reaches about 80 % within 40 ms and
the last 20 % take seconds; identified from a calibration run: ``alpha`` 0.78-0.79 and ``tau``
1.38-1.55 s on both channels, with and without the 5 kg payload (the mass only changes the
fast part). A payload does not change the creep; the firmware gains and the motors do.

The model per channel, sampled with the period ``dt`` (``z`` the lag's state, the command
held over each period):

``u_eff[k] = alpha u[k] + (1 - alpha) z[k]``, ``z[k+1] = p z[k] + (1 - p) u[k]``,
``p = exp(-dt / tau)``

where ``u_eff`` is what the base's fast part answers. :class:`IntegralInverse` sends
``u[k] = (u_eff[k] - (1 - alpha) z[k]) / alpha`` so that the base's fast part sees the wanted
``u_eff`` (a lead-lag of DC gain 1 and high-frequency gain ``1 / alpha``): during an
acceleration it commands more, after it less, and after a stop it commands the small reverse
drive that unwinds the firmware's integral instead of letting the base roll on for seconds
(``-(1 - alpha) / alpha`` of the creep's state, which then decays with ``alpha tau``).
:func:`fit_wheel_integral` identifies ``alpha`` and ``tau`` from a recorded run (what
``kobuki_mrac calibrate`` drives).
"""

from dataclasses import dataclass
import math

import numpy as np

from kobuki_mrac.core.fields import documented, number_pair

__all__ = ['WheelIntegral', 'IntegralInverse', 'fit_wheel_integral', 'WheelIntegralFit',
           'TAU_GRID', 'AT_REST']

#: below these measured speeds ``(v, w)`` [m/s, rad/s] a channel is at rest (a few encoder
#: ticks per period, 4.3 mm/s per wheel each; the gyro's noise and bias are below 0.01 rad/s)
AT_REST = (0.01, 0.02)


def _pair(name, val, lo, hi, lo_open):
    if isinstance(val, (str, bytes)):   # a string would pass as its characters
        raise ValueError(f'{name} needs two numbers, got {val!r}')
    a, b = number_pair(val, name)
    if any(isinstance(x, bool) for x in val):
        raise ValueError(f'{name} needs two numbers, got {val!r}')
    for x in (a, b):
        if not (math.isfinite(x) and (x > lo if lo_open else x >= lo) and x <= hi):
            raise ValueError(f'{name} must be two numbers in {"(" if lo_open else "["}{lo:g}, '
                             f'{hi:g}], got {(a, b)}')
    return a, b


@dataclass(frozen=True)
class WheelIntegral:
    """
    The creep of the firmware wheel loop's integral, per channel ``(v, w)``.

    Attributes
    ----------
    alpha : tuple of float
        Share of a command the base answers at once, in [0.5, 1] [-]; 1 on a channel: no creep
        there, the inverse sends the command as it is (the default: off).
    tau : tuple of float
        Time constant of the rest [s], in (0, 30].

    """

    alpha: tuple = documented(
        (1.0, 1.0), "Share (v, w) of a command the firmware's wheel loops answer at once; the "
        'rest creeps in by their integral (1: no inverse) [-].', unit='-', lo=0.5, hi=1.0)
    tau: tuple = documented(
        (1.25, 1.25), "Time constant (v, w) of the wheel loops' creep [s].", unit='s',
        lo=0.0, hi=30.0)

    def __post_init__(self):
        object.__setattr__(self, 'alpha', _pair('alpha', self.alpha, 0.5, 1.0, False))
        object.__setattr__(self, 'tau', _pair('tau', self.tau, 0.0, 30.0, True))

    @property
    def enabled(self):
        """Return True when a channel has a creep to invert (``alpha < 1``)."""
        return self.alpha[0] < 1.0 or self.alpha[1] < 1.0


class IntegralInverse:
    """
    The inverse of the creep, a stage between a compensator's command and the base.

    Parameters
    ----------
    model : WheelIntegral
        The creep.
    dt : float
        Control period [s].

    """

    def __init__(self, model, dt):
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f'dt must be > 0, got {dt!r}')
        self.model = model
        self.dt = float(dt)
        self._alpha = model.alpha
        self._p = tuple(math.exp(-self.dt / t) for t in model.tau)
        self.reset()

    def reset(self):
        """Forget the creep's state (the base at rest, its integral empty)."""
        self.z = [0.0, 0.0]

    def start_at(self, x):
        """
        Start the creep's state at a steady speed (its integral holds what keeps it there).

        A channel slower than :data:`AT_REST` starts empty: sensor noise (an encoder tick, the
        gyro's noise and bias) is no speed, and a channel at rest must get no drive.

        Parameters
        ----------
        x : sequence of float
            Measured ``(v, w)`` [m/s, rad/s].

        """
        self.z = [float(xi) if abs(xi) > r else 0.0 for xi, r in zip(x, AT_REST)]

    def command(self, u_eff):
        """
        Return the command that makes the base's fast part see ``u_eff``.

        Parameters
        ----------
        u_eff : sequence of float
            Wanted ``(v, w)`` [m/s, rad/s].

        Returns
        -------
        tuple of float
            The command to send (before the limits).

        """
        (a1, a2), (z1, z2) = self._alpha, self.z
        return (u_eff[0] - (1.0 - a1) * z1) / a1, (u_eff[1] - (1.0 - a2) * z2) / a2

    def effective(self, sent):
        """
        Return what the base's fast part sees of the command ``sent`` this period.

        Parameters
        ----------
        sent : sequence of float
            The command that went out (after the limits).

        Returns
        -------
        tuple of float
            ``alpha sent + (1 - alpha) z``.

        """
        (a1, a2), (z1, z2) = self._alpha, self.z
        return a1 * sent[0] + (1.0 - a1) * z1, a2 * sent[1] + (1.0 - a2) * z2

    def advance(self, sent):
        """
        Move the creep's state over one period with the command that went out.

        Parameters
        ----------
        sent : sequence of float
            The command (after the limits).

        """
        p1, p2 = self._p
        z = self.z
        z[0] = p1 * z[0] + (1.0 - p1) * sent[0]
        z[1] = p2 * z[1] + (1.0 - p2) * sent[1]


@dataclass(frozen=True)
class WheelIntegralFit:
    """
    The identified creep of one run.

    Attributes
    ----------
    model : WheelIntegral
        ``alpha``, ``tau`` per channel.
    dc_gain : tuple of float
        DC gain of the fitted channel (command to speed) [-]: near 1 for a wheel loop with an
        integral; far from it, the data or the delay do not fit the model.
    rss : tuple of float
        Residual sum of squares of the one-step prediction per channel.
    samples : int
        Samples used.
    alpha_fit : tuple of float
        ``b / (b + c)`` before the clip into the model's range: below 0.5 the lag carries most
        of the response, which is then no fast part plus a creep (a slow base: its own time
        constant is what the fit found).
    delay : int
        Command delay of the fit [samples].

    """

    model: WheelIntegral
    dc_gain: tuple
    rss: tuple
    samples: int
    alpha_fit: tuple = (1.0, 1.0)
    delay: int = 1

    def summary(self):
        """Return the fit's figures as plain lists (for JSON reports)."""
        return {'alpha': list(self.model.alpha), 'tau': list(self.model.tau),
                'dc_gain': list(self.dc_gain), 'alpha_fit': list(self.alpha_fit),
                'delay_samples': self.delay}


#: time constants searched by :func:`fit_wheel_integral` [s]
TAU_GRID = tuple(float(x) for x in np.geomspace(0.1, 10.0, 80))


def _lag(u, tau, dt):
    """Return ``z`` of the sampled lag: ``z[k+1] = p z[k] + (1 - p) u[k]``, ``z[0] = 0``."""
    p = math.exp(-dt / tau)
    z = np.empty(len(u))
    acc = 0.0
    for k, x in enumerate(u):
        z[k] = acc
        acc = p * acc + (1.0 - p) * x
    return z


def fit_wheel_integral(u, y, dt, delay=1, taus=TAU_GRID):
    """
    Identify the creep from commands and measured speeds of one run.

    Per channel, for each ``tau`` of the grid, least squares of the one-step prediction
    ``y[k] = a y[k-1] + b u[k-1-d] + c z[k-1-d]`` (``z`` the lag of ``tau`` on ``u``, as
    :class:`IntegralInverse` keeps it, ``d`` the command delay; the first-order term ``a``
    stands for the fast part); the ``tau`` with the smallest residual wins,
    ``alpha = b / (b + c)``. A run needs holds of a second or more
    after changes of the command (the calibration's segments: 0.6-2.5 s).

    Parameters
    ----------
    u : array_like, shape (n, 2)
        Commands ``(v, w)`` sent at each sample.
    y : array_like, shape (n, 2)
        Measured speeds at each sample.
    dt : float
        Sample period [s].
    delay : int or sequence of int
        Command delay [samples] >= 0, or the candidates to search (the one with the smallest
        mean squared residual over both channels wins, ``WheelIntegralFit.delay``).
    taus : sequence of float
        Time constants searched [s].

    Returns
    -------
    WheelIntegralFit
        ``alpha`` clipped into [0.5, 1] (the model's range; ``alpha_fit`` unclipped).

    Raises
    ------
    ValueError
        On too few samples, non-finite data or a channel without excitation.

    """
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    if u.ndim != 2 or u.shape[1] != 2 or y.shape != u.shape:
        raise ValueError('u and y must be arrays of shape (n, 2)')
    # the lags of the commands do not depend on the delay: computed once for every candidate
    lags = {}
    if np.ndim(delay) > 0:
        fits = [_fit_delay(u, y, dt, d, taus, lags) for d in delay]
        if not fits:
            raise ValueError('no delay candidate given')
        return min(fits, key=lambda f: sum(f.rss) / f.samples)
    return _fit_delay(u, y, dt, delay, taus, lags)


def _fit_delay(u, y, dt, delay, taus, lags):
    """Return :func:`fit_wheel_integral` for one delay; ``lags`` caches ``(ch, tau) -> z``."""
    d = int(delay)
    if d < 0 or d != delay:
        raise ValueError(f'delay must be an integer >= 0, got {delay!r}')
    n = len(u)
    k0 = 2 + d
    if n < k0 + 50:
        raise ValueError(f'need at least {k0 + 50} samples, got {n}')
    if not (np.all(np.isfinite(u)) and np.all(np.isfinite(y))):
        raise ValueError('u and y must be finite')
    alphas, taus_out, dcs, rsss, raw = [], [], [], [], []
    for ch in (0, 1):
        uc, yc = u[:, ch], y[:, ch]
        if float(np.std(uc)) == 0.0:
            raise ValueError(f'channel {"vw"[ch]} is not excited (constant command)')
        best = None
        for tau in taus:
            z = lags.get((ch, tau))
            if z is None:
                z = lags[(ch, tau)] = _lag(uc, float(tau), dt)
            x = np.column_stack([yc[k0 - 1:n - 1], uc[k0 - 1 - d:n - 1 - d],
                                 z[k0 - 1 - d:n - 1 - d]])
            target = yc[k0:]
            coef, *_ = np.linalg.lstsq(x, target, rcond=None)
            rss = float(np.sum((target - x @ coef) ** 2))
            if best is None or rss < best[0]:
                best = (rss, float(tau), coef)
        rss, tau, (a, b, c) = best
        alpha = float(b / (b + c)) if (b + c) != 0.0 else 1.0
        raw.append(alpha)
        alphas.append(min(max(alpha, 0.5), 1.0))
        taus_out.append(tau)
        dcs.append(float((b + c) / (1.0 - a)) if a != 1.0 else math.inf)
        rsss.append(rss)
    return WheelIntegralFit(WheelIntegral(tuple(alphas), tuple(taus_out)), tuple(dcs),
                            tuple(rsss), n - k0, tuple(raw), d)
