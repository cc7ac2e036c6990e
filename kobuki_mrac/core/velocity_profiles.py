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
Velocity-tracking benchmark of the drop-in mode: Nav2-like request profiles on a simulated base.

A velocity source (Nav2's controller_server behind its velocity smoother, a teleop node)
publishes requests at 10-20 Hz; the compensator holds the last one and runs once per odometry
sample (50 Hz) with it as ``u_c``. This module builds such request profiles and measures how
well the base's *measured* velocity follows the request, with the compensator and without it
(pass-through: the request goes straight to the base, as every TurtleBot2 stack does today).

Profiles (:func:`profiles`), each a list of requests ``(t, v, w)`` at the source's rate:

- ``nav2-ramps``: 20 Hz piecewise ramps towards seeded random targets (v in [0, 0.45] m/s,
  w in [-1.2, 1.2] rad/s) at a velocity smoother's acceleration limits (0.4 m/s^2,
  2.0 rad/s^2, below the Kobuki's 0.5 m/s^2 and 3.5 rad/s^2), each target held 1-3 s;
- ``rotate-in-place``: 20 Hz, v = 0, w ramped to +-0.8, +-1.5 rad/s and back (Nav2's rotation
  shim before a path, the spin recovery);
- ``stop-and-go``: 20 Hz, w = 0, v ramped to 0.2-0.45 m/s, cruise, ramp to a stop, wait;
- ``teleop-steps``: 10 Hz, steps without ramps between keyboard-teleop levels
  (v in {0, +-0.2, 0.35}, w in {0, +-1.0}), held 1-2.5 s.

Metric: RMS over the profile of ``measured(t) - requested(t - delay)`` for v and w
separately, ``delay`` = the base's one-packet command delay (the request in force one packet
earlier: no controller can undo the transport delay). ``measured`` is what the base reports
(encoder and gyro odometry with :meth:`BaseEffects.kobuki`), so the encoder quantization and
the gyro noise are in both numbers. Targets: compensator / pass-through <= 0.3 on every
profile with a 5 kg payload (theta1 x 2.4, theta2 x 2.0: :data:`scenarios.PAYLOAD_FACTORS`),
<= 0.5 without, and never > 1. A channel that is never requested (w on ``stop-and-go``, v on
``rotate-in-place``) has only noise and coupling to follow: it is judged by the "never worse"
rule alone (ratio <= 1).

The base is built by a factory ``base_factory(theta, seed)`` returning an object with the
``command(t, v, w)``, ``step(dt)``, ``measure()`` interface of :class:`base.KobukiBase` (default:
``KobukiBase`` with every Kobuki effect on), so the same benchmark runs on another plant.

For scale, each profile is also run with an *oracle*: on the theta plant
(:class:`OracleController`) the exact one-packet-ahead inverse of the true plant, with its true
state and the command delay known, saturated at the velocity limits; on the wheel plant
(:class:`WheelOracle`, which has no inverse in closed form) a receding-horizon least-squares
controller on the true base's exact state, with the request one packet ahead (what the metric's
delay shift allows). Neither is a controller one can build (they know the truth), but they show
what the base and its limits leave possible; the wheel oracle is no optimum, though (its move
penalty, its response measured at one operating point): the calibrated drop-in mode
(``dropin.yaml``: the inverse of the wheel loops' creep, :mod:`kobuki_mrac.core.wheel_integral`)
is ahead of it on v behind ramps (0.25 against 0.38 of the pass-through on ``nav2-ramps``). A
second reference, :func:`request_floor`, needs no plant: a command answers a request from the
next sample on, one sample later than the metric's shift, so a compensator that does not
predict the requests misses every change of the held request by one sample, even on a perfect
base. On unpredictable steps (``teleop-steps``) that floor binds every causal compensator: measured
0.63 / 0.56 of the pass-through without payload, 0.58 / 0.52 with it, above the targets.

``python -m kobuki_mrac.core.velocity_profiles`` prints the table with PASS/MISS per profile;
:func:`bench_section` returns it in the form of ``kobuki_mrac bench``'s targets.
"""

from dataclasses import dataclass
import math
import sys
from typing import NamedTuple

import numpy as np

from kobuki_mrac.core.base import BaseEffects, decode_command, encode_command, KobukiBase
from kobuki_mrac.core.model import KobukiLimits, theta_set
from kobuki_mrac.core.mrac import MracCompensator, MracGains
from kobuki_mrac.core.request_ramp import on_ramp
from kobuki_mrac.core.rls import RlsGains
from kobuki_mrac.core.scenarios import PAYLOAD, PAYLOAD_FACTORS
from kobuki_mrac.core.wheel_integral import WheelIntegral
from kobuki_mrac.core.wheels import Payload, WheelBase, WheelPlant

__all__ = ['OracleController', 'WheelOracle', 'request_floor', 'bench_section', 'PROFILE_NAMES',
           'Profile', 'profiles', 'held_request', 'requested_on_ramp', 'TrackRun', 'track',
           'tracking_rms',
           'ProfileResult', 'benchmark', 'kobuki_base', 'payload_theta', 'dropin_gains',
           'format_table', 'TARGET_PAYLOAD', 'TARGET_NOMINAL', 'main', 'CALIBRATED_MODE',
           'dropin_integral', 'wheel_base']

PROFILE_NAMES = ('nav2-ramps', 'rotate-in-place', 'stop-and-go', 'teleop-steps')
#: ratio compensator / pass-through required on every requested channel with the payload
TARGET_PAYLOAD = 0.3
#: ... and without it
TARGET_NOMINAL = 0.5
#: initial estimate relative to the nominal plant: the convention of every Kobuki scenario
_ESTIMATE_ERROR = (1.3, 0.8, 1.0, 1.0, 1.0, 1.0)


@dataclass(frozen=True)
class Profile:
    """
    A sequence of velocity requests as a source publishes them.

    Attributes
    ----------
    name : str
        Identification.
    t : tuple of float
        Request times [s], increasing, from 0.
    v, w : tuple of float
        Requested velocities [m/s, rad/s].
    duration : float
        Length of the run [s] (the last request is held until then).

    """

    name: str
    t: tuple
    v: tuple
    w: tuple
    duration: float

    def __post_init__(self):
        t, v, w = (tuple(float(x) for x in a) for a in (self.t, self.v, self.w))
        if not (len(t) == len(v) == len(w) and len(t) > 0):
            raise ValueError('a profile needs as many times as v and w values, at least one')
        if not all(math.isfinite(x) for x in t + v + w):
            raise ValueError('profile values must be finite')
        if t[0] < 0.0 or any(b <= a for a, b in zip(t, t[1:])):
            raise ValueError('profile times must start at >= 0 and increase')
        if not (math.isfinite(self.duration) and self.duration > t[-1]):
            raise ValueError('profile duration must be after the last request')
        object.__setattr__(self, 't', t)
        object.__setattr__(self, 'v', v)
        object.__setattr__(self, 'w', w)

    @property
    def rate(self):
        """Return the median request rate [Hz]."""
        return 1.0 / float(np.median(np.diff(self.t))) if len(self.t) > 1 else 0.0


def _ramp(cur, target, step):
    return target if abs(target - cur) <= step else cur + math.copysign(step, target - cur)


def _ramped(targets, rate, accel, alpha):
    """Return requests at ``rate`` ramping to each ``(v, w, hold)`` target at the limits."""
    dt = 1.0 / rate
    v = w = 0.0
    out = []
    for tv, tw, hold in targets:
        n_hold = int(round(hold * rate))
        k = 0
        while k < n_hold or (v, w) != (tv, tw):
            v = _ramp(v, tv, accel * dt)
            w = _ramp(w, tw, alpha * dt)
            out.append((v, w))
            if (v, w) == (tv, tw):
                k += 1
    t = tuple(round(i * dt, 9) for i in range(len(out)))
    return t, tuple(a for a, _ in out), tuple(b for _, b in out)


def profiles(seed=0):
    """
    Build the four request profiles.

    Parameters
    ----------
    seed : int
        Seed of the random targets of ``nav2-ramps`` and ``teleop-steps``.

    Returns
    -------
    dict
        Name -> :class:`Profile`, in :data:`PROFILE_NAMES` order.

    """
    rng = np.random.default_rng(seed)
    accel, alpha = 0.4, 2.0
    targets = [(float(rng.uniform(0.0, 0.45)), float(rng.uniform(-1.2, 1.2)),
                float(rng.uniform(1.0, 3.0))) for _ in range(16)] + [(0.0, 0.0, 2.0)]
    out = {}
    t, v, w = _ramped(targets, 20.0, accel, alpha)
    out['nav2-ramps'] = Profile('nav2-ramps', t, v, w, t[-1] + 0.5)
    spins = []
    for wt in (0.8, -0.8, 1.5, -1.5, 1.0, -1.2):
        spins += [(0.0, wt, 2.0), (0.0, 0.0, 1.0)]
    t, v, w = _ramped(spins, 20.0, accel, alpha)
    out['rotate-in-place'] = Profile('rotate-in-place', t, v, w, t[-1] + 0.5)
    stops = []
    for vt in (0.3, 0.45, 0.2, 0.4, 0.25):
        stops += [(vt, 0.0, 3.0), (0.0, 0.0, 1.5)]
    t, v, w = _ramped(stops, 20.0, accel, alpha)
    out['stop-and-go'] = Profile('stop-and-go', t, v, w, t[-1] + 0.5)
    levels_v = (0.0, 0.2, 0.35, -0.2)
    levels_w = (0.0, 1.0, -1.0)
    seq = []
    for _ in range(14):
        seq.append((levels_v[int(rng.integers(len(levels_v)))],
                    levels_w[int(rng.integers(len(levels_w)))], float(rng.uniform(1.0, 2.5))))
    seq.append((0.0, 0.0, 2.0))
    tv, vv, wv = [], [], []
    t0 = 0.0
    for sv, sw, hold in seq:
        n = int(round(hold * 10.0))
        for i in range(n):
            tv.append(round(t0 + i * 0.1, 9))
            vv.append(sv)
            wv.append(sw)
        t0 = round(t0 + n * 0.1, 9)
    out['teleop-steps'] = Profile('teleop-steps', tuple(tv), tuple(vv), tuple(wv), t0 + 0.5)
    return out


def held_request(profile, t):
    """
    Return the requests in force at the times ``t`` (zero before the first one).

    Parameters
    ----------
    profile : Profile
        The requests.
    t : array_like
        Times [s].

    Returns
    -------
    tuple of numpy.ndarray
        ``(v, w)`` held (zero-order hold of the last request at or before each time).

    """
    ts = np.asarray(profile.t)
    t = np.asarray(t, dtype=float)
    i = np.searchsorted(ts, t + 1e-9, side='right') - 1
    v = np.where(i >= 0, np.asarray(profile.v)[np.clip(i, 0, None)], 0.0)
    w = np.where(i >= 0, np.asarray(profile.w)[np.clip(i, 0, None)], 0.0)
    return v, w


class TrackRun(NamedTuple):
    """
    A run of a profile, one row per odometry sample.

    Attributes
    ----------
    t : numpy.ndarray
        Odometry times [s].
    v_req, w_req : numpy.ndarray
        Request held at each sample (the compensator's ``u_c``).
    v, w : numpy.ndarray
        Measured velocities.
    v_cmd, w_cmd : numpy.ndarray
        Commands sent to the base.

    """

    t: np.ndarray
    v_req: np.ndarray
    w_req: np.ndarray
    v: np.ndarray
    w: np.ndarray
    v_cmd: np.ndarray
    w_cmd: np.ndarray


def requested_on_ramp(profile, t):
    """
    Return what a compensator holds at the times ``t``: the requests on the source's ramp.

    :func:`held_request` moved on along the ramp of the last requests received
    (:func:`kobuki_mrac.core.request_ramp.on_ramp`, as the drop-in mode's request holder does).

    Parameters
    ----------
    profile : Profile
        The requests.
    t : array_like
        Times [s].

    Returns
    -------
    tuple of numpy.ndarray
        ``(v, w)``.

    """
    ts = np.asarray(profile.t)
    t = np.asarray(t, dtype=float)
    idx = np.searchsorted(ts, t + 1e-9, side='right') - 1
    out = np.zeros((len(t), 2))
    for k, (tk, i) in enumerate(zip(t, idx)):
        if i >= 0:
            hist = [(profile.t[j], profile.v[j], profile.w[j])
                    for j in range(max(0, i - 2), i + 1)]
            out[k] = on_ramp(hist, float(tk))
    return out[:, 0], out[:, 1]


def track(profile, base, compensator, dt=0.02, ramp=False):
    """
    Drive a base with a profile through a compensator, one update per odometry sample.

    Parameters
    ----------
    profile : Profile
        Requests.
    base : object
        ``command(t, v, w)``, ``step(dt)``, ``measure()`` (a :class:`base.KobukiBase`), reset.
    compensator : MracCompensator
        Its ``kinematic`` mode is the pass-through baseline.
    dt : float
        Odometry (control) period [s].
    ramp : bool
        Give the compensator the requests on the source's ramp (:func:`requested_on_ramp`,
        the drop-in mode) instead of held (the pass-through: the request straight to the base).

    Returns
    -------
    TrackRun
        The samples (``v_req``, ``w_req``: the held requests, what the metric compares with).

    """
    n = int(math.floor(profile.duration / dt + 1e-9)) + 1
    t = np.arange(n) * dt
    v_req, w_req = held_request(profile, t)
    v_c, w_c = requested_on_ramp(profile, t) if ramp else (v_req, w_req)
    meas = np.empty((n, 2))
    cmd = np.empty((n, 2))
    for k in range(n):
        m = base.measure()
        x = (m.v, m.w)
        out = compensator.update(t[k], x, (v_c[k], w_c[k]))
        base.command(t[k], out.v_cmd, out.w_cmd)
        meas[k] = x
        cmd[k] = (out.v_cmd, out.w_cmd)
        base.step(dt)
    return TrackRun(t, v_req, w_req, meas[:, 0], meas[:, 1], cmd[:, 0], cmd[:, 1])


class _Out(NamedTuple):
    v_cmd: float
    w_cmd: float


class OracleController:
    """
    The exact inverse of the true plant, one packet ahead, saturated (a reference, not a design).

    Parameters
    ----------
    base : KobukiBase
        The base it drives (its true parameters and state are read).
    limits : KobukiLimits
        Command limits.
    dt : float
        Period [s].

    """

    def __init__(self, base, limits, dt=0.02):
        self.base = base
        self.limits = limits
        self.dt = dt
        self._prev = (0.0, 0.0)  # executing during the next period (one-packet delay)

    def _step(self, th, v, w, u):
        a1 = math.exp(-self.dt * th.theta4 / th.theta1)
        a2 = math.exp(-self.dt * th.theta6 / th.theta2)
        v1 = a1 * v + (1.0 - a1) * (u[0] + th.theta3 * w * w) / th.theta4
        w1 = a2 * w + (1.0 - a2) * (u[1] - th.theta5 * v * w) / th.theta6
        return v1, w1, a1, a2

    def update(self, t, x, u_c):
        """Return the command that puts the true velocity on ``u_c`` one packet later."""
        th = self.base.theta_at(t)
        gt = self.base.ground_truth
        v1, w1, _, _ = self._step(th, gt.v, gt.w, self._prev)  # after the executing command
        _, _, a1, a2 = self._step(th, v1, w1, (0.0, 0.0))
        uv = th.theta4 * (u_c[0] - a1 * v1) / (1.0 - a1) - th.theta3 * w1 * w1
        uw = th.theta6 * (u_c[1] - a2 * w1) / (1.0 - a2) + th.theta5 * v1 * w1
        lim = self.limits
        uv = min(max(uv, -lim.v_max), lim.v_max)
        uw = min(max(uw, -lim.w_max), lim.w_max)
        self._prev = (uv, uw)
        return _Out(uv, uw)


class WheelOracle:
    """
    The best a compensator could do on a base it knows exactly: predictive control on it.

    No inverse of the wheel plant exists in closed form (motors, PID with its integral and
    filter, quantized encoders in the loop, current limits), and the exact one-packet-ahead
    inverse of its sampled response rings (the mean speed over a packet answers a command only
    in part in its first packet). So the oracle is a receding-horizon least-squares controller
    on the true base: at each sample it reads the base's exact state, predicts its free response
    (:meth:`base.KobukiBase.predict`), and chooses the next ``moves`` commands (held after the
    last) minimising, over ``horizon`` packets, the squared error to the request in force
    ``preview`` packets later (the metric's delay shift: what the metric allows, no more; held
    beyond) plus ``move_weight`` times the squared command changes; the response to a command
    change is the base's own, measured once at an operating point. The command is cut to the
    limits, and the int16 encoding's dead zones are respected (a command is sent as it is, as a
    straight line or as a pure rotation, whichever the prediction says is best). It is no
    controller one can build (it knows the true plant and one request ahead), and it shows what
    predictive control on the true state reaches with these settings; no optimum (the inverse
    of the wheel loops' creep is ahead of it on v behind ramps), and no reference on an
    unrequested channel: its corrections of v stir w through the firmware's tick-quantized
    wheel loops (stop-and-go).

    Parameters
    ----------
    base : KobukiBase
        The base it drives (state read through :meth:`base.KobukiBase.predict`).
    limits : KobukiLimits
        Command limits.
    profile : Profile
        The requests (for the one-packet preview).
    dt : float
        Period [s].
    preview : int
        Packets of preview (the metric's delay shift).
    horizon, moves : int
        Prediction horizon and free moves [packets].
    move_weight : float
        Weight of the squared command changes against the squared velocity errors.
    operating_point : tuple of float
        ``(v, w)`` at which the response to a command change is measured.

    """

    def __init__(self, base, limits, profile, dt=0.02, preview=1, horizon=8, moves=3,
                 move_weight=0.3, operating_point=(0.2, 0.5)):
        if not (1 <= moves <= horizon):
            raise ValueError(f'need 1 <= moves <= horizon, got {moves}, {horizon}')
        self.base = base
        self.limits = limits
        self.profile = profile
        self.dt = float(dt)
        self.preview = int(preview)
        self.horizon = int(horizon)
        self.moves = int(moves)
        self._delay = int(base.effects.command_delay)
        # commands the base will execute before the next one (its packet delay), decoded
        self._queue = [(0.0, 0.0)] * self._delay
        self._gain = self._sensitivity(operating_point)
        m = self.moves
        diff = np.eye(2 * m) - np.eye(2 * m, k=-2)
        self._normal = self._gain.T @ self._gain + move_weight * diff.T @ diff

    def _executed(self, u):
        """Return what the base executes of the command ``u`` (encoding, its limits)."""
        b = self.base
        v, w = u
        if b.effects.command_encoding:
            sep = b.geometry.wheel_separation
            v, w = decode_command(*encode_command(v, w, sep), sep)
        lim = b.limits
        return min(max(v, -lim.v_max), lim.v_max), min(max(w, -lim.w_max), lim.w_max)

    def _sensitivity(self, op):
        """Measure the response to command changes at a steady operating point."""
        h, m, d, dt = self.horizon, self.moves, self._delay, self.dt
        fork = self.base.fork()
        for _ in range(100):  # 2 s: the wheel loops' integral has settled
            fork.command(fork.t, *op)
            fork.step(dt)
        y0 = fork.predict(fork.t, [op] * (d + h), dt)[d:].ravel()
        gain = np.zeros((2 * h, 2 * m))
        step = (0.1, 0.5)  # above the firmware's tick quantization of the wheel speed
        for j in range(m):
            for i in (0, 1):
                cmds = [op] * d
                for k in range(h):
                    u = list(op)
                    if k >= j:
                        u[i] += step[i]
                    cmds.append(tuple(u))
                gain[:, 2 * j + i] = (fork.predict(fork.t, cmds, dt)[d:].ravel() - y0) / step[i]
        return gain

    def update(self, t, x, u_c):
        """Return the command for the sample at ``t`` (``x``, ``u_c`` unused: it knows)."""
        h, d, dt = self.horizon, self._delay, self.dt
        rv, rw = held_request(self.profile, [t + self.preview * dt])
        r = np.tile((float(rv[0]), float(rw[0])), h)
        u0 = self._queue[-1] if self._queue else self.base.executing
        y0 = self.base.predict(t, self._queue + [u0] * h, dt)[d:].ravel()
        du = np.linalg.solve(self._normal, self._gain.T @ (r - y0))
        lim = self.limits
        u = (min(max(u0[0] + du[0], -lim.v_max), lim.v_max),
             min(max(u0[1] + du[1], -lim.w_max), lim.w_max))
        first = self._gain[:, :2]
        best = None
        for cand in (u, (u[0], 0.0), (0.0, u[1])):
            ex = self._executed(cand)
            e = y0 + first @ (np.asarray(ex) - np.asarray(u0)) - r
            cost = float(e @ e)
            if best is None or cost < best[0]:
                best = (cost, cand, ex)
        _, cand, ex = best
        if d:
            self._queue = self._queue[1:] + [ex]
        return _Out(float(cand[0]), float(cand[1]))


def request_floor(profile, dt=0.02, delay_steps=1):
    """
    Return the RMS error of a perfect base behind a compensator that cannot predict requests.

    A command answers a request from the next packet on (one sample after it is seen) and the
    base executes it ``delay_steps`` packets later, while the metric shifts the request by
    ``delay_steps`` only: every change of the held request shows one sample late, whatever the
    base. On unpredictable requests (steps) no causal compensator does better; on ramps one that
    extrapolates the request could.

    Parameters
    ----------
    profile : Profile
        The requests.
    dt : float
        Odometry period [s].
    delay_steps : int
        Command delay [samples] (unused: the floor is one sample whatever it is).

    Returns
    -------
    tuple of float
        ``(rms_v, rms_w)`` of the held request's change per sample.

    """
    n = int(math.floor(profile.duration / dt + 1e-9)) + 1
    v, w = held_request(profile, np.arange(n) * dt)
    dv, dw = np.diff(v), np.diff(w)
    return float(np.sqrt(np.mean(dv * dv))), float(np.sqrt(np.mean(dw * dw)))


def tracking_rms(run, delay_steps=1):
    """
    RMS of measured minus requested velocity, the request shifted by the command delay.

    Parameters
    ----------
    run : TrackRun
        A run.
    delay_steps : int
        Command delay of the base [samples] (a Kobuki: one 20 ms packet).

    Returns
    -------
    tuple of float
        ``(rms_v, rms_w)`` over the samples from ``delay_steps`` on.

    """
    d = int(delay_steps)
    ev = run.v[d:] - run.v_req[:len(run.v_req) - d]
    ew = run.w[d:] - run.w_req[:len(run.w_req) - d]
    return float(np.sqrt(np.mean(ev * ev))), float(np.sqrt(np.mean(ew * ew)))


def payload_theta(theta):
    """
    Return a plant with the 5 kg payload of ``kobuki-payload`` put on.

    Parameters
    ----------
    theta : Theta
        Plant without payload.

    Returns
    -------
    Theta
        theta1, theta2 scaled and the couplings of :data:`scenarios.PAYLOAD_FACTORS`.

    """
    f = PAYLOAD_FACTORS
    return theta.replace(theta1=theta.theta1 * f['theta1'], theta2=theta.theta2 * f['theta2'],
                         theta3=f['theta3'], theta5=f['theta5'])


def kobuki_base(theta, seed):
    """
    Build the default benchmark base: ``KobukiBase`` with every Kobuki effect on.

    Parameters
    ----------
    theta : Theta
        True plant.
    seed : int
        Noise seed.

    Returns
    -------
    KobukiBase
        At rest at the origin.

    """
    return KobukiBase(theta, KobukiLimits(), BaseEffects.kobuki(), seed=seed)


def dropin_gains():
    """
    Return the compensator gains of the drop-in configuration (``config/nav2.yaml``).

    What it runs alone (``mode: mrac``, no inverse); ``kobuki_mrac calibrate``'s
    ``dropin.yaml`` overlays :data:`CALIBRATED_MODE` and the creep (:func:`dropin_integral`
    on the wheel-level base). The robot settings of
    ``config/turtlebot2.yaml`` (a_m = 10 1/s, Gamma = 5, the default; dead zone at the encoder
    noise level, sigma 0.5; RLS with the one-packet delay first, searched among 0..3,
    forgetting 0.999, the default, and an error dead zone at 3x the noise) with two changes for
    a Kobuki's wheel loops (measured on the wheel-level base, MRAC / pass-through v / w on
    ``nav2-ramps`` without payload):

    - no command-rate feedforward: its kick per change of ``u_c`` suits a base that answers as
      the first-order model does, and the factory wheel loop rings instead (a step gives 0.71,
      1.11, 0.59 of itself in the first three packets). Behind a 10-20 Hz source ``u_c``
      changes in steps every 2-3 samples: 1.17 / 1.34 with the robot file's 0.909, 1.00 / 0.80
      with 0; on the source's ramp (:func:`requested_on_ramp`), without the hand-off, 0.98 /
      1.12 against 0.87 / 0.68;
    - the hand-off of the steady correction to the firmware's integral after 1.5 s (the wheel
      plant's creep from 80 % to 100 % of a step: about 1.4 s): with all the drop-in rules,
      0.81 / 0.56 against 0.87 / 0.68 without it; the law keeps the estimated DC gain
      (``unit_dc_gain`` False: the hand-off holds the steady state instead; both together,
      0.90 / 0.63).

    On the theta model (no wheel integral, couplings no wheel loop rejects) both cost: see
    ``test/test_velocity_profiles.py``. A test checks that the preset and these agree.

    Returns
    -------
    tuple
        ``(MracGains, RlsGains)``.

    """
    gains = MracGains(a_m=(10.0, 10.0), dead_zone=0.005, sigma=0.5, feedforward=0.0,
                      handoff=1.5, unit_dc_gain=False)
    rls = RlsGains(error_dead_zone=(0.005, 0.01))
    return gains, rls


#: the compensator's mode behind a velocity source once ``kobuki_mrac calibrate`` has identified
#: the wheel loops' creep (its ``dropin.yaml`` overlay of ``config/nav2.yaml``): the request
#: through the inverse of the creep, no adaptive law (:func:`dropin_integral`)
CALIBRATED_MODE = 'kinematic'


def dropin_integral():
    """
    Return the creep of the wheel-level base, as a calibration run identifies it.

    ``kobuki_mrac bench --sections velocity`` identifies it the way ``kobuki_mrac calibrate``
    does on a robot (:func:`kobuki_mrac.app.excitation.identify_wheel_integral`: the
    calibration's 60 s excitation, seed 0, no payload, the request straight to the base) and
    runs the profiles with what it found; these are that fit, rounded (a test checks that they
    agree; ``config/nav2.yaml`` ships without them: a creep is a property of the robot's
    firmware loop, measured by ``calibrate``). On the profiles (ratio to the pass-through,
    v / w, wheel-level base, these values): the inverse alone 0.25 / 0.37 on ``nav2-ramps``
    (0.22 / 0.26 with 5 kg), the MRAC behind it 0.95 / 0.58 (0.63 / 0.37): the adaptive law's
    first-order reference model lags the request by ``1 / a_m`` on every ramp, and the base
    behind the inverse is faster than that.

    Returns
    -------
    WheelIntegral
        ``alpha`` (v, w) and ``tau`` [s].

    """
    return WheelIntegral(alpha=(0.792, 0.782), tau=(1.378, 1.461))


class ProfileResult(NamedTuple):
    """
    One profile of the benchmark.

    Attributes
    ----------
    profile : str
        Profile name.
    payload : bool
        With the 5 kg payload.
    rate : float
        Request rate [Hz].
    rms_pass : tuple of float
        Pass-through ``(rms_v, rms_w)``.
    rms_mrac : tuple of float
        With the compensator.
    ratio : tuple of float
        ``rms_mrac / rms_pass`` per channel.
    ratio_oracle : tuple of float
        ``rms_oracle / rms_pass`` per channel: :class:`OracleController` on the theta plant,
        :class:`WheelOracle` on the wheel plant (what any compensator can reach, for scale).
    requested : tuple of bool
        Whether each channel is ever requested (non-zero).
    target : float
        Ratio required on requested channels.
    status : str
        ``PASS`` or ``MISS``.
    ratio_floor : tuple of float
        :func:`request_floor` / pass-through per channel: what a perfect base behind a
        compensator that does not predict the requests reaches.
    ratio_preset : tuple of float
        When the compensator runs another mode or an inverse: the ``mrac`` mode without the
        inverse (``config/nav2.yaml`` alone, before a calibration) over the pass-through (nan
        otherwise).

    """

    profile: str
    payload: bool
    rate: float
    rms_pass: tuple
    rms_mrac: tuple
    ratio: tuple
    ratio_oracle: tuple
    requested: tuple
    target: float
    status: str
    ratio_floor: tuple = (math.nan, math.nan)
    ratio_preset: tuple = (math.nan, math.nan)


def wheel_base(payload, seed, plant=None):
    """
    Build the wheel-level benchmark base: a TurtleBot2, every Kobuki effect on.

    Parameters
    ----------
    payload : bool
        With the 5 kg payload of ``kobuki-payload`` (5 cm ahead of the axle).
    seed : int
        Noise seed.
    plant : WheelPlant, optional
        Another wheel-level TurtleBot2 (its payload replaced; default the nominal one).

    Returns
    -------
    WheelBase
        At rest at the origin.

    """
    plant = (plant if plant is not None else WheelPlant()).replace(
        payload=PAYLOAD if payload else Payload())
    return WheelBase(plant, KobukiLimits(), BaseEffects.kobuki(), seed=seed)


def benchmark(base_factory=None, seed=0, payloads=(False, True), names=PROFILE_NAMES,
              gains=None, dt=0.02, delay_steps=1, plant='wheels', mode='mrac', integral=None,
              wheel_plant=None):
    """
    Run every profile with and without the payload, pass-through and with the compensator.

    Parameters
    ----------
    base_factory : callable, optional
        ``base_factory(theta, seed)`` -> a base at rest (default :func:`kobuki_base`).
    seed : int
        Seed of the profiles and of the base's noise.
    payloads : sequence of bool
        Which cases to run.
    names : sequence of str
        Profiles to run.
    gains : tuple, optional
        ``(MracGains, RlsGains)`` (default :func:`dropin_gains`).
    dt : float
        Odometry period [s].
    delay_steps : int
        Command delay of the base [samples], for the metric.
    plant : str
        ``wheels`` (the default: :func:`wheel_base`, oracle :class:`WheelOracle`) or ``theta``
        (``base_factory`` on the theta plant, oracle :class:`OracleController`).
    mode : str
        The compensator's mode (``mrac``; ``kinematic`` is the pass-through, with
        ``integral`` the inverse of the wheel loops' creep alone). Another mode or an
        ``integral`` is also compared with the ``mrac`` mode without it (``ratio_preset``).
    integral : WheelIntegral, optional
        The creep the compensator inverts (:mod:`kobuki_mrac.core.wheel_integral`; None: none),
        identified on a run of its own, never on the profiles.
    wheel_plant : WheelPlant, optional
        The wheel-level base (``plant='wheels'``; default the nominal TurtleBot2).

    Returns
    -------
    list of ProfileResult
        One per (profile, payload).

    """
    factory = base_factory if base_factory is not None else kobuki_base
    plant_kind = plant
    comp_mode = mode
    mg, rg = gains if gains is not None else dropin_gains()
    nominal = theta_set('kobuki_nominal')
    theta0 = nominal.scaled(_ESTIMATE_ERROR)
    profs = profiles(seed)
    out = []
    for name in names:
        prof = profs[name]
        for payload in payloads:
            plant = payload_theta(nominal) if payload else nominal
            rms = {}
            runs = ('kinematic', 'mrac', 'oracle') + (
                ('preset',) if comp_mode != 'mrac' or integral is not None else ())
            for mode in runs:
                if plant_kind == 'wheels':
                    base = wheel_base(payload, seed, wheel_plant)
                else:
                    base = factory(plant, seed)
                if mode == 'oracle' and plant_kind == 'wheels':
                    comp = WheelOracle(base, KobukiLimits(), prof, dt, preview=delay_steps)
                elif mode == 'oracle':
                    comp = OracleController(base, KobukiLimits(), dt)
                elif mode == 'kinematic':  # the pass-through: the request straight to the base
                    comp = MracCompensator(theta0, mode, mg, rg, KobukiLimits(), dt,
                                           hold_unrequested=True)
                else:  # as the drop-in mode runs it
                    preset = mode == 'preset'
                    comp = MracCompensator(theta0, 'mrac' if preset else comp_mode, mg, rg,
                                           KobukiLimits(), dt, hold_unrequested=True,
                                           integral=None if preset else integral)
                run = track(prof, base, comp, dt, ramp=mode in ('mrac', 'preset'))
                rms[mode] = tracking_rms(run, delay_steps)
            requested = (any(v != 0.0 for v in prof.v), any(w != 0.0 for w in prof.w))
            rms['floor'] = request_floor(prof, dt, delay_steps)
            rms.setdefault('preset', (math.nan, math.nan))
            ratio, ratio_oracle, ratio_floor, ratio_preset = (
                tuple(m / p if p > 0.0 else math.inf for m, p in zip(rms[k], rms['kinematic']))
                for k in ('mrac', 'oracle', 'floor', 'preset'))
            target = TARGET_PAYLOAD if payload else TARGET_NOMINAL
            ok = all((r <= target) if req else (r <= 1.0) for r, req in zip(ratio, requested))
            out.append(ProfileResult(name, payload, prof.rate, rms['kinematic'], rms['mrac'],
                                     ratio, ratio_oracle, requested, target,
                                     'PASS' if ok else 'MISS', ratio_floor, ratio_preset))
    return out


def format_table(results):
    """
    Format benchmark results as a Markdown table.

    Parameters
    ----------
    results : sequence of ProfileResult
        From :func:`benchmark`.

    Returns
    -------
    str
        The table (a trailing ``*`` marks a channel never requested: judged by ratio <= 1).

    """
    preset = any(math.isfinite(x) for r in results for x in r.ratio_preset)
    lines = ['| profile | payload | rate [Hz] | pass-through RMS v [m/s] / w [rad/s] | '
             'compensator RMS v / w | ratio v / w | '
             + ('config/nav2.yaml alone (MRAC), ratio v / w | ' if preset else '')
             + 'oracle ratio v / w | floor ratio v / w | target | status |',
             '|---|---|---|---|---|---|' + ('---|' if preset else '') + '---|---|---|---|']
    for r in results:
        rv, rw = (f'{x:.2f}' + ('' if req else '*') for x, req in zip(r.ratio, r.requested))
        lines.append(f'| `{r.profile}` | {"5 kg" if r.payload else "none"} | {r.rate:.0f} | '
                     f'{r.rms_pass[0]:.4f} / {r.rms_pass[1]:.4f} | '
                     f'{r.rms_mrac[0]:.4f} / {r.rms_mrac[1]:.4f} | {rv} / {rw} | '
                     + (f'{r.ratio_preset[0]:.2f} / {r.ratio_preset[1]:.2f} | '
                        if preset else '')
                     + f'{r.ratio_oracle[0]:.2f} / {r.ratio_oracle[1]:.2f} | '
                     f'{r.ratio_floor[0]:.2f} / {r.ratio_floor[1]:.2f} | '
                     f'<= {r.target:g} | **{r.status}** |')
    return '\n'.join(lines)


def bench_section(results=None):
    """
    Return the benchmark as ``kobuki_mrac bench`` targets (for the lead's bench section).

    Parameters
    ----------
    results : sequence of ProfileResult, optional
        From :func:`benchmark` (run when not given).

    Returns
    -------
    dict
        ``targets``: one ``{'target', 'value', 'goal', 'status', 'note'}`` per profile and
        payload; ``results``: the rows as dicts; ``markdown``: :func:`format_table`.

    """
    if results is None:
        results = benchmark(mode=CALIBRATED_MODE, integral=dropin_integral())
    targets = []
    for r in results:
        req = [ch for ch, q in zip(('v', 'w'), r.requested) if q]
        note = (f'oracle (the true plant, one request ahead) '
                f'{r.ratio_oracle[0]:.2f} / {r.ratio_oracle[1]:.2f}; floor without prediction '
                f'{r.ratio_floor[0]:.2f} / {r.ratio_floor[1]:.2f}')
        if math.isfinite(r.ratio_preset[0]):
            note += (f'; config/nav2.yaml alone (MRAC) {r.ratio_preset[0]:.2f} / '
                     f'{r.ratio_preset[1]:.2f}')
        if len(req) < 2:
            note += '; unrequested channel judged by ratio <= 1'
        targets.append({
            'target': (f'velocity tracking drop-in (calibrated) / pass-through on {r.profile} '
                       f'({"5 kg payload" if r.payload else "no payload"})'),
            'value': [round(x, 4) for x in r.ratio], 'goal': f'<= {r.target:g} (v, w)',
            'status': r.status, 'note': note})
    return {'targets': targets, 'results': [r._asdict() for r in results],
            'markdown': format_table(results)}


def main(argv=None):
    """
    Print the benchmark table (``python -m kobuki_mrac.core.velocity_profiles``).

    Returns
    -------
    int
        0 when every profile passes, 1 otherwise.

    """
    results = benchmark(mode=CALIBRATED_MODE, integral=dropin_integral())
    print('Velocity tracking behind a velocity source: RMS of measured - requested (shifted by '
          'the one-packet delay), the wheel-level base with every Kobuki effect on, '
          "config/nav2.yaml with calibrate's dropin.yaml on the wheel-level base.")
    print(format_table(results))
    return 0 if all(r.status == 'PASS' for r in results) else 1


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
