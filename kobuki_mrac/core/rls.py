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
Recursive least squares estimate of the model parameters ``theta`` (section 4).

The paper writes the regression ``[[v', 0, -w^2, v, 0, 0], [0, w', 0, 0, v w, w]] theta =
[v_ref, w_ref]`` and low-pass filters both sides. We use the equivalent exact discretization
instead of filtered derivatives (either is sound, doc/paper_errata.md; a filtered-derivative fit
is biased at 50 Hz): with the command held over each control period ``dt`` (zero-order hold),
the velocity dynamics integrate exactly to two independent three-parameter regressions

    v[k+1] = alpha_v v[k] + beta_v v_ref[k-d] + gamma_v w[k]^2
    w[k+1] = alpha_w w[k] + beta_w w_ref[k-d] - gamma_w v[k] w[k]

plus, optionally, a constant ``+ beta d`` per channel: the input offset ``d`` of an unmodelled
input disturbance (the paper's section 5 steps, a floor slope, friction), estimated so that the
model parameters are not bent to explain it and the compensator can cancel it.
With ``alpha_v = exp(-dt theta4 / theta1)``, ``beta_v = (1 - alpha_v) / theta4``,
``gamma_v = beta_v theta3`` and likewise ``alpha_w = exp(-dt theta6 / theta2)``,
``beta_w = (1 - alpha_w) / theta6``, ``gamma_w = beta_w theta5`` (exact for a symmetric base;
the coupling terms are held over the period, an error of second order in ``dt``). ``d`` is the
input delay in control periods (one packet on a Kobuki). The map back to ``theta`` is
``theta4 = (1 - alpha_v) / beta_v``, ``theta1 = -dt theta4 / ln(alpha_v)``,
``theta3 = gamma_v / beta_v`` (and the same for 2, 5, 6).

Robustness (Astrom & Wittenmark 1995, ch. 11): exponential forgetting ``lambda``; no update
(and no forgetting) while the regressor is too small to carry information (robot at rest);
the covariance trace bounded by ``p_max`` (no wind-up on a circle, which never excites theta1,
theta2); projection of the estimate onto physical bounds (time constants, gains, couplings);
and an excitation measure, the smallest eigenvalue of the forgetting-weighted mean information
matrix of each channel.
"""

from collections import deque
from dataclasses import dataclass, fields, replace
import math

import numpy as np

from kobuki_mrac.core.fields import documented
from kobuki_mrac.core.model import Theta

__all__ = ['RlsGains', 'RlsEstimator', 'DelaySearch', 'make_estimator', 'theta_to_arx', 'arx_of',
           'arx_to_theta', 'PAPER_RLS']

#: a sample with a value beyond this carries no information, only overflow (its square, the
#: covariance products) [SI]
_HUGE = 1e50


@dataclass(frozen=True)
class RlsGains:
    """
    Settings of the estimator.

    Attributes
    ----------
    forgetting : float
        Exponential forgetting factor ``lambda`` in (0, 1]; memory ~ dt / (1 - lambda). Default
        0.999 (20 s at 50 Hz): in closed loop a short memory follows the correlations the loop
        itself creates (0.995, 4 s, drove theta2 and theta6 to their bounds on the wheel plant
        and the compensator into chatter); the paper preset keeps 0.995.
    p0 : float
        Initial covariance (times the identity).
    p_max : float
        Bound on the covariance trace of each channel.
    min_regressor : float
        Regressor norm below which a sample is skipped (no information).
    delay_steps : int
        Input delay ``d`` in control periods. Default 1: a Kobuki executes a command from the
        next 20 ms packet on (kobuki_core sends one command per received packet).
    tau_min, tau_max : float
        Bounds on the time constants ``theta1 / theta4`` and ``theta2 / theta6`` [s].
    gain_min, gain_max : float
        Bounds on the DC gains ``1 / theta4`` and ``1 / theta6``.
    coupling_max : float
        Bound on ``|theta3|`` and ``|theta5|``. Default 0.1: above every published value (the
        largest, 0.084, a Pioneer 3-DX; wheelchairs with 55-125 kg stay below 0.014; the
        identification of the wheel plant gives ``|theta3|`` 0.007, ``|theta5|`` up to 0.021).
        In closed loop on a trajectory that excites them little the coupling estimates
        otherwise wander to a wide bound (0.5 before): with no packet delay on the wheel plant
        they dragged the w channel into chatter and the supervisor's fallback to a drifted
        estimate (58 mm RMS against 22 mm kinematic only; with 0.1, 3.2 mm at gamma 10 and
        5.2 mm at 5). The paper preset keeps 0.5.
    offset_max : float
        Bound on the estimated input offset ``d`` [m/s or rad/s]; 0 turns the offset off.
    error_dead_zone : tuple of float
        No update (and no forgetting) while the one-step prediction error of a channel is
        below this [m/s, rad/s]: set it at the measurement noise level, so that noise on a
        non-exciting path cannot drag the estimate (and the covariance) around.
    delay_max : int
        Identify the input delay online among 0 .. ``delay_max`` periods (one estimator per
        candidate, the one with the smallest recent prediction error in use, ``delay_steps``
        first); 0 turns the search off. Default 3: a model with the wrong delay is what made
        the adaptation chatter on a base with a 60 ms delay, and one with too long a delay is
        worse still.

    """

    forgetting: float = documented(
        0.999, 'Exponential forgetting factor lambda [-].', unit='-', lo=0.5, hi=1.0)
    p0: float = documented(
        1.0, 'Initial covariance (times the identity) [-].', unit='-', lo=0.0, hi=1e6)
    p_max: float = documented(
        10.0, 'Bound on the covariance trace of each channel [-].', unit='-', lo=0.0, hi=1e6)
    min_regressor: float = documented(
        0.02, 'Regressor norm below which a sample is skipped [-].', unit='-', lo=0.0, hi=100.0)
    delay_steps: int = documented(
        1, 'Input delay in control periods (1 on a Kobuki).', lo=0, hi=10)
    tau_min: float = documented(
        0.02, 'Lower bound on the time constants theta1/theta4, theta2/theta6 [s].',
        unit='s', lo=0.0, hi=100.0)
    tau_max: float = documented(
        5.0, 'Upper bound on the time constants [s].', unit='s', lo=0.0, hi=100.0)
    gain_min: float = documented(
        0.2, 'Lower bound on the DC gains 1/theta4, 1/theta6 [-].', unit='-', lo=0.0, hi=100.0)
    gain_max: float = documented(
        5.0, 'Upper bound on the DC gains [-].', unit='-', lo=0.0, hi=100.0)
    coupling_max: float = documented(
        0.1, 'Bound on |theta3| [s m/rad^2] and |theta5| [s/m].', lo=0.0, hi=100.0)
    offset_max: float = documented(
        0.0, 'Bound on the estimated input offset [m/s, rad/s]; 0: off.',
        unit='m/s, rad/s', lo=0.0, hi=100.0)
    error_dead_zone: tuple = documented(
        (0.0, 0.0), 'No update while the one-step prediction error is below this, per channel '
        '[m/s, rad/s]: the measurement noise level.', unit='m/s, rad/s', lo=0.0, hi=10.0)
    delay_max: int = documented(
        3, 'Identify the input delay online among 0..delay_max periods (0: use delay_steps '
        'only).', lo=0, hi=10)

    def __post_init__(self):
        try:
            dz = tuple(float(x) for x in self.error_dead_zone)
        except (TypeError, ValueError):
            raise ValueError('RLS error_dead_zone needs two numbers') from None
        if len(dz) != 2 or not all(math.isfinite(x) and x >= 0.0 for x in dz):
            raise ValueError(f'RLS error_dead_zone needs two values >= 0, got {dz}')
        object.__setattr__(self, 'error_dead_zone', dz)
        for f in fields(self):
            if f.name == 'error_dead_zone':
                continue
            val = getattr(self, f.name)
            if not isinstance(val, (int, float)) or not math.isfinite(val):
                raise ValueError(f'RLS {f.name} must be a finite number, got {val!r}')
        if not 0.0 < self.forgetting <= 1.0:
            raise ValueError(f'RLS forgetting must be in (0, 1], got {self.forgetting}')
        if self.offset_max < 0.0:
            raise ValueError('RLS offset_max must be >= 0')
        for name in ('p0', 'p_max', 'tau_min', 'tau_max', 'gain_min', 'gain_max',
                     'coupling_max'):
            if getattr(self, name) <= 0.0:
                raise ValueError(f'RLS {name} must be > 0, got {getattr(self, name)}')
        if self.min_regressor < 0.0:
            raise ValueError('RLS min_regressor must be >= 0')
        if int(self.delay_steps) != self.delay_steps or not 0 <= self.delay_steps <= 10:
            raise ValueError(f'RLS delay_steps must be an integer in [0, 10], got '
                             f'{self.delay_steps!r}')
        if int(self.delay_max) != self.delay_max or not 0 <= self.delay_max <= 10:
            raise ValueError(f'RLS delay_max must be an integer in [0, 10], got '
                             f'{self.delay_max!r}')
        if self.tau_min >= self.tau_max or self.gain_min >= self.gain_max:
            raise ValueError('RLS bounds need min < max')
        if self.p0 > self.p_max:
            raise ValueError('RLS p0 must not exceed p_max')


#: the paper reproduction's estimator: 4 s memory, no input delay (its plant has none)
PAPER_RLS = RlsGains(forgetting=0.995, delay_steps=0, delay_max=0, coupling_max=0.5)


def theta_to_arx(theta, dt):
    """
    Exact ZOH discretization of the velocity dynamics near rest.

    Parameters
    ----------
    theta : Theta
        Model parameters.
    dt : float
        Control period [s].

    Returns
    -------
    tuple of tuple
        ``((alpha_v, beta_v, gamma_v), (alpha_w, beta_w, gamma_w))``.

    """
    return arx_of((theta.theta1, theta.theta2, theta.theta3, theta.theta4, theta.theta5,
                   theta.theta6), dt)


def arx_of(th, dt):
    """
    Return :func:`theta_to_arx` of ``theta1..theta6`` given as a tuple (no :class:`Theta` built).

    Parameters
    ----------
    th : tuple of float
        ``(theta1, ..., theta6)``.
    dt : float
        Control period [s].

    Returns
    -------
    tuple of tuple
        ``((alpha_v, beta_v, gamma_v), (alpha_w, beta_w, gamma_w))``.

    """
    t1, t2, t3, t4, t5, t6 = th
    av = math.exp(-dt * t4 / t1)
    bv = (1.0 - av) / t4
    aw = math.exp(-dt * t6 / t2)
    bw = (1.0 - aw) / t6
    return (av, bv, bv * t3), (aw, bw, bw * t5)


def _bounds(dt, g):
    """Return the projection's bounds: alpha, inverse gain, coupling, offset (per settings)."""
    return (math.exp(-dt / g.tau_min), math.exp(-dt / g.tau_max), 1.0 / g.gain_max,
            1.0 / g.gain_min, g.coupling_max, g.offset_max)


def _project(p, dt, bounds):
    """
    Project ``(alpha, beta, gamma[, delta])`` onto the bounds; return it and theta, offset.

    ``bounds`` from :func:`_bounds`. Without ``delta`` (three parameters) the offset is 0.
    The clamps are written out: ``if lo > x: x = lo`` is ``max(x, lo)`` and
    ``if hi < x: x = hi`` is ``min(x, hi)``, nan and signed zeros included.
    """
    a_lo, a_hi, ig_lo, ig_hi, c_max, d_max = bounds
    a = p[0]
    if a_lo > a:
        a = a_lo
    if a_hi < a:
        a = a_hi
    inv_gain = (1.0 - a) / p[1] if p[1] > 0.0 else ig_hi
    if ig_lo > inv_gain:
        inv_gain = ig_lo
    if ig_hi < inv_gain:
        inv_gain = ig_hi
    b = (1.0 - a) / inv_gain
    c = p[2] / b
    if -c_max > c:
        c = -c_max
    if c_max < c:
        c = c_max
    tc = -dt / math.log(a)
    # (alpha, beta, gamma[, delta]), (time-constant parameter, coupling, inverse gain), offset
    if len(p) == 3:
        return [a, b, c * b], (tc * inv_gain, c, inv_gain), 0.0
    d = p[3] / b
    if -d_max > d:
        d = -d_max
    if d_max < d:
        d = d_max
    return [a, b, c * b, d * b], (tc * inv_gain, c, inv_gain), d


def arx_to_theta(pv, pw, dt):
    """
    Map the discrete parameters back to ``theta`` (no projection).

    Parameters
    ----------
    pv, pw : sequence of float
        ``(alpha, beta, gamma)`` of the v and w channels, with 0 < alpha < 1 and beta > 0.
    dt : float
        Control period [s].

    Returns
    -------
    Theta
        The continuous-time parameters.

    """
    t4 = (1.0 - pv[0]) / pv[1]
    t6 = (1.0 - pw[0]) / pw[1]
    return Theta(-dt * t4 / math.log(pv[0]), -dt * t6 / math.log(pw[0]), pv[2] / pv[1], t4,
                 pw[2] / pw[1], t6)


class _Channel:
    """One small RLS problem in plain floats (for n <= 4 faster than numpy)."""

    __slots__ = ('p', 'cov', 'info', 'lam', 'p_max', 'n')

    def __init__(self, p, p0, lam, p_max, n):
        self.n = n
        self.p = list(p)
        self.cov = [[p0 if i == j else 0.0 for j in range(n)] for i in range(n)]
        self.info = [[0.0] * n for _ in range(n)]
        self.lam = lam
        self.p_max = p_max

    def predict(self, phi):
        p = self.p
        return sum(p[i] * phi[i] for i in range(self.n))

    def update(self, phi, y):
        if self.n == 3:
            return self._update3(phi[0], phi[1], phi[2], y)
        n = self.n
        rn = range(n)
        c = self.cov
        pphi = [sum(c[i][j] * phi[j] for j in rn) for i in rn]
        den = self.lam + sum(phi[i] * pphi[i] for i in rn)
        k = [pphi[i] / den for i in rn]
        err = y - sum(self.p[i] * phi[i] for i in rn)
        for i in rn:
            self.p[i] += k[i] * err
        inv_lam = 1.0 / self.lam
        for i in rn:
            ci = c[i]
            for j in rn:
                ci[j] = (ci[j] - k[i] * pphi[j]) * inv_lam
        tr = sum(c[i][i] for i in rn)
        if tr > self.p_max:
            s = self.p_max / tr
            for i in rn:
                ci = c[i]
                for j in rn:
                    ci[j] *= s
        one_m = 1.0 - self.lam if self.lam < 1.0 else 1e-3
        info = self.info
        for i in range(3):
            for j in range(3):
                info[i][j] = self.lam * info[i][j] + one_m * phi[i] * phi[j]
        return err

    def _update3(self, f0, f1, f2, y):
        # the same update as the generic loop, unrolled for three parameters (the hot path),
        # on locals: new lists for p, cov and info instead of stores into the old ones
        (c00, c01, c02), (c10, c11, c12), (c20, c21, c22) = self.cov
        q0 = c00 * f0 + c01 * f1 + c02 * f2
        q1 = c10 * f0 + c11 * f1 + c12 * f2
        q2 = c20 * f0 + c21 * f1 + c22 * f2
        lam = self.lam
        den = lam + f0 * q0 + f1 * q1 + f2 * q2
        k0, k1, k2 = q0 / den, q1 / den, q2 / den
        p0, p1, p2 = self.p
        err = y - (p0 * f0 + p1 * f1 + p2 * f2)
        self.p = [p0 + k0 * err, p1 + k1 * err, p2 + k2 * err]
        il = 1.0 / lam
        c00 = (c00 - k0 * q0) * il
        c01 = (c01 - k0 * q1) * il
        c02 = (c02 - k0 * q2) * il
        c10 = (c10 - k1 * q0) * il
        c11 = (c11 - k1 * q1) * il
        c12 = (c12 - k1 * q2) * il
        c20 = (c20 - k2 * q0) * il
        c21 = (c21 - k2 * q1) * il
        c22 = (c22 - k2 * q2) * il
        tr = c00 + c11 + c22
        if tr > self.p_max:
            sc = self.p_max / tr
            self.cov = [[c00 * sc, c01 * sc, c02 * sc], [c10 * sc, c11 * sc, c12 * sc],
                        [c20 * sc, c21 * sc, c22 * sc]]
        else:
            self.cov = [[c00, c01, c02], [c10, c11, c12], [c20, c21, c22]]
        om = 1.0 - lam if lam < 1.0 else 1e-3
        (i00, i01, i02), (_, i11, i12), (_, _, i22) = self.info
        i01 = lam * i01 + om * f0 * f1
        i02 = lam * i02 + om * f0 * f2
        i12 = lam * i12 + om * f1 * f2
        self.info = [[lam * i00 + om * f0 * f0, i01, i02], [i01, lam * i11 + om * f1 * f1, i12],
                     [i02, i12, lam * i22 + om * f2 * f2]]
        return err

    def excitation(self):
        m = np.array(self.info)[:3, :3]
        return float(np.linalg.eigvalsh(m)[0])


class RlsEstimator:
    """
    Online estimate of ``theta`` from measured velocities and applied commands.

    Parameters
    ----------
    theta0 : Theta
        Initial estimate.
    dt : float
        Control period [s] (the regression is exact for this sampling).
    gains : RlsGains, optional
        Forgetting, covariance, bounds, delay.

    """

    def __init__(self, theta0, dt=0.02, gains=None):
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f'dt must be > 0, got {dt!r}')
        self.dt = float(dt)
        self.gains = gains if gains is not None else RlsGains()
        self.reset(theta0)

    def reset(self, theta0=None):
        """
        Restart from an initial estimate (the last one by default), forgetting all data.

        Parameters
        ----------
        theta0 : Theta, optional
            New initial estimate.

        """
        if theta0 is not None:
            self.theta0 = theta0
        g = self.gains
        pv, pw = theta_to_arx(self.theta0, self.dt)
        n = 4 if g.offset_max > 0.0 else 3
        self._use_settings(g)
        pv, _, _ = _project(list(pv) + [0.0], self.dt, self._bounds)
        pw, _, _ = _project(list(pw) + [0.0], self.dt, self._bounds)
        self._v = _Channel(pv[:n], g.p0, g.forgetting, g.p_max, n)
        self._w = _Channel(pw[:n], g.p0, g.forgetting, g.p_max, n)
        self._offset = (0.0, 0.0)
        self._theta = self.theta0
        self._theta_t = tuple(self.theta0.as_array().tolist())
        self._x_prev = None
        self._u_hist = deque(maxlen=int(g.delay_steps) + 1)
        self.n_updates = 0
        #: prior one-step prediction errors of the last sample, (v, w) [m/s, rad/s]
        self.prediction_error = (0.0, 0.0)
        self._raw = None

    def _use_settings(self, g):
        """Keep what every sample reads of the settings: bounds, dead zone, regressor floor."""
        self._bounds = _bounds(self.dt, g)
        self._dz = g.error_dead_zone
        self._mr2 = g.min_regressor * g.min_regressor

    def interrupt(self):
        """Forget the previous sample and the command history (the data stream was cut)."""
        self._x_prev = None
        self._u_hist.clear()

    def retune(self, gains):
        """
        Apply new settings keeping the estimate and the covariance.

        Parameters
        ----------
        gains : RlsGains
            Settings with the same ``delay_steps``, ``delay_max`` and ``offset_max`` (the
            structure of the regression); others need a new estimator.

        """
        g = self.gains
        if (gains.delay_steps, gains.delay_max, gains.offset_max) != \
                (g.delay_steps, g.delay_max, g.offset_max):
            raise ValueError('retune keeps the structure: delay and offset settings differ')
        self.gains = gains
        for ch in (self._v, self._w):
            ch.lam = gains.forgetting
            ch.p_max = gains.p_max
        self._use_settings(gains)

    @property
    def theta(self):
        """Return the current (projected) estimate, a :class:`Theta`."""
        if self._theta is None:
            self._theta = Theta(*self._theta_t)
        return self._theta

    @property
    def at_bounds(self):
        """
        Tell which bound the projection enforced at the last update.

        Returns
        -------
        tuple of tuple of bool
            Per channel, whether ``(alpha, beta, gamma)`` were moved: for v (theta1/theta4
            time constant, DC gain, theta3 coupling), likewise for w.

        """
        if self._raw is None:
            return (False, False, False), (False, False, False)
        raw_v, pv, raw_w, pw = self._raw
        return ((_moved(raw_v[0], pv[0]), _moved(raw_v[1], pv[1]), _moved(raw_v[2], pv[2])),
                (_moved(raw_w[0], pw[0]), _moved(raw_w[1], pw[1]), _moved(raw_w[2], pw[2])))

    @property
    def theta_tuple(self):
        """Return the current estimate as a plain tuple (cheap: the control loop uses it)."""
        return self._theta_t

    @property
    def offset(self):
        """Return the estimated input offsets ``(d_v, d_w)`` (an input disturbance) [SI]."""
        return self._offset

    def excitation(self):
        """
        Excitation of each channel.

        Returns
        -------
        tuple of float
            Smallest eigenvalue of the forgetting-weighted mean information matrix of the v and
            w regressions (0 = some direction unexcited).

        """
        return self._v.excitation(), self._w.excitation()

    def update(self, t, x, u_applied):
        """
        Take one control period of data.

        Parameters
        ----------
        t : float
            Time [s] (unused; the sampling is the fixed ``dt``).
        x : sequence of float
            Measured ``[v, w]`` now.
        u_applied : sequence of float
            The command applied over the period that just ended, ``[v_ref, w_ref]``.

        Returns
        -------
        bool
            True when the sample was used.

        """
        sample = _checked(x, u_applied)
        if sample is None:
            self.interrupt()  # neither this sample nor the next regression over it
            return False
        return self._take(*sample)

    def _take(self, xv, xw, u0n, u1n):
        """Take a sample :func:`_checked` passed (see :meth:`update`)."""
        hist = self._u_hist
        hist.append((u0n, u1n))
        x_prev, self._x_prev = self._x_prev, (xv, xw)
        if x_prev is None or len(hist) < hist.maxlen:
            return False
        u0, u1 = hist[0]
        v0, w0 = x_prev
        used = False
        dz_v, dz_w = self._dz
        ch_v, ch_w = self._v, self._w
        pv, pw = ch_v.p, ch_w.p
        f2v = w0 * w0
        f2w = -v0 * w0
        three = ch_v.n == 3
        if three:
            ev = xv - (pv[0] * v0 + pv[1] * u0 + pv[2] * f2v)
            ew = xw - (pw[0] * w0 + pw[1] * u1 + pw[2] * f2w)
        else:
            ev = xv - ch_v.predict((v0, u0, f2v, 1.0))
            ew = xw - ch_w.predict((w0, u1, f2w, 1.0))
        self.prediction_error = (ev, ew)
        mr2 = self._mr2
        if u0 * u0 + v0 * v0 > mr2 and (dz_v <= 0.0 or abs(ev) > dz_v):
            if three:
                ch_v._update3(v0, u0, f2v, xv)
            else:
                ch_v.update((v0, u0, f2v, 1.0), xv)
            used = True
        if u1 * u1 + w0 * w0 > mr2 and (dz_w <= 0.0 or abs(ew) > dz_w):
            if three:
                ch_w._update3(w0, u1, f2w, xw)
            else:
                ch_w.update((w0, u1, f2w, 1.0), xw)
            used = True
        if used:
            self.n_updates += 1
            raw_v, raw_w = ch_v.p, ch_w.p
            bounds = self._bounds
            pv, (t1, t3, t4), dv = _project(raw_v, self.dt, bounds)
            pw, (t2, t5, t6), dw = _project(raw_w, self.dt, bounds)
            self._raw = (raw_v, pv, raw_w, pw)  # for at_bounds, computed when asked
            ch_v.p, ch_w.p = pv[:], pw[:]
            self._theta_t = (t1, t2, t3, t4, t5, t6)
            self._theta = None
            self._offset = (dv, dw)
        return used


def _checked(x, u):
    """Return ``(x_v, x_w, u_v, u_w)`` as floats, or None when one is not finite or huge."""
    u0, u1 = float(u[0]), float(u[1])
    xv, xw = float(x[0]), float(x[1])
    # also catches nan
    if abs(u0) < _HUGE and abs(u1) < _HUGE and abs(xv) < _HUGE and abs(xw) < _HUGE:
        return xv, xw, u0, u1
    return None


def _moved(a, b):
    """Tell whether the projection moved a parameter (beyond rounding)."""
    return abs(a - b) > 1e-12 * max(1.0, abs(a))


class DelaySearch:
    """
    One :class:`RlsEstimator` per candidate input delay; the best recent predictor is in use.

    Same interface as :class:`RlsEstimator` (it delegates to the estimator in use). Each
    candidate ``d`` in 0 .. ``delay_max`` sees the same data; after every sample the
    forgetting-weighted mean squared one-step prediction error of each (``w`` weighted by half
    the wheel separation, so both channels are rim speeds) is updated over ``memory`` seconds,
    and the estimator in use changes when another one predicts ``1 - hysteresis`` better.

    Parameters
    ----------
    theta0 : Theta
        Initial estimate.
    dt : float
        Control period [s].
    gains : RlsGains
        Settings; ``delay_steps`` is the first delay in use.
    memory : float
        Averaging time of the prediction errors [s].
    hysteresis : float
        Relative improvement needed to switch.

    """

    def __init__(self, theta0, dt=0.02, gains=None, memory=5.0, hysteresis=0.2):
        self.gains = gains if gains is not None else RlsGains()
        self.dt = float(dt)
        self._ests = [RlsEstimator(theta0, dt, replace(self.gains, delay_steps=d))
                      for d in range(self.gains.delay_max + 1)]
        self._alpha = min(1.0, self.dt / memory)
        self._hyst = hysteresis
        self.reset(theta0)

    @property
    def delay(self):
        """Return the input delay in use [periods]."""
        return self._active

    @property
    def scores(self):
        """Return each candidate's mean squared prediction error (index = delay)."""
        return tuple(self._score)

    def reset(self, theta0=None):
        """Restart every candidate (see :meth:`RlsEstimator.reset`)."""
        for e in self._ests:
            e.reset(theta0)
        self._active = min(self.gains.delay_steps, self.gains.delay_max)
        self._score = [0.0] * len(self._ests)
        self._n = 0

    def interrupt(self):
        """Cut the data stream of every candidate."""
        for e in self._ests:
            e.interrupt()

    def retune(self, gains):
        """Apply new settings to every candidate (see :meth:`RlsEstimator.retune`)."""
        for d, e in enumerate(self._ests):
            e.retune(replace(gains, delay_steps=d))
        self.gains = gains

    def update(self, t, x, u_applied):
        """
        Take one control period of data (see :meth:`RlsEstimator.update`).

        Returns
        -------
        bool
            True when the estimator in use took the sample.

        """
        sample = _checked(x, u_applied)
        if sample is None:
            self.interrupt()  # as each candidate's update does
            return False
        used = False
        a = self._alpha
        score = self._score
        active = self._active
        for d, e in enumerate(self._ests):
            if e._take(*sample):
                ev, ew = e.prediction_error
                ew *= 0.115
                score[d] += a * (ev * ev + ew * ew - score[d])
                if d == active:
                    used = True
        if used:
            self._n += 1
            best = 0   # the first of the smallest, as min(range(n), key=score.__getitem__)
            for d in range(1, len(score)):
                if score[d] < score[best]:
                    best = d
            if self._n > 1.0 / a and score[best] < (1.0 - self._hyst) * score[active]:
                self._active = best
        return used

    # the attributes the control loop reads every period, without __getattr__

    @property
    def theta_tuple(self):
        """Return the estimate in use as a plain tuple (see :class:`RlsEstimator`)."""
        return self._ests[self._active].theta_tuple

    @property
    def prediction_error(self):
        """Return the prediction errors of the estimator in use."""
        return self._ests[self._active].prediction_error

    @property
    def offset(self):
        """Return the input offsets of the estimator in use."""
        return self._ests[self._active].offset

    @property
    def at_bounds(self):
        """Return what the projection of the estimator in use enforced (the supervisor's)."""
        return self._ests[self._active].at_bounds

    def __getattr__(self, name):
        # everything else (theta, excitation, at_bounds, n_updates, theta0) from the estimator
        # in use
        if name.startswith('_'):
            raise AttributeError(name)
        return getattr(self._ests[self._active], name)


def make_estimator(theta0, dt=0.02, gains=None):
    """
    Build the estimator the settings ask for.

    Parameters
    ----------
    theta0 : Theta
        Initial estimate.
    dt : float
        Control period [s].
    gains : RlsGains, optional
        Settings.

    Returns
    -------
    RlsEstimator or DelaySearch
        A :class:`DelaySearch` when ``delay_max > 0``.

    """
    g = gains if gains is not None else RlsGains()
    if g.delay_max > 0:
        return DelaySearch(theta0, dt, g)
    return RlsEstimator(theta0, dt, g)
