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
ROS-free application layer of kobuki_mrac: what the nodes and tools do, without a middleware.

- :mod:`.velocity_request`: the drop-in mode (velocity requests from any source, held with a
  timeout and run through the compensator once per odometry sample);
- :mod:`.excitation`: the bounded excitation of ``kobuki_mrac calibrate`` and its geofence.

Layering: ``core`` <- ``app`` <- nodes and tools <- cli. Nothing here imports ROS.
"""
