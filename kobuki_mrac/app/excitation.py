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
The excitation of ``kobuki_mrac calibrate``: bounded, safe, rich enough to identify theta.

The robot starts at the centre of a free square of side ``side`` (the user measures it), axes
along its start heading. :class:`ExcitationPlanner` chains seeded random segments:

- ``spin``: rotation in place at ``w`` in +-[0.3, 1] x ``w_max`` (the w channel, no travel);
- ``line``: straight forward or backward at ``v`` in +-[0.25, 1] x ``v_max`` (the v channel);
- ``arc``: forward at up to 0.6 ``v_max`` while turning (the couplings theta3, theta5);
- ``pause``: a stop (steps down to zero are informative too);

each held 0.6-2.5 s, in cycles of six (two spins, two lines, an arc, a pause, shuffled: any
few seconds of the run excite both channels), every command ramped at ``accel``, ``alpha``
(below the Kobuki's 0.5 m/s^2 and 3.5 rad/s^2, as the speeds are below its 0.7 m/s and
pi rad/s). A motion back towards the centre is never cut. Lines and arcs
head towards the centre when the robot is off it, and a segment that moves is cut (ramped to a
stop) as soon as the stopping point, predicted with the ramp and a lag of ``lag`` seconds,
would leave the inner square (``side / 2 - margin``); in a square too small for any travel the
plan degenerates to spins, and the calibration refuses the run (the v channel is not excited).

:class:`Geofence` is the hard limit: the tool stops the base and aborts the run as soon as the
odometry leaves the square itself. Everything here is ROS-free and deterministic for a seed.
:func:`identify_wheel_integral` drives the excitation on a simulated base and identifies its
wheel loops' creep from it (what ``kobuki_mrac calibrate`` writes as ``integral.*``), for the
benchmarks.
"""

from dataclasses import dataclass
import math
from typing import NamedTuple

import numpy as np

from kobuki_mrac.core.wheel_integral import fit_wheel_integral

__all__ = ['ExcitationPolicy', 'Geofence', 'ExcitationPlanner', 'PlannedCommand',
           'identify_wheel_integral',
           'KOBUKI_V_MAX', 'KOBUKI_W_MAX', 'KOBUKI_ACCEL', 'KOBUKI_ALPHA']

#: the Kobuki's own limits: the excitation stays below each
KOBUKI_V_MAX = 0.7
KOBUKI_W_MAX = math.pi
KOBUKI_ACCEL = 0.5
KOBUKI_ALPHA = 3.5


def _positive(name, val, below=None):
    if isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val) \
            or val <= 0.0:
        raise ValueError(f'{name} must be a finite number > 0, got {val!r}')
    if below is not None and val >= below:
        raise ValueError(f"{name} must be below the Kobuki's {below:g}, got {val!r}")


@dataclass(frozen=True)
class ExcitationPolicy:
    """
    Bounds of the calibration run.

    Attributes
    ----------
    side : float
        Side of the free square the robot starts in the middle of [m] (0.3-20).
    margin : float
        Planning margin inside the square [m] (< side / 2).
    v_max, w_max : float
        Speed limits [m/s, rad/s], below the Kobuki's 0.7 m/s and pi rad/s.
    accel, alpha : float
        Ramp rates [m/s^2, rad/s^2], below the Kobuki's 0.5 and 3.5.
    duration : float
        Length of the excitation [s] (10-600).
    lag : float
        Velocity lag assumed when predicting where the robot stops [s].
    seed : int
        Seed of the segments.
    dt : float
        Nominal command period [s] (one per odometry sample; the ramps use the time between
        samples, so odometry at another rate keeps the accelerations).

    """

    side: float = 1.0
    margin: float = 0.1
    v_max: float = 0.3
    w_max: float = 1.5
    accel: float = 0.4
    alpha: float = 2.0
    duration: float = 60.0
    lag: float = 1.0
    seed: int = 0
    dt: float = 0.02

    def __post_init__(self):
        _positive('side', self.side)
        if not 0.3 <= self.side <= 20.0:
            raise ValueError(f'side must be in [0.3, 20] m, got {self.side!r}')
        _positive('margin', self.margin)
        if self.margin >= self.side / 2.0:
            raise ValueError(f'margin must be below half the side, got {self.margin!r}')
        _positive('v_max', self.v_max, KOBUKI_V_MAX)
        _positive('w_max', self.w_max, KOBUKI_W_MAX)
        _positive('accel', self.accel, KOBUKI_ACCEL)
        _positive('alpha', self.alpha, KOBUKI_ALPHA)
        _positive('duration', self.duration)
        if not 10.0 <= self.duration <= 600.0:
            raise ValueError(f'duration must be in [10, 600] s, got {self.duration!r}')
        _positive('lag', self.lag)
        _positive('dt', self.dt)
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f'seed must be an integer >= 0, got {self.seed!r}')


class Geofence(NamedTuple):
    """
    The square, in the frame of the start pose.

    Attributes
    ----------
    x0, y0, yaw0 : float
        Start pose in the odometry frame (the square's centre and axes).
    half : float
        Half the side [m].

    """

    x0: float
    y0: float
    yaw0: float
    half: float

    def local(self, x, y):
        """Return ``(x, y)`` of an odometry position in the square's frame."""
        dx, dy = x - self.x0, y - self.y0
        c, s = math.cos(self.yaw0), math.sin(self.yaw0)
        return c * dx + s * dy, -s * dx + c * dy

    def inside(self, x, y, margin=0.0):
        """Return True when the odometry position is inside the square shrunk by ``margin``."""
        lx, ly = self.local(x, y)
        h = self.half - margin
        return abs(lx) <= h and abs(ly) <= h


class PlannedCommand(NamedTuple):
    """A command of the planner: ``v, w`` [m/s, rad/s], the segment kind, done flag."""

    v: float
    w: float
    segment: str
    done: bool


_CYCLE = ('spin', 'line', 'arc', 'spin', 'line', 'pause')


def _toward(cur, target, step):
    return target if abs(target - cur) <= step else cur + math.copysign(step, target - cur)


class ExcitationPlanner:
    """
    Segments of spins, lines, arcs and pauses inside the square, one command per sample.

    Parameters
    ----------
    policy : ExcitationPolicy
        Bounds.
    fence : Geofence
        The square (from the first odometry sample).

    """

    def __init__(self, policy, fence):
        self.policy = policy
        self.fence = fence
        self._rng = np.random.default_rng(policy.seed)
        self._cmd = (0.0, 0.0)
        self._seg = None  # (kind, v, w, t_end)
        self._t0 = self._t_last = None
        self._cut = False
        self._bag = []
        self.counts = dict.fromkeys(('spin', 'line', 'arc', 'pause', 'cut'), 0)

    def _new_segment(self, t, x, y, yaw):
        p, rng = self.policy, self._rng
        if not self._bag:
            # every cycle of six segments spins, drives and turns: any part of the run (the
            # held-out part too) excites both channels
            self._bag = [str(k) for k in rng.permutation(_CYCLE)]
        kind = self._bag.pop()
        hold = float(rng.uniform(0.6, 2.5))
        lx, ly = self.fence.local(x, y)
        lyaw = yaw - self.fence.yaw0
        # moving forward brings the robot closer to the centre when this is positive
        toward = -(math.cos(lyaw) * lx + math.sin(lyaw) * ly)
        off = math.hypot(lx, ly) > 0.25 * (self.fence.half - p.margin)
        sign = (1.0 if toward >= 0.0 else -1.0) if off else float(rng.choice((-1.0, 1.0)))
        v = w = 0.0
        if kind == 'spin':
            w = float(rng.choice((-1.0, 1.0)) * rng.uniform(0.3, 1.0) * p.w_max)
        elif kind == 'line':
            v = sign * float(rng.uniform(0.25, 1.0)) * p.v_max
        elif kind == 'arc':
            v = abs(sign) * float(rng.uniform(0.25, 0.6)) * p.v_max
            if off and toward < 0.0:
                v = -v
            w = float(rng.choice((-1.0, 1.0)) * rng.uniform(0.3, 0.8) * p.w_max)
        self.counts[kind] += 1
        self._seg = (kind, v, w, t + hold)
        self._cut = False

    def _stop_leaves(self, x, y, yaw, v, w):
        """Return True when the predicted stop point leaves the inner square, moving out."""
        p = self.policy
        d = max(abs(v), 1e-3) * p.lag + v * v / (2.0 * p.accel)
        heading = yaw + w * (p.lag + abs(w) / (2.0 * p.alpha)) * 0.5
        sx = x + math.copysign(d, v) * math.cos(heading)
        sy = y + math.copysign(d, v) * math.sin(heading)
        if self.fence.inside(sx, sy, p.margin):
            return False
        # outside: cut unless the motion brings the robot back towards the centre
        now = max(abs(c) for c in self.fence.local(x, y))
        return max(abs(c) for c in self.fence.local(sx, sy)) >= now

    def command(self, t, x, y, yaw, v_meas=0.0):
        """
        Return the command for the odometry sample at ``t`` with pose ``(x, y, yaw)``.

        Parameters
        ----------
        t : float
            Time [s].
        x, y, yaw : float
            Odometry pose.
        v_meas : float
            Measured linear velocity (for the stop prediction) [m/s].

        Returns
        -------
        PlannedCommand
            Inside the policy's limits; ``done`` once the duration is over and the robot was
            ramped to a stop (the command is then zero).

        """
        p = self.policy
        if self._t0 is None:
            self._t0 = self._t_last = t
        # ramp by the time since the last sample (odometry at another rate than 50 Hz), at
        # most five periods' worth after a gap
        h = min(max(t - self._t_last, 0.0), 5.0 * p.dt) if t > self._t_last else p.dt
        self._t_last = t
        el = t - self._t0
        if el >= p.duration:
            kind, tv, tw = 'stop', 0.0, 0.0
        else:
            if self._seg is None or t >= self._seg[3]:
                self._new_segment(t, x, y, yaw)
            kind, tv, tw, _ = self._seg
            v_dir = self._cmd[0] if self._cmd[0] != 0.0 else tv
            if v_dir != 0.0 and not self._cut:
                # the robot still coasting the same way counts (its velocity lags the command)
                same = v_meas * v_dir > 0.0
                speed = max(abs(self._cmd[0]), abs(v_meas) if same else 0.0)
                if self._stop_leaves(x, y, yaw, math.copysign(speed, v_dir), self._cmd[1]):
                    self._cut = True
                    self.counts['cut'] += 1
            if self._cut:
                tv = 0.0
        v = _toward(self._cmd[0], tv, p.accel * h)
        w = _toward(self._cmd[1], tw, p.alpha * h)
        v = min(max(v, -p.v_max), p.v_max)
        w = min(max(w, -p.w_max), p.w_max)
        self._cmd = (v, w)
        done = kind == 'stop' and v == 0.0 and w == 0.0
        return PlannedCommand(v, w, kind, done)


def identify_wheel_integral(base, policy=None, delay=1):
    """
    Drive the calibration's excitation on a simulated base and identify its wheel loops' creep.

    The commands of :class:`ExcitationPlanner` go straight to the base, one per odometry
    sample, as ``kobuki_mrac calibrate`` sends them; the fit is
    :func:`kobuki_mrac.core.wheel_integral.fit_wheel_integral` on the whole run.

    Parameters
    ----------
    base : object
        ``command(t, v, w)``, ``step(dt)``, ``measure()`` (a ``KobukiBase`` or ``WheelBase``),
        at rest.
    policy : ExcitationPolicy, optional
        The run (default: the calibration's defaults, 60 s in a 1 m square, seed 0).
    delay : int
        Command delay assumed by the fit [samples].

    Returns
    -------
    kobuki_mrac.core.wheel_integral.WheelIntegralFit
        The identified creep.

    """
    pol = policy if policy is not None else ExcitationPolicy()
    plan = ExcitationPlanner(pol, Geofence(0.0, 0.0, 0.0, pol.side / 2.0))
    dt = pol.dt
    u, y = [], []
    t = 0.0
    for _ in range(int(round(pol.duration / dt)) + 1000):  # the final stop ramp included
        m = base.measure()
        c = plan.command(t, m.x, m.y, m.yaw, m.v)
        base.command(t, c.v, c.w)
        u.append((c.v, c.w))
        y.append((m.v, m.w))
        if c.done:
            break
        base.step(dt)
        t += dt
    return fit_wheel_integral(u, y, dt, delay)
