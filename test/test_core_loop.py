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

"""The one closed-loop step (kobuki_mrac.core.loop.ControlStep) of simulate, replay, compute."""

import numpy as np

from kobuki_mrac.core.dfl import DflController
from kobuki_mrac.core.kinematic import KinematicController
from kobuki_mrac.core.loop import ControlStep
from kobuki_mrac.core.model import KobukiLimits, theta_set
from kobuki_mrac.core.mrac import MracCompensator
from kobuki_mrac.core.scenarios import get_scenario
from kobuki_mrac.core.sim import make_base, SimConfig, simulate, TRACE_COLUMNS


class _Watcher:
    """Records the supervisor calls."""

    def __init__(self):
        self.calls = []

    def prepare(self, comp):
        self.calls.append(('prepare', comp, comp.delta[:]))

    def update(self, t, u_c, out, comp):
        self.calls.append((t, u_c, out, comp))


def test_the_step_runs_the_law_the_compensator_and_the_supervisor_in_order():
    sc = get_scenario('kobuki-eight')
    watcher = _Watcher()
    comp = MracCompensator(theta_set('kobuki_nominal'), 'mrac', limits=KobukiLimits(), dt=0.02)
    step = ControlStep(KinematicController(limits=KobukiLimits()), comp, watcher)
    step.reset((0.0, 0.0))
    ref = sc.trajectory().sample(1.0)
    ko, out = step.update(1.0, (ref.x + 0.05, ref.y, ref.yaw), (0.1, 0.0), ref)
    assert watcher.calls == [('prepare', comp, [0.0] * 8), (1.0, (ko.v_c, ko.w_c), out, comp)]
    assert ko.e1 != 0.0 and np.isfinite(out.v_cmd)


def test_reset_with_a_pose_resets_the_kinematic_law_too():
    lim = KobukiLimits()
    dfl = DflController(None, lim, 0.02)
    step = ControlStep(dfl, MracCompensator(theta_set('kobuki_nominal'), 'kinematic',
                                            limits=lim, dt=0.02))
    step.reset((0.3, 0.0), (0.0, 0.0, 0.0))
    assert dfl.xi == 0.3
    step.reset((0.1, 0.0))  # the compensator only (replay, compute)
    assert dfl.xi == 0.3


def test_drive_measures_steps_and_commands_the_base_as_simulate_does():
    """Three periods by hand with drive() give simulate's first rows, to the bit."""
    sc = get_scenario('kobuki-eight')
    tr = simulate(sc, SimConfig(controller='mrac', duration=0.04))
    base = make_base(sc)
    s0 = sc.start_state()
    base.reset(s0)
    step = ControlStep(KinematicController(limits=sc.limits),
                       MracCompensator(sc.theta0, 'mrac', sc.mrac_gains, sc.rls_gains,
                                       sc.limits, sc.dt))
    step.reset((s0[3], s0[4]), s0[:3])
    i_cmd = TRACE_COLUMNS.index('v_cmd')
    for k in range(3):
        m, ko, out = step.drive(base, k * sc.dt, sc.trajectory().sample(k * sc.dt))
        assert (out.v_cmd, out.w_cmd) == tuple(tr.data[k, i_cmd:i_cmd + 2])
        assert tuple(m[1:]) == tuple(tr.data[k, TRACE_COLUMNS.index('x_odom'):][:5])
        base.step(sc.dt)
