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
Reference trajectories: pose ``q_r = [x_r, y_r, yaw_r]`` and inputs ``(v_r, w_r)`` at time t.

Every trajectory is flat: the pose and the inputs follow from the path point and its time
derivatives (section 4: ``yaw_r = atan2(y_r', x_r')``, ``v_r = |p_r'|``,
``w_r = (x_r' y_r'' - y_r' x_r'') / v_r^2``). Before t = 0 a trajectory rests at its start pose.
"""

from dataclasses import dataclass
import math
from typing import NamedTuple

import numpy as np

__all__ = ['RefSample', 'TrajectoryCheck', 'Circle', 'Lemniscate', 'RoundedSquare', 'Line',
           'make_trajectory', 'TRAJECTORY_TYPES', 'unicycle_sample', 'StreamedReference']


class RefSample(NamedTuple):
    """
    One sample of a reference trajectory.

    Attributes
    ----------
    t : float
        Time [s].
    x, y, yaw : float
        Reference pose ``q_r`` [m, m, rad].
    v, w : float
        Reference inputs ``u_r1 = v_r`` [m/s], ``u_r2 = w_r`` [rad/s].
    dv, dw : float
        Their time derivatives [m/s^2, rad/s^2].
    xd, yd, xdd, ydd : float
        First and second time derivatives of the path point (for dynamic feedback
        linearization).

    """

    t: float
    x: float
    y: float
    yaw: float
    v: float
    w: float
    dv: float
    dw: float
    xd: float
    yd: float
    xdd: float
    ydd: float


def unicycle_sample(t, x, y, yaw, v, w, dv, dw):
    """
    Return the reference sample of a forward-driving unicycle from its pose, inputs and rates.

    What a receiver of the reference over topics can rebuild (``nav_msgs/Odometry`` carries
    the pose and the inputs, no acceleration): ``xd = v cos(yaw)``, ``yd = v sin(yaw)``,
    ``xdd = dv cos(yaw) - v w sin(yaw)``, ``ydd = dv sin(yaw) + v w cos(yaw)``.

    Parameters
    ----------
    t : float
        Time [s].
    x, y, yaw : float
        Pose [m, m, rad].
    v, w : float
        Inputs [m/s, rad/s].
    dv, dw : float
        Their rates [m/s^2, rad/s^2].

    Returns
    -------
    RefSample
        The sample.

    """
    c, s = math.cos(yaw), math.sin(yaw)
    return RefSample(t, x, y, yaw, v, w, dv, dw, v * c, v * s,
                     dv * c - v * w * s, dv * s + v * w * c)


class StreamedReference:
    """
    A trajectory as the kinematic controller node receives it: samples on a grid of stamps.

    The node gets each sample's pose and inputs only, and derives the rest
    (:class:`kobuki_mrac.app.sync.ReferenceBuffer`): ``dv, dw`` by central differences of the
    neighbouring samples (a forward difference at the first sample of the stream, ``t = 0``),
    the path derivatives by :func:`unicycle_sample`. The simulator samples the trajectory
    through this class, so that a law that uses them (``dfl``) gets the numbers the node gets
    (the pose and the inputs are the trajectory's, unchanged).

    Parameters
    ----------
    trajectory : object
        Anything with ``sample(t)`` returning a :class:`RefSample`.
    dt : float
        Grid period [s], > 0 (the control period).

    """

    def __init__(self, trajectory, dt):
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0.0):
            raise ValueError(f'grid period dt must be finite and > 0, got {dt!r}')
        self.trajectory = trajectory
        self.dt = float(dt)
        # the node's divisor: the stamp difference in integer nanoseconds, then seconds
        self._period_ns = int(round(self.dt * 1e9))
        self._cache = {}

    @property
    def period(self):
        """Return the trajectory's lap [s]."""
        return self.trajectory.period

    def _grid(self, k):
        """Return the trajectory's sample at grid point ``k``."""
        r = self._cache.get(k)
        if r is None:
            r = self.trajectory.sample(k * self.dt)
        return r

    def sample(self, t):
        """
        Sample the reference at ``t`` as the node derives it.

        Parameters
        ----------
        t : float
            Time [s]; the neighbours are the grid points around ``round(t / dt)``.

        Returns
        -------
        RefSample
            The trajectory's pose and inputs at ``t``; ``dv, dw`` and the path derivatives
            from the neighbouring grid samples.

        """
        k = int(round(t / self.dt))
        lo = k - 1 if k > 0 else k
        a, b = self._grid(lo), self._grid(k + 1)
        r = self._grid(k) if t == k * self.dt else self.trajectory.sample(t)
        self._cache = {lo: a, k: r, k + 1: b} if t == k * self.dt else {lo: a, k + 1: b}
        h = ((k + 1 - lo) * self._period_ns) * 1e-9
        return unicycle_sample(t, r.x, r.y, r.yaw, r.v, r.w, (b.v - a.v) / h, (b.w - a.w) / h)


class TrajectoryCheck(NamedTuple):
    """Peak demands of a trajectory and whether they fit given limits."""

    ok: bool
    v_max: float
    w_max: float
    a_max: float
    alpha_max: float
    problems: tuple


def _from_flat(t, x, y, xd, yd, xdd, ydd, xddd, yddd):
    """Pose and inputs of a forward-driving unicycle from the path derivatives."""
    v2 = xd * xd + yd * yd
    v = math.sqrt(v2)
    yaw = math.atan2(yd, xd)
    if v < 1e-9:
        return RefSample(t, x, y, yaw, 0.0, 0.0, 0.0, 0.0, xd, yd, xdd, ydd)
    n = xd * ydd - yd * xdd
    w = n / v2
    dv = (xd * xdd + yd * ydd) / v
    dn = xd * yddd - yd * xddd
    dw = dn / v2 - 2.0 * n * dv / (v2 * v)
    return RefSample(t, x, y, yaw, v, w, dv, dw, xd, yd, xdd, ydd)


def _check_positive(what, value):
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f'{what} must be > 0, got {value!r}')


class _Trajectory:
    """Common behaviour: rest before t = 0, limit checks."""

    #: one lap [s]; math.inf for an open path
    period = math.inf

    def sample(self, t):
        """
        Sample the trajectory.

        Parameters
        ----------
        t : float
            Time from the trajectory start [s]; before 0 the start pose at rest.

        Returns
        -------
        RefSample
            Pose, inputs and derivatives at ``t``.

        """
        if t < 0.0:
            s = self._sample(0.0)
            return RefSample(t, s.x, s.y, s.yaw, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        return self._sample(float(t))

    def sample_many(self, times):
        """
        Sample at many times.

        Parameters
        ----------
        times : array_like
            Times [s].

        Returns
        -------
        numpy.ndarray
            Shape (len(times), 12), columns in :class:`RefSample` order.

        """
        return np.array([tuple(self.sample(t)) for t in np.asarray(times, dtype=float)])

    def check(self, limits, duration=None, dt=0.01):
        """
        Check the trajectory's peak demands against limits.

        Parameters
        ----------
        limits : KobukiLimits
            Velocity (and optional acceleration) limits.
        duration : float, optional
            Time span to check [s]; one lap (or 60 s for an open path) by default.
        dt : float
            Sampling step of the check [s].

        Returns
        -------
        TrajectoryCheck
            Peaks and a list of violated limits.

        """
        if duration is None:
            duration = self.period if math.isfinite(self.period) else 60.0
        arr = self.sample_many(np.arange(0.0, duration + dt / 2, dt))
        v = float(np.max(np.abs(arr[:, 4])))
        w = float(np.max(np.abs(arr[:, 5])))
        a = float(np.max(np.abs(arr[:, 6])))
        al = float(np.max(np.abs(arr[:, 7])))
        problems = []
        if v > limits.v_max:
            problems.append(f'|v_r| reaches {v:.3f} m/s > v_max {limits.v_max:.3f}')
        if w > limits.w_max:
            problems.append(f'|w_r| reaches {w:.3f} rad/s > w_max {limits.w_max:.3f}')
        a_lim = min(x for x in (limits.a_max, limits.a_min, math.inf) if x is not None)
        if a > a_lim:
            problems.append(f'|dv_r| reaches {a:.3f} m/s^2 > {a_lim:.3f}')
        al_lim = min(x for x in (limits.alpha_max, limits.alpha_min, math.inf) if x is not None)
        if al > al_lim:
            problems.append(f'|dw_r| reaches {al:.3f} rad/s^2 > {al_lim:.3f}')
        return TrajectoryCheck(not problems, v, w, a, al, tuple(problems))


@dataclass(frozen=True)
class Circle(_Trajectory):
    """
    Circle ``x = cx + R cos(phase + Omega t)``, ``y = cy + R sin(phase + Omega t)``.

    ``Omega = speed / R``; a negative speed runs clockwise (still driving forwards). The paper's
    section 5 circle is ``Circle(radius=2, speed=2)``: ``v_r = 2 m/s``, ``w_r = 1 rad/s``.
    """

    radius: float = 1.0
    speed: float = 0.3
    cx: float = 0.0
    cy: float = 0.0
    phase: float = 0.0

    def __post_init__(self):
        _check_positive('circle radius', self.radius)
        if not (math.isfinite(self.speed) and self.speed != 0.0):
            raise ValueError(f'circle speed must be finite and non-zero, got {self.speed!r}')

    @property
    def period(self):
        """Return the duration of one lap [s]."""
        return 2.0 * math.pi * self.radius / abs(self.speed)

    def _sample(self, t):
        om = self.speed / self.radius
        a = self.phase + om * t
        r = self.radius
        c, s = math.cos(a), math.sin(a)
        return _from_flat(t, self.cx + r * c, self.cy + r * s,
                          -r * om * s, r * om * c,
                          -r * om ** 2 * c, -r * om ** 2 * s,
                          r * om ** 3 * s, -r * om ** 3 * c)


@dataclass(frozen=True)
class Lemniscate(_Trajectory):
    """
    Figure eight ``x = cx + A sin(2 pi t / T)``, ``y = cy + A sin(4 pi t / T)``.

    With ``A = 0.75 m``, ``T = 20 s`` (``kobuki-eight``) ``v_r`` peaks at 0.53 m/s at the
    crossing.
    """

    amplitude: float = 0.75
    period_s: float = 20.0
    cx: float = 0.0
    cy: float = 0.0

    def __post_init__(self):
        _check_positive('lemniscate amplitude', self.amplitude)
        _check_positive('lemniscate period', self.period_s)

    @property
    def period(self):
        """Return the duration of one lap [s]."""
        return self.period_s

    def _sample(self, t):
        a = self.amplitude
        o1 = 2.0 * math.pi / self.period_s
        o2 = 2.0 * o1
        s1, c1 = math.sin(o1 * t), math.cos(o1 * t)
        s2, c2 = math.sin(o2 * t), math.cos(o2 * t)
        return _from_flat(t, self.cx + a * s1, self.cy + a * s2,
                          a * o1 * c1, a * o2 * c2,
                          -a * o1 ** 2 * s1, -a * o2 ** 2 * s2,
                          -a * o1 ** 3 * c1, -a * o2 ** 3 * c2)


@dataclass(frozen=True)
class Line(_Trajectory):
    """Straight line from ``(x0, y0)`` along ``heading`` at constant ``speed`` (> 0)."""

    speed: float = 0.3
    heading: float = 0.0
    x0: float = 0.0
    y0: float = 0.0

    def __post_init__(self):
        _check_positive('line speed', self.speed)

    def _sample(self, t):
        c, s = math.cos(self.heading), math.sin(self.heading)
        return RefSample(t, self.x0 + self.speed * t * c, self.y0 + self.speed * t * s,
                         math.atan2(s, c), self.speed, 0.0, 0.0, 0.0,
                         self.speed * c, self.speed * s, 0.0, 0.0)


class RoundedSquare(_Trajectory):
    """
    Square with rounded corners of continuous curvature, driven at constant speed.

    Each side is a straight of length ``side - corner_length`` followed by a corner of arc length
    ``corner_length`` whose curvature rises and falls as a raised cosine,
    ``kappa(s) = (pi / 2) / L_c (1 - cos(2 pi s / L_c))``, so curvature and its derivative are
    continuous (no jump in ``w_r``, no infinite ``dw_r``). Centred on ``(cx, cy)``; starts in the
    middle of the bottom side heading +x, counter-clockwise.
    """

    def __init__(self, side=1.5, corner_length=0.8, speed=0.3, cx=0.0, cy=0.0):
        vals = {'side': side, 'corner_length': corner_length, 'speed': speed}
        for k, v in vals.items():
            _check_positive(f'rounded square {k}', v)
        if corner_length >= side:
            raise ValueError('rounded square corner_length must be shorter than side')
        self.side = float(side)
        self.corner_length = float(corner_length)
        self.speed = float(speed)
        self.cx = float(cx)
        self.cy = float(cy)
        self._lap = 4.0 * self.side
        n = 4001
        s = np.linspace(0.0, self._lap, n)
        yaw = self._heading(s)
        # scipy only here: a node that never builds this trajectory does not load it
        from scipy.integrate import cumulative_simpson
        from scipy.interpolate import CubicHermiteSpline
        x = cumulative_simpson(np.cos(yaw), x=s, initial=0.0)
        y = cumulative_simpson(np.sin(yaw), x=s, initial=0.0)
        # start in the middle of the bottom straight, centred on (cx, cy)
        y = y - 0.5 * (np.max(y) + np.min(y))
        x = x - 0.5 * (np.max(x) + np.min(x))
        self._sx = CubicHermiteSpline(s, x, np.cos(yaw))
        self._sy = CubicHermiteSpline(s, y, np.sin(yaw))

    def __repr__(self):
        return (f'RoundedSquare(side={self.side}, corner_length={self.corner_length}, '
                f'speed={self.speed}, cx={self.cx}, cy={self.cy})')

    @property
    def period(self):
        """Return the duration of one lap [s]."""
        return self._lap / self.speed

    def _straight(self):
        return self.side - self.corner_length

    def _split(self, s):
        """Side index and arc length into that side's corner (negative before it)."""
        # each side: half a straight, the corner, half a straight
        u = np.mod(np.asarray(s, dtype=float), self._lap)
        k = np.floor(u / self.side)
        return k, u - k * self.side - 0.5 * self._straight()

    def _heading(self, s):
        lc = self.corner_length
        k, sigma = self._split(s)
        inside = np.clip(sigma, 0.0, lc)
        turned = (math.pi / 2.0) / lc * (inside - lc / (2.0 * math.pi)
                                         * np.sin(2.0 * math.pi * inside / lc))
        return k * (math.pi / 2.0) + turned

    def _kappa(self, s):
        lc = self.corner_length
        _, sigma = self._split(s)
        on = (sigma >= 0.0) & (sigma <= lc)
        kap = (math.pi / 2.0) / lc * (1.0 - np.cos(2.0 * math.pi * sigma / lc))
        dkap = (math.pi / 2.0) / lc * (2.0 * math.pi / lc) * np.sin(2.0 * math.pi * sigma / lc)
        return np.where(on, kap, 0.0), np.where(on, dkap, 0.0)

    def _sample(self, t):
        s = self.speed * t
        u = s % self._lap
        v = self.speed
        yaw = float(self._heading(u))
        kap, dkap = (float(a) for a in self._kappa(u))
        c, sn = math.cos(yaw), math.sin(yaw)
        x = float(self._sx(u)) + self.cx
        y = float(self._sy(u)) + self.cy
        return RefSample(t, x, y, math.atan2(sn, c), v, v * kap, 0.0, v * v * dkap,
                         v * c, v * sn, -v * v * kap * sn, v * v * kap * c)


TRAJECTORY_TYPES = ('circle', 'lemniscate', 'rounded_square', 'line')


def make_trajectory(kind, **params):
    """
    Build a trajectory by type name.

    Parameters
    ----------
    kind : str
        One of ``circle``, ``lemniscate``, ``rounded_square``, ``line``.
    **params
        The constructor arguments of that type.

    Returns
    -------
    Circle or Lemniscate or RoundedSquare or Line
        The trajectory.

    """
    classes = {'circle': Circle, 'lemniscate': Lemniscate, 'rounded_square': RoundedSquare,
               'line': Line}
    if kind not in classes:
        raise ValueError(f'unknown trajectory type {kind!r}; known: {", ".join(TRAJECTORY_TYPES)}')
    try:
        return classes[kind](**params)
    except TypeError as exc:
        raise ValueError(f'bad parameters for {kind}: {exc}') from None
