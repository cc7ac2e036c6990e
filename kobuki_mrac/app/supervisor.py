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
The adaptation supervisor: watch the adaptive compensator, fall back when it misbehaves.

Adaptive control under unmodelled dynamics and delay can go wrong (Rohrs et al. 1985): the
estimates drift, the command chatters between the limits. The supervisor watches five kinds of
evidence over a sliding window of ``window`` seconds, after every compensator step:

- **chatter**: the command's total variation per second above ``chatter_ratio`` times that of
  the kinematic command ``u_c`` (or of ``tv_floor``, whichever is larger), in either channel;
- **saturation**: the command cut to the limits in more than ``saturation_max`` of the window;
- **prediction error**: the RMS one-step prediction error of the estimator above
  ``prediction_error_max`` in either channel (the model no longer explains the base);
- **misprediction**: that error above ``prediction_fallback``, far above what healthy runs
  reach: the model explains so little of the base that a law built on it cannot be trusted;
- **bounds**: an estimated time constant or DC gain held on its projection bound for more than
  ``bound_fraction_max`` of the window (a coupling on its bound is not counted: with the centre
  of mass on the axle the couplings are unidentifiable and wander). Reported, but no reason to
  fall back on its own: on the wheel plant without friction a healthy run (4.5 mm) holds a
  bound 92 % of the time while failing ones hold them 12-96 %.

The defaults come from the wheel plant (``kobuki_mrac bench``, robustness family): over the
healthy runs the largest 2 s values were a variation ratio of 25.5 (the all-extremes corner,
during its start), a saturated fraction of 0.54 and prediction errors of 0.087 m/s and
0.29 rad/s; the failing configurations (the paper's gains, a 4 s RLS memory, a wrong fixed
delay) reached ratios of 63 to 318, saturation up to 1.0 and w errors of 0.40 to 0.91.

It starts in **warm-up**: the pass-through (``u_ref = u_c``) while the estimator learns from the
data, until its prediction error has been clear for ``warmup`` seconds (a prior estimate far
from the base, the nominal one on a stiff base for instance, would otherwise drive the
certainty-equivalence law into seconds of chatter before the estimate converges). Then the
adaptive law takes over. On chatter or saturation (the prediction error only with
``prediction_triggers``) it falls back to the fixed compensator on the last good estimate (the
newest estimate recorded at least one window before the evidence began, else the initial one)
and keeps the estimator running; if the command still chatters in the fixed law for a window, it
goes on to the pass-through (``u_ref = u_c``, the kinematic-only command; later fallbacks go
straight there). It returns to the adaptive law, the estimator restarted from the last good
estimate, when every piece of evidence has been clear for ``recover_time``; the evidence window
is kept across that switch, so that a relapse is seen within a fraction of a window. Each
relapse within ``relapse_window`` of a recovery doubles the recovery time (up to
``recover_time_max``), and after ``max_relapses`` relapses in a row the fallback is latched
until :meth:`reset` (a plant the adaptation cannot handle stays on the safe law instead of
cycling). Every change is reported with its reasons (the node puts them in ``/diagnostics``).
"""

from collections import deque
from dataclasses import dataclass, fields
import math
from typing import NamedTuple

from kobuki_mrac.core.fields import documented

__all__ = ['SupervisorParams', 'SupervisorStatus', 'AdaptationSupervisor', 'STATES']

#: the supervisor's states: warm-up (pass-through until the estimator has shown it predicts the
#: base), then adaptive, and the two fallbacks in order of caution
STATES = ('warmup', 'adaptive', 'fixed', 'pass_through')


@dataclass(frozen=True)
class SupervisorParams:
    """
    Thresholds of the adaptation supervisor (module doc).

    Attributes
    ----------
    enabled : bool
        Watch and fall back (False: the compensator runs unsupervised).
    window : float
        Evidence window [s].
    chatter_ratio : float
        Command total variation over that of ``u_c`` that counts as chatter.
    tv_floor : tuple of float
        Smallest ``u_c`` total variation per second the ratio is taken against [m/s^2,
        rad/s^2] (at rest ``u_c`` hardly varies).
    saturation_max : float
        Fraction of the window with a saturated command that counts as failure.
    prediction_error_max : tuple of float
        RMS one-step prediction error that counts as failure [m/s, rad/s].
    prediction_fallback : tuple of float
        RMS one-step prediction error that falls back on its own, whatever
        ``prediction_triggers`` says [m/s, rad/s]. Default (0.3, 1.0): on the wheel plant (the
        bench's scenarios and the 100 Monte-Carlo plants) the healthy runs reached at most 0.079
        m/s and 0.621 rad/s; the one that chattered unseen (the Monte-Carlo's run 31: PID gains
        x1.46, a 29 ms speed filter; its variation ratio 3-12, under ``chatter_ratio``) held
        0.78 rad/s as its median and 1.98 at most. Of 248 runs (those, the robot file's, the
        robustness family, the theta plant's scenarios and Monte-Carlo, the purpose-built
        failures) it changed that one, 10.7 mm instead of 60.3 (kinematic only 14.7), and the
        wrong-delay failure by 0.02 mm; no other run by a bit.
    bound_fraction_max : float
        Fraction of the window with a time constant or DC gain on its bound that counts.
    recover_time : float
        Clear evidence needed to return to the adaptive law [s].
    recover_time_max : float
        Cap of the doubled recovery time [s].
    relapse_window : float
        A failure this soon after a recovery doubles the recovery time [s].
    max_relapses : int
        Relapses in a row after which the fallback stays (latched).
    prediction_triggers : bool
        Let the prediction error alone trigger a fallback (default False: it is reported; on
        the wheel plant healthy runs reach 0.35 rad/s in the w channel and failing ones
        0.40-0.91, no threshold separates them, while chatter and saturation do).
    warmup : float
        Clear evidence needed before the adaptive law engages at start [s]; 0 starts adaptive.

    """

    enabled: bool = documented(
        True, 'Watch the adaptation and fall back to the fixed law, then the pass-through, on '
        'evidence (kobuki_mrac.app.supervisor).')
    window: float = documented(2.0, 'Evidence window [s].', unit='s', lo=0.1, hi=60.0)
    chatter_ratio: float = documented(
        40.0, 'Command total variation over that of u_c that counts as chatter [-].',
        unit='-', lo=1.0, hi=1e6)
    tv_floor: tuple = documented(
        (0.1, 0.5), 'Smallest u_c total variation per second the ratio is taken against [m/s^2, '
        'rad/s^2].', unit='m/s^2, rad/s^2', lo=0.0, hi=100.0)
    saturation_max: float = documented(
        0.75, 'Saturated fraction of the window that counts as failure [-].',
        unit='-', lo=0.0, hi=1.0)
    prediction_error_max: tuple = documented(
        (0.15, 0.35), 'RMS one-step prediction error that counts as failure [m/s, rad/s].',
        unit='m/s, rad/s', lo=0.0, hi=100.0)
    prediction_fallback: tuple = documented(
        (0.3, 1.0), 'RMS one-step prediction error that falls back on its own, whatever '
        'prediction_triggers says [m/s, rad/s].', unit='m/s, rad/s', lo=0.0, hi=100.0)
    bound_fraction_max: float = documented(
        0.9, 'Fraction of the window with a time constant or DC gain on its bound that is '
        'reported [-].', unit='-', lo=0.0, hi=1.0)
    recover_time: float = documented(
        5.0, 'Clear evidence needed to return to the adaptive law [s].',
        unit='s', lo=0.0, hi=3600.0)
    recover_time_max: float = documented(
        60.0, 'Cap of the doubled recovery time [s].', unit='s', lo=0.0, hi=3600.0)
    relapse_window: float = documented(
        10.0, 'A failure this soon after a recovery doubles the recovery time [s].',
        unit='s', lo=0.0, hi=3600.0)
    max_relapses: int = documented(
        1, 'Relapses in a row after which the fallback stays (latched).', lo=0, hi=100)
    prediction_triggers: bool = documented(
        False, 'Let the prediction error alone trigger a fallback (default: reported only).')
    warmup: float = documented(
        2.0, 'Clear evidence needed before the adaptive law engages at start [s] (the '
        'pass-through until then); 0: start adaptive.', unit='s', lo=0.0, hi=600.0)

    def __post_init__(self):
        for name in ('enabled', 'prediction_triggers'):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f'supervisor {name} must be a bool')
        for name in ('tv_floor', 'prediction_error_max', 'prediction_fallback'):
            try:
                pair = tuple(float(x) for x in getattr(self, name))
            except (TypeError, ValueError):
                raise ValueError(f'supervisor {name} needs two numbers') from None
            if len(pair) != 2 or not all(math.isfinite(x) and x > 0.0 for x in pair):
                raise ValueError(f'supervisor {name} needs two numbers > 0, got {pair}')
            object.__setattr__(self, name, pair)
        for f in fields(self):
            if f.name in ('enabled', 'tv_floor', 'prediction_error_max', 'prediction_fallback',
                          'max_relapses', 'prediction_triggers'):
                continue
            val = getattr(self, f.name)
            if not isinstance(val, (int, float)) or not math.isfinite(val) or val < 0.0 or (
                    val == 0.0 and f.name != 'warmup'):
                raise ValueError(f'supervisor {f.name} must be a number > 0, got {val!r}')
        for name in ('saturation_max', 'bound_fraction_max'):
            if getattr(self, name) > 1.0:
                raise ValueError(f'supervisor {name} is a fraction in (0, 1]')
        if not isinstance(self.max_relapses, int) or self.max_relapses < 0:
            raise ValueError(f'supervisor max_relapses must be an integer >= 0, got '
                             f'{self.max_relapses!r}')
        if self.chatter_ratio <= 1.0:
            raise ValueError('supervisor chatter_ratio must be > 1')
        if self.recover_time_max < self.recover_time:
            raise ValueError('supervisor recover_time_max must be >= recover_time')


class SupervisorStatus(NamedTuple):
    """
    The supervisor after one step.

    Attributes
    ----------
    state : str
        One of :data:`STATES`.
    reasons : tuple of str
        The evidence in force (empty when clear).
    changed : bool
        The state changed at this step.
    n_fallbacks : int
        Fallbacks so far.

    """

    state: str
    reasons: tuple
    changed: bool
    n_fallbacks: int


class _Window:
    """Running sum of the last ``n`` values (O(1) per step)."""

    __slots__ = ('buf', 'total', 'k')

    def __init__(self, n):
        self.buf = deque([0.0] * n, maxlen=n)
        self.total = 0.0
        self.k = 0

    def push(self, x):
        self.total += x - self.buf[0]
        self.buf.append(x)
        self.k += 1
        if self.k % 4096 == 0:  # no drift of the running sum over hours
            self.total = math.fsum(self.buf)


class AdaptationSupervisor:
    """
    Watches an :class:`kobuki_mrac.core.mrac.MracCompensator` and falls back (module doc).

    Parameters
    ----------
    params : SupervisorParams, optional
        Thresholds.
    dt : float
        Control period [s].

    """

    def __init__(self, params=None, dt=0.02):
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f'dt must be > 0, got {dt!r}')
        self.params = params if params is not None else SupervisorParams()
        self.dt = float(dt)
        self.reset()

    def reset(self, theta0=None):
        """
        Forget the evidence and return to the adaptive state.

        Parameters
        ----------
        theta0 : sequence of float, optional
            The estimate to fall back on until a good one is recorded.

        """
        p = self.params
        n = max(2, int(round(p.window / self.dt)))
        self._n = n
        self._tv = [_Window(n) for _ in range(4)]       # |d cmd| v, w, |d u_c| v, w
        self._sat = _Window(n)
        self._err = [_Window(n), _Window(n)]             # squared prediction errors
        self._bound = _Window(n)
        self._prev = None
        self._steps = 0
        self.state = 'warmup' if p.warmup > 0.0 else 'adaptive'
        self._started = False
        self.reasons = ()
        self.n_fallbacks = 0
        self._clear_since = None
        self._recover = p.recover_time
        self._recovered_at = -math.inf
        self._relapses = 0
        self._fallback_theta = None
        self._fixed_failed = False
        self.latched = False
        self._good = deque(maxlen=64)                    # (t, theta) while clear
        self._theta0 = None if theta0 is None else tuple(float(x) for x in theta0)
        self.events = []                                 # (t, state, reasons)

    def measures(self):
        """
        Return the evidence measures over the window (None while it is not full yet).

        Returns
        -------
        dict or None
            ``tv_ratio`` (v, w): command total variation over that of ``u_c`` (or the floor);
            ``saturation``: fraction saturated; ``prediction_rms`` (v, w) [m/s, rad/s];
            ``bounds``: fraction with a time constant or DC gain on its bound.

        """
        if self._steps < self._n:
            return None
        p = self.params
        span = self._n * self.dt
        ratio = tuple((self._tv[i].total / span)
                      / max(self._tv[2 + i].total / span, p.tv_floor[i]) for i in (0, 1))
        return {'tv_ratio': ratio, 'saturation': self._sat.total / self._n,
                'prediction_rms': tuple(math.sqrt(max(0.0, self._err[i].total) / self._n)
                                        for i in (0, 1)),
                'bounds': self._bound.total / self._n}

    def evidence(self):
        """
        Return the evidence in force over the window.

        Returns
        -------
        tuple of str
            ``chatter_v``, ``chatter_w``, ``saturation``, ``prediction_v``, ``prediction_w``,
            ``misprediction_v``, ``misprediction_w``,
            ``bounds``: those that hold (empty when the window is not full yet).

        """
        m = self.measures()
        if m is None:
            return ()
        p = self.params
        out = [name for name, r in zip(('chatter_v', 'chatter_w'), m['tv_ratio'])
               if r > p.chatter_ratio]
        if m['saturation'] > p.saturation_max:
            out.append('saturation')
        out += [name for name, e, lim in zip(('prediction_v', 'prediction_w'),
                                             m['prediction_rms'], p.prediction_error_max)
                if e > lim]
        out += [name for name, e, lim in zip(('misprediction_v', 'misprediction_w'),
                                             m['prediction_rms'], p.prediction_fallback)
                if e > lim]
        if m['bounds'] > p.bound_fraction_max:
            out.append('bounds')
        return tuple(out)

    def _last_good(self, t):
        cut = t - self.params.window
        for tg, th in reversed(self._good):
            if tg <= cut:
                return th
        return self._theta0

    def prepare(self, comp):
        """
        Put the compensator into the supervisor's state before its first step.

        Called before every compensator step (it acts once after each :meth:`reset`): in
        warm-up the first command is then already the pass-through's, not the adaptive law's
        on the prior estimate.

        Parameters
        ----------
        comp : MracCompensator
            The compensator.

        """
        if self._started or not self.params.enabled or getattr(comp, 'mode', None) != 'mrac':
            return
        self._started = True
        if self.state == 'warmup':
            comp.fall_back(pass_through=True)

    def update(self, t, u_c, out, comp):
        """
        Take one compensator step and act on the compensator when needed.

        Parameters
        ----------
        t : float
            Time [s].
        u_c : sequence of float
            The kinematic command of this step.
        out : CompensatorOutput
            What the compensator returned for it.
        comp : MracCompensator
            The compensator (``fall_back`` / ``resume_adaptation`` are called on it).

        Returns
        -------
        SupervisorStatus
            The state after this step.

        """
        p = self.params
        if not p.enabled or getattr(comp, 'mode', None) != 'mrac':
            return SupervisorStatus(self.state, (), False, self.n_fallbacks)
        if self._theta0 is None:
            self._theta0 = tuple(comp.theta0.as_array().tolist())
        self.prepare(comp)
        cur = (out.v_cmd, out.w_cmd, float(u_c[0]), float(u_c[1]))
        if self._prev is not None:
            for i in range(4):
                self._tv[i].push(abs(cur[i] - self._prev[i]))
        self._prev = cur
        self._sat.push(1.0 if out.saturated else 0.0)
        ev, ew = comp.rls.prediction_error
        self._err[0].push(min(ev * ev, 1e6))
        self._err[1].push(min(ew * ew, 1e6))
        bv, bw = comp.rls.at_bounds
        self._bound.push(1.0 if (bv[0] or bv[1] or bw[0] or bw[1]) else 0.0)
        self._steps += 1
        evidence = self.evidence()
        # what falls back: chatter and saturation (and the prediction error if asked); what
        # must be clear to engage and to recover: all of it but the bounds
        warnings = ('bounds',) if p.prediction_triggers else \
            ('bounds', 'prediction_v', 'prediction_w')
        failing = any(e not in warnings for e in evidence)
        unclear = any(e != 'bounds' for e in evidence)
        changed = False
        if self.state == 'warmup':
            if unclear or self._steps < self._n:
                self._clear_since = None
            else:
                if self._clear_since is None:
                    self._clear_since = t
                if t - self._clear_since >= p.warmup:
                    comp.resume_adaptation()
                    self.state = 'adaptive'
                    self._clear_since = None
                    changed = True
        elif self.state == 'adaptive':
            if failing:
                if t - self._recovered_at < p.relapse_window:
                    self._recover = min(2.0 * self._recover, p.recover_time_max)
                    self._relapses += 1
                    self.latched = self._relapses >= p.max_relapses
                else:
                    self._relapses = 0
                # the fixed law chattered before on this plant: straight to the pass-through
                # the estimate to fall back on (and to restart from): none recorded while the
                # evidence was building up
                while self._good and self._good[-1][0] > t - p.window:
                    self._good.pop()
                self._fallback_theta = self._last_good(t)
                comp.fall_back(self._fallback_theta, pass_through=self._fixed_failed)
                self.state = 'pass_through' if self._fixed_failed else 'fixed'
                self.n_fallbacks += 1
                self._clear_since = None
                changed = True
            elif self._steps % max(1, int(round(0.5 / self.dt))) == 0:
                self._good.append((t, comp.rls.theta_tuple))
        else:
            if failing:
                self._clear_since = None
                if self.state == 'fixed' and any(e.startswith('chatter') for e in evidence):
                    comp.fall_back(pass_through=True)
                    self.state = 'pass_through'
                    self._fixed_failed = True
                    changed = True
            elif unclear:
                self._clear_since = None
            else:
                if self._clear_since is None:
                    self._clear_since = t
                if t - self._clear_since >= self._recover and not self.latched:
                    comp.resume_adaptation(self._fallback_theta)
                    self.state = 'adaptive'
                    self._recovered_at = t
                    changed = True
        if changed:
            if self.state != 'adaptive':
                # the fallback law is judged on its own: the window restarts
                self._restart_window()
            self.events.append((t, self.state, evidence))
        self.reasons = evidence
        return SupervisorStatus(self.state, evidence, changed, self.n_fallbacks)

    def _restart_window(self):
        n = self._n
        self._tv = [_Window(n) for _ in range(4)]
        self._sat = _Window(n)
        self._err = [_Window(n), _Window(n)]
        self._bound = _Window(n)
        self._steps = 0
        self._prev = None
