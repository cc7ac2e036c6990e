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
Dependencies by the names the package is specified with, for pip and for rosdep.

- ``scripts/requirements.txt`` and the ``ros`` extra of ``setup.py`` pin the ROS wheels as
  ``ros-jazzy-rclpy[fastrtps]`` and ``ros-jazzy-common-interfaces`` (the Jazzy meta-packages),
  and the colcon packages the build test uses;
- ``package.xml`` declares every package the code and the tests import: the ROS packages as
  exec (and test) dependencies, the Python ones by their rosdep keys; ``rosbags`` and ``mcap``
  have no rosdep key, which the README's colcon section explains.
"""

import ast
from pathlib import Path
import re
import sys
from xml.etree import ElementTree

ROOT = Path(__file__).resolve().parents[1]

#: top-level Python module -> rosdep key / ROS package name
ROSDEP = {
    'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'matplotlib': 'python3-matplotlib',
    'yaml': 'python3-yaml', 'pytest': 'python3-pytest', 'hypothesis': 'python3-hypothesis',
    'psutil': 'python3-psutil', 'rclpy': 'rclpy', 'geometry_msgs': 'geometry_msgs',
    'nav_msgs': 'nav_msgs', 'std_msgs': 'std_msgs', 'sensor_msgs': 'sensor_msgs',
    'diagnostic_msgs': 'diagnostic_msgs', 'std_srvs': 'std_srvs',
    'rosgraph_msgs': 'rosgraph_msgs', 'rcl_interfaces': 'rcl_interfaces',
    'builtin_interfaces': 'builtin_interfaces', 'ament_index_python': 'ament_index_python',
}
#: PyPI only (no rosdep key): installed with pip, see the README (apsw comes with rosbags)
PIP_ONLY = {'rosbags', 'mcap', 'apsw'}
#: our own modules: the package, every module of test/ (its shared helpers test/_*.py included)
#: and the build and lint tools
_LOCAL = {'kobuki_mrac', 'ament_flake8', 'ament_pep257', 'setuptools'} | {
    p.stem for p in (ROOT / 'test').glob('*.py')}


def _imports(paths):
    out = set()
    for p in paths:
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, ast.Import):
                out.update(a.name.split('.')[0] for a in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                out.add(node.module.split('.')[0])
    return {m for m in out - set(sys.stdlib_module_names) - _LOCAL
            if not m.startswith('test_')}


def _depends(*tags):
    root = ElementTree.parse(ROOT / 'package.xml').getroot()
    return {e.text.strip() for tag in tags for e in root.iter(tag)}


def test_requirements_pin_the_jazzy_meta_packages_and_colcon():
    req = (ROOT / 'scripts' / 'requirements.txt').read_text()
    pins = dict(re.findall(r'^([A-Za-z0-9_.\[\]-]+)==([^;\s]+)', req, flags=re.M))
    assert pins['ros-jazzy-rclpy[fastrtps]'] == '7.1.6'
    assert pins['ros-jazzy-common-interfaces'] == '5.3.6'
    for name in ('colcon-core', 'colcon-ros', 'colcon-python-setup-py', 'ros-ament-package'):
        assert name in pins, name
    # no pin by the names the package is not specified with
    assert not re.search(r'^ros-(rclpy|common-interfaces)==', req, flags=re.M)
    setup = (ROOT / 'setup.py').read_text()
    assert "'ros-jazzy-rclpy[fastrtps]==7.1.6'" in setup
    assert "'ros-jazzy-common-interfaces==5.3.6'" in setup
    assert "'ros-rclpy==" not in setup and "'ros-common-interfaces==" not in setup


def test_package_xml_declares_what_the_code_imports():
    runtime = _imports((ROOT / 'kobuki_mrac').rglob('*.py'))
    exec_deps = _depends('exec_depend', 'depend')
    for mod in sorted(runtime - PIP_ONLY):
        assert mod in ROSDEP, f'kobuki_mrac imports {mod}: add it to ROSDEP and package.xml'
        assert ROSDEP[mod] in exec_deps, f'package.xml lacks <exec_depend>{ROSDEP[mod]}'
    assert 'rosbags' in runtime


def test_package_xml_declares_what_the_tests_import():
    tests = _imports((ROOT / 'test').glob('*.py'))
    deps = _depends('exec_depend', 'depend', 'test_depend')
    for mod in sorted(tests - PIP_ONLY):
        assert mod in ROSDEP, f'the tests import {mod}: add it to ROSDEP and package.xml'
        assert ROSDEP[mod] in deps, f'package.xml lacks <test_depend>{ROSDEP[mod]}'
    assert {'python3-hypothesis', 'python3-psutil'} <= _depends('test_depend')
    assert 'mcap' in tests | _imports((ROOT / 'kobuki_mrac').rglob('*.py'))
    assert {'ament_copyright', 'ament_flake8', 'ament_pep257'} <= _depends('test_depend')


def test_readme_says_where_the_bag_packages_come_from():
    text = (ROOT / 'README.md').read_text()
    section = text.split('## colcon and launch files', 1)[1].split('\n## ', 1)[0]
    for name in ('rosbags', 'mcap', 'pip', 'rosdep'):
        assert name in section, name
    assert 'launch/' in section and 'qos_overrides' in text
