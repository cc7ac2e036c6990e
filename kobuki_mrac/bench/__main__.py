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
``python -m kobuki_mrac.bench``: the bench's command line and its node entry points.

- ``--relay odom|command [--ros-args ...]``: a bare relay node (the latency section's
  reference, :func:`kobuki_mrac.bench.ros.relay_main`);
- ``--profile-node TARGET OUTFILE [--ros-args ...]``: one node under cProfile
  (:func:`kobuki_mrac.bench.ros.profiled_node_main`);
- anything else: the options of ``kobuki_mrac bench`` (:func:`kobuki_mrac.bench.cli.main`).
"""

import sys

from kobuki_mrac.bench.cli import main
from kobuki_mrac.bench.ros import profiled_node_main, relay_main

if __name__ == '__main__':
    if len(sys.argv) > 1 and sys.argv[1] == '--relay':
        sys.exit(relay_main(sys.argv[1:]))
    if len(sys.argv) > 3 and sys.argv[1] == '--profile-node':
        sys.exit(profiled_node_main(sys.argv[1:]))
    sys.exit(main(sys.argv[1:]))
