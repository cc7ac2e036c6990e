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
Tests of the dynamic feedback linearization controller (kobuki_mrac.core.dfl).

The plant is the unicycle of eq. (3.2) driven by the command held over each control period
(zero-order hold, integrated with RK4), i.e. a base that executes its command perfectly.
"""

import math

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from kobuki_mrac.core.dfl import DflController, DflGains
from kobuki_mrac.core.kinematic import KinematicOutput
from kobuki_mrac.core.model import KobukiLimits, rk4_step, unicycle
from kobuki_mrac.core.trajectory import Circle, Lemniscate, Line, RefSample, RoundedSquare

DT = 0.02
EIGHT = Lemniscate(0.75, 20.0)


class DipCircle:
    """
    Circle of radius ``radius`` whose speed dips from ``v0`` to ``v_min`` and back.

    The speed is ``v0 - (v0 - v_min) (1 - cos(2 pi (t - t1) / width)) / 2`` for ``t`` in
    ``[t1, t1 + width]`` and ``v0`` elsewhere (continuous acceleration); at rest before t = 0.
    """

    def __init__(self, radius=0.5, v0=0.3, v_min=1e-3, t1=5.0, width=6.0):
        self.radius, self.v0, self.v_min, self.t1, self.width = radius, v0, v_min, t1, width

    def _arc(self, t):
        dip = self.v0 - self.v_min
        k = 2.0 * math.pi / self.width
        if self.t1 <= t <= self.t1 + self.width:
            u = t - self.t1
            s = self.v0 * t - 0.5 * dip * (u - math.sin(k * u) / k)
            sd = self.v0 - 0.5 * dip * (1.0 - math.cos(k * u))
            return s, sd, -0.5 * dip * k * math.sin(k * u)
        if t > self.t1 + self.width:
            return self.v0 * t - 0.5 * dip * self.width, self.v0, 0.0
        return self.v0 * t, self.v0, 0.0

    def sample(self, t):
        """Sample like the package's trajectories (rest at the start pose before t = 0)."""
        r = self.radius
        s, sd, sdd = self._arc(max(t, 0.0))
        if t < 0.0:
            sd = sdd = 0.0
        a = s / r
        c, sn = math.cos(a), math.sin(a)
        return RefSample(t, r * c, r * sn, math.atan2(c, -sn), sd, sd / r, sdd, sdd / r,
                         -sn * sd, c * sd, -c * sd * sd / r - sn * sdd,
                         -sn * sd * sd / r + c * sdd)


def simulate(ctrl, traj, q0, t0=0.0, t1=60.0, dt=DT, measured=False):
    """
    Close the loop on the ideal unicycle; return times, position errors and outputs.

    With ``measured`` the controller gets ``x`` = the command held over the last period (what
    an ideal base's odometry reports); otherwise ``x=None``.
    """
    q = list(q0)
    x_meas = None
    ts, errs, outs, guards = [], [], [], []
    for k in range(int(round((t1 - t0) / dt))):
        t = t0 + k * dt
        ref = traj.sample(t)
        errs.append(math.hypot(ref.x - q[0], ref.y - q[1]))
        ts.append(t)
        out = ctrl.update(t, q, ref, x_meas if measured else None)
        outs.append(out)
        guards.append(ctrl.guard_active)
        x_meas = (out.v_c, out.w_c)
        q = rk4_step(unicycle, t, q, (out.v_c, out.w_c), None, dt, substeps=4)
    return np.array(ts), np.array(errs), outs, np.array(guards)


def start_pose(traj, lateral=0.0, heading=0.0):
    """Return the reference pose at t = 0 moved ``lateral`` to the left, turned by ``heading``."""
    r = traj.sample(0.0)
    return (r.x - lateral * math.sin(r.yaw), r.y + lateral * math.cos(r.yaw), r.yaw + heading)


def rms(a):
    return float(np.sqrt(np.mean(np.square(a))))


def assert_commands_ok(outs, limits):
    for o in outs:
        assert isinstance(o, KinematicOutput)
        assert math.isfinite(o.v_c) and math.isfinite(o.w_c)
        assert limits.within(o.v_c, o.w_c)


# 1. exact tracking on a plant that executes its command ------------------------------------

def eight_rms(dt):
    r0 = EIGHT.sample(0.0)
    ctrl = DflController(dt=dt, velocity_source='xi')
    ctrl.reset(start_pose(EIGHT), (r0.v, r0.w))
    ts, errs, outs, _ = simulate(ctrl, EIGHT, start_pose(EIGHT), dt=dt)
    assert not any(o.saturated for o in outs)
    return rms(errs[ts >= 20.0])


def test_exact_tracking_on_the_eight():
    # Started on the reference with xi = v_r(0) the continuous law tracks exactly; the only
    # error is the zero-order hold. The implementation is second order in dt, so the error
    # must scale with dt^2 (ratio 4 between dt = 0.02 and 0.01; [3, 5] allows for the next
    # order). Size: the hold leaves a position defect of about dt^3 J / 24 per period, J the
    # size of the path's jerk and curvature terms (~0.5 m/s^3 on this eight); the PD loop
    # turns a steady defect d per period into a steady error of about (kd / kp) d / dt
    # = 1 s * d / dt, i.e. ~ dt^2 J / 24 * 1 s = 8 um at dt = 0.02. Measured 10.7 um RMS;
    # the bound of 50 um leaves a factor 5 and is still 20x below 1 mm.
    e02 = eight_rms(0.02)
    e01 = eight_rms(0.01)
    assert e02 < 50e-6
    assert 3.0 < e02 / e01 < 5.0


def test_converges_from_an_offset():
    # 0.2 m to the left and 0.3 rad off. Each axis error obeys e'' + 4 e' + 4 e = 0, so the
    # transient decays like (1 + 2 t) exp(-2 t): 1e-15 of its size after 20 s; what remains is
    # the 11 um discretization error of the test above. Bound: 0.1 mm (the issue asks < 1 mm).
    r0 = EIGHT.sample(0.0)
    q0 = start_pose(EIGHT, lateral=0.2, heading=0.3)
    ctrl = DflController(velocity_source='xi')
    ctrl.reset(q0, (r0.v, r0.w))
    ts, errs, outs, _ = simulate(ctrl, EIGHT, q0)
    assert errs[0] == pytest.approx(0.2, abs=1e-12)
    assert errs[ts >= 20.0].max() < 1e-4
    assert_commands_ok(outs, ctrl.limits)


def test_error_dynamics_are_linear():
    # On a straight line started 0.1 m to the left with xi = v_r and the reference heading,
    # e_y(t) = -0.1 (1 + 2 t) exp(-2 t) exactly in continuous time (critically damped double
    # pole at -2). The hold delays the feedback by dt / 2 on average, a relative change of
    # the response of order omega dt / 2 = 2 %; measured 0.76 mm. Bound: 2 mm.
    traj = Line(0.3, 0.0)
    ctrl = DflController(velocity_source='xi')
    ctrl.reset((0.0, 0.1, 0.0), (0.3, 0.0))
    q = [0.0, 0.1, 0.0]
    for k in range(int(5.0 / DT)):
        t = k * DT
        ref = traj.sample(t)
        assert ref.y - q[1] == pytest.approx(-0.1 * (1 + 2 * t) * math.exp(-2 * t), abs=2e-3)
        out = ctrl.update(t, q, ref)
        q = rk4_step(unicycle, t, q, (out.v_c, out.w_c), None, DT, substeps=4)


def test_measured_velocity_on_an_ideal_plant():
    # With velocity_source='measured' the controller sees the speed held over the last
    # period, which lags xi by a_t dt / 2. Through kd that is an acceleration error
    # kd a_t dt / 2, a position error of about (kd / kp) a_t dt / 2 = 1 s * 0.22 m/s^2 *
    # 0.01 s = 2.2 mm at the eight's peak tangential acceleration, ~1.1 mm RMS (measured
    # 1.15 mm). Bound: 2 mm RMS. First order in dt: the error halves with dt (ratio in [1.6, 2.4]).
    def run(dt):
        r0 = EIGHT.sample(0.0)
        ctrl = DflController(dt=dt)
        ctrl.reset(start_pose(EIGHT), (r0.v, r0.w))
        ts, errs, _, _ = simulate(ctrl, EIGHT, start_pose(EIGHT), dt=dt, measured=True)
        return rms(errs[ts >= 20.0])
    e02, e01 = run(0.02), run(0.01)
    assert e02 < 2e-3
    assert 1.6 < e02 / e01 < 2.4


# 2. singularity guard ------------------------------------------------------------------------

@pytest.mark.parametrize('velocity_source', ['xi', 'measured'])
def test_start_at_rest_with_a_moving_reference(velocity_source):
    # xi = 0 at t = 0 while the eight starts at 0.53 m/s: the guard must engage (first step:
    # v_c = a_t dt / 2 ~ 0.02 m/s < xi_min), the commands stay finite and inside the limits,
    # and the robot catches up. The critically damped catch-up of a 0.53 m/s velocity error
    # peaks at v_r / (omega e) ~ 0.1 m (measured 0.094 m; bound 0.15 m); after 20 s only the
    # discretization error is left: 17 um peak with 'xi', with 'measured' the half-period-old
    # speed of the test above (estimated 2.2 mm peak, measured 1.65 mm): bound 3 mm.
    ctrl = DflController(velocity_source=velocity_source)
    ctrl.reset(start_pose(EIGHT))
    assert ctrl.xi == 0.0
    ts, errs, outs, guards = simulate(ctrl, EIGHT, start_pose(EIGHT), measured=True)
    assert guards[0]
    assert ctrl.guard_count >= 1
    assert_commands_ok(outs, ctrl.limits)
    assert errs.max() < 0.15
    assert errs[ts >= 20.0].max() < 3e-3


@pytest.mark.parametrize('v_min', [1e-3, 0.0])
def test_reference_through_near_zero_speed(v_min):
    # A circle whose speed dips from 0.3 m/s to v_min (1 mm/s, or a full stop) and back over
    # 6 s. The guard must engage while the speed is below xi_min = 0.05 m/s, the commands stay
    # finite and inside the limits, and the error stays small: at the slow point the demanded
    # normal acceleration v^2 / R is tiny, so the guard costs little. Measured peak 0.15 mm
    # (both v_min); bound 1 mm. 20 s after the dip only the discretization error is left
    # (measured 2 um; bound 0.1 mm, as for the eight).
    traj = DipCircle(v_min=v_min)
    r0 = traj.sample(0.0)
    ctrl = DflController(velocity_source='xi')
    ctrl.reset(start_pose(traj), (r0.v, r0.w))
    ts, errs, outs, guards = simulate(ctrl, traj, start_pose(traj), t1=40.0)
    speeds = np.array([traj.sample(t).v for t in ts])
    assert guards.any()
    assert guards[speeds < 0.5 * ctrl.gains.xi_min].all()
    assert not guards[speeds > 2.0 * ctrl.gains.xi_min].any()
    assert_commands_ok(outs, ctrl.limits)
    assert errs.max() < 1e-3
    assert errs[ts >= 31.0].max() < 1e-4


def test_robot_at_rest_stays_at_rest():
    # Reference at rest (before t = 0: zero velocities and accelerations) and the robot at rest
    # on it: the guard keeps the division finite and, since only the divisor is guarded, the
    # command is exactly zero (no creep at xi_min) and xi stays 0.
    ctrl = DflController()
    ctrl.reset(start_pose(EIGHT))
    q = start_pose(EIGHT)
    for k in range(50):
        t = -1.0 + k * DT
        out = ctrl.update(t, q, EIGHT.sample(t), (0.0, 0.0))
        assert ctrl.guard_active
        assert (out.v_c, out.w_c) == (0.0, 0.0)
        assert ctrl.xi == 0.0
    assert ctrl.guard_count == 50


def test_turn_rate_guard_bounds_w():
    # Far behind the reference and at rest the DFL's heading gain |r| / xi is huge; the guard
    # makes |w_c| <= w_cap (default: w_max) so the command is never scaled for w.
    ctrl = DflController(gains=DflGains(w_cap=2.0))
    ctrl.reset()
    ref = EIGHT.sample(0.0)
    out = ctrl.update(0.0, (ref.x - 1.0, ref.y + 1.0, ref.yaw + 2.0), ref)
    assert ctrl.guard_active
    assert abs(out.w_c) <= 2.0 + 1e-12
    assert math.isfinite(out.w_c)


# 3. limits and robustness ---------------------------------------------------------------------

def test_saturation_and_anti_windup():
    # A circle at 1.0 m/s exceeds v_max = 0.7: the command is scaled and xi never exceeds v_max
    # and equals the speed actually commanded after every scaled step.
    traj = Circle(radius=1.0, speed=1.0)
    ctrl = DflController()
    ctrl.reset(start_pose(traj), (0.7, 0.7))
    q = list(start_pose(traj))
    n_sat = 0
    for k in range(500):
        t = k * DT
        out = ctrl.update(t, q, traj.sample(t), None)
        assert ctrl.limits.within(out.v_c, out.w_c)
        assert abs(ctrl.xi) <= ctrl.limits.v_max
        if out.saturated:
            n_sat += 1
            assert ctrl.xi == out.v_c
        q = rk4_step(unicycle, t, q, (out.v_c, out.w_c), None, DT, substeps=4)
    assert n_sat > 400


def test_acceleration_limits_are_respected():
    # With kobuki_core's limiter in the limits, xi' is clipped to +0.5 / -0.6 m/s^2, so two
    # consecutive held speeds differ by at most 0.6 m/s^2 * dt (plus rounding).
    limits = KobukiLimits.kobuki_accel()
    ctrl = DflController(limits=limits)
    ctrl.reset()
    q = list(start_pose(EIGHT))
    v_prev = 0.0
    for k in range(1000):
        t = k * DT
        out = ctrl.update(t, q, EIGHT.sample(t), (v_prev, 0.0))
        assert abs(out.v_c - v_prev) <= 0.6 * DT + 1e-12
        v_prev = out.v_c
        q = rk4_step(unicycle, t, q, (out.v_c, out.w_c), None, DT, substeps=4)


def _random_reference(rng):
    kind = rng.integers(4)
    if kind == 0:
        traj = Circle(radius=rng.uniform(0.2, 3.0), speed=rng.uniform(-1.0, 1.0) or 0.1)
    elif kind == 1:
        traj = Lemniscate(rng.uniform(0.2, 2.0), rng.uniform(5.0, 60.0))
    elif kind == 2:
        traj = Line(rng.uniform(0.01, 1.0), rng.uniform(-4.0, 4.0))
    else:
        traj = RoundedSquare(side=1.5, corner_length=0.8, speed=rng.uniform(0.05, 0.6))
    return traj.sample(rng.uniform(-5.0, 100.0))


@pytest.mark.parametrize('limits', [KobukiLimits(), KobukiLimits.kobuki_accel()])
def test_random_poses_and_references(limits):
    # Seeded random references (including speeds above the limits, and rest), poses up to 3 m
    # off, any heading, any xi in [-0.7, 0.7], measured or not: every command is finite and
    # inside the limits, and so is xi.
    rng = np.random.default_rng(20260707)
    for i in range(400):
        source = 'xi' if i % 2 else 'measured'
        ctrl = DflController(limits=limits, velocity_source=source)
        ctrl.reset(x0=(rng.uniform(-0.7, 0.7), 0.0))
        for _ in range(5):
            ref = _random_reference(rng)
            q = (ref.x + rng.uniform(-3, 3), ref.y + rng.uniform(-3, 3), rng.uniform(-4, 4))
            x = (rng.uniform(-0.7, 0.7), rng.uniform(-3.0, 3.0)) if i % 3 else None
            out = ctrl.update(ref.t, q, ref, x)
            assert math.isfinite(out.v_c) and math.isfinite(out.w_c)
            assert limits.within(out.v_c, out.w_c)
            assert abs(ctrl.xi) <= limits.v_max


finite = st.floats(-1e3, 1e3, allow_nan=False)


@settings(max_examples=300, deadline=None, derandomize=True)
@given(q=st.tuples(finite, finite, finite), xi=st.floats(-0.7, 0.7),
       ref=st.tuples(finite, finite, finite, st.floats(-2, 2), st.floats(-2, 2), finite, finite,
                     finite, finite))
def test_commands_within_limits_hypothesis(q, xi, ref):
    # Arbitrary (finite) pose, compensator state and reference sample, zero included.
    x_r, y_r, yaw_r, v_r, w_r, xd, yd, xdd, ydd = ref
    sample = RefSample(0.0, x_r, y_r, yaw_r, v_r, w_r, 0.0, 0.0, xd, yd, xdd, ydd)
    ctrl = DflController()
    ctrl.reset(x0=(xi, 0.0))
    out = ctrl.update(0.0, q, sample)
    assert math.isfinite(out.v_c) and math.isfinite(out.w_c)
    assert ctrl.limits.within(out.v_c, out.w_c)


def test_non_finite_input_stops_the_robot():
    ctrl = DflController()
    ctrl.reset(x0=(0.3, 0.0))
    out = ctrl.update(0.0, (math.nan, 0.0, 0.0), EIGHT.sample(1.0))
    assert (out.v_c, out.w_c, out.saturated) == (0.0, 0.0, True)
    assert ctrl.xi == 0.0


def test_reset_sets_xi_from_the_measured_speed():
    ctrl = DflController()
    ctrl.reset(x0=(0.25, 0.1))
    assert ctrl.xi == 0.25
    ctrl.reset(x0=(5.0, 0.0))
    assert ctrl.xi == ctrl.limits.v_max
    ctrl.reset()
    assert ctrl.xi == 0.0 and ctrl.guard_count == 0 and not ctrl.guard_active
    with pytest.raises(ValueError):
        ctrl.reset(x0=(math.nan, 0.0))


# 4. gains validation ----------------------------------------------------------------------

def test_default_gains_are_critically_damped_at_2_rad_s():
    g = DflGains()
    for kp, kd in ((g.kp1, g.kd1), (g.kp2, g.kd2)):
        assert math.sqrt(kp) == pytest.approx(2.0)
        assert kd / (2.0 * math.sqrt(kp)) == pytest.approx(1.0)
    assert DflGains.from_poles(2.0) == g


@pytest.mark.parametrize('field', ['kp1', 'kp2', 'kd1', 'kd2', 'xi_min'])
@pytest.mark.parametrize('value', [0.0, -1.0, math.nan, math.inf, '1', True, None])
def test_gains_reject_bad_values(field, value):
    with pytest.raises(ValueError):
        DflGains(**{field: value})


@pytest.mark.parametrize('kwargs', [
    {'xi_max': 0.05}, {'xi_max': 0.01}, {'xi_max': math.nan}, {'xi_max': '1'},
    {'w_cap': 0.0}, {'w_cap': -1.0}, {'w_cap': math.nan},
])
def test_gains_reject_bad_caps(kwargs):
    with pytest.raises(ValueError):
        DflGains(**kwargs)


def test_gains_accept_caps_and_bad_poles_are_rejected():
    g = DflGains(xi_max=0.5, w_cap=2.0)
    assert (g.xi_max, g.w_cap) == (0.5, 2.0)
    for omega, zeta in ((0.0, 1.0), (2.0, -1.0), (math.nan, 1.0)):
        with pytest.raises(ValueError):
            DflGains.from_poles(omega, zeta)


@pytest.mark.parametrize('kwargs', [{'dt': 0.0}, {'dt': -0.02}, {'dt': math.inf},
                                    {'velocity_source': 'odometry'}])
def test_controller_rejects_bad_arguments(kwargs):
    with pytest.raises(ValueError):
        DflController(**kwargs)


def test_xi_max_caps_the_speed():
    ctrl = DflController(gains=DflGains(xi_max=0.3))
    ctrl.reset(x0=(0.6, 0.0))
    assert ctrl.xi == 0.3
    out = ctrl.update(0.0, start_pose(EIGHT), EIGHT.sample(0.0))
    assert abs(out.v_c) <= 0.3


def test_dfl_with_mrac_on_kobuki_eight():
    """DFL in front of the MRAC compensator tracks kobuki-eight inside the issue's bound."""
    from kobuki_mrac.core.metrics import tracking_metrics
    from kobuki_mrac.core.model import KobukiLimits
    from kobuki_mrac.core.scenarios import get_scenario
    from kobuki_mrac.app.simulation import simulate_supervised
    from kobuki_mrac.core.sim import SimConfig
    sc = get_scenario('kobuki-eight')
    tr = simulate_supervised(sc, SimConfig(controller='mrac', kinematic='dfl'))
    m = tracking_metrics(tr, (20.0, 60.0))
    # the bound asked of it is 1.5 cm; on the wheel plant with every effect on, odometry RMS
    # measured 2.0 mm (the true pose adds the gyro drift, the same for every controller)
    assert m['rms_position_odom'] <= 0.015
    lim = KobukiLimits()
    assert all(lim.within(v, w) for v, w in zip(tr['v_cmd'], tr['w_cmd']))
