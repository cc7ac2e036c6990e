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
The ROS-free application layer: what runs the numeric core on a robot or in a simulation.

It imports :mod:`kobuki_mrac.core` and itself only (no rclpy, no message types, no tools); the
nodes and the tools import it.

- :mod:`.supervisor`: the adaptation supervisor (fallback to the fixed compensator).
- :mod:`.simulation`: the offline closed loop with the supervisor in it.
- :mod:`.velocity_request`: the drop-in mode's held velocity requests.
- :mod:`.excitation`, :mod:`.calibration`: the calibration run's commands and its verdict.
- :mod:`.compensator_loop`, :mod:`.kinematic_loop`: the decisions of the two controller nodes
  (pairing by stamp, watchdogs, suspect holds, resume, diagnostics).
- :mod:`.schedule`: the grid of stamps on a clock that may jump, the reference schedule.
- :mod:`.fake_base`: the fake base's covariances and wheel joints.
- :mod:`.guard` (input checks), :mod:`.sync` (stamp matching), :mod:`.telemetry` (counters,
  log lines, rejection tallies): shared by the loops.
- :mod:`.topics`: the names of the chain's topics and services (nodes, recorders, tools).

The nodes (:mod:`kobuki_mrac.nodes`) declare parameters, convert messages, call these and
publish what they return.
"""
