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
Named scenarios: the paper's section 5 runs and the Kobuki cases the package is judged on.

``kobuki_mrac scenarios`` lists them. Every scenario fixes the trajectory, the true plant (and
its changes over time), the controller's initial estimate, the limits, the start state, the
duration and the window its metrics are taken over.
"""

from dataclasses import dataclass, field, replace
from typing import Callable

from kobuki_mrac.core.base import BaseEffects, scheduled_theta, StepDisturbance, ThetaChange
from kobuki_mrac.core.model import KobukiLimits, Theta, theta_set
from kobuki_mrac.core.mrac import MracGains, PAPER_GAINS
from kobuki_mrac.core.names import lookup
from kobuki_mrac.core.rls import PAPER_RLS, RlsGains
from kobuki_mrac.core.trajectory import Circle, Lemniscate, RoundedSquare
from kobuki_mrac.core.wheels import (BatteryRamp, Body, floor, Lift, Obstacle, Payload,
                                     pid_preset, PlantChange, WheelPlant)

__all__ = ['Scenario', 'scenario_names', 'get_scenario', 'PAYLOAD_FACTORS', 'PAYLOAD',
           'FAULT_SCENARIOS', 'robustness_family', 'draw_physical']

#: initial estimate of the Kobuki scenarios, relative to the truth
_ESTIMATE_ERROR = (1.3, 0.8, 1.0, 1.0, 1.0, 1.0)


@dataclass(frozen=True)
class Scenario:
    """
    A closed-loop test case.

    Attributes
    ----------
    name, description : str
        Identification.
    trajectory : callable
        Builds the reference trajectory (a factory, so scenarios stay immutable).
    theta_true : Theta
        True plant at t = 0.
    theta0 : Theta
        Controller's initial estimate.
    limits : KobukiLimits
        Limits of the controller and of the base.
    duration : float
        Length of the run [s].
    window : tuple of float
        Metrics window ``(t0, t1)`` [s].
    schedule : tuple of ThetaChange
        Plant changes.
    disturbances : tuple of StepDisturbance
        Input disturbances.
    effects : BaseEffects
        Command path and sensing of the simulated base (every Kobuki effect on the kobuki-* and
        fault scenarios, none on the paper's).
    plant : str
        The default plant: ``wheels`` (core.wheels) or ``theta`` (core.base).
    wheel_plant : WheelPlant
        The wheel plant at t = 0.
    events : tuple
        Wheel plant events (payload, floor, battery, obstacle, lift).
    fault : tuple of float or None
        ``(t0, t1)`` of the fault a fault scenario is about; tracking must be back 5 s after.
    mrac_gains, rls_gains : MracGains, RlsGains or None
        The compensator's gains for this scenario (None: the robot defaults); the paper's
        scenarios use :data:`kobuki_mrac.core.mrac.PAPER_GAINS` and ``PAPER_RLS``.
    supervised : bool
        Run with the adaptation supervisor, as on the robot (the paper's scenarios reproduce
        the paper's scheme: without it).
    start : tuple of float or None
        Start state ``[x, y, yaw, v, w]``; None: at rest on the reference's initial pose.
    dt : float
        Control period [s].

    """

    name: str
    description: str
    trajectory: Callable
    theta_true: Theta
    theta0: Theta
    limits: KobukiLimits
    duration: float
    window: tuple
    schedule: tuple = ()
    disturbances: tuple = ()
    effects: BaseEffects = field(default_factory=BaseEffects)
    start: tuple = None
    dt: float = 0.02
    plant: str = 'theta'
    wheel_plant: WheelPlant = field(default_factory=WheelPlant)
    events: tuple = ()
    fault: tuple = None
    mrac_gains: MracGains = None
    rls_gains: RlsGains = None
    supervised: bool = True

    def start_state(self):
        """
        Return the start state ``[x, y, yaw, v, w]``.

        Returns
        -------
        tuple of float
            The given start, or at rest on the reference's initial pose.

        """
        if self.start is not None:
            return tuple(self.start)
        r = self.trajectory().sample(0.0)
        return (r.x, r.y, r.yaw, 0.0, 0.0)

    def theta_true_at(self, t):
        """Return the true plant parameters at time ``t``."""
        return scheduled_theta(self.theta_true, self.schedule, t)


#: the `kobuki-payload` change: +5 kg slightly off the axle (theta1 x 2.4, theta2 x 2.0)
PAYLOAD_FACTORS = {'theta1': 2.4, 'theta2': 2.0, 'theta3': -0.01, 'theta5': 0.02}


#: the wheel plant's payload of ``kobuki-payload``: 5 kg (the documented maximum on a hard
#: floor), 5 cm ahead of the axle
PAYLOAD = Payload(5.0, x=0.05)


def _payload(theta):
    return theta.replace(theta1=theta.theta1 * PAYLOAD_FACTORS['theta1'],
                         theta2=theta.theta2 * PAYLOAD_FACTORS['theta2'],
                         theta3=PAYLOAD_FACTORS['theta3'], theta5=PAYLOAD_FACTORS['theta5'])


def _paper_circle():
    return Circle(radius=2.0, speed=2.0)


def _eight():
    return Lemniscate(amplitude=0.75, period_s=20.0)


def _eight_fast():
    return Lemniscate(amplitude=0.9, period_s=19.0)


def _kobuki_circle():
    return Circle(radius=1.0, speed=0.3)


def _square():
    return RoundedSquare(side=1.5, corner_length=0.8, speed=0.3)


def _scenarios():
    kob = theta_set('kobuki_nominal')
    kob0 = kob.scaled(_ESTIMATE_ERROR)
    p3dx = theta_set('pioneer3dx')
    unl = KobukiLimits.unlimited()
    lim = KobukiLimits()
    eight0 = (0.0, 0.0, _eight().sample(0.0).yaw, 0.0, 0.0)
    KOBUKI = BaseEffects.kobuki()  # noqa: N806 (a constant of this table)
    out = [
        Scenario('paper-circle', 'Section 5: circle R = 2 m, v_r = 2 m/s, w_r = 1 rad/s, '
                 'Pioneer 3-DX plant, limits off', _paper_circle, p3dx, kob, unl, 40.0,
                 (10.0, 40.0), mrac_gains=PAPER_GAINS, rls_gains=PAPER_RLS, supervised=False),
        Scenario('paper-disturbance', 'Section 5 second run: +0.5 on v_ref from 15 s, +0.5 on '
                 'w_ref from 10 s', _paper_circle, p3dx, kob, unl, 40.0, (20.0, 40.0),
                 disturbances=(StepDisturbance(15.0, dv=0.5), StepDisturbance(10.0, dw=0.5)),
                 mrac_gains=PAPER_GAINS, rls_gains=PAPER_RLS, supervised=False),
        Scenario('kobuki-eight', 'Figure eight A = 0.75 m, T = 20 s (v_r <= 0.53 m/s), Kobuki '
                 'limits, 3 laps', _eight, kob, kob0, lim, 60.0, (20.0, 60.0),
                 start=eight0, plant='wheels', effects=KOBUKI),
        Scenario('kobuki-payload', 'kobuki-eight with +5 kg slightly off the axle put on at '
                 't = 20 s', _eight, kob, kob0, lim, 60.0, (25.0, 60.0),
                 schedule=(ThetaChange(20.0, _payload(kob)),), start=eight0, plant='wheels',
                 effects=KOBUKI,
                 events=(PlantChange(20.0, payload=PAYLOAD),)),
        Scenario('kobuki-circle', 'Circle R = 1 m at 0.3 m/s for 10 minutes: not persistently '
                 'exciting', _kobuki_circle, kob, kob0, lim, 600.0, (20.0, 600.0),
                 plant='wheels', effects=KOBUKI),
        Scenario('kobuki-square', 'Rounded square (1.5 m sides, continuous curvature) at '
                 '0.3 m/s, 3 laps', _square, kob, kob0, lim, 60.0, (20.0, 60.0), plant='wheels',
                 effects=KOBUKI),
        Scenario('kobuki-eight-fast', 'Aggressive figure eight A = 0.9 m, T = 19 s, near the '
                 'Kobuki limits', _eight_fast, kob, kob0, lim, 57.0, (19.0, 57.0),
                 start=(0.0, 0.0, _eight_fast().sample(0.0).yaw, 0.0, 0.0), plant='wheels',
                 effects=KOBUKI),
        # what a TurtleBot2 meets (wheel plant only: the theta plant has no such events)
        Scenario('fault-stall', 'kobuki-eight, both wheels blocked by an obstacle from 25 s to '
                 '27 s (the current limit holds them)', _eight, kob, kob0, lim, 60.0,
                 (20.0, 60.0), start=eight0, plant='wheels', effects=KOBUKI,
                 events=(Obstacle(25.0, 27.0),),
                 fault=(25.0, 27.0)),
        Scenario('fault-lift', 'kobuki-eight, the robot lifted for 0.5 s at 25 s (wheels spin '
                 'free)', _eight, kob, kob0, lim, 60.0, (20.0, 60.0), start=eight0,
                 plant='wheels', effects=KOBUKI, events=(Lift(25.0, 25.5),), fault=(25.0, 25.5)),
        Scenario('fault-battery', 'kobuki-eight while the battery sags from 16.8 V to 13.2 V',
                 _eight, kob, kob0, lim, 60.0, (20.0, 60.0), start=eight0, plant='wheels',
                 effects=KOBUKI,
                 wheel_plant=WheelPlant(battery_voltage=16.8),
                 events=(BatteryRamp(0.0, 60.0, 13.2),), fault=(0.0, 60.0)),
        Scenario('fault-floor', 'kobuki-eight from carpet onto a hard floor at 30 s', _eight, kob,
                 kob0, lim, 60.0, (20.0, 60.0), start=eight0, plant='wheels', effects=KOBUKI,
                 wheel_plant=WheelPlant(floor=floor('carpet')),
                 events=(PlantChange(30.0, floor=floor('hard')),), fault=(30.0, 30.0)),
        Scenario('fault-payload', 'kobuki-eight with 5 kg put on at 20 s and taken off at 40 s',
                 _eight, kob, kob0, lim, 60.0, (20.0, 60.0), start=eight0, plant='wheels',
                 effects=KOBUKI,
                 events=(PlantChange(20.0, payload=PAYLOAD), PlantChange(40.0, payload=Payload())),
                 fault=(40.0, 40.0)),
    ]
    return {s.name: s for s in out}


#: the fault scenarios (wheel plant)
FAULT_SCENARIOS = ('fault-stall', 'fault-lift', 'fault-battery', 'fault-floor', 'fault-payload')


def scenario_names():
    """
    Return the names of the scenarios.

    Returns
    -------
    list of str
        In a fixed order.

    """
    return list(_scenarios())


def get_scenario(name):
    """
    Return a scenario by name.

    Parameters
    ----------
    name : str
        A name from :func:`scenario_names`.

    Returns
    -------
    Scenario
        The scenario.

    """
    return lookup(_scenarios(), name, 'scenario')


def robustness_family(base='kobuki-eight'):
    """
    Return the robustness family of wheel plants: one property at a time, and the corner.

    Around the default TurtleBot2 (factory PID, 10 ms speed filter, hard floor, one-packet
    delay): the command delay 0, 2 and 3 packets; the wheel PID gains x0.5 and x1.5; the
    integral-dominant loop (``pid_preset('integral')``) and its gains x0.5, x1.5; the speed
    filter 0, 20 and 40 ms; the friction x0 and x3; a 5 kg payload 5 cm ahead of the axle; and
    the corner with every one of them at its worst at once (gains x1.5, filter 40 ms, friction
    x3, 5 kg, 3 packets).

    Parameters
    ----------
    base : str
        The scenario they are put into.

    Returns
    -------
    list of tuple
        ``(label, Scenario)``.

    """
    sc = get_scenario(base)
    p = sc.wheel_plant

    def with_filter(plant, tau):
        return plant.replace(pid=replace(plant.pid, speed_filter=tau))

    ip = p.replace(pid=pid_preset('integral'))
    members = [(f'delay {d} packets', p, d) for d in (0, 2, 3)]
    members += [(f'PID gains x{g:g}', p.scaled(pid_gains=g), 1) for g in (0.5, 1.5)]
    members += [('integral-dominant PID', ip, 1)]
    members += [(f'integral-dominant x{g:g}', ip.scaled(pid_gains=g), 1) for g in (0.5, 1.5)]
    members += [(f'speed filter {tau * 1e3:g} ms', with_filter(p, tau), 1)
                for tau in (0.0, 0.02, 0.04)]
    members += [(f'friction x{f:g}', p.scaled(friction=f), 1) for f in (0.0, 3.0)]
    members += [('payload 5 kg', p.replace(payload=PAYLOAD), 1)]
    worst = with_filter(p.scaled(pid_gains=1.5, friction=3.0), 0.04).replace(payload=PAYLOAD)
    members += [('all at once (corner)', worst, 3)]
    return [(label, replace(sc, name=f'{base} [{label}]', wheel_plant=plant,
                            effects=replace(sc.effects, command_delay=delay)))
            for label, plant, delay in members]


def draw_physical(rng, base='kobuki-eight'):
    """
    Draw one wheel plant for the Monte-Carlo over physical parameters.

    Total mass 2.5-10 kg (the TurtleBot2 structure 0-2.6 kg and a payload make up the rest, the
    payload anywhere within 8 cm of the axle), the floor (hard or carpet) and the friction
    x0.5-x2, the battery 13-16.8 V, the wheel PID gains x0.5-x1.5 (factory or
    integral-dominant), the speed filter 0-30 ms, the encoder speed noise 0-5 mm/s, the gyro
    noise 0-0.005 rad/s and its bias +-0.003 rad/s.

    Parameters
    ----------
    rng : numpy.random.Generator
        The draws' source.
    base : str
        The scenario the plant is put into.

    Returns
    -------
    tuple
        ``(Scenario, dict)``: the scenario and what was drawn.

    """
    sc = get_scenario(base)
    p = sc.wheel_plant
    total = float(rng.uniform(2.5, 10.0))
    top = float(min(2.6, max(0.0, total - p.body.base_mass) * rng.uniform(0.0, 1.0)))
    load = max(0.0, total - p.body.base_mass - top)
    px, py = (float(x) for x in rng.uniform(-0.08, 0.08, 2))
    flr = floor('carpet' if rng.uniform() < 0.5 else 'hard')
    friction = float(rng.uniform(0.5, 2.0))
    volt = float(rng.uniform(13.0, 16.8))
    gains = float(rng.uniform(0.5, 1.5))
    kind = 'integral' if rng.uniform() < 0.3 else 'factory'
    tau = float(rng.uniform(0.0, 0.03))
    v_noise = float(rng.uniform(0.0, 0.005))
    g_noise = float(rng.uniform(0.0, 0.005))
    g_bias = float(rng.uniform(-0.003, 0.003))
    plant = WheelPlant(body=Body(top_mass=top, top_yaw_inertia=0.03 * top / 2.6),
                       payload=Payload(load, px, py), floor=flr, battery_voltage=volt,
                       pid=replace(pid_preset(kind), speed_filter=tau)).scaled(
                           pid_gains=gains, friction=friction)
    eff = replace(sc.effects, velocity_noise=(v_noise, 0.0), gyro_noise=g_noise, gyro_bias=g_bias)
    drawn = {'total_mass': total, 'top_mass': top, 'payload': load, 'payload_x': px,
             'payload_y': py, 'floor': flr.name, 'friction': friction, 'battery': volt,
             'pid': kind, 'pid_gains': gains, 'speed_filter': tau, 'velocity_noise': v_noise,
             'gyro_noise': g_noise, 'gyro_bias': g_bias}
    return replace(sc, wheel_plant=plant, effects=eff), drawn
