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
The launch files under ``launch/`` (XML frontend), checked without ``launch``.

``launch`` / ``launch_ros`` are not installable from the registry this project builds from, so
each file is parsed here: every ``<arg>`` has a default and a description, the file takes the
``namespace``, ``params_file`` and ``use_sim_time`` arguments, every ``<node>`` names one of our
installed executables under its own node name, every params file exists and parses as ROS
parameters of that node (rclpy's parser; every name it sets is a parameter the node declares),
and every remap names a topic that node really publishes or subscribes (the node is built here
and its topics read back). Substitutions other than ``$(var ...)`` and
``$(find-pkg-share kobuki_mrac)`` are refused, so that nothing here goes unchecked.
"""

import importlib.metadata
from pathlib import Path
import re
from xml.etree import ElementTree

import pytest

ROOT = Path(__file__).resolve().parents[1]
LAUNCH_FILES = sorted((ROOT / 'launch').glob('*.launch.xml'))
NODE_CLASSES = {
    'trajectory_generator': ('kobuki_mrac.nodes.trajectory_generator', 'TrajectoryGenerator'),
    'kinematic_controller': ('kobuki_mrac.nodes.kinematic_controller',
                             'KinematicControllerNode'),
    'mrac_compensator': ('kobuki_mrac.nodes.mrac_compensator', 'MracCompensatorNode'),
    'fake_kobuki': ('kobuki_mrac.nodes.fake_kobuki', 'FakeKobuki'),
}
_SUBST = re.compile(r'\$\(([^)]*)\)')


def _resolve(text, args, share):
    def one(m):
        words = m.group(1).split()
        if words[0] == 'var' and len(words) == 2:
            assert words[1] in args, f'$(var {words[1]}) names no <arg>'
            return _resolve(args[words[1]], args, share)
        if words == ['find-pkg-share', 'kobuki_mrac']:
            return str(share)
        raise AssertionError(f'unchecked substitution $({m.group(1)})')
    return _SUBST.sub(one, text)


def _installed_executables():
    eps = importlib.metadata.distribution('kobuki_mrac').entry_points
    return {ep.name for ep in eps if ep.group == 'console_scripts'}


def parse_launch(path, share=ROOT):
    """
    Return the arguments and nodes of an XML launch file, substitutions resolved (defaults).

    Returns
    -------
    tuple
        ``(args, nodes)``: ``{name: (default, description)}`` and a list of dicts with
        ``pkg``, ``exec``, ``name``, ``namespace``, ``params_files``, ``params``, ``remaps``.

    """
    root = ElementTree.parse(path).getroot()
    assert root.tag == 'launch'
    args = {}
    for a in root.iter('arg'):
        args[a.get('name')] = (a.get('default'), a.get('description'))
    defaults = {k: v[0] for k, v in args.items()}
    nodes = []
    for n in root.iter('node'):
        nodes.append({
            'pkg': n.get('pkg'), 'exec': n.get('exec'), 'name': n.get('name'),
            'namespace': _resolve(n.get('namespace', ''), defaults, share),
            'params_files': [_resolve(p.get('from'), defaults, share)
                             for p in n.findall('param') if p.get('from')],
            'params': {p.get('name'): _resolve(p.get('value'), defaults, share)
                       for p in n.findall('param') if p.get('name')},
            'remaps': [(_resolve(r.get('from'), defaults, share),
                        _resolve(r.get('to'), defaults, share)) for r in n.findall('remap')],
        })
    return args, nodes


def test_there_are_the_three_launch_files():
    names = ['fake.launch.xml', 'nav2.launch.xml', 'turtlebot2.launch.xml']
    assert [p.name for p in LAUNCH_FILES] == names


@pytest.mark.parametrize('path', LAUNCH_FILES, ids=lambda p: p.name)
def test_launch_file_arguments(path):
    args, nodes = parse_launch(path)
    for name in ('namespace', 'params_file', 'use_sim_time'):
        assert name in args, f'{path.name} has no <arg name="{name}">'
    for name, (default, description) in args.items():
        assert default is not None and description, f'{path.name}: arg {name}'
    for node in nodes:
        assert node['params'].get('use_sim_time') == args['use_sim_time'][0]
        assert node['namespace'] == args['namespace'][0]
    preset = Path(_resolve(args['params_file'][0], {}, ROOT))
    assert preset.name == path.name.replace('.launch.xml', '.yaml')


@pytest.mark.ros
@pytest.mark.parametrize('path', LAUNCH_FILES, ids=lambda p: p.name)
def test_launch_file_nodes_params_and_remaps_are_real(path):
    import importlib
    import os

    import rclpy
    from rclpy.context import Context
    from rclpy.parameter import Parameter, parameter_dict_from_yaml_file
    import yaml

    from kobuki_mrac.presets import file_parameters
    _, nodes = parse_launch(path)
    assert nodes
    exes = _installed_executables()
    expected = {'fake.launch.xml': set(NODE_CLASSES), 'nav2.launch.xml': {'mrac_compensator'},
                'turtlebot2.launch.xml': set(NODE_CLASSES) - {'fake_kobuki'}}[path.name]
    assert {n['exec'] for n in nodes} == expected
    ctx = Context()
    rclpy.init(context=ctx, domain_id=int(os.environ.get('ROS_DOMAIN_ID', '0')))
    try:
        for n in nodes:
            assert n['pkg'] == 'kobuki_mrac' and n['exec'] in exes, n
            module, cls_name = NODE_CLASSES[n['exec']]
            cls = getattr(importlib.import_module(module), cls_name)
            # the node as the launch file starts it: with its params files (read-only ones,
            # the drop-in input mode for instance, decide its topics)
            overrides = {}
            for f in n['params_files']:
                data = yaml.safe_load(Path(f).read_text())
                keys = [k for k in data if file_parameters({k: data[k]}, n['name'])]
                if keys:
                    overrides.update(parameter_dict_from_yaml_file(f, use_wildcard=True,
                                                                   target_nodes=keys))
            node = cls(context=ctx, parameter_overrides=[
                Parameter.from_parameter_msg(v) for v in overrides.values()])
            try:
                assert n['name'] == node.get_name(), 'the params file keys use the node name'
                declared = set(node.list_parameters([], 0).names)
                topics = {t.topic_name for t in [*node.publishers, *node.subscriptions]}
            finally:
                node.destroy_node()
            assert n['params_files'], f'{n["name"]} gets no params file'
            for f in n['params_files']:
                assert Path(f).is_file(), f
                data = yaml.safe_load(Path(f).read_text())
                keys = [k for k in data if file_parameters({k: data[k]}, n['name'])]
                assert keys, f'{f} has no parameters for {n["name"]}'
                parsed = parameter_dict_from_yaml_file(f, use_wildcard=True,
                                                       target_nodes=keys)
                unknown = sorted(set(parsed) - declared)
                assert parsed and not unknown, (n['name'], unknown)
            for src, dst in n['remaps']:
                assert dst and not dst.startswith('$'), (src, dst)
                fq = src if src.startswith('/') else '/' + src
                assert fq in topics, f'{n["name"]} has no topic {src} to remap: {topics}'
    finally:
        rclpy.try_shutdown(context=ctx)


def test_turtlebot2_launch_sends_the_command_to_kobuki_node():
    _, nodes = parse_launch(ROOT / 'launch' / 'turtlebot2.launch.xml')
    (comp,) = [n for n in nodes if n['exec'] == 'mrac_compensator']
    assert comp['remaps'] == [('cmd_vel', 'commands/velocity')]
    assert [n['exec'] for n in nodes][0] == 'mrac_compensator'  # the command path first
