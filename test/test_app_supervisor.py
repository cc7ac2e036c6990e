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
The adaptation supervisor (kobuki_mrac.app.supervisor): its state machine and real failures.

The state machine is driven with a fake compensator (the attributes and methods the
supervisor uses, recording every call) and synthetic CompensatorOutput values at dt = 20 ms
(a 2 s window is 100 samples); unless a test is about the warm-up, it starts adaptive
(``warmup=0``). The closed-loop tests run kobuki-eight on the wheel plant with
simulate_supervised, once per session (functools.lru_cache), and compare the odometry
position error RMS (what the controller sees) over [20, 60] s.
"""

from dataclasses import fields
import functools
import math

import numpy as np
import pytest

from kobuki_mrac.app.simulation import simulate_supervised
from kobuki_mrac.app.supervisor import AdaptationSupervisor, SupervisorParams
from kobuki_mrac.core.model import KobukiLimits, theta_set
from kobuki_mrac.core.mrac import CompensatorOutput, PAPER_GAINS
from kobuki_mrac.core.rls import PAPER_RLS, RlsGains
from kobuki_mrac.core.scenarios import get_scenario
from kobuki_mrac.core.sim import SimConfig

DT = 0.02
N_WINDOW = 100
_FIELDS = {f.name for f in fields(SupervisorParams)}


def _params(**kw):
    """
    Supervisor parameters starting in the adaptive state (no warm-up) unless given.

    The state-machine tests drive it with synthetic prediction errors: they let the prediction
    error trigger (``prediction_triggers``; by default it only gates engaging and recovering).
    """
    if 'warmup' in _FIELDS:
        kw.setdefault('warmup', 0.0)
    kw.setdefault('prediction_triggers', True)
    return SupervisorParams(**kw)


def test_prediction_error_alone_does_not_fall_back_by_default():
    """
    Check that a prediction error under ``prediction_fallback`` is reported only (by default).

    0.29 m/s and 0.99 rad/s: above ``prediction_error_max`` (0.15, 0.35), under the fallback
    threshold (0.3, 1.0).
    """
    sup, comp = AdaptationSupervisor(SupervisorParams(warmup=0.0), DT), _FakeComp()
    _feed(sup, comp, 0, 300, err=lambda k: (0.29, 0.99))
    assert sup.state == 'adaptive' and sup.reasons == ('prediction_v', 'prediction_w')
    assert not [c for c in comp.calls if c[0] == 'fall_back']


@pytest.mark.parametrize('err, reason', [((0.31, 0.0), 'misprediction_v'),
                                         ((0.0, 1.01), 'misprediction_w')])
def test_a_misprediction_falls_back_by_default(err, reason):
    """
    Check ``prediction_fallback`` (0.3 m/s, 1.0 rad/s) with the default ``prediction_triggers``.

    A constant error just above it falls back to the fixed law at the first full window
    (1.98 s), the reasons naming it next to the reported prediction error; the wheel
    Monte-Carlo's run 31 needs it (0.78 rad/s median, 1.98 at most, while its command chattered
    under the variation threshold).
    """
    sup, comp = AdaptationSupervisor(SupervisorParams(warmup=0.0), DT), _FakeComp()
    t, st = _first_change(_feed(sup, comp, 0, 300, err=lambda k: err))
    assert t == pytest.approx(1.98) and st.state == 'fixed'
    assert st.reasons == ((reason.replace('mis', ''), reason))


class _FakeRls:

    def __init__(self):
        self.prediction_error = (0.0, 0.0)
        self.at_bounds = ((False, False, False), (False, False, False))
        self.theta_tuple = (1.0,) * 6
        self.resets = []

    def reset(self, theta=None):
        self.resets.append(theta)


class _FakeComp:
    """What the supervisor touches of an MracCompensator; records the calls."""

    def __init__(self, mode='mrac'):
        self.mode = mode
        self.theta0 = theta_set('kobuki_nominal')
        self.rls = _FakeRls()
        self.calls = []

    def fall_back(self, theta=None, pass_through=False):
        self.calls.append(('fall_back', None if theta is None else tuple(theta),
                           pass_through))

    def resume_adaptation(self, theta=None):
        self.calls.append(('resume', None if theta is None else tuple(theta)))


def _out(v=0.0, w=0.0, saturated=False):
    return CompensatorOutput(v, w, 0.0, 0.0, (), (), saturated, False, (math.nan, math.nan))


def _feed(sup, comp, k0, k1, cmd=None, uc=None, sat=None, err=None, bounds=None, theta=None):
    """Step the supervisor for k in [k0, k1) at t = k dt; return [(t, status)]."""
    log = []
    for k in range(k0, k1):
        t = k * DT
        comp.rls.prediction_error = err(k) if err else (0.0, 0.0)
        comp.rls.at_bounds = bounds(k) if bounds else ((False,) * 3, (False,) * 3)
        if theta:
            comp.rls.theta_tuple = theta(k)
        v, w = cmd(k) if cmd else (0.0, 0.0)
        st = sup.update(t, uc(k) if uc else (0.0, 0.0), _out(v, w, sat(k) if sat else False),
                        comp)
        log.append((t, st))
    return log


def _first_change(log):
    ch = [(t, st) for t, st in log if st.changed]
    return ch[0] if ch else (None, None)


def _square(amp, channel=0):
    def cmd(k):
        x = amp if k % 2 else -amp
        return (x, 0.0) if channel == 0 else (0.0, x)
    return cmd


# --- parameters --------------------------------------------------------------------------------

@pytest.mark.parametrize('kw, match', [
    ({'window': 0.0}, 'window must be a number > 0'),
    ({'recover_time': -1.0}, 'recover_time must be a number > 0'),
    ({'chatter_ratio': 1.0}, 'chatter_ratio must be > 1'),
    ({'saturation_max': 1.5}, 'saturation_max is a fraction'),
    ({'bound_fraction_max': 2.0}, 'bound_fraction_max is a fraction'),
    ({'tv_floor': (0.1,)}, 'tv_floor needs two numbers'),
    ({'prediction_error_max': (0.1, -1.0)}, 'prediction_error_max needs two numbers > 0'),
    ({'prediction_error_max': 'ab'}, 'prediction_error_max needs two numbers'),
    ({'prediction_fallback': (0.3, 0.0)}, 'prediction_fallback needs two numbers > 0'),
    ({'max_relapses': -1}, 'max_relapses must be an integer >= 0'),
    ({'max_relapses': 1.5}, 'max_relapses must be an integer >= 0'),
    ({'recover_time': 10.0, 'recover_time_max': 5.0}, 'recover_time_max must be >= recover'),
    ({'enabled': 'yes'}, 'enabled must be a bool'),
    ({'window': math.nan}, 'window must be a number > 0'),
])
def test_params_validation(kw, match):
    """Check that each bad supervisor parameter raises ValueError naming it."""
    with pytest.raises(ValueError, match=match):
        SupervisorParams(**kw)


def test_supervisor_dt_validation():
    """Check that a non-positive or non-finite control period is refused."""
    for dt in (0.0, -0.02, math.inf):
        with pytest.raises(ValueError, match='dt must be > 0'):
            AdaptationSupervisor(None, dt)


# --- the state machine on synthetic evidence ---------------------------------------------------

@pytest.mark.parametrize('channel, amp_lo, amp_hi', [(0, 0.039, 0.041), (1, 0.195, 0.205)])
def test_chatter_triggers_at_the_threshold_not_below(channel, amp_lo, amp_hi):
    """
    Check chatter evidence against the ratio 40 and the u_c floor (0.1 m/s^2, 0.5 rad/s^2).

    A command alternating +-A every step with u_c constant has a total variation of 2 A per
    step: 100 A per second over the floor 0.1 (v) gives a ratio of 1000 A, so 40 at A = 0.04;
    on w (floor 0.5) 200 A, 40 at A = 0.2. At 2.5 % above (0.041, 0.205) it falls back to the
    fixed law at the first full window (t = 1.98 s, reason chatter_v / chatter_w); 2.5 %
    below it never does in 10 s (measured ratio 39.0).
    """
    name = ('chatter_v', 'chatter_w')[channel]
    sup, comp = AdaptationSupervisor(_params(), DT), _FakeComp()
    log = _feed(sup, comp, 0, 500, cmd=_square(amp_lo, channel))
    assert not any(st.changed for _, st in log) and comp.calls == []
    assert sup.measures()['tv_ratio'][channel] == pytest.approx(39.0, rel=1e-6)
    sup, comp = AdaptationSupervisor(_params(), DT), _FakeComp()
    t, st = _first_change(_feed(sup, comp, 0, 500, cmd=_square(amp_hi, channel)))
    assert t == pytest.approx(1.98) and st.state == 'fixed' and name in st.reasons
    assert comp.calls[0][0] == 'fall_back' and comp.calls[0][2] is False


def test_chatter_ratio_is_taken_against_the_kinematic_command():
    """
    Check that a command varying like u_c is not chatter (ratio = command TV / u_c TV).

    Command alternating +-0.5 m/s while u_c alternates +-0.05 m/s: ratio 10 (< 40), no
    fallback in 10 s; the same command against a constant u_c is 500 and falls back.
    """
    sup, comp = AdaptationSupervisor(_params(), DT), _FakeComp()
    uc = _square(0.05)
    log = _feed(sup, comp, 0, 500, cmd=_square(0.5), uc=uc)
    assert not any(st.changed for _, st in log)
    assert sup.measures()['tv_ratio'][0] == pytest.approx(10.0, rel=1e-6)
    sup, comp = AdaptationSupervisor(_params(), DT), _FakeComp()
    assert _first_change(_feed(sup, comp, 0, 500, cmd=_square(0.5)))[0] is not None


@pytest.mark.parametrize('per_10, triggers', [(7, False), (8, True)])
def test_saturation_triggers_above_its_fraction(per_10, triggers):
    """
    Check the saturation evidence: 80 % of the window saturated falls back, 70 % does not.

    The threshold is 0.75 (default); saturated on per_10 steps of every 10.
    """
    sup, comp = AdaptationSupervisor(_params(), DT), _FakeComp()
    t, st = _first_change(_feed(sup, comp, 0, 500, sat=lambda k: k % 10 < per_10))
    if triggers:
        assert t == pytest.approx(1.98) and st.reasons == ('saturation',)
        assert st.state == 'fixed'
    else:
        assert t is None and comp.calls == []
        assert sup.measures()['saturation'] == pytest.approx(0.7)


@pytest.mark.parametrize('err, reason', [((0.16, 0.0), 'prediction_v'),
                                         ((0.0, 0.36), 'prediction_w'), ((0.14, 0.34), None)])
def test_prediction_error_triggers_above_its_rms(err, reason):
    """
    Check the prediction error evidence at the default RMS limits 0.15 m/s and 0.35 rad/s.

    A constant error of 0.16 m/s (or 0.36 rad/s) falls back at the first full window; 0.14
    and 0.34 together do not in 10 s.
    """
    sup, comp = AdaptationSupervisor(_params(), DT), _FakeComp()
    t, st = _first_change(_feed(sup, comp, 0, 500, err=lambda k: err))
    if reason is None:
        assert t is None and comp.calls == []
    else:
        assert t == pytest.approx(1.98) and st.reasons == (reason,)


def test_bounds_alone_do_not_fall_back():
    """
    Check that estimates held on their bounds are reported but never cause a fallback.

    Time constant and DC gain on their bounds on every step for 20 s: evidence 'bounds' from
    the first full window on, state adaptive, no call on the compensator. A coupling on its
    bound is not counted at all (fraction 0).
    """
    sup, comp = AdaptationSupervisor(_params(), DT), _FakeComp()
    log = _feed(sup, comp, 0, 1000, bounds=lambda k: ((True, True, False), (True, False, False)))
    assert all(st.state == 'adaptive' and not st.changed for _, st in log)
    assert log[-1][1].reasons == ('bounds',) and comp.calls == []
    sup, comp = AdaptationSupervisor(_params(), DT), _FakeComp()
    _feed(sup, comp, 0, 200, bounds=lambda k: ((False, False, True), (False, False, True)))
    assert sup.measures()['bounds'] == 0.0 and sup.evidence() == ()


def _trigger_at(sup, comp, k0, k_err, theta=None):
    """Clear until k_err, then a 1 m/s prediction error until the fallback; return its k."""
    _feed(sup, comp, k0, k_err, theta=theta)
    for k in range(k_err, k_err + 200):
        (t, st), = _feed(sup, comp, k, k + 1, err=lambda _: (1.0, 0.0), theta=theta)
        if st.changed:
            return k
    raise AssertionError('no fallback')


def _recover_k(sup, comp, k0, k1, theta=None):
    for k in range(k0, k1):
        (t, st), = _feed(sup, comp, k, k + 1, theta=theta)
        if st.changed:
            return k, st
    return None, None


def test_recovery_after_recover_time_of_clear_evidence():
    """
    Check the return to the adaptive law after recover_time (5 s) of clear evidence.

    A 1 m/s prediction error from 5.0 s falls back at 5.04 s (the window RMS passes 0.15
    m/s at the third sample); clear data from 5.06 s on: resume_adaptation at 5.06 + 5.0 s
    (one sample of tolerance), with the last good estimate, state adaptive.
    """
    sup, comp = AdaptationSupervisor(_params(), DT), _FakeComp()
    k_fb = _trigger_at(sup, comp, 0, 250)
    assert k_fb * DT == pytest.approx(5.04)
    assert sup.state == 'fixed'
    k_rec, st = _recover_k(sup, comp, k_fb + 1, k_fb + 1000)
    assert k_rec is not None and st.state == 'adaptive'
    assert (k_rec - (k_fb + 1)) * DT == pytest.approx(5.0, abs=DT + 1e-9)
    assert comp.calls[-1][0] == 'resume' and comp.calls[-1][1] is not None


def test_chatter_in_the_fixed_law_goes_to_pass_through_and_stays_there_later():
    """
    Check the second level: chatter for a window in the fixed law goes to the pass-through.

    Falls back to fixed on a prediction error at 5.04 s; the command then chatters (+-0.1
    m/s, ratio 100): fall_back(pass_through=True) one window later. After the recovery, the
    next fallback goes straight to the pass-through (the fixed law failed on this plant).
    """
    sup, comp = AdaptationSupervisor(_params(), DT), _FakeComp()
    k_fb = _trigger_at(sup, comp, 0, 250)
    log = _feed(sup, comp, k_fb + 1, k_fb + 300, cmd=_square(0.1))
    t, st = _first_change(log)
    assert st.state == 'pass_through' and 'chatter_v' in st.reasons
    assert (t - k_fb * DT) == pytest.approx(N_WINDOW * DT, abs=2 * DT)
    assert comp.calls[-1] == ('fall_back', None, True)
    k_end = int(round(t / DT)) + 1
    k_rec, st = _recover_k(sup, comp, k_end, k_end + 1000)
    assert st.state == 'adaptive'
    # a failure long after the recovery (no relapse): straight to the pass-through
    k2 = _trigger_at(sup, comp, k_rec + 1, k_rec + 1 + 800)
    assert sup.state == 'pass_through' and comp.calls[-1][2] is True
    assert k2 > k_rec


def test_relapse_doubles_the_recovery_time():
    """
    Check that a failure within relapse_window (10 s) of a recovery doubles recover_time.

    With max_relapses = 2 (so no latch yet): first recovery after 5 s of clear evidence, the
    relapse 1 s after it, then the next recovery takes 10 s (one sample of tolerance).
    """
    sup, comp = AdaptationSupervisor(_params(max_relapses=2), DT), _FakeComp()
    k_fb = _trigger_at(sup, comp, 0, 250)
    k_rec, _ = _recover_k(sup, comp, k_fb + 1, k_fb + 1000)
    assert (k_rec - k_fb - 1) * DT == pytest.approx(5.0, abs=DT + 1e-9)
    k_fb2 = _trigger_at(sup, comp, k_rec + 1, k_rec + 50)
    assert (k_fb2 - k_rec) * DT < 10.0
    k_rec2, st = _recover_k(sup, comp, k_fb2 + 1, k_fb2 + 2000)
    assert k_rec2 is not None and st.state == 'adaptive'
    assert (k_rec2 - k_fb2 - 1) * DT == pytest.approx(10.0, abs=DT + 1e-9)


def test_latch_after_max_relapses():
    """
    Check the latch: after max_relapses (default 1) relapses in a row the fallback stays.

    The module doc and SupervisorParams.max_relapses ("Relapses in a row after which the
    fallback stays (latched)"): with max_relapses = 1, the first relapse (a failure 1 s after
    a recovery) must latch: no recovery in the following 60 s of clear evidence (more than
    the 10 s doubled recovery time and the 60 s cap), until reset().
    """
    sup, comp = AdaptationSupervisor(_params(), DT), _FakeComp()
    k_fb = _trigger_at(sup, comp, 0, 250)
    k_rec, _ = _recover_k(sup, comp, k_fb + 1, k_fb + 1000)
    k_fb2 = _trigger_at(sup, comp, k_rec + 1, k_rec + 50)
    assert sup.n_fallbacks == 2
    k_rec2, _ = _recover_k(sup, comp, k_fb2 + 1, k_fb2 + 3000)
    assert k_rec2 is None, f'recovered {(k_rec2 - k_fb2) * DT:.2f} s after the first relapse'
    assert sup.latched and sup.state != 'adaptive'
    sup.reset()
    assert not sup.latched and sup.n_fallbacks == 0


def test_latch_with_max_relapses_zero_is_at_the_first_relapse():
    """
    Check max_relapses = 0: the first relapse latches (no second recovery in 60 s).

    The first fallback is not a relapse: the recovery after it happens (5 s).
    """
    sup, comp = AdaptationSupervisor(_params(max_relapses=0), DT), _FakeComp()
    k_fb = _trigger_at(sup, comp, 0, 250)
    k_rec, _ = _recover_k(sup, comp, k_fb + 1, k_fb + 1000)
    assert k_rec is not None
    k_fb2 = _trigger_at(sup, comp, k_rec + 1, k_rec + 50)
    assert _recover_k(sup, comp, k_fb2 + 1, k_fb2 + 3000)[0] is None
    assert sup.latched


def test_last_good_estimate_is_one_window_before_the_trigger():
    """
    Check the estimate the fixed law gets: the newest recorded at least a window earlier.

    The fake estimate encodes the time (theta1 = 1 + t); estimates are recorded every 0.5 s
    (t = 0.48, 0.98, ...). The error starts at 5.0 s and triggers at 5.04 s: the newest
    record at or before 5.04 - 2 s is the one at 2.98 s, so fall_back gets theta1 = 3.98
    (not the 4.98 one recorded while the evidence was building). On the recovery the
    estimator restarts from the last good estimate then (newest record a window before).
    """
    def theta(k):
        return (1.0 + k * DT, 1.0, 0.0, 1.0, 0.0, 1.0)
    sup, comp = AdaptationSupervisor(_params(), DT), _FakeComp()
    _trigger_at(sup, comp, 0, 250, theta=theta)
    name, th, pt = comp.calls[-1]
    assert name == 'fall_back' and pt is False
    assert th[0] == pytest.approx(1.0 + 2.98)


def test_recovery_restarts_from_an_estimate_recorded_before_the_evidence():
    """
    Check the estimate the estimator restarts from on recovery (module doc: the last good).

    The fake estimate encodes the time (theta1 = 1 + t). Every command saturated from 5.0 s
    on: the saturated fraction passes 0.75 at 6.50 s (fallback), while estimates were still
    recorded at 5.48, 5.98 and 6.48 s, during the failure (on the wheel plant: during a
    stall, with the time constants wound up to their 5 s bound). fall_back gets the newest
    one at least a window before the trigger, 4.48 s (theta1 = 5.48: before the failure
    began). On the recovery (clear evidence from 6.52 s, resume 5 s later) resume_adaptation
    must get an estimate recorded before the failure began (theta1 <= 6.0), the same as the
    fixed law's; measured: theta1 = 7.48, the one recorded at 6.48 s inside the failure (the
    newest one a window before the recovery, not before the failure).
    """
    def theta(k):
        return (1.0 + k * DT, 1.0, 0.0, 1.0, 0.0, 1.0)
    sup, comp = AdaptationSupervisor(_params(), DT), _FakeComp()
    _feed(sup, comp, 0, 250, theta=theta)
    log = _feed(sup, comp, 250, 400, sat=lambda k: True, theta=theta)
    t_fb, st = _first_change(log)
    assert t_fb == pytest.approx(6.50) and st.state == 'fixed'
    fb_theta = comp.calls[-1][1]
    assert fb_theta[0] == pytest.approx(1.0 + 4.48)
    k_fb = int(round(t_fb / DT))
    # clear from the step after the fallback (the samples after it up to k = 399 were fed
    # saturated, but the window restarted at the fallback: refeed from there)
    sup, comp = AdaptationSupervisor(_params(), DT), _FakeComp()
    _feed(sup, comp, 0, 250, theta=theta)
    _feed(sup, comp, 250, k_fb + 1, sat=lambda k: True, theta=theta)
    assert sup.state == 'fixed'
    k_rec, st = _recover_k(sup, comp, k_fb + 1, k_fb + 1000, theta=theta)
    assert st.state == 'adaptive'
    name, th = comp.calls[-1]
    assert name == 'resume'
    assert th[0] <= 1.0 + 5.0, f'restarted from the estimate of t = {th[0] - 1.0:.2f} s'
    assert th == comp.calls[0][1]


def test_no_good_estimate_falls_back_on_the_initial_one():
    """Check a failure in the first window: fall_back gets comp.theta0 (nothing recorded)."""
    sup, comp = AdaptationSupervisor(_params(), DT), _FakeComp()
    _feed(sup, comp, 0, 200, err=lambda k: (1.0, 0.0), theta=lambda k: (9.0,) * 6)
    name, th, _ = comp.calls[0]
    assert name == 'fall_back'
    np.testing.assert_allclose(th, comp.theta0.as_array())


def test_disabled_or_not_adaptive_is_ignored():
    """Check that enabled=False, or a compensator not in 'mrac' mode, is never acted on."""
    for params, mode in ((_params(enabled=False), 'mrac'), (_params(), 'fixed'),
                         (_params(), 'kinematic')):
        sup, comp = AdaptationSupervisor(params, DT), _FakeComp(mode)
        log = _feed(sup, comp, 0, 300, err=lambda k: (1.0, 1.0), cmd=_square(0.5))
        assert comp.calls == [] and not any(st.changed for _, st in log)
        assert sup.n_fallbacks == 0


@pytest.mark.skipif('warmup' not in _FIELDS, reason='no warm-up in this supervisor')
def test_warmup_passes_through_until_the_evidence_is_clear():
    """
    Check the warm-up (default 2 s): pass-through from the first step, adaptive after it.

    fall_back(pass_through=True) at the first step; a 1 m/s prediction error for the first
    4 s keeps it there; from then on clear data: the window must be full and clear (its RMS
    drops below 0.15 m/s at 5.94 s, when two errored samples are left in it) and then stay
    clear for 2 s: resume_adaptation at 7.94 s (measured; asserted within one sample), state
    'adaptive'.
    """
    sup, comp = AdaptationSupervisor(SupervisorParams(), DT), _FakeComp()
    _feed(sup, comp, 0, 1, err=lambda k: (1.0, 0.0))
    assert comp.calls == [('fall_back', None, True)] and sup.state == 'warmup'
    _feed(sup, comp, 1, 200, err=lambda k: (1.0, 0.0))
    assert sup.state == 'warmup'
    t, st = _first_change(_feed(sup, comp, 200, 600))
    assert st.state == 'adaptive' and comp.calls[-1] == ('resume', None)
    assert t == pytest.approx(7.94, abs=DT + 1e-9)


def test_prepare_enters_the_warm_up_before_the_first_step_and_once():
    sup, comp = AdaptationSupervisor(SupervisorParams(), DT), _FakeComp()
    sup.prepare(comp)
    assert comp.calls == [('fall_back', None, True)]
    sup.prepare(comp)
    _feed(sup, comp, 0, 5)
    assert comp.calls == [('fall_back', None, True)]  # the update does not repeat it
    sup.reset()
    sup.prepare(comp)
    assert comp.calls[-1] == ('fall_back', None, True) and len(comp.calls) == 2


def test_warm_up_commands_are_u_c_from_the_first_period_on():
    # kobuki-square from rest with the scenario's prior (30 % off on theta1): the first command
    # was the adaptive law's, 0.7 m/s (the limit) for u_c 0.3 m/s, before the pass-through
    # began at the second period
    tr = simulate_supervised(get_scenario('kobuki-square'), SimConfig(duration=3.0))
    assert tr['v_c'][0] == pytest.approx(0.3)
    assert np.array_equal(tr['v_cmd'], tr['v_c']) and np.array_equal(tr['w_cmd'], tr['w_c'])


# --- closed loop on the wheel plant --------------------------------------------------------

_FAILURES = {
    'paper': {'mrac_gains': PAPER_GAINS, 'rls_gains': PAPER_RLS},
    'wrong_delay': {'rls_gains': RlsGains(delay_steps=3, delay_max=0)},
}


@functools.lru_cache(maxsize=None)
def _run(kind, supervised=True, duration=None):
    cfg = SimConfig(controller='kinematic', duration=duration) if kind == 'kinematic' else \
        SimConfig(duration=duration, **_FAILURES.get(kind, {}))
    params = None if supervised else SupervisorParams(enabled=False)
    return simulate_supervised(get_scenario('kobuki-eight'), cfg, params)


def _rms_odom(tr, t0=20.0, t1=60.0):
    t = tr['t']
    m = (t >= t0 - 1e-9) & (t <= t1 + 1e-9)
    e = np.hypot(tr['x_ref'] - tr['x_odom'], tr['y_ref'] - tr['y_odom'])[m]
    return float(np.sqrt(np.mean(e ** 2)))


def _commands_ok(tr):
    lim = KobukiLimits()
    return np.all(np.isfinite(tr.data)) and all(
        lim.within(v, w) for v, w in zip(tr['v_cmd'], tr['w_cmd']))


def test_healthy_default_run_never_falls_back():
    """
    Check 30 s of kobuki-eight with the robot defaults: no fallback, tracking intact.

    n_fallbacks 0 and no fallback state among the events (the only change is the end of the
    warm-up, measured at 3.98 s); odometry RMS on [20, 30] s measured 7.09 mm (7.15 before the
    warm-up held from the first command, 6.50 before the law took unit DC gain, whose cost on
    the figure eight this is), asserted < 11 mm; the evidence stayed far from its thresholds
    (measured on this run: variation ratio <= 10.3 of 40, prediction RMS <= 0.048 m/s and
    0.070 rad/s, saturation 2 %).
    """
    tr = _run('healthy', duration=30.0)
    meta = tr.meta['supervisor']
    assert meta['n_fallbacks'] == 0
    assert all(state in ('adaptive', 'warmup') for _, state, _ in meta['events'])
    assert _rms_odom(tr, 20.0, 30.0) < 0.011
    assert _commands_ok(tr)


@pytest.mark.parametrize('kind', ['paper', 'wrong_delay'])
def test_supervisor_catches_purpose_built_failures(kind):
    """
    Check the paper's gains (PAPER_GAINS, PAPER_RLS) and a wrong fixed delay (3, no search).

    Measured (60 s kobuki-eight, wheel plant): the first fallback to 'fixed' 0.50 s (paper) and
    1.06 s (delay) after the adaptive law engages at the end of the warm-up (3.98 s), asserted
    within one window (2 s); then 'pass_through' (the fixed law chattered too) 2 s later, and
    every later fallback straight to 'pass_through'; 3 fallbacks, the last one at 22.9 s and
    24.5 s, after which no recovery in the remaining 35 s (latched). Odometry RMS on [20, 60] s:
    supervised 22.4 mm and 23.0 mm, kinematic-only 23.3 mm, unsupervised 139 mm and 38.4 mm.
    Asserted: supervised <= 1.15 x kinematic-only (measured 0.96, 0.98) and <= 0.3 x (paper,
    measured 0.16) or 0.8 x (delay, measured 0.60) the unsupervised one. Every command finite
    and inside KobukiLimits, supervised or not.
    """
    sup, uns, kin = _run(kind), _run(kind, supervised=False), _run('kinematic')
    events = sup.meta['supervisor']['events']
    fallbacks = [(t, s) for t, s, _ in events if s in ('fixed', 'pass_through')]
    engaged = [t for t, s, _ in events if s == 'adaptive']
    assert engaged and fallbacks
    assert 0.0 < fallbacks[0][0] - engaged[0] <= 2.0
    assert fallbacks[0][1] == 'fixed' and fallbacks[1][1] == 'pass_through'
    assert all(s == 'pass_through' for _, s in fallbacks[1:])
    assert events[-1][1] == 'pass_through' and events[-1][0] < 60.0 - 20.0
    assert 2 <= sup.meta['supervisor']['n_fallbacks'] <= 3
    r_sup, r_uns, r_kin = _rms_odom(sup), _rms_odom(uns), _rms_odom(kin)
    assert r_sup <= 1.15 * r_kin
    assert r_sup <= (0.3 if kind == 'paper' else 0.8) * r_uns
    assert _commands_ok(sup) and _commands_ok(uns)
