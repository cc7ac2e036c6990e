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
The kinematic controller's loop without ROS: odometry/reference pairing, checks, watchdog.

:class:`KinematicLoop` is everything the ``kinematic_controller`` node decides; the node turns
messages into plain values and publishes and logs, in order, what each call returns:
:class:`KinematicCommand` (``kinematic/cmd_vel`` and ``kinematic/tracking_error``) and
:class:`.telemetry.Log` lines. Times are the node's clock [ns].

Pairing: the reference for an odometry stamp ``t`` is looked up in a
:class:`.sync.ReferenceBuffer` (the sample at ``t`` or the interpolation around it); an
odometry sample that cannot be answered yet waits for a reference sample stamped after ``t``
(a newer odometry sample replaces it, counted as ``dropped``). No command while the newest
reference is older than the odometry by more than ``reference_timeout``.
"""

import math
from typing import NamedTuple

from kobuki_mrac.app import guard
from kobuki_mrac.app import sync
from kobuki_mrac.app.sync import ns_to_sec, sec_to_ns
from kobuki_mrac.app.telemetry import ERROR, INFO, Log, OK, RateWarning, Rejections, WARN
from kobuki_mrac.core.dfl import DflController, DflGains
from kobuki_mrac.core.kinematic import KinematicController, KinematicGains
from kobuki_mrac.core.model import KobukiLimits

__all__ = ['KinematicLoop', 'KinematicConfig', 'KinematicCommand']


class KinematicConfig(NamedTuple):
    """What the kinematic controller runs (built by ``build_kinematic``)."""

    kind: str
    gains: KinematicGains
    dfl_gains: DflGains
    velocity_source: str
    limits: KobukiLimits
    dt: float
    reference_timeout: float
    guard: guard.GuardConfig


class KinematicCommand(NamedTuple):
    """
    One answer to an odometry sample.

    Attributes
    ----------
    stamp_ns : int
        The odometry's stamp.
    frame : str
        The odometry's child frame.
    v, w : float
        ``u_c`` (finite, inside the limits).
    error : tuple of float or None
        ``(e1, e2, e3)``, None when not finite (not published).

    """

    stamp_ns: int
    frame: str
    v: float
    w: float
    error: object


class KinematicLoop:
    """
    The decisions of the kinematic controller node.

    Parameters
    ----------
    config : KinematicConfig
        Controller kind, gains, limits, period, reference timeout, input checks.
    counters : kobuki_mrac.app.telemetry.Counters
        The node's counters.

    """

    def __init__(self, config, counters):
        cfg = self.config = config
        self.counters = counters
        if cfg.kind == 'dfl':
            self.controller = DflController(cfg.dfl_gains, cfg.limits, cfg.dt,
                                            cfg.velocity_source)
        else:
            self.controller = KinematicController(cfg.gains, cfg.limits)
        self.refs = sync.ReferenceBuffer(capacity=400)
        self._pending = None  # (OdomSample, child_frame_id) waiting for a reference
        self._last_odom_rx = None
        self._last_ref_rx = None
        self._odom_gap = False
        self._problems = []
        self.last_output = None
        self._odom_guard = guard.OdomGuard()
        self._ref_guard = guard.ReferenceGuard()
        self._rejections = Rejections(counters)
        self.rate_check = RateWarning(sync.RateCheck(sec_to_ns(cfg.dt)), counters)
        self._out = []

    def _take(self):
        out, self._out = self._out, []
        return out

    def reconfigure(self, config):
        """Apply new gains while running (the kind is read-only)."""
        self.config = config
        self.controller.gains = config.dfl_gains if config.kind == 'dfl' else config.gains

    def reference(self, f, now_ns):
        """
        Take one reference sample.

        Parameters
        ----------
        f : kobuki_mrac.app.guard.OdomFields
            Its fields.
        now_ns : int
            The node's clock.

        Returns
        -------
        list
            What to publish and log (the answer to a waiting odometry sample).

        """
        verdict = self._ref_guard.check(self.config.guard, f.valid_stamp, f.stamp_ns,
                                        f.frame_id, f.x, f.y, f.yaw, f.v, f.w, f.quat, now_ns)
        if not verdict.ok:
            self._out.append(self._rejections.reject('reference', verdict))
            return self._take()
        if verdict.restart:
            self.refs.clear()
            self.counters.bump('reference_restarts')
            self._out.append(Log(INFO, f'reference: {verdict.detail}: buffer restarted'))
        self.refs.add(f.stamp_ns, (f.x, f.y, f.yaw, f.v, f.w))
        self.counters.bump('reference')
        self._last_ref_rx = now_ns
        if self._pending is not None:
            self._process()
        return self._take()

    def odometry(self, f, now_ns):
        """
        Take one odometry sample.

        Parameters
        ----------
        f : kobuki_mrac.app.guard.OdomFields
            Its fields.
        now_ns : int
            The node's clock.

        Returns
        -------
        list
            What to publish and log (its answer when the reference is in).

        """
        verdict = self._odom_guard.check(self.config.guard, f.valid_stamp, f.stamp_ns,
                                         f.frame_id, f.child_frame_id, f.x, f.y, f.yaw, f.v,
                                         f.w, f.quat, now_ns)
        if not verdict.ok:
            self._out.append(self._rejections.reject('odom', verdict))
            return self._take()
        warning = self.rate_check.add(f.stamp_ns)
        if warning is not None:
            self._out.append(warning)
        self.counters.bump('odom')
        self._last_odom_rx = now_ns
        if verdict.jump or verdict.restart:
            self.counters.bump('odom_jumps' if verdict.jump else 'odom_restarts')
            self._out.append(Log(WARN, f'odom: {verdict.detail}; controller state restarted',
                                 'odom_jump'))
        if self._odom_gap or verdict.jump or verdict.restart:
            self.controller.reset((f.x, f.y, f.yaw), (f.v, f.w))
            self._odom_gap = False
        if self._pending is not None:
            self.counters.bump('dropped')
            if len(self.refs):
                self._out.append(Log(WARN, 'odometry superseded before its reference arrived',
                                     'superseded'))
        self._pending = (f, f.child_frame_id)
        self._process()
        return self._take()

    def _process(self):
        o, frame = self._pending
        status, ref = self.refs.lookup(o.stamp_ns, sec_to_ns(self.config.reference_timeout))
        if status in (sync.WAIT, sync.EMPTY):
            return  # answered when the reference arrives (the watchdog warns if it never does)
        self._pending = None
        if status == sync.STALE:
            self.counters.bump('no_reference')
            self._out.append(Log(WARN, 'reference older than reference_timeout: no command',
                                 'stale'))
            return
        if status == sync.BEFORE:
            self.counters.bump('reference_before')
        out = self.controller.update(ns_to_sec(o.stamp_ns), (o.x, o.y, o.yaw), ref, (o.v, o.w))
        self.last_output = out
        v, w = out.v_c, out.w_c
        if not self.config.limits.within(v, w):
            self.counters.bump('bad_command')
            self._out.append(Log(ERROR, f'controller output ({v}, {w}) non-finite or out of '
                                 'the limits: zero sent', 'bad_command'))
            v, w = 0.0, 0.0
        if out.saturated:
            self.counters.bump('saturated')
        error = (out.e1, out.e2, out.e3)
        if not all(math.isfinite(e) for e in error):
            error = None
        self._out.append(KinematicCommand(o.stamp_ns, frame, v, w, error))
        self.counters.bump('commands')

    def watchdog(self, now_ns):
        """
        Watch the inputs (every second): warn, and note an odometry gap.

        After a gap the next odometry sample restarts the controller's state.

        Returns
        -------
        list
            What to log; :meth:`diagnostics` then reports the same problems.

        """
        now = now_ns
        odom_age = None if self._last_odom_rx is None else ns_to_sec(now - self._last_odom_rx)
        ref_age = None if self._last_ref_rx is None else ns_to_sec(now - self._last_ref_rx)
        timeout = self.config.reference_timeout
        problems = self._problems = []
        if odom_age is None or odom_age > timeout:
            problems.append('no odom' if odom_age is None else f'odom {odom_age:.1f} s old')
            if odom_age is not None:
                self._odom_gap = True
        if ref_age is None or ref_age > timeout:
            problems.append('no reference' if ref_age is None
                            else f'reference stale ({ref_age:.1f} s old)')
        if problems and (odom_age is not None or ref_age is not None):
            self._out.append(Log(WARN, '; '.join(problems), 'inputs'))
        return self._take()

    def diagnostics(self):
        """
        Return the diagnostics of the last :meth:`watchdog` call.

        Returns
        -------
        tuple
            ``(level, message, values)``: :data:`.telemetry.OK` or ``WARN``, the problems
            (stale inputs, rejections since the last call, a rate disagreement) or
            ``tracking``, the counters and the last tracking error.

        """
        problems = list(self._problems)
        rejected = self._rejections.take_summary()
        if rejected is not None:
            problems.append(rejected)
        rate = self.rate_check.rate
        if rate.disagrees:
            problems.append(rate.describe())
        level = WARN if problems else OK
        out = self.last_output
        values = {'controller': self.config.kind, **self.counters}
        if out is not None:
            values.update({'e1': out.e1, 'e2': out.e2, 'e3': out.e3})
        if self.config.kind == 'dfl':
            values['guard_count'] = self.controller.guard_count
        return level, '; '.join(problems) if problems else 'tracking', values
