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
The compensator's loop without ROS: pairing, input checks, watchdog, suspect holds, resume.

:class:`CompensatorLoop` is everything the ``mrac_compensator`` node decides; the node turns
messages into the plain values taken here and publishes and logs, in order, what each call
returns: :class:`Command` (``cmd_vel``), :class:`Telemetry` (``mrac/reference_model``,
``mrac/theta_hat``, ``mrac/theta_c``, ``mrac/status``), :class:`.telemetry.Log` lines and
:class:`ZeroTimer` (start or stop the timer that calls :meth:`CompensatorLoop.zero_tick` every
control period). Times are the node's clock [ns].

Pairing: the measured velocity for a ``u_c`` stamped ``t`` is the odometry stamped ``t``
(waited for when ``u_c`` arrives first; the newest odometry not after ``t`` when that one never
comes): a function of the stamps, not of the arrival order. In ``velocity`` input mode each
accepted odometry sample is answered with the request held then
(:class:`.velocity_request.RequestHolder`).

Watchdog (:meth:`CompensatorLoop.watchdog`, every ``input_timeout / 4``): when ``u_c`` or
odometry has not been accepted for ``input_timeout``, the adaptation is frozen and an explicit
zero goes out at once and then every control period while the inputs stay stale; a ``u_c``
answered while the odometry is stale is answered with zero too. When the inputs return, the
reference model restarts from the measured velocity (``resume``) and the adaptation is
released. Suspect data (see :data:`.guard.SUSPECT_REASONS`, a confirmed jump, a rejected
``u_c``, a compensator failure) freezes the adaptation for ``input.suspect_hold``. After any
zero sent outside the control law the reference model restarts from the measured velocity at
the next command. Every command is checked (finite, inside the limits) before it is returned.
"""

from typing import NamedTuple

from kobuki_mrac.app import guard
from kobuki_mrac.app import sync
from kobuki_mrac.app.supervisor import AdaptationSupervisor, SupervisorParams
from kobuki_mrac.app.sync import ns_to_sec, sec_to_ns
from kobuki_mrac.app.telemetry import ERROR, INFO, Log, OK, RateWarning, Rejections, WARN
from kobuki_mrac.core.l1 import L1Gains
from kobuki_mrac.core.model import KobukiLimits, Theta
from kobuki_mrac.core.mrac import MracCompensator, MracGains
from kobuki_mrac.core.rls import RlsGains
from kobuki_mrac.core.wheel_integral import WheelIntegral

__all__ = ['CompensatorLoop', 'MracConfig', 'Command', 'Telemetry', 'ZeroTimer', 'THETA_NAMES',
           'THETA_C_NAMES', 'STATUS_NAMES']

#: labels of ``mrac/theta_hat`` and of the diagnostics' ``theta_hat.*`` values
THETA_NAMES = tuple(f'theta{i}' for i in range(1, 7))
#: labels of ``mrac/theta_c`` and of the diagnostics' ``theta_c.*`` values
THETA_C_NAMES = ('m1', 'm2', 'm3', 'm4', 'l1', 'l2', 'l3', 'l4')
#: labels of ``mrac/status``
STATUS_NAMES = ('saturated', 'adapting', 'frozen', 'excitation_v', 'excitation_w')


class MracConfig(NamedTuple):
    """What the compensator runs (built from the node's parameters by ``build_mrac``)."""

    mode: str
    theta0: Theta
    gains: MracGains
    rls: RlsGains
    limits: KobukiLimits
    dt: float
    input_timeout: float
    guard: guard.GuardConfig
    suspect_hold: float
    supervisor: SupervisorParams
    l1: L1Gains = None
    integral: WheelIntegral = None


class Command(NamedTuple):
    """A base command to publish on ``cmd_vel`` (finite, inside the limits)."""

    stamp_ns: int
    v: float
    w: float


class Telemetry(NamedTuple):
    """
    The outputs of one control update, to publish with the command.

    Attributes
    ----------
    stamp_ns : int
        The stamp of the ``u_c`` answered.
    frame : str
        Its frame.
    out : kobuki_mrac.core.mrac.MracOutput
        The update.
    status : tuple of float
        ``mrac/status`` values, in :data:`STATUS_NAMES` order.

    """

    stamp_ns: int
    frame: str
    out: object
    status: tuple


class ZeroTimer(NamedTuple):
    """Start (``run``) or stop the timer calling :meth:`CompensatorLoop.zero_tick`."""

    run: bool


class CompensatorLoop:
    """
    The decisions of the compensator node.

    Parameters
    ----------
    config : MracConfig
        Mode, initial estimate, gains, limits, period, watchdog, input checks, supervisor.
    counters : kobuki_mrac.app.telemetry.Counters
        The node's counters (shared: the node's throttled logging counts its lines there).
    requests : kobuki_mrac.app.velocity_request.RequestHolder, optional
        The held velocity requests: ``velocity`` input mode; None: ``paired``.
    publish : callable, optional
        Called with each :class:`Command` the moment it is decided, instead of returning it
        with the other items: a node publishes the base command before the rest of the period
        (the adaptation supervisor, the telemetry) is done. The commands and their order are
        the same either way.

    """

    def __init__(self, config, counters, requests=None, publish=None):
        cfg = self.config = config
        self.counters = counters
        self.requests = requests
        self._publish = publish
        # behind a velocity source a channel requested at zero is not driven (MracCompensator)
        self.compensator = MracCompensator(cfg.theta0, cfg.mode, cfg.gains, cfg.rls,
                                           cfg.limits, cfg.dt,
                                           hold_unrequested=requests is not None, l1=cfg.l1,
                                           integral=cfg.integral)
        self.supervisor = AdaptationSupervisor(cfg.supervisor, cfg.dt)
        self.odom = sync.StampedBuffer(capacity=100)
        self._pending = None  # (stamp_ns, frame, (v_c, w_c)) waiting for its odometry
        self._last_uc_rx = None
        self._last_odom_rx = None
        self.stale_since = None  # time [ns] the inputs went stale, None while fresh
        self._suspect_until = None  # time [ns] the suspect-data hold ends
        self._needs_resume = False  # a zero went out outside the control law
        self.last_output = None
        self._n_adapting = 0
        self._n_updates = 0
        self._odom_guard = guard.OdomGuard()
        self._uc_guard = guard.CommandGuard()
        self._rejections = Rejections(counters)
        self._rejected_odom = None  # stamp of the last rejected odometry
        self.rate_check = RateWarning(sync.RateCheck(sec_to_ns(cfg.dt)), counters)
        self._out = []

    @property
    def velocity_mode(self):
        """Return True in ``velocity`` input mode (requests held, one update per odometry)."""
        return self.requests is not None

    def _take(self):
        out, self._out = self._out, []
        return out

    def _log(self, level, text, key=None):
        self._out.append(Log(level, text, key))

    # ------------------------------------------------------------------ parameters

    def reconfigure(self, config, now_ns):
        """
        Apply a new configuration while running (gains, mode, supervisor, hold).

        The caller re-creates its watchdog timer when ``input_timeout`` changed.

        Returns
        -------
        list
            What to publish and log (nothing today).

        """
        old, cfg = self.config, config
        self.config = cfg
        comp = self.compensator
        if cfg.gains != old.gains:
            comp.set_gains(cfg.gains)
        if cfg.rls != old.rls:
            comp.set_rls_gains(cfg.rls)
        if cfg.l1 != old.l1:
            comp.set_l1_gains(cfg.l1 if cfg.l1 is not None else L1Gains())
        if cfg.integral != old.integral:
            comp.set_integral(cfg.integral)
        if cfg.mode != old.mode:
            comp.mode = cfg.mode
            comp.resume(self.measured())
        if cfg.supervisor != old.supervisor or cfg.mode != old.mode:
            # the supervisor restarts (warm-up) with its new thresholds or the new mode
            comp.resume_adaptation()
            self.supervisor = AdaptationSupervisor(cfg.supervisor, cfg.dt)
        if cfg.suspect_hold != old.suspect_hold and self._suspect_until is not None:
            self._suspect_until = now_ns + sec_to_ns(cfg.suspect_hold)
        return self._take()

    # ------------------------------------------------------------------ inputs

    def measured(self):
        """Return the newest measured velocity ``(v, w)`` ((0, 0) before any odometry)."""
        newest = self.odom.newest()
        return newest[1] if newest is not None else (0.0, 0.0)

    def _suspect(self, now, why):
        """Freeze the adaptation for ``input.suspect_hold`` from now on."""
        hold = self.config.suspect_hold
        if hold <= 0.0:
            return
        self._suspect_until = now + sec_to_ns(hold)
        self.counters.bump('suspect_holds')
        if not self.compensator.frozen:
            self.compensator.freeze(True)
            self._log(WARN, f'{why}: adaptation frozen for {hold:g} s', 'suspect')

    def hold_active(self, now_ns):
        """Return True while a suspect-data hold freezes the adaptation."""
        return self._suspect_until is not None and now_ns < self._suspect_until

    def odometry(self, f, now_ns):
        """
        Take one odometry message.

        Parameters
        ----------
        f : kobuki_mrac.app.guard.OdomFields
            Its fields (stamp, frames, pose, twist, quaternion).
        now_ns : int
            The node's clock.

        Returns
        -------
        list
            What to publish and log: the answer to a ``u_c`` that waited for this odometry,
            in ``velocity`` mode the answer to the held request.

        """
        now = now_ns
        verdict = self._odom_guard.check(self.config.guard, f.valid_stamp, f.stamp_ns,
                                         f.frame_id, f.child_frame_id, f.x, f.y, f.yaw, f.v,
                                         f.w, f.quat, now)
        if not verdict.ok:
            self._out.append(self._rejections.reject('odom', verdict))
            if verdict.reason in guard.SUSPECT_REASONS:
                self._suspect(now, f'suspect odometry ({verdict.reason})')
            self._rejected_odom = f.stamp_ns
            if self._pending is not None and self._pending[0] <= f.stamp_ns:
                self._answer(now, *self._pending)  # its odometry will not come: the previous
            return self._take()
        if verdict.restart:
            self.odom.clear()
            self._needs_resume = True
            self.counters.bump('odom_restarts')
            self._log(INFO, f'odom: {verdict.detail}: buffer restarted')
        if verdict.jump:
            self.counters.bump('odom_jumps')
            self._suspect(now, 'odometry jump confirmed')
        self.odom.add(f.stamp_ns, (f.v, f.w))
        warning = self.rate_check.add(f.stamp_ns)
        if warning is not None:
            self._out.append(warning)
        self.counters.bump('odom')
        self._last_odom_rx = now
        if self._pending is not None and self.odom.newest_stamp >= self._pending[0]:
            self._answer(now, *self._pending)
        if self.velocity_mode and self.requests.ever:
            held = self.requests.held(ns_to_sec(now))
            if held is None:
                self.counters.bump('request_stale_zeros')
                self._zero(f.stamp_ns)
            else:
                self._answer(now, f.stamp_ns, f.child_frame_id, held)
        return self._take()

    def request(self, v, w, now_ns):
        """
        Take one velocity request: ``velocity`` input mode only.

        Returns
        -------
        list
            What to log (a request that was not accepted as it is).

        """
        self._needs_resume |= not self.requests.ever  # first request: model from the measured
        offer = self.requests.offer(ns_to_sec(now_ns), v, w)
        self.counters.bump('requests')
        if offer.status != 'accepted':
            self.counters.bump(f'request_{offer.status}')
            self._log(WARN, f'cmd_vel_in request {offer.status}: holding ({offer.v:g}, '
                      f'{offer.w:g})', 'request' + offer.status)
        return self._take()

    def command(self, valid_stamp, stamp_ns, frame, v_c, w_c, now_ns):
        """
        Take one ``u_c`` (``paired`` input mode).

        Parameters
        ----------
        valid_stamp : bool
            From :func:`kobuki_mrac.app.guard.stamp_valid`.
        stamp_ns : int
            Its stamp (that of the odometry it answers).
        frame : str
            Its ``header.frame_id``.
        v_c, w_c : float
            The kinematic command.
        now_ns : int
            The node's clock.

        Returns
        -------
        list
            What to publish and log: its answer when its odometry is in, a zero for a broken
            ``u_c``, the answer to a previous ``u_c`` whose odometry never came.

        """
        now = now_ns
        verdict = self._uc_guard.check(self.config.guard, valid_stamp, stamp_ns, frame, v_c,
                                       w_c, now)
        if not verdict.ok and verdict.reason not in (guard.NON_FINITE, guard.OUT_OF_RANGE):
            self._out.append(self._rejections.reject('command', verdict))
            return self._take()  # dropped: the watchdog covers a silence
        self._last_uc_rx = now
        self.counters.bump('u_c')
        if self._pending is not None:
            # the odometry of the previous u_c never came: answer it with what there is
            self._answer(now, *self._pending)
        if not verdict.ok:
            self._out.append(self._rejections.reject('command', verdict))
            self._suspect(now, f'rejected u_c ({verdict.reason})')
            self._zero(stamp_ns)
            return self._take()
        self._pending = (stamp_ns, frame, (v_c, w_c))
        newest = self.odom.newest_stamp
        if (newest is not None and newest >= stamp_ns) or stamp_ns == self._rejected_odom:
            self._answer(now, *self._pending)
        return self._take()

    def _answer(self, now, stamp, frame, u_c):
        self._pending = None
        timeout = sec_to_ns(self.config.input_timeout)
        if self._last_odom_rx is None or now - self._last_odom_rx > timeout:
            self.counters.bump('odom_stale_answers')
            self._log(WARN, 'u_c while the odometry is stale: zero sent', 'no_odom')
            self._zero(stamp)
            return
        x = self.odom.get(stamp)
        if x is None:
            self.counters.bump('odom_unmatched')
            item = self.odom.at_or_before(stamp) or self.odom.newest()
            if abs(stamp - item[0]) > timeout:  # the odometry of this u_c is long gone
                self.counters.bump('odom_stale_answers')
                self._log(WARN, 'no recent odometry for this u_c: zero sent', 'no_odom')
                self._zero(stamp)
                return
            x = item[1]
        comp = self.compensator
        if self.stale_since is not None:
            self.stale_since = None
            self._out.append(ZeroTimer(False))
            self._log(INFO, 'inputs back: reference model restarted from the measured velocity')
        if self._needs_resume:
            comp.resume(x)
            self._needs_resume = False
        if comp.frozen and not self.hold_active(now):
            comp.freeze(False)
            self._suspect_until = None
            self._log(INFO, 'adaptation released')
        self.supervisor.prepare(comp)  # in warm-up the first command is the pass-through's
        try:
            out = comp.update(ns_to_sec(stamp), x, u_c)
        except (ValueError, ArithmeticError) as exc:  # the input checks should prevent both
            self.counters.bump('bad_command')
            self._log(ERROR, f'compensator failed ({exc}): zero sent, compensator reset',
                      'failed')
            comp.reset(x)  # a poisoned state must not fail every later period too
            self.supervisor.reset()
            self._suspect(now, 'compensator failure')
            self._zero(stamp)
            return
        self.last_output = out
        self._n_updates += 1
        self._n_adapting += int(out.adapting)
        if out.saturated:
            self.counters.bump('saturated')
        # the command first: the supervisor acts on the compensator for the next period only
        self._command(stamp, out.v_cmd, out.w_cmd)
        st = self.supervisor.update(ns_to_sec(stamp), u_c, out, comp)
        if st.changed:
            text = (f'adaptation supervisor: {st.state}'
                    + (f' ({", ".join(st.reasons)})' if st.reasons else ''))
            self._log(WARN if st.state in ('fixed', 'pass_through') else INFO, text)
        exc_v, exc_w = out.excitation
        self._out.append(Telemetry(stamp, frame, out, (
            float(out.saturated), float(out.adapting), float(comp.frozen), exc_v, exc_w)))

    def _zero(self, stamp):
        """Send a zero command outside the control law (the model restarts afterwards)."""
        self._needs_resume = True
        self._command(stamp, 0.0, 0.0)

    def _command(self, stamp, v, w):
        if not self.config.limits.within(v, w):
            self.counters.bump('bad_command')
            self._log(ERROR, f'command ({v}, {w}) non-finite or out of the limits: zero sent',
                      'bad_command')
            v, w = 0.0, 0.0
            self._needs_resume = True
        if self._publish is None:
            self._out.append(Command(stamp, v, w))
        else:
            self._publish(Command(stamp, v, w))
        self.counters.bump('commands')

    def stop_command(self, now_ns):
        """
        Return the zero command of a node that stops (the base must not keep the last one).

        Returns
        -------
        list
            The command.

        """
        self._command(now_ns, 0.0, 0.0)
        return self._take()

    # ------------------------------------------------------------------ watchdog, reset

    def stale_inputs(self, now_ns):
        """Return the names of the inputs not accepted for ``input_timeout``."""
        timeout = sec_to_ns(self.config.input_timeout)
        watched = (('u_c', self._last_uc_rx),) if not self.velocity_mode else ()
        return [name for name, rx in watched + (('odom', self._last_odom_rx),)
                if rx is None or now_ns - rx > timeout]

    def watchdog(self, now_ns):
        """
        Check the inputs (every ``input_timeout / 4``).

        Returns
        -------
        list
            When the inputs just went stale: the warning, :class:`ZeroTimer` ``(True)`` and
            the first zero command.

        """
        if self._last_uc_rx is None and self._last_odom_rx is None:
            return []  # nothing ever came: nothing to stop
        if self.stale_since is not None:
            return []  # the zero timer runs until an answer clears the state
        stale = self.stale_inputs(now_ns)
        if not stale:
            return []
        self.stale_since = now_ns
        self.counters.bump('watchdog_trips')
        self.compensator.freeze(True)
        self._log(WARN, f'stale input ({", ".join(stale)}): zero command every '
                  f'{self.config.dt:g} s, adaptation frozen', 'stale')
        self._out.append(ZeroTimer(True))
        return self._take() + self.zero_tick(now_ns)

    def zero_tick(self, now_ns):
        """
        Return the zero command of one control period while the inputs are stale.

        Returns
        -------
        list
            The zero, or :class:`ZeroTimer` ``(False)`` once the inputs are back.

        """
        if self.stale_since is None:
            return [ZeroTimer(False)]
        self._zero(now_ns)
        self.counters.bump('watchdog_zeros')
        return self._take()

    def reset(self):
        """
        Restart the estimate and the adaptation from the measured velocity (``mrac/reset``).

        Returns
        -------
        tuple
            The measured velocity ``(v, w)`` the reset started from.

        """
        x = self.measured()
        self.compensator.reset(x)
        self.supervisor.reset()
        return x

    # ------------------------------------------------------------------ diagnostics

    def diagnostics(self, now_ns):
        """
        Return the diagnostics of the last second and restart its statistics.

        Returns
        -------
        tuple
            ``(level, message, values)``: :data:`.telemetry.OK` or ``WARN``, a one-line
            summary, the key values (state, counters, supervisor, estimate).

        """
        out = self.last_output
        comp = self.compensator
        now = now_ns
        values = {'mode': self.config.mode, 'frozen': comp.frozen,
                  'watchdog': 'stale' if self.stale_since is not None else 'ok',
                  'suspect_hold': self.hold_active(now),
                  'adapting_fraction': (self._n_adapting / self._n_updates
                                        if self._n_updates else 0.0), **self.counters}
        sup = self.supervisor
        values.update({'supervisor': sup.state, 'supervisor_reasons': ', '.join(sup.reasons),
                       'supervisor_fallbacks': sup.n_fallbacks,
                       'supervisor_latched': sup.latched})
        level = OK
        message = 'adapting' if (out is not None and out.adapting) else 'running'
        if sup.state in ('fixed', 'pass_through'):
            level = WARN
            message = (f'adaptation supervisor: fallen back to {sup.state.replace("_", "-")}'
                       + (' (latched)' if sup.latched else '')
                       + (f': {", ".join(sup.reasons)}' if sup.reasons else ''))
        elif sup.state == 'warmup' and self.config.mode == 'mrac':
            message = 'warming up: pass-through until the estimate predicts the base'
        if out is not None:
            values.update({f'theta_hat.{n}': float(x)
                           for n, x in zip(THETA_NAMES, out.theta_hat)})
            values.update({f'theta_c.{n}': float(x)
                           for n, x in zip(THETA_C_NAMES, out.theta_c)})
            values['excitation_v'], values['excitation_w'] = (float(e) for e in out.excitation)
            values['saturated'] = out.saturated
            if out.saturated:
                level, message = WARN, 'command saturated'
        if out is None:
            # nothing commanded yet: name the inputs that never came (WARN: a robot waits)
            wanted = (('odom', 'odom'),
                      ('requests', 'requests') if self.velocity_mode else ('u_c', 'u_c'))
            missing = [name for name, key in wanted if not self.counters.get(key)]
            message = 'waiting for ' + (' and '.join(missing) if missing else wanted[1][0])
            if missing:
                level = WARN
        if self.hold_active(now):
            level, message = WARN, 'suspect inputs: adaptation frozen'
        if self.stale_since is not None:
            level, message = WARN, 'inputs stale: zero command, base stopped'
        rejected = self._rejections.take_summary()
        if rejected is not None:  # also while stale: the rejections may be why
            level = WARN
            message += '; ' + rejected
        rate = self.rate_check.rate
        if rate.disagrees:
            level = WARN
            message += '; ' + rate.describe()
        self._n_adapting = self._n_updates = 0
        return level, message, values
