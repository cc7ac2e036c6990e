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

"""config/nav2.yaml and launch/nav2.launch.xml: what ships is what the benchmark measures."""

from pathlib import Path
from xml.etree import ElementTree

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]


def test_launch_file_wires_the_compensator_behind_nav2():
    root = ElementTree.parse(ROOT / 'launch' / 'nav2.launch.xml').getroot()
    assert root.tag == 'launch'
    args = {a.get('name'): a.get('default') for a in root.findall('arg')}
    assert args['input'] == 'cmd_vel' and args['output'] == 'commands/velocity'
    assert args['params_file'].endswith('/config/nav2.yaml')
    (node,) = root.findall('node')
    assert (node.get('pkg'), node.get('exec')) == ('kobuki_mrac', 'mrac_compensator')
    remaps = {r.get('from'): r.get('to') for r in node.findall('remap')}
    assert remaps == {'cmd_vel_in': '$(var input)', 'cmd_vel': '$(var output)',
                      'odom': '$(var odom)'}
    params = [p.get('from') for p in node.findall('param') if p.get('from')]
    assert params == ['$(var params_file)', '$(var calibration)']
    assert args['use_sim_time'] == 'false'


def test_nav2_config_is_the_drop_in_mode():
    p = yaml.safe_load((ROOT / 'config' / 'nav2.yaml').read_text())
    ps = p['/**/mrac_compensator']['ros__parameters']
    assert ps['input_mode'] == 'velocity' and ps['enable_stamped_cmd_vel'] is False
    assert 0.2 < ps['request_timeout'] < 0.6


@pytest.mark.ros
def test_nav2_config_loads_and_matches_the_benchmark():
    import rclpy
    from rclpy.context import Context

    from kobuki_mrac.core.velocity_profiles import dropin_gains
    from kobuki_mrac.core.wheel_integral import WheelIntegral
    from kobuki_mrac.nodes.mrac_compensator import MracCompensatorNode
    ctx = Context()
    rclpy.init(context=ctx, args=['--ros-args', '--params-file',
                                  str(ROOT / 'config' / 'nav2.yaml')])
    try:
        node = MracCompensatorNode(context=ctx)
        try:
            gains, rls = dropin_gains()
            assert node.config.gains == gains and node.config.rls == rls
            assert node.config.mode == 'mrac'  # before a calibration: no inverse
            assert node.config.integral == WheelIntegral()
            assert node.compensator.integral is None
            assert node.requests.policy.timeout == 0.5
            assert node.count_subscribers('cmd_vel_in') == 1
            assert node.count_subscribers('kinematic/cmd_vel') == 0
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
