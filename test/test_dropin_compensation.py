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
What the compensator does differently behind a velocity source (the drop-in mode).

The request on the source's ramp (kobuki_mrac.core.request_ramp), no drive on a channel
requested at zero and the hand-off of the steady correction to the firmware's integral
(kobuki_mrac.core.mrac), the request holder's ramp (kobuki_mrac.app.velocity_request).
"""

import math

import pytest

from kobuki_mrac.app.velocity_request import RequestHolder, RequestPolicy, VelocityLoop
from kobuki_mrac.core.model import KobukiLimits, theta_set
from kobuki_mrac.core.mrac import MracCompensator, MracGains
from kobuki_mrac.core.request_ramp import on_ramp

LIM = KobukiLimits()
KOBUKI = theta_set('kobuki_nominal')


def _ramp(n, t0=0.0, period=0.05, v0=0.0, dv=0.02, w0=0.0, dw=0.1):
    return [(t0 + i * period, v0 + i * dv, w0 + i * dw) for i in range(n)]


def test_a_ramp_moves_on_between_requests_for_at_most_one_period():
    hist = _ramp(3)  # 0, 0.02, 0.04 m/s at 20 Hz; 0, 0.1, 0.2 rad/s
    assert on_ramp(hist, 0.10) == (0.04, 0.2)  # at the last request: itself
    v, w = on_ramp(hist, 0.12)
    assert v == pytest.approx(0.04 + 0.4 * 0.02) and w == pytest.approx(0.2 + 2.0 * 0.02)
    assert on_ramp(hist, 0.30) == pytest.approx((0.06, 0.3))  # one period at most
    assert on_ramp(hist, 0.05) == (0.04, 0.2)  # a clock before the last request: held
    assert on_ramp(hist[1:], 0.12) == (0.04, 0.2)  # two requests: no ramp yet


def test_a_step_the_end_of_a_ramp_and_a_repeated_request_are_held():
    step = [(0.0, 0.0, 0.0), (0.1, 0.0, 0.0), (0.2, 0.35, 1.0)]
    assert on_ramp(step, 0.25) == (0.35, 1.0)
    end = [(0.0, 0.26, 0.0), (0.05, 0.28, 0.0), (0.1, 0.29, 0.0)]  # a partial last increment
    assert on_ramp(end, 0.12) == (0.29, 0.0)
    same = [(0.0, 0.3, 0.5), (0.05, 0.3, 0.5), (0.1, 0.3, 0.5)]
    assert on_ramp(same, 0.12) == (0.3, 0.5)
    # one channel ramps, the other holds
    mixed = [(0.0, 0.1, 0.5), (0.05, 0.12, 0.5), (0.1, 0.14, 0.5)]
    v, w = on_ramp(mixed, 0.12)
    assert v == pytest.approx(0.148) and w == 0.5


def test_the_receive_time_jitter_is_tolerated_and_a_ramp_never_crosses_zero():
    jitter = [(0.0, 0.0, 0.0), (0.052, 0.02, 0.0), (0.1, 0.04, 0.0)]  # rates 0.385, 0.417
    assert on_ramp(jitter, 0.12)[0] == pytest.approx(0.04 + 0.02 / 0.048 * 0.02)
    assert on_ramp(jitter, 0.12, tolerance=0.01)[0] == 0.04
    down = [(0.0, 0.04, -0.2), (0.05, 0.02, -0.1), (0.1, 0.0, 0.0)]  # a stop: held at zero
    assert on_ramp(down, 0.14) == (0.0, 0.0)
    across = [(0.0, 0.05, 0.15), (0.05, 0.03, 0.05), (0.1, 0.01, -0.05)]
    v, w = on_ramp(across, 0.149)
    assert v == 0.0  # 0.01 - 0.4 * 0.049 < 0: not across zero
    assert w == pytest.approx(-0.05 - 2.0 * 0.049)  # already across: on the ramp


def test_the_holder_gives_the_ramp_inside_the_limits():
    h = RequestHolder(RequestPolicy(0.5, LIM))
    for t, v, w in _ramp(3, v0=0.66, w0=0.0, dw=0.0):
        h.offer(t, v, w)  # 0.66, 0.68, 0.70 m/s
    assert h.held(0.10) == (0.70, 0.0)
    v, w = h.held(0.13)
    assert v == pytest.approx(0.7) and LIM.within(v, w)  # 0.712 on the ramp, cut to 0.7
    h.offer(0.15, 0.5, 0.0)  # a step: held
    assert h.held(0.19) == (0.5, 0.0)
    h.offer(0.05, 0.5, 0.0)  # a clock that went backwards: no ramp across it
    assert h.held(0.06) == (0.5, 0.0)


def _steps(comp, n, x, u_c):
    return [comp.update(k * 0.02, x, u_c) for k in range(n)]


def test_a_channel_requested_at_zero_is_not_driven():
    """Measured yaw rate off zero (gyro bias, a wobble): no w command when w is not requested."""
    for hold in (False, True):
        comp = MracCompensator(KOBUKI, 'fixed', limits=LIM, hold_unrequested=hold)
        outs = _steps(comp, 50, (0.28, 0.03), (0.3, 0.0))
        if hold:
            assert all(o.w_cmd == 0.0 for o in outs) and all(o.v_cmd > 0.3 for o in outs)
        else:
            assert all(o.w_cmd < -0.01 for o in outs[1:])  # the law pushes w back to zero
    comp = MracCompensator(KOBUKI, 'mrac', limits=LIM, hold_unrequested=True)
    assert all(o.v_cmd == 0.0 for o in _steps(comp, 50, (0.004, 1.2), (0.0, 1.3)))
    # the drop-in loop switches it on
    loop = VelocityLoop(MracCompensator(KOBUKI, limits=LIM), RequestHolder())
    assert loop.compensator.hold_unrequested
    assert not MracCompensator(KOBUKI).hold_unrequested  # the paired mode: off


def test_the_steady_correction_is_handed_off_to_the_base():
    """
    With a constant request and measurement the correction u - u_c decays as exp(-t / handoff).

    The plain fixed law (``unit_dc_gain`` False, as config/nav2.yaml runs it) on theta4 = 1.15
    (the first-order fit of the wheel plant's fast part) asks a static 15 % more than the
    request; handed off, the base's integral takes it over.
    """
    theta = KOBUKI.replace(theta4=1.15, theta6=1.15)
    x, u_c = (0.25, 0.8), (0.3, 1.0)
    plain = MracGains(feedforward=0.0, unit_dc_gain=False)
    static = _steps(MracCompensator(theta, 'fixed', plain, limits=LIM), 300, x, u_c)
    c0 = (static[0].v_cmd - u_c[0], static[0].w_cmd - u_c[1])
    assert c0[0] > 0.01 and c0[1] > 0.01
    assert all(o.v_cmd - u_c[0] == pytest.approx(c0[0]) for o in static)  # static
    tau = 1.5
    comp = MracCompensator(theta, 'fixed', MracGains(feedforward=0.0, handoff=tau,
                                                     unit_dc_gain=False), limits=LIM)
    a = math.exp(-0.02 / tau)
    for k, o in enumerate(_steps(comp, 300, x, u_c)):
        assert o.v_cmd - u_c[0] == pytest.approx(c0[0] * a ** k, rel=1e-9, abs=1e-15)
        assert o.w_cmd - u_c[1] == pytest.approx(c0[1] * a ** k, rel=1e-9, abs=1e-15)
    comp.resume(x)  # the hand-off restarts with the model
    assert comp.update(6.0, x, u_c).v_cmd - u_c[0] == pytest.approx(c0[0])


@pytest.mark.parametrize('request_v', [0.7, 0.5], ids=['at_the_limit', 'below_it'])
def test_the_handoff_winds_nothing_up_while_the_command_is_cut(request_v):
    """
    A stall: the base does not move while the request stays, then it is free.

    The hand-off's low-pass is held while the limits cut the command. Fed the law's unlimited
    correction instead, it had grown to what the velocity feedback asks of a blocked base and,
    once the wheels turned again, subtracted it: the command went to -0.12 m/s after a request
    at the 0.7 m/s limit (on fault-stall: -0.7 m/s, full speed backwards, for 8 s), to -0.09
    after one of 0.5 (fed what was sent, the low-pass integrated the cut below the limit: 0.24
    after 0.5). Now the commands after the release stay at the request or above it (the
    plain law on theta4 = 1.15 asks 15 % more, which the hand-off then drains), forwards.
    """
    theta = KOBUKI.replace(theta4=1.15, theta6=1.15)
    comp = MracCompensator(theta, 'fixed', MracGains(feedforward=0.0, handoff=1.5,
                                                     unit_dc_gain=False), limits=LIM)
    blocked = _steps(comp, 100, (0.0, 0.0), (request_v, 0.0))  # 2 s, wheels blocked
    assert all(o.v_cmd == pytest.approx(0.7) for o in blocked)  # at the limit throughout
    free = _steps(comp, 50, (request_v, 0.0), (request_v, 0.0))
    assert min(o.v_cmd for o in free) >= request_v * 0.99, min(o.v_cmd for o in free)


@pytest.mark.parametrize('bad', [-0.1, math.nan, math.inf, 'x'])
def test_handoff_validates_itself(bad):
    with pytest.raises(ValueError):
        MracGains(handoff=bad)
