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


"""The offline closed loop as it runs on the robot: the core simulator with the supervisor."""

from kobuki_mrac.app.supervisor import AdaptationSupervisor
from kobuki_mrac.core.sim import SimConfig, simulate

__all__ = ['simulate_supervised']


def simulate_supervised(scenario, config=None, supervisor=None):
    """
    Run a scenario in closed loop with the adaptation supervisor watching the compensator.

    Parameters
    ----------
    scenario : Scenario
        What to run.
    config : SimConfig, optional
        Controller choice and overrides.
    supervisor : SupervisorParams, optional
        Its thresholds (default: the robot defaults); ``enabled=False`` runs unsupervised.

    Returns
    -------
    Trace
        As :func:`kobuki_mrac.core.sim.simulate`; ``meta['supervisor']`` holds the number of
        fallbacks and the state changes. A scenario with ``supervised=False`` (the paper's)
        runs without the supervisor.

    """
    cfg = config if config is not None else SimConfig()
    if not scenario.supervised:
        return simulate(scenario, cfg)
    sup = AdaptationSupervisor(supervisor, scenario.dt)
    return simulate(scenario, cfg, supervisor=sup)
