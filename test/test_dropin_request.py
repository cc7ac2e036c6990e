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

"""ROS-free tests of the drop-in mode (kobuki_mrac.app.velocity_request)."""

import math

import numpy as np
import pytest

from kobuki_mrac.app.velocity_request import (ACCEPTED, CLIPPED, CONTROL, FAILED, IMPLAUSIBLE,
                                              NO_REQUEST, NON_FINITE, RequestHolder,
                                              RequestPolicy, STALE_REQUEST, VelocityLoop)
from kobuki_mrac.core.base import BaseEffects, KobukiBase
from kobuki_mrac.core.model import KobukiLimits, theta_set
from kobuki_mrac.core.mrac import MracCompensator

LIM = KobukiLimits()


def _loop(mode='mrac', timeout=0.5):
    comp = MracCompensator(theta_set('kobuki_nominal'), mode, limits=LIM)
    return VelocityLoop(comp, RequestHolder(RequestPolicy(timeout, LIM)))


def test_policy_validates_itself():
    for bad in (0.0, -1.0, math.nan, math.inf, 0.61, True):
        with pytest.raises(ValueError):
            RequestPolicy(timeout=bad)
    with pytest.raises(ValueError):
        RequestPolicy(max_request=0.0)
    # unlimited (the paper's runs): nothing is scaled, max_request still rejects nonsense
    h = RequestHolder(RequestPolicy(limits=KobukiLimits.unlimited()))
    assert h.offer(0.0, 5.0, 9.0).status == ACCEPTED
    assert h.offer(0.0, 11.0, 0.0).status == IMPLAUSIBLE
    with pytest.raises(ValueError):
        RequestPolicy(limits=(0.7, 3.0))


def test_holder_holds_the_last_request_until_its_timeout():
    h = RequestHolder(RequestPolicy(timeout=0.5))
    assert h.held(0.0) is None and not h.ever
    assert h.offer(1.0, 0.2, 0.5) == (ACCEPTED, 0.2, 0.5)
    assert h.held(1.0) == (0.2, 0.5)
    assert h.held(1.5) == (0.2, 0.5)  # exactly the timeout: still held
    assert h.held(1.5001) is None
    assert h.ever
    assert h.offer(1.6, -0.1, 0.0).status == ACCEPTED
    assert h.held(1.7) == (-0.1, 0.0)
    assert h.age(1.7) == pytest.approx(0.1)


def test_holder_clock_going_backwards_restarts_the_age():
    h = RequestHolder(RequestPolicy(timeout=0.5))
    h.offer(100.0, 0.2, 0.0)
    assert h.held(1.0) == (0.2, 0.0)  # a restarted simulation clock: fresh from now
    assert h.held(1.4) == (0.2, 0.0)
    assert h.held(1.6) is None


def test_requests_beyond_the_limits_are_scaled_keeping_the_curvature():
    h = RequestHolder()
    off = h.offer(0.0, 1.4, 1.0)
    assert off.status == CLIPPED
    assert off.v == pytest.approx(0.7) and off.w == pytest.approx(0.5)
    off = h.offer(0.0, 0.1, -2 * math.pi)
    assert off.status == CLIPPED
    assert off.w == pytest.approx(-math.pi) and off.v == pytest.approx(0.05)
    assert LIM.within(*h.held(0.0))
    assert h.counts[CLIPPED] == 2


@pytest.mark.parametrize('v, w, status', [(math.nan, 0.0, NON_FINITE), (0.1, math.inf, NON_FINITE),
                                          ('x', 0.0, NON_FINITE), (20.0, 0.0, IMPLAUSIBLE),
                                          (0.0, -1e9, IMPLAUSIBLE)])
def test_broken_requests_are_held_as_zero(v, w, status):
    h = RequestHolder()
    h.offer(0.0, 0.3, 0.3)
    assert h.offer(0.1, v, w) == (status, 0.0, 0.0)
    assert h.held(0.1) == (0.0, 0.0)
    assert h.counts[status] == 1


def test_loop_sends_nothing_but_zero_before_any_request_and_after_the_timeout():
    loop = _loop()
    s = loop.step(0.0, (0.0, 0.0), 0.0)
    assert (s.v, s.w, s.reason) == (0.0, 0.0, NO_REQUEST)
    loop.holder.offer(0.01, 0.3, 0.0)
    s = loop.step(0.02, (0.0, 0.0), 0.02)
    assert s.reason == CONTROL and s.v > 0.3  # the compensator pushes the lagging base
    assert s.u_c == (0.3, 0.0) and s.output is not None
    s = loop.step(0.54, (0.2, 0.0), 0.54)
    assert (s.v, s.w, s.reason) == (0.0, 0.0, STALE_REQUEST)
    assert loop.counts[STALE_REQUEST] == 1


def test_loop_resumes_from_the_measured_velocity_without_a_jump():
    loop = _loop()
    loop.holder.offer(0.0, 0.2, 0.0)
    loop.step(0.0, (0.0, 0.0), 0.0)
    loop.step(1.0, (0.0, 0.0), 1.0)  # stale
    loop.holder.offer(1.01, 0.2, 0.0)
    s = loop.step(1.02, (0.15, 0.0), 1.02)
    assert s.reason == CONTROL
    assert s.output.v_m == pytest.approx(0.15)  # the model restarted at the measured velocity


def test_loop_kinematic_mode_is_the_pass_through():
    loop = _loop('kinematic')
    loop.holder.offer(0.0, 0.25, -0.4)
    s = loop.step(0.02, (0.0, 0.0), 0.02)
    assert (s.v, s.w) == (0.25, -0.4)


def test_loop_compensator_failure_is_answered_with_zero():
    loop = _loop()
    loop.holder.offer(0.0, 0.2, 0.0)
    s = loop.step(0.0, (math.nan, 0.0), 0.0)  # the node's input checks prevent this
    assert (s.v, s.w, s.reason) == (0.0, 0.0, FAILED)
    s = loop.step(0.02, (0.0, 0.0), 0.02)
    assert s.reason == CONTROL


def _drive(rate, duration=12.0, silent_after=None, seed=0, phase=0.0037, mode='mrac'):
    """Drive a Kobuki from a source at ``rate`` (not synchronised with the 50 Hz odometry)."""
    rng = np.random.default_rng(seed)
    theta = theta_set('kobuki_nominal')
    base = KobukiBase(theta, LIM, BaseEffects.kobuki(), seed=seed)
    loop = _loop(mode)
    period = 1.0 / rate
    t_req = phase
    out = []
    target = (0.0, 0.0)
    for k in range(int(duration / 0.02) + 1):
        t = k * 0.02
        while t_req <= t and (silent_after is None or t_req < silent_after):
            if rng.random() < 0.05 * period * 20:
                target = (float(rng.uniform(0.0, 0.4)), float(rng.uniform(-1.0, 1.0)))
            loop.holder.offer(t_req, *target)
            t_req += period
        m = base.measure()
        s = loop.step(t, (m.v, m.w), t)
        assert math.isfinite(s.v) and math.isfinite(s.w) and LIM.within(s.v, s.w)
        base.command(t, s.v, s.w)
        out.append((t, m.v, m.w, s.v, s.w, s.reason) + (loop.holder.held(t) or (0.0, 0.0)))
        base.step(0.02)
    return out


def _errors(rows):
    t, v, w, v_req, w_req = (np.array([r[i] for r in rows]) for i in (0, 1, 2, 6, 7))
    m = t > 1.0
    steady = m & (np.abs(np.gradient(v_req)) < 1e-9) & (np.abs(np.gradient(w_req)) < 1e-9)
    rms = np.sqrt(np.mean((v[m][1:] - v_req[m][:-1]) ** 2))
    return (float(np.median(np.abs(v[steady] - v_req[steady]))),
            float(np.median(np.abs(w[steady] - w_req[steady]))), float(rms))


@pytest.mark.parametrize('rate', [5.0, 10.0, 20.0, 33.0, 50.0])
def test_any_request_rate_is_followed(rate):
    rows = _drive(rate)
    assert all(r[5] == CONTROL for r in rows if r[0] > 0.03)
    med_v, med_w, rms = _errors(rows)
    # measured at 5/10/20/33/50 Hz (seeded random steps, every Kobuki effect on): median
    # steady error v 1.5-1.9 mm/s (the encoder resolution is 4.3 mm/s), w 2.5-8.1 mrad/s;
    # bounds at 2x the worst
    assert med_v < 0.004
    assert med_w < 0.016
    # and better than the request sent straight to the base (measured ratios 0.66-0.76 on steps,
    # which the velocity limits cap)
    _, _, rms_pass = _errors(_drive(rate, mode='kinematic'))
    assert rms < 0.85 * rms_pass


def test_a_silent_source_stops_the_base_within_the_timeout():
    rows = _drive(20.0, duration=6.0, silent_after=3.0)
    last_req = max(0.0037 + k / 20.0 for k in range(200) if 0.0037 + k / 20.0 < 3.0)
    zeros = [r for r in rows if r[5] == STALE_REQUEST]
    assert zeros, 'no zero after the source went silent'
    first = zeros[0][0]
    assert last_req + 0.5 < first <= last_req + 0.5 + 0.02 + 1e-9
    assert all(r[3] == 0.0 and r[4] == 0.0 for r in rows if r[0] >= first)
    final = rows[-1]
    assert abs(final[1]) < 0.01 and abs(final[2]) < 0.01  # the base has stopped
