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
Hardening, item 1: properties of the core's public functions (hypothesis, derandomized).

Two input domains. *Plausible* values are what the nodes let through their input checks
(:mod:`kobuki_mrac.app.guard` defaults: ``|x|, |y| <= 1e4`` m, ``|v| <= 10`` m/s, ``|w| <= 20``
rad/s): there every output is finite, every command inside the limits and every estimate
inside its projection set. *Any* float (nan, inf, 1e308) is what a broken publisher sends:
there the last line of defence must still hold (a command is finite and inside the limits, or
the call refuses with ValueError).
"""

import math

from hypothesis import given, settings, strategies as st
import pytest

from kobuki_mrac.core.base import BaseEffects, decode_command, encode_command, KobukiBase
from kobuki_mrac.core.kinematic import KinematicController, KinematicGains, tangent_law
from kobuki_mrac.core.model import KobukiLimits, saturate, Theta, theta_set
from kobuki_mrac.core.mrac import MracCompensator, MracGains
from kobuki_mrac.core.rls import RlsEstimator, RlsGains
from kobuki_mrac.core.trajectory import Circle, Lemniscate, Line, RefSample, RoundedSquare

MAX_POSITION, MAX_SPEED, MAX_YAW_RATE = 1e4, 10.0, 20.0

any_float = st.floats(allow_nan=True, allow_infinity=True)
finite = st.floats(allow_nan=False, allow_infinity=False)
position = st.floats(-MAX_POSITION, MAX_POSITION)
speed = st.floats(-MAX_SPEED, MAX_SPEED)
yaw_rate = st.floats(-MAX_YAW_RATE, MAX_YAW_RATE)
angle = st.floats(-100.0, 100.0)
limits = st.builds(KobukiLimits, v_max=st.floats(0.01, 100.0) | st.just(math.inf),
                   w_max=st.floats(0.01, 100.0) | st.just(math.inf))
plausible_limits = st.sampled_from([KobukiLimits(), KobukiLimits.kobuki_accel(),
                                    KobukiLimits.unlimited(), KobukiLimits(v_max=0.3,
                                                                           w_max=1.0)])
theta = st.builds(Theta, st.floats(0.05, 2.0), st.floats(0.05, 2.0), st.floats(-0.1, 0.1),
                  st.floats(0.5, 2.0), st.floats(-0.1, 0.1), st.floats(0.5, 2.0))

FAST = settings(max_examples=200)
SLOW = settings(max_examples=100)


def _in_projection(th, g, tol=1e-9):
    """Tell whether a theta tuple is inside the RLS projection set of the gains ``g``."""
    t1, t2, t3, t4, t5, t6 = th
    ok = all(math.isfinite(x) for x in th)
    for tc, inv_gain in ((t1 / t4, t4), (t2 / t6, t6)):
        ok = ok and g.tau_min * (1 - tol) <= tc <= g.tau_max * (1 + tol)
        ok = ok and 1.0 / g.gain_max * (1 - tol) <= inv_gain <= 1.0 / g.gain_min * (1 + tol)
    return ok and abs(t3) <= g.coupling_max + tol and abs(t5) <= g.coupling_max + tol


# ------------------------------------------------------------------ saturation, kinematic law


@FAST
@given(any_float, any_float, limits)
def test_saturate_is_always_finite_and_inside(v, w, lim):
    vs, ws, scale = saturate(v, w, lim)
    assert math.isfinite(vs) and math.isfinite(ws)
    assert lim.within(vs, ws, tol=0.0)
    assert scale >= 1.0
    if math.isfinite(v) and math.isfinite(w) and lim.within(v, w, tol=0.0):
        assert (vs, ws) == (v, w)


def _ref(x, y, yaw, v, w):
    c, s = (math.cos(yaw), math.sin(yaw)) if math.isfinite(yaw) else (math.nan, math.nan)
    return RefSample(0.0, x, y, yaw, v, w, 0.0, 0.0, v * c, v * s, 0.0, 0.0)


@FAST
@given(position, position, angle, position, position, angle, speed, yaw_rate,
       st.floats(0.01, 10.0), st.floats(0.01, 1000.0))
def test_tangent_law_is_finite_on_plausible_inputs(x, y, yaw, xr, yr, yawr, vr, wr, zeta, b):
    out = tangent_law((x, y, yaw), _ref(xr, yr, yawr, vr, wr), KinematicGains(zeta, b))
    assert all(math.isfinite(z) for z in out), out


@FAST
@given(st.tuples(any_float, any_float, any_float), st.tuples(*[any_float] * 5), limits)
def test_kinematic_controller_output_is_inside_the_limits_for_any_input(q, r, lim):
    ctl = KinematicController(KinematicGains(), lim)
    if math.isinf(q[2]):
        # an infinite heading of the robot: math.cos refuses (ValueError), as the compensator
        # refuses any non-finite input; the nodes never pass one (guard: non_finite)
        with pytest.raises(ValueError):
            ctl.update(0.0, q, _ref(*r))
        return
    out = ctl.update(0.0, q, _ref(*r))
    assert lim.within(out.v_c, out.w_c, tol=0.0), out


# ------------------------------------------------------------------ compensator, estimator


@st.composite
def _plausible_run(draw):
    n = draw(st.integers(1, 60))
    # mostly smooth signals (random walks) with a few arbitrary samples mixed in
    steps = []
    x = [draw(speed), draw(yaw_rate)]
    u = [draw(speed), draw(yaw_rate)]
    for _ in range(n):
        if draw(st.integers(0, 9)) == 0:
            x = [draw(speed), draw(yaw_rate)]
            u = [draw(speed), draw(yaw_rate)]
        else:
            x = [min(max(x[0] + draw(st.floats(-0.2, 0.2)), -MAX_SPEED), MAX_SPEED),
                 min(max(x[1] + draw(st.floats(-0.5, 0.5)), -MAX_YAW_RATE), MAX_YAW_RATE)]
        steps.append((tuple(x), tuple(u)))
    return steps


@SLOW
@given(_plausible_run(), st.sampled_from(['mrac', 'fixed', 'kinematic']), plausible_limits,
       st.sampled_from([RlsGains(), RlsGains(delay_steps=1, offset_max=0.5)]),
       st.sampled_from([MracGains(), MracGains(normalize=False, sigma=0.0, gamma=(1e6,) * 8),
                        MracGains(a_m=(5.0, 50.0), dead_zone=0.01)]))
def test_compensator_invariants_on_plausible_inputs(run, mode, lim, rls, gains):
    comp = MracCompensator(theta_set('kobuki_nominal'), mode, gains, rls, lim, 0.02)
    comp.reset(run[0][0])
    for k, (x, u_c) in enumerate(run):
        out = comp.update(k * 0.02, x, u_c)
        assert lim.within(out.v_cmd, out.w_cmd, tol=0.0), out
        assert all(math.isfinite(z) for z in (out.v_m, out.w_m) + tuple(out.theta_c)), out
        assert all(abs(d) <= m for d, m in zip(comp.delta, gains.delta_max)), comp.delta
        assert _in_projection(out.theta_hat, rls), out.theta_hat
        assert all(math.isfinite(z) for z in comp.x_m)


#: far beyond what the input checks admit (1e5 times), still no overflow in a square
wild = st.floats(-1e6, 1e6)


@SLOW
@given(st.lists(st.tuples(st.tuples(wild, wild), st.tuples(wild, wild)), min_size=1,
                max_size=30), plausible_limits)
def test_compensator_command_is_safe_for_wild_inputs(run, lim):
    comp = MracCompensator(theta_set('kobuki_nominal'), 'mrac', None, None, lim, 0.02)
    for k, (x, u_c) in enumerate(run):
        out = comp.update(k * 0.02, x, u_c)
        assert lim.within(out.v_cmd, out.w_cmd, tol=0.0), out


@SLOW
@given(st.lists(st.tuples(wild | any_float, wild | any_float, wild | any_float,
                          wild | any_float), min_size=1, max_size=20))
def test_compensator_refuses_non_finite_input_and_stays_usable(run):
    comp = MracCompensator(theta_set('kobuki_nominal'))
    lim = comp.limits
    for k, (v, w, vc, wc) in enumerate(run):
        if all(math.isfinite(z) for z in (v, w, vc, wc)):
            if max(abs(v), abs(w), abs(vc), abs(wc)) > 1e6:
                continue  # the overflow case below
            out = comp.update(k * 0.02, (v, w), (vc, wc))
            assert lim.within(out.v_cmd, out.w_cmd, tol=0.0)
        else:
            with pytest.raises(ValueError):
                comp.update(k * 0.02, (v, w), (vc, wc))
    out = comp.update(1.0, (0.1, 0.0), (0.1, 0.0))
    assert lim.within(out.v_cmd, out.w_cmd, tol=0.0)


def test_compensator_survives_a_huge_finite_input():
    comp = MracCompensator(theta_set('kobuki_nominal'))
    huge = 1.3407807929942597e+154
    for k, x in enumerate([(0.0, 0.0), (0.0, huge), (0.1, 0.0), (0.1, 0.0)]):
        out = comp.update(k * 0.02, x, (0.1, 0.0))
        assert comp.limits.within(out.v_cmd, out.w_cmd, tol=0.0)


@SLOW
@given(theta, st.lists(st.tuples(speed, yaw_rate, speed, yaw_rate), min_size=1, max_size=80),
       st.sampled_from([RlsGains(), RlsGains(forgetting=0.9, p0=10.0, p_max=100.0),
                        RlsGains(delay_steps=2, offset_max=1.0, min_regressor=0.0)]))
def test_rls_estimate_stays_in_its_projection_set(theta0, run, gains):
    rls = RlsEstimator(theta0, 0.02, gains)
    for k, (v, w, uv, uw) in enumerate(run):
        rls.update(k * 0.02, (v, w), (uv, uw))
        if rls.n_updates:
            assert _in_projection(rls.theta_tuple, gains), rls.theta_tuple
        assert all(math.isfinite(d) for d in rls.offset)
        assert all(abs(d) <= gains.offset_max for d in rls.offset)


# ------------------------------------------------------------------ the base, the encoding


@SLOW
@given(st.lists(st.tuples(any_float, any_float), min_size=1, max_size=40),
       st.sampled_from([BaseEffects(), BaseEffects(accel_limiter=True, command_delay=1,
                                                   command_timeout=0.6, encoders=True,
                                                   gyro=True, velocity_noise=(0.01, 0.02))]),
       st.sampled_from([KobukiLimits(), KobukiLimits(v_max=0.3, w_max=1.0)]))
def test_base_stays_finite_and_executes_inside_its_limits(cmds, effects, lim):
    base = KobukiBase(theta_set('kobuki_nominal'), lim, effects)
    for k, (v, w) in enumerate(cmds):
        accepted = base.command(k * 0.02, v, w)
        assert accepted == (math.isfinite(v) and math.isfinite(w))
        m = base.step(0.02)
        ev, ew = base.executing
        assert abs(ev) <= lim.v_max + 1e-12 and abs(ew) <= lim.w_max + 1e-12
        assert all(math.isfinite(z) for z in m) and all(math.isfinite(z) for z in base.s)


command = st.floats(-1e3, 1e3)


@FAST
@given(command, command)
def test_encoding_round_trip_is_finite_int16(v, w):
    speed_mm, radius = encode_command(v, w)
    assert all(isinstance(i, int) and -32768 <= i <= 32767 for i in (speed_mm, radius))
    dv, dw = decode_command(speed_mm, radius)
    assert math.isfinite(dv) and math.isfinite(dw)


@FAST
@given(st.integers(-32768, 32767), st.integers(-32768, 32767))
def test_decoding_any_int16_pair_is_finite(speed_mm, radius):
    v, w = decode_command(speed_mm, radius)
    assert math.isfinite(v) and math.isfinite(w)


def test_encoding_saturates_any_finite_command():
    base = KobukiBase(theta_set('kobuki_nominal'), effects=BaseEffects.kobuki())
    assert encode_command(1e308, 1.0) == (32767, 32767)
    base.command(0.0, 1e308, 1.0)


# ------------------------------------------------------------------ trajectories

TRAJECTORIES = [Circle(), Circle(radius=2.0, speed=-2.0), Lemniscate(), Line(speed=0.3),
                Line(speed=10.0, heading=1.0), RoundedSquare()]


@FAST
@given(st.sampled_from(TRAJECTORIES), st.floats(-1e6, 1e7))
def test_trajectory_samples_are_finite(traj, t):
    r = traj.sample(t)
    assert all(math.isfinite(z) for z in r[1:]), r
    if t < 0.0:
        assert (r.v, r.w) == (0.0, 0.0)
