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
A node process loads no library that only the tools need (a TurtleBot2's netbook pays for it).

scipy (identification, gain tuning, the rounded square's arc length), matplotlib (figures),
rosbags and mcap (bags) are the tools' imports: each node module is imported in a fresh
interpreter and the loaded top-level packages are read. Loading scipy alone costs about
50 MB of resident memory per process (measured: 105 MB with it, 56 MB without, the node
modules imported).
"""

import json
import subprocess
import sys

import pytest

NODES = ('kobuki_mrac.nodes.mrac_compensator', 'kobuki_mrac.nodes.kinematic_controller',
         'kobuki_mrac.nodes.trajectory_generator', 'kobuki_mrac.nodes.fake_kobuki')
TOOLS_ONLY = ('scipy', 'matplotlib', 'rosbags', 'mcap')


def _loaded(module):
    code = (f'import sys, json, {module}; '
            'print(json.dumps(sorted({m.split(".")[0] for m in sys.modules})))')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=120, check=True)
    return set(json.loads(out.stdout.strip().splitlines()[-1]))


@pytest.mark.parametrize('module', NODES)
def test_node_module_loads_no_tool_library(module):
    loaded = _loaded(module)
    assert 'rclpy' in loaded  # the check itself sees what is imported
    assert not loaded & set(TOOLS_ONLY), sorted(loaded & set(TOOLS_ONLY))


def test_the_cli_loads_no_tool_library_before_a_tool_runs():
    # kobuki_mrac bringup runs the nodes in the CLI's process: the CLI and its helpers
    # (tools.common imports kobuki_mrac.bag.errors) must not load the bag libraries
    loaded = _loaded('kobuki_mrac.cli')
    assert not loaded & set(TOOLS_ONLY), sorted(loaded & set(TOOLS_ONLY))


def test_the_check_sees_a_tool_library():
    # the same probe on a tool module reports scipy: the test above can fail
    assert 'scipy' in _loaded('kobuki_mrac.bag.identify')
