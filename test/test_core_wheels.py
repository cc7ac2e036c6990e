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
Physics and numerics of the wheel-level Kobuki (kobuki_mrac.core.wheels).

Every run is open loop (a command held or a seeded piecewise-constant sequence sent to the
base each 20 ms packet), fixed-step and deterministic, and simulated once per session
(functools.lru_cache). Unless stated the base has no sensing effects (BaseEffects()), so the
trace is the true state. The factory wheel PID reads quantized encoders: the true speed ripples
by about 2 % around its mean (measured), so steady values are means over a window.
"""

import functools
import math

import numpy as np
import pytest

from kobuki_mrac.core.base import BaseEffects
from kobuki_mrac.core.model import KobukiGeometry, KobukiLimits
from kobuki_mrac.core.wheels import (BatteryRamp, Body, FirmwarePid, Floor, floor, G, Gearbox,
                                     Lift, Motor, Obstacle, Payload, pid_preset, PlantChange,
                                     step_response, WheelBase, WheelPlant)

DT = 0.02
COLS = ('t', 'x', 'y', 'yaw', 'v', 'w', 'i_r', 'i_l', 's_r', 's_l', 'duty_r', 'duty_l',
        'x_odom', 'y_odom', 'yaw_odom', 'v_odom', 'w_odom')


def _drive_commands(plant, cmds, events=(), effects=None, seed=0, limits=None):
    base = WheelBase(plant, limits=limits, effects=effects if effects is not None else
                     BaseEffects(), events=events, seed=seed)
    base.reset()
    rows = []
    for k, (v, w) in enumerate(cmds):
        base.command(k * DT, v, w)
        base.step(DT)
        gt, m = base.ground_truth, base.measure()
        rows.append((base.t, base.s[0], base.s[1], base.s[2], gt.v, gt.w) + base.current
                    + (base.s[5], base.s[6]) + base.duty + (m.x, m.y, m.yaw, m.v, m.w))
    arr = np.array(rows)
    return {name: arr[:, i] for i, name in enumerate(COLS)}


@functools.lru_cache(maxsize=None)
def _held(plant, v, w, duration, events=(), effects=None, seed=0, limits=None):
    """Hold ``(v, w)`` from rest for ``duration``; row k is the state at (k + 1) dt."""
    cmds = [(v, w)] * int(round(duration / DT))
    return _drive_commands(plant, cmds, events, effects, seed, limits)


def _random_commands(seed=7, duration=30.0):
    """Seeded piecewise-constant commands (held 10-59 packets, v in [-0.3, 0.6], |w| <= 2.5)."""
    rng = np.random.default_rng(seed)
    n = int(round(duration / DT))
    cmds = []
    while len(cmds) < n:
        hold = int(rng.integers(10, 60))
        cmds += [(float(rng.uniform(-0.3, 0.6)), float(rng.uniform(-2.5, 2.5)))] * hold
    return tuple(cmds[:n])


@functools.lru_cache(maxsize=None)
def _random_run(substeps):
    plant = WheelPlant(payload=Payload(5.0), substeps=substeps)
    return _drive_commands(plant, _random_commands())


def _mean(tr, name, t0, t1=math.inf):
    t = tr['t']
    return float(np.mean(tr[name][(t >= t0 - 1e-9) & (t <= t1 + 1e-9)]))


def _mask(tr, t0, t1=math.inf):
    t = tr['t']
    return (t >= t0 - 1e-9) & (t <= t1 + 1e-9)


# --- documented figures ------------------------------------------------------------------------

def test_duty_gain_is_the_documented_no_load_speed():
    """
    Check duty_gain(12 V) against the documented 9960 rpm no-load motor speed at 12 V.

    9960 rpm / (6545/132) * 2 pi / 60 * 0.035 m = 0.73624 m/s at the rim, to 1e-9 relative
    (measured: equal to the last digit); it scales linearly with the voltage.
    """
    expected = 9960.0 / (6545.0 / 132.0) * 2.0 * math.pi / 60.0 * 0.035
    plant = WheelPlant()
    assert plant.duty_gain(12.0) == pytest.approx(expected, rel=1e-9)
    assert plant.duty_gain(6.0) == pytest.approx(0.5 * expected, rel=1e-9)
    assert plant.duty_gain() == pytest.approx(expected * 15.5 / 12.0, rel=1e-9)


def test_motor_and_geometry_constants():
    """
    Check the back-EMF constant from 830 rpm/V and the documented geometry defaults.

    K_e = 60 / (2 pi 830) = 0.0115052 V s/rad (1e-12 relative); the gearbox ratio 6545/132;
    wheel radius 0.035 m, separation 0.230 m, 2578.33 ticks per revolution (exact).
    """
    assert Motor().back_emf == pytest.approx(60.0 / (2.0 * math.pi * 830.0), rel=1e-12)
    assert Motor().back_emf == pytest.approx(0.0115052, rel=1e-5)
    assert Gearbox().ratio == pytest.approx(6545.0 / 132.0, rel=1e-12)
    geo = WheelPlant().geometry
    assert (geo.wheel_radius, geo.wheel_separation, geo.ticks_per_rev) == (0.035, 0.230, 2578.33)
    assert geo == KobukiGeometry()


# --- steady state, step response -------------------------------------------------------------

@pytest.mark.parametrize('floor_name', ['hard', 'carpet'])
@pytest.mark.parametrize('mass', [0.0, 5.0])
def test_held_command_reaches_the_command(floor_name, mass):
    """
    Check that a held 0.3 m/s and a held 1.5 rad/s are reached once the PID integral has acted.

    Mean of the true speed over [5, 6] s within 0.5 % of the command (a 1 % requirement
    tightened; measured -0.21 % to -0.33 % over both floors and payloads, both channels), the
    other channel near 0 (|v| < 5 mm/s, |w| < 0.01 rad/s; measured <= 4.2 mm/s and 1e-12).
    Without the integral (I = 0) the error is 22-28 % (measured), so the bound needs it.
    """
    plant = WheelPlant(floor=floor(floor_name), payload=Payload(mass))
    lin = _held(plant, 0.3, 0.0, 6.0)
    rot = _held(plant, 0.0, 1.5, 6.0)
    assert abs(_mean(lin, 'v', 5.0) / 0.3 - 1.0) < 0.005
    assert abs(_mean(rot, 'w', 5.0) / 1.5 - 1.0) < 0.005
    assert abs(_mean(lin, 'w', 5.0)) < 0.01
    assert abs(_mean(rot, 'v', 5.0)) < 0.005


def test_held_command_ripple_from_the_encoders_is_bounded():
    """
    Check the encoder-quantization ripple of the true speed over [5, 6] s (hard floor, 0 kg).

    max |v / 0.3 - 1| measured 2.05 %, asserted < 3.5 %; max |w / 1.5 - 1| measured 3.5 %,
    asserted < 5 %. It must be there (> 0.3 %): the PID reads whole encoder ticks.
    """
    plant = WheelPlant()
    lin, rot = _held(plant, 0.3, 0.0, 6.0), _held(plant, 0.0, 1.5, 6.0)
    m = _mask(lin, 5.0)
    rip_v = np.max(np.abs(lin['v'][m] / 0.3 - 1.0))
    rip_w = np.max(np.abs(rot['w'][m] / 1.5 - 1.0))
    assert 0.003 < rip_v < 0.035
    assert 0.003 < rip_w < 0.05


def _step(preset, mass):
    return _held(WheelPlant(pid=pid_preset(preset), payload=Payload(mass)), 0.3, 0.0, 3.0)


def test_factory_step_response_is_proportional_dominant():
    """
    Check the factory loop's step signature (0.3 m/s from rest, hard floor, 0 kg).

    Mean of v / 0.3 over [0.4, 0.6] s measured 0.854 (asserted 0.82-0.89), over [0.9, 1.1] s
    0.902 (0.87-0.93), over [2.8, 3.0] s 0.978 (0.96-0.99): a fast proportional response to
    about 0.8, then the 1 s integral. The 0.2 s moving average first reaches 0.97 at 2.54 s
    (asserted 2.0-3.2 s).
    """
    tr = _step('factory', 0.0)
    y = tr['v'] / 0.3
    assert 0.82 < np.mean(y[_mask(tr, 0.4, 0.6)]) < 0.89
    assert 0.87 < np.mean(y[_mask(tr, 0.9, 1.1)]) < 0.93
    assert 0.96 < np.mean(y[_mask(tr, 2.8, 3.0)]) < 0.99
    ma = np.convolve(y, np.ones(10) / 10.0, 'valid')
    t97 = tr['t'][9:][np.nonzero(ma >= 0.97)[0][0]]
    assert 2.0 < t97 < 3.2


def test_integral_preset_step_response_is_first_order():
    """
    Check the 'integral' preset: a first-order-like response at 1.0 of the command.

    step_response t63 measured 0.08 s (asserted 0.06-0.12 s), overshoot 0.18 % (< 1 %); mean
    of v / 0.3 over [0.4, 0.6] s 0.9955 and over [2.8, 3.0] s 1.0001 (both within 1 %); the
    factory loop at 0.5 s is 14 % short of that.
    """
    r = step_response(WheelPlant(pid=pid_preset('integral')), v=0.3, duration=3.0)
    assert 0.06 <= r['t63_v'] <= 0.12
    assert r['overshoot_v'] < 0.01
    tr = _step('integral', 0.0)
    y = tr['v'] / 0.3
    assert abs(np.mean(y[_mask(tr, 0.4, 0.6)]) - 1.0) < 0.01
    assert abs(np.mean(y[_mask(tr, 2.8, 3.0)]) - 1.0) < 0.01
    assert np.mean(y[_mask(tr, 0.4, 0.6)]) - np.mean(_step('factory', 0.0)['v'][
        _mask(tr, 0.4, 0.6)] / 0.3) > 0.08


@pytest.mark.parametrize('preset', ['factory', 'integral'])
def test_payload_slows_the_early_response(preset):
    """
    Check that 5 kg makes the first 60 ms of the step response slower.

    v / 0.3 after the first packet measured factory 0.712 vs 0.377 with 5 kg, integral 0.279
    vs 0.173; after three packets integral 0.595 vs 0.491. Asserted: with 5 kg the first-
    packet value is below 0.75 x the unloaded one (measured 0.53 and 0.62) and the mean over
    the first three packets below 0.9 x (measured factory 0.873 vs 0.698: 0.80; integral 0.449
    vs 0.336: 0.75).
    """
    y0 = _step(preset, 0.0)['v'] / 0.3
    y5 = _step(preset, 5.0)['v'] / 0.3
    assert y5[0] < 0.75 * y0[0]
    assert np.mean(y5[:3]) < 0.9 * np.mean(y0[:3])


# --- current limit, lift ---------------------------------------------------------------------

@functools.lru_cache(maxsize=None)
def _obstacle_run():
    return _held(WheelPlant(), 0.3, 0.0, 6.0, events=(Obstacle(1.0, 3.0),))


def test_obstacle_holds_the_wheels_at_the_current_limit():
    """
    Check the blocked interval (0.3 m/s held, obstacle 1-3 s).

    True v = w = 0 and no pose change (exactly: measured 0); |current| <= 3 A over the whole
    run (measured max 3.0) and == 3 A (1e-12) on every step of the obstacle, while the PID
    pushes (duty >= 0.99; measured min 0.9968).
    """
    tr = _obstacle_run()
    m = _mask(tr, 1.0 + DT, 3.0)
    assert np.all(tr['v'][m] == 0.0) and np.all(tr['w'][m] == 0.0)
    for name in ('x', 'y', 'yaw'):
        assert np.ptp(tr[name][m]) == 0.0
    assert np.max(np.abs(np.concatenate([tr['i_r'], tr['i_l']]))) <= 3.0 + 1e-12
    assert np.all(np.abs(tr['i_r'][m] - 3.0) < 1e-12)
    assert np.all(np.abs(tr['i_l'][m] - 3.0) < 1e-12)
    assert np.min(tr['duty_r'][m]) >= 0.99


def test_obstacle_release_resumes_without_windup():
    """
    Check the release at 3 s: the robot moves again and the anti-windup holds the overshoot.

    Max of v / 0.3 after 3 s measured 1.310 (the proportional kick of the 0.3 m/s error),
    asserted < 1.45; without the anti-windup the 2 s of blocked integral give 2.73 (measured
    with the clamp removed in a scratch copy). Mean over [5, 6] s within 3 % of the command
    (measured -1.2 %: the integral is still settling); the pose advances again (> 0.5 m by 6 s;
    measured 0.87 m total).
    """
    tr = _obstacle_run()
    aft = _mask(tr, 3.0 + DT)
    assert np.max(tr['v'][aft]) / 0.3 < 1.45
    assert abs(_mean(tr, 'v', 5.0) / 0.3 - 1.0) < 0.03
    assert tr['x'][-1] - tr['x'][_mask(tr, 0.0, 3.0)][-1] > 0.5


@functools.lru_cache(maxsize=None)
def _lift_run():
    return _held(WheelPlant(), 0.3, 0.0, 4.0, events=(Lift(2.0, 2.5),))


def test_lift_spins_the_wheels_without_moving_the_robot():
    """
    Check the lifted interval (0.3 m/s held, lifted 2.0-2.5 s).

    The pose does not change (exactly; measured 0), the body speed is 0, and the encoders'
    wheel travel grows at the commanded 0.3 m/s within 6 % on each wheel (measured 0.2898 m/s:
    -3.4 %, the free wheel's loop without the body's load).
    """
    tr = _lift_run()
    m = _mask(tr, 2.0 + DT, 2.5)
    for name in ('x', 'y', 'yaw'):
        assert np.ptp(tr[name][m]) == 0.0
    assert np.all(tr['v'][m] == 0.0)
    t = tr['t'][m]
    for name in ('s_r', 's_l'):
        rate = (tr[name][m][-1] - tr[name][m][0]) / (t[-1] - t[0])
        assert abs(rate / 0.3 - 1.0) < 0.06


def test_touchdown_shares_the_wheels_momentum():
    """
    Check the touchdown at 2.5 s: continuous speed (momentum shared), no NaN.

    The first sample after touchdown is within 0.1 m/s of the speed before the lift (measured
    0.2247 vs 0.2855: 0.061), the next 0.5 s stay within 0.5 x the command (measured max 0.393,
    a 31 % kick), the mean over [3.5, 4] s within 3 % of 0.3 (measured -0.4 %). The exact
    momentum share: wheels at rim speeds (0.3, 0.3) dropped with no duty give the body
    v = J_r (v_r + v_l) / (m + 2 J_r), J_r = (J_wheel + N^2 J_rotor) / r^2 = 0.0307 m/s (to 1e-8
    after 1 ns: the back-EMF and friction decelerate it by ~2 m/s^2).
    """
    tr = _lift_run()
    assert np.all(np.isfinite(np.column_stack([tr[c] for c in COLS])))
    lf = np.nonzero(_mask(tr, 2.0 + DT, 2.5))[0]
    before, after = tr['v'][lf[0] - 1], tr['v'][lf[-1] + 1]
    assert abs(after - before) < 0.1
    m = _mask(tr, 2.5 + DT, 3.0)
    assert np.max(np.abs(tr['v'][m] - 0.3)) < 0.15
    assert abs(_mean(tr, 'v', 3.5) / 0.3 - 1.0) < 0.03
    # the momentum share itself
    plant = WheelPlant()
    base = WheelBase(plant, effects=BaseEffects())
    base.reset()
    cfg = base._config(plant.payload, plant.floor)
    base._free = [0.3, 0.3]
    base._was_lifted = True
    base._mechanics(cfg, (0.0, 0.0), 15.5, 'floor', 1e-9, 0.115)
    mo, gb, bo, r = Motor(), Gearbox(), Body(), 0.035
    j_r = (bo.wheel_inertia + gb.ratio ** 2 * mo.rotor_inertia) / r ** 2
    v_share = j_r * 0.6 / (bo.base_mass + bo.top_mass + 2.0 * j_r)
    assert base.s[3] == pytest.approx(v_share, abs=1e-8)
    assert abs(base.s[4]) < 1e-9


# --- battery -----------------------------------------------------------------------------------

def test_battery_events_change_the_conditions_as_documented():
    """
    Check conditions_at under a BatteryRamp and a PlantChange (linear ramp, held ends).

    16.8 V ramping to 13.2 V over [1, 3] s: 16.8 at 0 and 1 s, 15.0 at 2 s, 13.2 from 3 s on
    (1e-12). A PlantChange to 14 V at 2 s then a ramp to 12 V over [3, 5] s: 16.8 before 2 s,
    14.0 on [2, 3], 13.0 at 4 s, 12.0 from 5 s on; contact stays 'floor'.
    """
    base = WheelBase(WheelPlant(battery_voltage=16.8), events=(BatteryRamp(1.0, 3.0, 13.2),))
    for t, volt in ((0.0, 16.8), (1.0, 16.8), (2.0, 15.0), (2.5, 14.1), (3.0, 13.2),
                    (10.0, 13.2)):
        assert base.conditions_at(t)[2] == pytest.approx(volt, abs=1e-12)
    base = WheelBase(WheelPlant(battery_voltage=16.8),
                     events=(BatteryRamp(3.0, 5.0, 12.0), PlantChange(2.0, battery_voltage=14.0)))
    for t, volt in ((0.0, 16.8), (1.99, 16.8), (2.0, 14.0), (3.0, 14.0), (4.0, 13.0),
                    (5.0, 12.0), (6.0, 12.0)):
        payload, flr, v, contact = base.conditions_at(t)
        assert v == pytest.approx(volt, abs=1e-12)
        assert contact == 'floor'


def test_low_battery_still_reaches_the_command():
    """
    Check that at 13.2 V the PID still holds 0.3 m/s: mean over [5, 6] s within 0.5 %.

    Measured -0.34 % (the duty needed rises with the lower voltage; the integral supplies it).
    """
    tr = _held(WheelPlant(battery_voltage=13.2), 0.3, 0.0, 6.0)
    assert abs(_mean(tr, 'v', 5.0) / 0.3 - 1.0) < 0.005


def _top_speed_expected(volt, mass=0.0, rolling=0.015):
    """Full-duty steady speed from the module's equations (straight, no current limit)."""
    mo, gb, bo, r = Motor(), Gearbox(), Body(), 0.035
    n = gb.ratio
    k_cur = gb.efficiency * n * mo.torque_constant / r
    emf = mo.back_emf * n / r
    f_c = gb.coulomb_torque / r + 0.5 * rolling * (bo.base_mass + bo.top_mass + mass) * G
    # k_cur (V - emf v) / R - viscous v / r^2 - f_c = 0
    return (k_cur * volt / mo.resistance - f_c) / (k_cur * emf / mo.resistance
                                                   + gb.viscous / r ** 2)


@pytest.mark.parametrize('volt', [10.0, 13.2, 16.8])
def test_top_speed_at_full_duty_scales_with_the_voltage(volt):
    """
    Check the top speed at full duty (3 m/s asked, limits 5 m/s) against the equations.

    Mean over [2, 3] s measured 0.5994, 0.7955, 1.0160 m/s at 10, 13.2, 16.8 V; the
    closed form (k_cur V / R - F_c) / (k_cur K_e N / (r R) + c / r^2) gives these within
    0.5 % (asserted 1 %); the duty is 1 throughout that window; the ratio to the 16.8 V top
    speed is the voltage ratio within 1 % (Coulomb friction makes it not exactly
    proportional).
    """
    lim = KobukiLimits(v_max=5.0)
    tr = _held(WheelPlant(battery_voltage=volt), 3.0, 0.0, 3.0, limits=lim)
    top = _mean(tr, 'v', 2.0)
    assert top == pytest.approx(_top_speed_expected(volt), rel=0.01)
    assert np.all(tr['duty_r'][_mask(tr, 2.0)] == 1.0)
    ref = _mean(_held(WheelPlant(battery_voltage=16.8), 3.0, 0.0, 3.0, limits=lim), 'v', 2.0)
    assert top / ref == pytest.approx(volt / 16.8, rel=0.01)


# --- integration -------------------------------------------------------------------------------

def test_substeps_2_matches_substeps_8_on_a_random_sequence():
    """
    Check the default 2 mechanical substeps against 8 (30 s seeded random commands, 5 kg).

    Differences of the true state (measured): max |dv| 4.7 mm/s, RMS 1.5 mm/s, max |dw| 0.057
    rad/s, RMS 0.018 rad/s, max position 24 mm (over a 7 m path), max heading 0.03 rad.
    Asserted: 8 mm/s, 2.5 mm/s, 0.09 rad/s, 0.03 rad/s, 40 mm, 0.06 rad. Most of it is not
    integration error but the encoder quantization the PID sees (a tick earlier or later):
    16 vs 8 substeps differ as much. The runs differ at all (> 0.1 mm/s); a coarser
    integration shows: 1 substep vs 16 gives max |dv| 14.2 mm/s (measured), over the bound.
    """
    a, b = _random_run(2), _random_run(8)
    dv, dw = a['v'] - b['v'], a['w'] - b['w']
    dyaw = np.angle(np.exp(1j * (a['yaw'] - b['yaw'])))
    assert np.max(np.abs(dv)) < 0.008
    assert np.sqrt(np.mean(dv ** 2)) < 0.0025
    assert np.max(np.abs(dw)) < 0.09
    assert np.sqrt(np.mean(dw ** 2)) < 0.03
    assert np.max(np.hypot(a['x'] - b['x'], a['y'] - b['y'])) < 0.04
    assert np.max(np.abs(dyaw)) < 0.06
    assert np.max(np.abs(dv)) > 1e-4


def _frictionless():
    return WheelPlant(gearbox=Gearbox(coulomb_torque=0.0, viscous=0.0),
                      floor=Floor('none', 0.0, 0.0), payload=Payload(0.0))


def _linear_constants():
    """Constants of the linear part derived from the module doc's equations."""
    mo, gb, bo, r, hb = Motor(), Gearbox(), Body(), 0.035, 0.115
    n = gb.ratio
    j = bo.wheel_inertia + n * n * mo.rotor_inertia
    k_cur = gb.efficiency * n * mo.torque_constant / r      # rim force per ampere
    emf = mo.back_emf * n / r                               # volts per rim m/s
    c_emf = k_cur * emf / mo.resistance                     # back-EMF damping per wheel
    mass = bo.base_mass + bo.top_mass + 2.0 * j / r ** 2
    inertia = bo.base_yaw_inertia + bo.top_yaw_inertia + j * 2.0 * hb * hb / r ** 2
    return emf, c_emf, mass, inertia, hb


@pytest.mark.parametrize('turn', [False, True])
def test_linear_part_is_integrated_exactly(turn):
    """
    Check the exponential integrator against the analytic first-order solution.

    Friction zeroed, payload none (centre of mass on the axle), duty 0.1 (1 A at rest: the 3 A
    limit is never reached). The module doc's equations reduce to M v' = 2 (k_i / R)(u V -
    k_e v) (straight, u on both wheels) and I w' = 2 h (k_i / R)(u V - k_e h w) (u, -u):
    v = u V / k_e (1 - exp(-t / tau)), tau = M R / (2 k_i k_e) = 24.2 ms, and w the same with
    h = d / 2 (24.4 ms). Over 2 s of 5 ms mechanical steps the error is below 1e-9 relative to
    the final value (measured 7e-16 and 9e-16); the other channel stays 0; the position
    (trapezoidal over a step) within 2e-5 m of the analytic integral (measured 8.2e-6 m).
    """
    plant = _frictionless()
    base = WheelBase(plant, effects=BaseEffects())
    base.reset()
    cfg = base._config(plant.payload, plant.floor)
    emf, c_emf, mass, inertia, hb = _linear_constants()
    u, volt, h = 0.1, 15.5, 0.005
    if turn:
        final, tau = u * volt / (emf * hb), inertia / (2.0 * hb * hb * c_emf)
    else:
        final, tau = u * volt / emf, mass / (2.0 * c_emf)
    assert 0.02 < tau < 0.03
    worst = 0.0
    for k in range(400):
        base._mechanics(cfg, (u, -u) if turn else (u, u), volt, 'floor', h, hb)
        assert max(abs(i) for i in base.current) < 3.0
        t = (k + 1) * h
        got = base.s[4] if turn else base.s[3]
        worst = max(worst, abs(got - final * (1.0 - math.exp(-t / tau))))
    assert worst < 1e-9 * final
    assert abs(base.s[3] if turn else base.s[4]) < 1e-12
    if not turn:
        x_exact = final * (t - tau * (1.0 - math.exp(-t / tau)))
        assert abs(base.s[0] - x_exact) < 2e-5


# --- determinism, validation -----------------------------------------------------------------

def test_determinism_and_seeded_sensing_noise():
    """
    Check that a seed fixes the trace and another seed changes only the sensing.

    Every Kobuki effect plus 5 mm/s, 0.01 rad/s velocity noise, (0.3, 0.5) held 3 s: seeds
    3 and 3 give identical arrays; seed 4 gives the same true state (open loop) and measured
    v differing by up to 0.02 m/s (measured 0.0199; asserted > 1 mm/s).
    """
    eff = BaseEffects.kobuki(velocity_noise=(0.005, 0.01))
    cmds = [(0.3, 0.5)] * 150
    a = _drive_commands(WheelPlant(), cmds, effects=eff, seed=3)
    b = _drive_commands(WheelPlant(), cmds, effects=eff, seed=3)
    c = _drive_commands(WheelPlant(), cmds, effects=eff, seed=4)
    assert all(np.array_equal(a[k], b[k]) for k in COLS)
    assert all(np.array_equal(a[k], c[k]) for k in ('x', 'y', 'yaw', 'v', 'w'))
    assert np.max(np.abs(a['v_odom'] - c['v_odom'])) > 1e-3


@pytest.mark.parametrize('build, match', [
    (lambda: Body(base_mass=-1.0), 'base_mass must be > 0'),
    (lambda: Payload(mass=-0.5), 'mass must be > 0'),
    (lambda: Gearbox(efficiency=1.2), 'efficiency must be <= 1'),
    (lambda: FirmwarePid(rate=5.0), r'rate must be in \[10, 2000\]'),
    (lambda: FirmwarePid(rate=2500.0), r'rate must be in \[10, 2000\]'),
    (lambda: WheelPlant(substeps=0), 'substeps must be an integer'),
    (lambda: Payload(5.0, x=0.3), 'within 0.2 m of the axle'),
    (lambda: BatteryRamp(2.0, 2.0, 13.0), 't1 > t0'),
    (lambda: BatteryRamp(2.0, 1.0, 13.0), 't1 > t0'),
    (lambda: floor('ice'), "unknown floor 'ice'"),
    (lambda: pid_preset('stiff'), "unknown PID preset 'stiff'"),
    (lambda: WheelPlant(battery_voltage=20.0), r'battery_voltage must be in \[6, 17\]'),
    (lambda: Obstacle(3.0, 3.0), 't1 > t0'),
    (lambda: Lift(1.0, 0.5), 't1 > t0'),
    (lambda: WheelBase(events=('not an event',)), 'unknown plant event'),
])
def test_bad_parameters_raise(build, match):
    """Check that each bad parameter raises ValueError with a message naming the problem."""
    with pytest.raises(ValueError, match=match):
        build()


# --- couplings ---------------------------------------------------------------------------------

def _turn(x, pid=None):
    plant = WheelPlant(payload=Payload(5.0, x=x), pid=pid if pid is not None else FirmwarePid())
    return _held(plant, 0.3, 1.5, 10.0)


def test_payload_off_the_axle_couples_the_channels():
    """
    Check that 5 kg at x = 0.05 m changes what a turning robot (0.3 m/s, 1.5 rad/s) needs.

    The couplings come out of the rigid-body equations by themselves: the centripetal term
    m b_x w^2 (theta3) pushes forward and m b_x v w (theta5) resists the turn. With the factory
    PID the integral removes the speed error (|dv| measured 3e-5 m/s, asserted < 3e-4), and the
    effort shows it: over [6, 10] s the sum of the duties drops by m b_x w^2 R / (k_i V) =
    0.0052 (measured 0.0059, asserted within 25 %) and their difference rises by m b_x v w R /
    (h k_i V) = 0.0090 (measured 0.00895, asserted within 5 %). With a P-only loop (I = 0) the
    steady speeds differ: dw measured -4.8 mrad/s (asserted -7.2 to -2.4), dv +0.38 mm/s (> 0).
    """
    cen, off = _turn(0.0), _turn(0.05)

    def eff(tr):
        m = _mask(tr, 6.0)
        return (np.mean(tr['duty_r'][m] + tr['duty_l'][m]),
                np.mean(tr['duty_r'][m] - tr['duty_l'][m]))
    (s0, d0), (s1, d1) = eff(cen), eff(off)
    mo, gb = Motor(), Gearbox()
    k_i = gb.efficiency * gb.ratio * mo.torque_constant / 0.035
    mbx = 5.0 * 0.05
    pred_sum = -mbx * 1.5 ** 2 * mo.resistance / (k_i * 15.5)
    pred_diff = mbx * 0.3 * 1.5 / 0.115 * mo.resistance / (k_i * 15.5)
    assert s1 - s0 == pytest.approx(pred_sum, rel=0.25)
    assert d1 - d0 == pytest.approx(pred_diff, rel=0.05)
    assert abs(_mean(off, 'v', 6.0) - _mean(cen, 'v', 6.0)) < 3e-4
    p_only = FirmwarePid(i=0.0)
    cen_p, off_p = _turn(0.0, p_only), _turn(0.05, p_only)
    dw = _mean(off_p, 'w', 6.0) - _mean(cen_p, 'w', 6.0)
    dv = _mean(off_p, 'v', 6.0) - _mean(cen_p, 'v', 6.0)
    assert -0.0072 < dw < -0.0024
    assert dv > 0.0
