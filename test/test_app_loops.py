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
The controller nodes' decisions without rclpy: the compensator's and the controller's loops.

The same scenarios as the rclpy hardening tests (stale inputs, suspect data, pairing by stamp,
drop-in requests, a stale reference), driven by plain values and a clock of our own.
"""

import math

import pytest

from kobuki_mrac.app.compensator_loop import (Command, CompensatorLoop, MracConfig, Telemetry,
                                              ZeroTimer)
from kobuki_mrac.app.guard import GuardConfig, OdomFields
from kobuki_mrac.app.kinematic_loop import KinematicCommand, KinematicConfig, KinematicLoop
from kobuki_mrac.app.supervisor import SupervisorParams
from kobuki_mrac.app.telemetry import Counters, Log, OK, WARN
from kobuki_mrac.app.velocity_request import RequestHolder, RequestPolicy
from kobuki_mrac.core.dfl import DflGains
from kobuki_mrac.core.kinematic import KinematicGains
from kobuki_mrac.core.model import KobukiLimits, Theta, theta_set
from kobuki_mrac.core.mrac import MracGains
from kobuki_mrac.core.rls import RlsGains
from kobuki_mrac.core.trajectory import Line

from _lockstep import zeros_per_step  # noqa: I100

PERIOD = 20_000_000  # ns


def odom(stamp, x=0.0, y=0.0, yaw=0.0, v=0.0, w=0.0, frame='odom', child='base_footprint'):
    q = (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
    return OdomFields(True, stamp, frame, child, x, y, yaw, v, w, q)


def mrac_config(**kw):
    cfg = MracConfig('mrac', theta_set('kobuki_nominal'), MracGains(), RlsGains(),
                     KobukiLimits(), 0.02, 0.3, GuardConfig(), 2.0, SupervisorParams())
    return cfg._replace(**kw)


def commands(items):
    return [(c.v, c.w) for c in items if isinstance(c, Command)]


class _Comp:
    """A compensator loop, fed step by step, its watchdog and zero timer on our clock."""

    def __init__(self, requests=None, **kw):
        self.loop = CompensatorLoop(mrac_config(**kw), Counters(), requests)
        self.timer = False
        self.cmds = []  # (k, v, w)
        self.models = {}
        self.logs = []

    def take(self, k, items):
        for it in items:
            if isinstance(it, Command):
                self.cmds.append((k, it.v, it.w))
            elif isinstance(it, Telemetry):
                self.models[it.stamp_ns] = (it.out.v_m, it.out.w_m)
            elif isinstance(it, ZeroTimer):
                self.timer = it.run
            elif isinstance(it, Log):
                self.logs.append(it)

    def step(self, k, v=0.2, w=0.1, send_odom=True, send_uc=True):
        s = k * PERIOD
        lp = self.loop
        # the timers due at this time: watchdog every input_timeout / 4, zeros every period
        running = self.timer
        if k % int(round(lp.config.input_timeout / 4 / 0.02)) == 0:
            self.take(k, lp.watchdog(s))  # a trip sends the first zero itself
        if running and self.timer:
            self.take(k, lp.zero_tick(s))
        if send_odom:
            self.take(k, lp.odometry(odom(s, v=v, w=w), s))
        if send_uc:
            self.take(k, lp.command(True, s, 'base_footprint', 0.25, 0.1, s))

    def zeros(self, k0, k1):
        return zeros_per_step(self.cmds, k0, k1)


def test_compensator_loop_publish_hook_gives_the_same_commands_and_items():
    # the node publishes each command the moment it is decided (publish=...): the same commands
    # in the same order, the other items and the state as when they are returned
    sent = []
    loops = [CompensatorLoop(mrac_config(), Counters()),
             CompensatorLoop(mrac_config(), Counters(), publish=sent.append)]
    got = [[], []]
    for k in range(1, 400):
        s = k * PERIOD
        gap = 150 <= k < 190  # odometry stale: watchdog, zeros, resume
        bad = k in (60, 61, 250)  # a broken u_c: zero and a suspect hold
        for lp, out in zip(loops, got):
            if k % 4 == 0:
                out.append(lp.watchdog(s))
            if lp.stale_since is not None:
                out.append(lp.zero_tick(s))
            if not gap:
                out.append(lp.odometry(odom(s, v=0.2 + 0.001 * (k % 7), w=0.1), s))
            out.append(lp.command(True, s, 'base_footprint', math.inf if bad else 0.25,
                                  0.1 + 0.01 * math.sin(k / 9), s))
    plain, hooked = loops
    returned = [c for items in got[0] for c in items if isinstance(c, Command)]
    assert len(returned) > 380 and returned == sent
    assert sum((c.v, c.w) == (0.0, 0.0) for c in sent) > 40  # watchdog and broken-u_c zeros
    assert sum(isinstance(x, Telemetry) for items in got[1] for x in items) > 300
    assert not any(isinstance(c, Command) for items in got[1] for c in items)
    assert [[x for x in items if not isinstance(x, Command)] for items in got[0]] == got[1]
    assert dict(plain.counters) == dict(hooked.counters)
    assert list(plain.counters) == list(hooked.counters)  # the diagnostics' order too
    assert plain.last_output == hooked.last_output
    assert plain.compensator.rls.theta_tuple == hooked.compensator.rls.theta_tuple
    assert plain.supervisor.state == hooked.supervisor.state


def test_compensator_loop_first_command_in_warm_up_is_the_pass_through():
    # the supervisor's warm-up holds from the first command on: u_c as it is (it used to put
    # the compensator into the pass-through only after the first step, whose command was the
    # adaptive law's on the prior estimate: here 0.7 m/s (the limit) and 0.205 rad/s for u_c
    # 0.25 m/s, 0.1 rad/s with the base at 0.05 m/s); the same after a reset
    c = _Comp(theta0=Theta(0.325, 0.2, 0.0, 1.0, 0.0, 1.0))
    for k in range(1, 40):
        c.step(k, v=0.05, w=0.0)
    assert c.loop.supervisor.state == 'warmup'
    assert c.cmds and all((v, w) == (0.25, 0.1) for _, v, w in c.cmds)
    c.loop.reset()
    n = len(c.cmds)
    for k in range(40, 45):
        c.step(k, v=0.05, w=0.0)
    assert len(c.cmds) > n and all((v, w) == (0.25, 0.1) for _, v, w in c.cmds[n:])


def test_compensator_loop_diagnostics_name_the_inputs_that_never_came():
    """A compensator that never heard an input said OK, 'waiting for u_c' (odometry not named)."""
    h = _Comp()
    lp = h.loop
    level, message, _ = lp.diagnostics(0)
    assert (level, message) == (WARN, 'waiting for odom and u_c')
    h.step(1, send_uc=False)
    assert lp.diagnostics(PERIOD)[:2] == (WARN, 'waiting for u_c')
    # stale and rejecting: the summary says both (the rejection may be why it is stale)
    for k in range(2, 41):
        h.step(k)
    for k in range(41, 80):
        h.step(k, send_odom=False)
        h.take(k, lp.odometry(odom(k * PERIOD, frame='map'), k * PERIOD))
    level, message, _ = lp.diagnostics(80 * PERIOD)
    assert level == WARN and message.startswith('inputs stale'), message
    assert "odom wrong_frame (frame_id 'map', expected 'odom')" in message, message


@pytest.mark.parametrize('missing', ['u_c', 'odom'])
def test_compensator_loop_zero_at_the_control_rate_while_stale_then_resume(missing):
    h = _Comp()
    lp, c = h.loop, h.loop.counters
    timeout = lp.config.input_timeout
    for k in range(1, 41):
        h.step(k)
    assert not lp.compensator.frozen and not any((v, w) == (0, 0) for _, v, w in h.cmds)
    for k in range(41, 191):
        h.step(k, send_odom=missing != 'odom', send_uc=missing != 'u_c')
    zeros = h.zeros(41, 191)
    first = min(k for k, n in zeros.items() if n)
    delay = (first - 40) * 0.02
    assert timeout < delay <= timeout * 1.25 + 0.02 + 1e-9, delay
    assert all(zeros[k] >= 1 for k in range(first, 191)), zeros
    assert all((v, w) == (0.0, 0.0) for k, v, w in h.cmds if k >= first)
    assert lp.compensator.frozen and c['watchdog_trips'] == 1 and h.timer
    assert lp.stale_inputs(190 * PERIOD) == [missing]
    level, message, values = lp.diagnostics(190 * PERIOD)
    assert level == WARN and message.startswith('inputs stale') and values['watchdog'] == 'stale'
    # back: the model restarts from the measured velocity, the adaptation is released
    h.step(191, v=0.15, w=-0.05)
    assert h.models[191 * PERIOD] == (0.15, -0.05)
    assert not lp.compensator.frozen and not h.timer and lp.stale_since is None
    for k in range(192, 202):
        h.step(k, v=0.15, w=-0.05)
    assert not any((v, w) == (0.0, 0.0) for k, v, w in h.cmds if k >= 192)
    assert c['watchdog_trips'] == 1
    assert sum(1 for g in h.logs if g.key == 'stale') == 1
    assert any(g.text.startswith('inputs back') for g in h.logs)


def test_compensator_loop_pairs_by_stamp_whatever_the_arrival_order():
    a, b = _Comp(), _Comp()
    for k in range(1, 30):
        s = k * PERIOD
        v = 0.1 + 0.005 * k
        a.take(k, a.loop.odometry(odom(s, v=v), s))
        a.take(k, a.loop.command(True, s, 'base_footprint', 0.25, 0.1, s))
        # u_c first: it waits for its odometry
        out = b.loop.command(True, s, 'base_footprint', 0.25, 0.1, s)
        assert commands(out) == [] or k == 1
        b.take(k, out)
        b.take(k, b.loop.odometry(odom(s, v=v), s))
    assert a.cmds == b.cmds and a.models == b.models and len(a.cmds) == 29
    # an odometry that never comes: the next u_c answers the waiting one with the newest
    s = 30 * PERIOD
    b.take(30, b.loop.command(True, s, 'base_footprint', 0.25, 0.1, s))
    b.take(31, b.loop.command(True, s + PERIOD, 'base_footprint', 0.25, 0.1, s + PERIOD))
    assert s in b.models and b.loop.counters['odom_unmatched'] == 1


def test_compensator_loop_rejects_and_holds_on_suspect_data():
    h = _Comp(suspect_hold=1.0)
    lp, c = h.loop, h.loop.counters
    for k in range(1, 21):
        h.step(k)
    s = 21 * PERIOD
    h.step(21)
    # transport defects: rejected and counted, no hold
    lp.odometry(odom(s, v=0.2), s)
    lp.odometry(odom(s + 5_000_000_000, v=0.2), s)
    lp.odometry(odom(s + 1, v=0.2, frame='map'), s)
    assert commands(lp.command(True, s, 'base_footprint', 0.25, 0.0, s)) == []
    assert c['odom_rejected.duplicate'] == 1 and c['odom_rejected.future'] == 1
    assert c['odom_rejected.wrong_frame'] == 1 and c['command_rejected.duplicate'] == 1
    assert not lp.compensator.frozen
    # an implausible velocity: rejected, a hold of suspect_hold
    s = 22 * PERIOD
    h.step(22)
    out = lp.odometry(odom(s + 1, v=1e308), s)
    assert any(g.key == 'odom_rejectedout_of_range' for g in out)
    assert c['odom_rejected.out_of_range'] == 1 and lp.compensator.frozen
    assert lp.hold_active(s) and lp.diagnostics(s)[1].startswith('suspect inputs')
    k = 22
    while lp.compensator.frozen:
        k += 1
        h.step(k)
        assert not lp.last_output.adapting
    assert 1.0 <= (k - 22) * 0.02 <= 1.05
    # a non-finite u_c: an explicit zero, a hold, then a model restarted from the measured
    s = (k + 1) * PERIOD
    lp.odometry(odom(s, v=0.2), s)
    assert commands(lp.command(True, s, 'base_footprint', math.nan, 0.0, s)) == [(0.0, 0.0)]
    assert c['command_rejected.non_finite'] == 1 and lp.compensator.frozen
    h.step(k + 2, v=0.17, w=0.0)
    assert h.models[(k + 2) * PERIOD] == (0.17, 0.0)
    level, message, values = lp.diagnostics(s)
    assert level == WARN and values['odom_rejected'] >= 3


def test_compensator_loop_velocity_mode_holds_requests_and_zeros_when_stale():
    lim = KobukiLimits()
    h = _Comp(requests=RequestHolder(RequestPolicy(0.5, lim)))
    lp = h.loop
    assert lp.stale_inputs(0) == ['odom']  # no u_c watched in velocity mode
    assert commands(lp.odometry(odom(PERIOD), PERIOD)) == []  # no request ever: nothing
    lp.request(0.3, 0.0, PERIOD)
    out = lp.odometry(odom(2 * PERIOD, v=0.1), 2 * PERIOD)
    assert len(commands(out)) == 1 and commands(out)[0] != (0.0, 0.0)
    assert next(t for t in out if isinstance(t, Telemetry)).out.v_m == pytest.approx(
        0.1, abs=0.05)  # the model starts from the measured velocity
    late = 2 * PERIOD + 600_000_000
    assert commands(lp.odometry(odom(late, v=0.1), late)) == [(0.0, 0.0)]
    assert lp.counters['request_stale_zeros'] == 1
    out = lp.request(math.nan, 0.0, late)
    assert [g.key for g in out] == ['requestnon_finite']


def test_compensator_loop_reconfigure_reset_and_stop():
    h = _Comp()
    lp = h.loop
    for k in range(1, 11):
        h.step(k)
    sup = lp.supervisor
    lp.reconfigure(lp.config._replace(supervisor=SupervisorParams(warmup=0.5)), 10 * PERIOD)
    assert lp.supervisor is not sup
    lp.reconfigure(lp.config._replace(mode='fixed'), 10 * PERIOD)
    assert lp.compensator.mode == 'fixed'
    assert lp.reset() == (0.2, 0.1)
    assert commands(lp.stop_command(11 * PERIOD)) == [(0.0, 0.0)]
    level, message, values = lp.diagnostics(11 * PERIOD)
    assert values['mode'] == 'fixed' and values['commands'] == 11
    assert lp.diagnostics(11 * PERIOD)[2]['adapting_fraction'] == 0.0  # restarted


def test_compensator_loop_replaces_a_bad_command_by_zero():
    lp = CompensatorLoop(mrac_config(), Counters())
    lp._command(PERIOD, math.inf, 0.0)
    out = lp._take()
    assert commands(out) == [(0.0, 0.0)] and lp.counters['bad_command'] == 1
    assert out[0] == Log('error', 'command (inf, 0.0) non-finite or out of the limits: zero '
                         'sent', 'bad_command')


def kinematic_config(**kw):
    cfg = KinematicConfig('tangent', KinematicGains(), DflGains(), 'odom', KobukiLimits(),
                          0.02, 0.5, GuardConfig())
    return cfg._replace(**kw)


def test_kinematic_loop_pairs_odometry_with_the_reference_of_its_stamp():
    line = Line(speed=0.3)
    a = KinematicLoop(kinematic_config(), Counters())
    b = KinematicLoop(kinematic_config(), Counters())

    def ref(k):
        r = line.sample(k * 0.02)
        return odom(k * PERIOD, r.x, r.y, r.yaw, r.v, r.w, child='')

    def od(k):
        r = line.sample(k * 0.02)
        return odom(k * PERIOD, r.x, r.y, r.yaw, 0.3, 0.0)
    got_a, got_b = [], []
    for k in range(5):
        a.reference(ref(k), k * PERIOD)
    for k in range(60):
        got_a += a.reference(ref(k + 5), k * PERIOD) + a.odometry(od(k), k * PERIOD)
        # odometry first: it waits for a reference stamped after it
        out = b.odometry(od(k), k * PERIOD)
        assert not any(isinstance(x, KinematicCommand) for x in out)
        got_b += out + b.reference(ref(k), k * PERIOD) + b.reference(ref(k + 1), k * PERIOD)
    cmds_a = [x for x in got_a if isinstance(x, KinematicCommand)]
    cmds_b = [x for x in got_b if isinstance(x, KinematicCommand)]
    assert [c.stamp_ns for c in cmds_a] == [k * PERIOD for k in range(60)]
    assert [(c.v, c.w) for c in cmds_a] == [(c.v, c.w) for c in cmds_b]
    assert all(c.error is not None and c.frame == 'base_footprint' for c in cmds_a)
    assert a.diagnostics() == (OK, 'tracking', a.diagnostics()[2])


def test_kinematic_loop_stale_reference_gives_no_command_and_resumes():
    line = Line(speed=0.3)
    lp = KinematicLoop(kinematic_config(), Counters())
    for k in range(5):
        lp.reference(odom(k * PERIOD, *line.sample(k * 0.02)[1:4]), 0)
    got = []
    for k in range(100):
        r = line.sample(k * 0.02)
        got += lp.odometry(odom(k * PERIOD, r.x, r.y, r.yaw, 0.3), k * PERIOD)
    stamps = [x.stamp_ns for x in got if isinstance(x, KinematicCommand)]
    assert max(stamps) == 3 * PERIOD  # never extrapolated
    assert lp.counters['no_reference'] >= 1
    out = lp.watchdog(100 * PERIOD)
    assert [g.key for g in out] == ['inputs']
    level, message, _ = lp.diagnostics()
    assert level == WARN and 'reference stale' in message
    # rejections are reported once, with their count
    bad = odom(101 * PERIOD, math.nan)
    assert [g.key for g in lp.odometry(bad, 101 * PERIOD)] == ['odom_rejectednon_finite']
    assert 'rejected 1 odom non_finite' in lp.diagnostics()[1]
    assert 'rejected' not in lp.diagnostics()[1]


def test_the_rejection_summary_stays_short():
    """A storm of reasons with long frame ids: the diagnostics message stayed one line of 1590."""
    from kobuki_mrac.app import guard
    from kobuki_mrac.app.telemetry import Rejections
    rej = Rejections(Counters())
    for i, reason in enumerate((guard.WRONG_FRAME, guard.NON_FINITE, guard.BAD_STAMP,
                                guard.FUTURE, guard.DUPLICATE)):
        for _ in range(5 - i):
            rej.reject('odom', guard.Verdict(False, reason, 'x' * 500))
    text = rej.take_summary()
    assert text.startswith('rejected 5 odom wrong_frame (' + 'x' * 57 + '...)'), text
    assert text.endswith(', +2 more') and len(text) < 300, text
    assert rej.take_summary() is None
