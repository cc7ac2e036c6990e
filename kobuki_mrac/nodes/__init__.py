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
rclpy nodes of kobuki_mrac: thin ROS 2 wrappers over :mod:`kobuki_mrac.core`.

- :mod:`.trajectory_generator`: the reference ``q_r, (v_r, w_r)`` on ``trajectory/reference``.
- :mod:`.kinematic_controller`: ``odom`` + reference -> ``u_c`` on ``kinematic/cmd_vel``.
- :mod:`.mrac_compensator`: ``u_c`` + ``odom`` -> ``cmd_vel`` (section 4 MRAC).
- :mod:`.fake_kobuki`: the simulated base (:class:`kobuki_mrac.core.base.KobukiBase`), with an
  optional lockstep mode that owns ``/clock``.
- :mod:`.chain`: the four nodes and a trace recorder in one process.

Shared pieces: :mod:`.qos` (QoS by role), :mod:`.parameters` (parameter declaration and
validation), :mod:`.params` (the four nodes' parameters and the configurations they build),
:mod:`.convert` (message <-> core conversions), :mod:`.runner` (``main()``, counted throttled
logging). The decisions the nodes take (stamp matching, input checks,
watchdogs, the trajectory clock, the fake base's reports) are in the ROS-free
:mod:`kobuki_mrac.app`; the nodes declare parameters, convert messages and publish.
"""
