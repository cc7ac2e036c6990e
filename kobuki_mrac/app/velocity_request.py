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
Drop-in mode: compensate the base's dynamics behind any velocity source (Nav2, teleop, ...).

A velocity source (Nav2's ``controller_server`` or ``velocity_smoother``, a teleop node, a
script) publishes requests at its own rate (5-50 Hz), not synchronised with the odometry. The
compensator's loop runs once per odometry sample instead, on the request held at that moment:

- :class:`RequestHolder` keeps the last request with the time it was *received* (the node's
  clock). Header stamps of a TwistStamped are not used for timing: Nav2 stamps with its own
  clock, teleop nodes often with zero, a bag replay with the recording's time. A request older
  than ``RequestPolicy.timeout`` is stale: a silent source stops the base. A non-finite or
  implausible request (beyond ``RequestPolicy.max_request``, a broken source) is held as an
  explicit zero; a request beyond the velocity limits is scaled into them keeping its curvature
  (:func:`kobuki_mrac.core.model.saturate`: the robot follows the same arc, slower). Between
  two requests of a source that ramps (a velocity smoother), the request in force moves on
  along the ramp of its last messages (:func:`kobuki_mrac.core.request_ramp.on_ramp`); a
  step, or the end of a ramp, is held.
- :class:`VelocityLoop` runs :meth:`kobuki_mrac.core.mrac.MracCompensator.update` with
  ``u_c`` = the held request on each odometry sample, sends an explicit zero while no fresh
  request is held, and restarts the reference model from the measured velocity when requests
  come back (no jump). Its commands are always finite and inside the limits.

The ``mrac_compensator`` node in ``input_mode: velocity`` uses a :class:`RequestHolder` for its
``cmd_vel_in`` subscription and its own (shared with the paired mode) compensator path for the
rest (input checks, watchdog, telemetry); :class:`VelocityLoop` is the same loop without ROS,
for tools and offline runs.

Usage::

    holder = RequestHolder(RequestPolicy(timeout=0.5, limits=KobukiLimits()))
    loop = VelocityLoop(MracCompensator(theta0, limits=limits), holder)
    holder.offer(now, v, w)                 # on every request
    step = loop.step(t_odom, (v, w), now)   # on every odometry sample: send step.v, step.w
"""

from collections import deque
from dataclasses import dataclass, field
import math
from typing import NamedTuple, Optional

from kobuki_mrac.core.model import KobukiLimits, saturate
from kobuki_mrac.core.request_ramp import on_ramp

__all__ = ['INPUT_MODES', 'PAIRED', 'VELOCITY', 'RequestPolicy', 'Offer', 'RequestHolder',
           'LoopStep', 'VelocityLoop', 'ACCEPTED', 'CLIPPED', 'NON_FINITE', 'IMPLAUSIBLE',
           'CONTROL', 'NO_REQUEST', 'STALE_REQUEST', 'FAILED']

#: today's mode: ``u_c`` paired with the odometry of the same stamp (behind our own controller)
PAIRED = 'paired'
#: drop-in mode: velocity requests from any source, held, one loop per odometry sample
VELOCITY = 'velocity'
INPUT_MODES = (PAIRED, VELOCITY)

ACCEPTED = 'accepted'
CLIPPED = 'clipped'
NON_FINITE = 'non_finite'
IMPLAUSIBLE = 'implausible'

CONTROL = 'control'
NO_REQUEST = 'no_request'
STALE_REQUEST = 'stale_request'
FAILED = 'failed'


@dataclass(frozen=True)
class RequestPolicy:
    """
    How velocity requests are held.

    Attributes
    ----------
    timeout : float
        A request older than this [s] is stale and the base is stopped (explicit zero). Longer
        than the period of the slowest source (5 Hz: 0.2 s) with margin, shorter than the
        Kobuki's own 0.6 s command timeout. Default 0.5 s.
    limits : KobukiLimits
        Velocity limits: a request beyond them is scaled into them (curvature kept).
    max_request : float
        A request component beyond this [m/s or rad/s] is implausible (a broken source): held
        as zero. Default 10.

    """

    timeout: float = 0.5
    limits: KobukiLimits = field(default_factory=KobukiLimits)
    max_request: float = 10.0

    def __post_init__(self):
        for name in ('timeout', 'max_request'):
            val = getattr(self, name)
            if isinstance(val, bool) or not isinstance(val, (int, float)) \
                    or not math.isfinite(val) or val <= 0.0:
                raise ValueError(f'{name} must be finite and > 0, got {val!r}')
        if self.timeout > 0.6:
            raise ValueError(f'timeout must be <= 0.6 s (the Kobuki stops after 0.6 s without '
                             f'a command), got {self.timeout!r}')
        if not isinstance(self.limits, KobukiLimits):
            raise ValueError('limits must be a KobukiLimits')


class Offer(NamedTuple):
    """
    What :meth:`RequestHolder.offer` did with a request.

    Attributes
    ----------
    status : str
        ``accepted``, ``clipped`` (scaled into the limits), ``non_finite`` or ``implausible``
        (both held as zero).
    v, w : float
        The request as held [m/s, rad/s].

    """

    status: str
    v: float
    w: float


class RequestHolder:
    """
    The last velocity request, with its receive time and its own timeout.

    Parameters
    ----------
    policy : RequestPolicy, optional
        Timeout and limits (defaults: 0.5 s, the Kobuki's velocity limits).

    """

    def __init__(self, policy=None):
        self.policy = policy if policy is not None else RequestPolicy()
        self.counts = dict.fromkeys((ACCEPTED, CLIPPED, NON_FINITE, IMPLAUSIBLE), 0)
        self.clear()

    def clear(self):
        """Forget the held request (as if no source had ever published)."""
        self._held = None  # (v, w)
        self._rx = None  # receive time [s]
        self._history = deque(maxlen=3)  # the last (rx, v, w) held, for the source's ramp

    @property
    def ever(self):
        """Return True once a request was held (since the last :meth:`clear`)."""
        return self._rx is not None

    def offer(self, now, v, w):
        """
        Take a request received at ``now``.

        Parameters
        ----------
        now : float
            Receive time [s] on the clock :meth:`held` is asked with (not a header stamp).
        v, w : float
            Requested velocities [m/s, rad/s].

        Returns
        -------
        Offer
            What is held now.

        """
        if not math.isfinite(now):
            raise ValueError(f'now must be finite, got {now!r}')
        try:
            v, w = float(v), float(w)
        except (TypeError, ValueError):
            v = w = math.nan
        pol = self.policy
        if not (math.isfinite(v) and math.isfinite(w)):
            status, hv, hw = NON_FINITE, 0.0, 0.0
        elif abs(v) > pol.max_request or abs(w) > pol.max_request:
            status, hv, hw = IMPLAUSIBLE, 0.0, 0.0
        else:
            hv, hw, scale = saturate(v, w, pol.limits)
            status = CLIPPED if scale > 1.0 else ACCEPTED
        self.counts[status] += 1
        self._held = (hv, hw)
        self._rx = float(now)
        self._history.append((self._rx, hv, hw))
        return Offer(status, hv, hw)

    def age(self, now):
        """Return the age [s] of the held request at ``now`` (None when none was held)."""
        if self._rx is None:
            return None
        return now - self._rx

    def held(self, now):
        """
        Return the request in force at ``now``.

        The last request, moved on along the source's ramp when its last increments agree
        (:func:`kobuki_mrac.core.request_ramp.on_ramp`), inside the limits. A clock that went
        backwards (a restarted simulation) makes the held request fresh from ``now`` on.

        Parameters
        ----------
        now : float
            Time [s], same clock as :meth:`offer`.

        Returns
        -------
        tuple of float or None
            ``(v, w)``, inside the limits; None when no request was ever held or the held one
            is older than the timeout.

        """
        if self._rx is None:
            return None
        if now < self._rx:
            self._rx = float(now)
            self._history.clear()
            self._history.append((self._rx,) + self._held)
        if now - self._rx > self.policy.timeout + 1e-9:
            return None
        v, w = on_ramp(self._history, now)
        if (v, w) == self._held:
            return self._held
        v, w, _ = saturate(v, w, self.policy.limits)
        return v, w


class LoopStep(NamedTuple):
    """
    One step of :class:`VelocityLoop`.

    Attributes
    ----------
    v, w : float
        Command for the base (finite, inside the limits).
    reason : str
        ``control`` (the compensator ran), ``no_request`` (none ever: nothing needs to be sent,
        the command is zero), ``stale_request`` (explicit zero) or ``failed`` (the compensator
        raised: zero, compensator reset).
    u_c : tuple of float or None
        The held request used as ``u_c``.
    output : CompensatorOutput or None
        The compensator's output when it ran.

    """

    v: float
    w: float
    reason: str
    u_c: Optional[tuple]
    output: object


class VelocityLoop:
    """
    The drop-in loop: one compensator update per odometry sample on the held request.

    Parameters
    ----------
    compensator : MracCompensator
        The compensator (any mode; ``kinematic`` passes the request through). Switched to
        drop-in behaviour: a channel requested at zero is not driven
        (``MracCompensator.hold_unrequested``).
    holder : RequestHolder
        Where the requests are held.

    """

    def __init__(self, compensator, holder):
        compensator.hold_unrequested = True
        self.compensator = compensator
        self.holder = holder
        self._needs_resume = True
        self.counts = dict.fromkeys((CONTROL, NO_REQUEST, STALE_REQUEST, FAILED), 0)

    def step(self, t, x, now):
        """
        Compute the command for the odometry sample ``(t, x)`` received at ``now``.

        Parameters
        ----------
        t : float
            Odometry stamp [s] (the compensator's time).
        x : sequence of float
            Measured ``[v, w]`` (finite: checked upstream).
        now : float
            Current time [s] on the requests' clock.

        Returns
        -------
        LoopStep
            The command and why.

        """
        comp = self.compensator
        held = self.holder.held(now)
        if held is None:
            reason = STALE_REQUEST if self.holder.ever else NO_REQUEST
            self._needs_resume = True
            self.counts[reason] += 1
            return LoopStep(0.0, 0.0, reason, None, None)
        if self._needs_resume:
            comp.resume(x)
            self._needs_resume = False
        try:
            out = comp.update(t, x, held)
        except (ValueError, ArithmeticError):
            comp.reset(x)  # a poisoned state must not fail every later sample too
            self._needs_resume = True
            self.counts[FAILED] += 1
            return LoopStep(0.0, 0.0, FAILED, held, None)
        v, w = out.v_cmd, out.w_cmd
        if not comp.limits.within(v, w):  # the compensator guarantees it; never trust blindly
            self._needs_resume = True
            self.counts[FAILED] += 1
            return LoopStep(0.0, 0.0, FAILED, held, out)
        self.counts[CONTROL] += 1
        return LoopStep(v, w, CONTROL, held, out)
