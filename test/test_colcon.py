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
The package as a ROS user meets it: built with colcon, found through the ament index.

The checkout is built with ``colcon build`` (colcon-core, colcon-ros, colcon-python-setup-py
and ament_package from the venv) into a temporary workspace against the ROS wheels of the
venv; the install layout is checked; then every executable is found as ``ros2 run`` finds it
(``ament_index_python.get_package_prefix`` on an ``AMENT_PREFIX_PATH`` holding the workspace,
then ``lib/kobuki_mrac/<exe>``), started as ``source install/setup.bash`` would (that
``PYTHONPATH``) with ``--ros-args --params-file`` on the *installed*
``share/kobuki_mrac/config/turtlebot2.yaml``, and watched from a node in this process: every
value of the file is in force (the parameter services, as ``ros2 param get`` asks them), and
the chain talks on its topics. SIGTERM (what launch and systemd send) stops each one quietly,
the compensator after its zero command.
"""

import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import time

import pytest
import yaml

from _processes import stop_process  # noqa: I100

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[1]
NODES = ('fake_kobuki', 'mrac_compensator', 'kinematic_controller', 'trajectory_generator')
EXECUTABLES = NODES + ('kobuki_mrac',)
PRESET = 'turtlebot2.yaml'


def _colcon():
    exe = Path(sys.executable).with_name('colcon')
    return str(exe) if exe.exists() else shutil.which('colcon')


@pytest.fixture(scope='module')
def workspace(tmp_path_factory):
    """Build the checkout with colcon; return the workspace folder."""
    ws = tmp_path_factory.mktemp('colcon_ws')
    colcon = _colcon()
    assert colcon, 'colcon is not installed (scripts/requirements.txt pins colcon-core)'
    cmd = [colcon, '--log-base', str(ws / 'log'), 'build', '--base-paths', str(ROOT),
           '--build-base', str(ws / 'build'), '--install-base', str(ws / 'install'),
           '--event-handlers', 'console_direct+']
    res = subprocess.run(cmd, cwd=ws, capture_output=True, text=True, timeout=600,
                         stdin=subprocess.DEVNULL)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    out = res.stdout + res.stderr
    assert 'Finished <<< kobuki_mrac' in out
    # the one package of the checkout (the venv's ROS wheels are behind its COLCON_IGNORE)
    assert out.count('Starting >>> ') == 1, out[-3000:]
    return ws


def _prefix(ws):
    return ws / 'install' / 'kobuki_mrac'


def test_colcon_install_layout(workspace):
    prefix = _prefix(workspace)
    share = prefix / 'share' / 'kobuki_mrac'
    assert (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' /
            'kobuki_mrac').is_file()
    assert (share / 'package.xml').read_text() == (ROOT / 'package.xml').read_text()
    for sub, pattern in (('config', '*.yaml'), ('launch', '*.launch.xml')):
        src = sorted(p.name for p in (ROOT / sub).glob(pattern))
        assert src, sub
        assert sorted(p.name for p in (share / sub).iterdir()) == src
        for name in src:
            assert (share / sub / name).read_bytes() == (ROOT / sub / name).read_bytes()
    for exe in EXECUTABLES:
        path = prefix / 'lib' / 'kobuki_mrac' / exe
        assert path.is_file() and os.access(path, os.X_OK), path
    site = prefix / 'lib' / f'python{sys.version_info[0]}.{sys.version_info[1]}' / \
        'site-packages' / 'kobuki_mrac'
    assert (site / 'nodes' / 'mrac_compensator.py').is_file()
    assert (workspace / 'install' / 'setup.sh').is_file()


def _env(ws):
    """Return the environment of ``source install/setup.bash`` (what colcon's hooks set)."""
    prefix = _prefix(ws)
    env = dict(os.environ)
    site = prefix / 'lib' / f'python{sys.version_info[0]}.{sys.version_info[1]}' / \
        'site-packages'
    env['AMENT_PREFIX_PATH'] = os.pathsep.join(
        [str(prefix)] + [p for p in env.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p])
    env['PYTHONPATH'] = os.pathsep.join(
        [str(site)] + [p for p in env.get('PYTHONPATH', '').split(os.pathsep) if p])
    env['PYTHONUNBUFFERED'] = '1'
    return env


def test_ament_index_finds_the_installed_package(workspace, monkeypatch):
    from ament_index_python.packages import (get_package_prefix, get_package_share_directory,
                                             PackageNotFoundError)
    monkeypatch.setenv('AMENT_PREFIX_PATH', sys.prefix)
    with pytest.raises(PackageNotFoundError):
        get_package_prefix('kobuki_mrac')  # the venv's editable install is no ament package
    monkeypatch.setenv('AMENT_PREFIX_PATH', _env(workspace)['AMENT_PREFIX_PATH'])
    assert Path(get_package_prefix('kobuki_mrac')) == _prefix(workspace)
    assert Path(get_package_share_directory('kobuki_mrac')) == \
        _prefix(workspace) / 'share' / 'kobuki_mrac'


def _stop(proc):
    return stop_process(proc, signal.SIGTERM, 20.0)


def test_installed_executables_run_with_the_installed_preset(workspace, monkeypatch, tmp_path):
    import rclpy
    from ament_index_python.packages import get_package_prefix, get_package_share_directory
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import Twist, TwistStamped
    from nav_msgs.msg import Odometry
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter_client import AsyncParameterClient

    from kobuki_mrac.nodes import qos
    from kobuki_mrac.presets import file_parameters

    env = _env(workspace)
    monkeypatch.setenv('AMENT_PREFIX_PATH', env['AMENT_PREFIX_PATH'])
    # as `ros2 run kobuki_mrac <exe>` finds them
    prefix = Path(get_package_prefix('kobuki_mrac'))
    preset = Path(get_package_share_directory('kobuki_mrac')) / 'config' / PRESET
    data = yaml.safe_load(preset.read_text())

    # a namespace of its own: other ROS processes on this machine may share the domain (the
    # preset's `/**/<node>` keys match in any namespace)
    ns = f'/colcon_test_{os.getpid()}'
    ctx = Context()
    rclpy.init(context=ctx, domain_id=int(os.environ.get('ROS_DOMAIN_ID', '0')))
    node = Node('colcon_listener', namespace=ns, context=ctx)
    seen = {'odom': 0, 'reference': 0, 'u_c': 0, 'cmd_vel': [], 'diagnostics': set()}

    def count(key):
        def cb(_msg):
            seen[key] += 1
        return cb
    node.create_subscription(Odometry, 'odom', count('odom'), 50)
    node.create_subscription(Odometry, 'trajectory/reference', count('reference'),
                             qos.qos_for(qos.REFERENCE))
    node.create_subscription(TwistStamped, 'kinematic/cmd_vel', count('u_c'), 50)
    node.create_subscription(Twist, 'cmd_vel', lambda m: seen['cmd_vel'].append(
        (m.linear.x, m.angular.z)), 50)
    node.create_subscription(DiagnosticArray, '/diagnostics', lambda m: seen['diagnostics'].update(
        s.name.split(':')[0] for s in m.status), 50)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)

    def spin_until(cond, timeout):
        deadline = time.monotonic() + timeout
        while not cond() and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        return cond()

    procs, logs = {}, {}
    try:
        for name in NODES:
            exe = prefix / 'lib' / 'kobuki_mrac' / name
            logs[name] = tmp_path / f'{name}.log'
            with open(logs[name], 'w') as f:
                procs[name] = subprocess.Popen(
                    [str(exe), '--ros-args', '--params-file', str(preset), '-r',
                     f'__ns:={ns}'], env=env,
                    stdout=f, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)

        def report():
            return {n: logs[n].read_text()[-1500:] for n in NODES}
        talking = spin_until(lambda: seen['odom'] >= 50 and seen['reference'] >= 1
                             and seen['u_c'] >= 50 and len(seen['cmd_vel']) >= 50
                             and set(NODES) <= seen['diagnostics'], 120.0)
        assert talking, ({k: v if not isinstance(v, list) else len(v)
                          for k, v in seen.items()}, report())
        # the installed code runs, not the checkout's
        for name in NODES:
            assert procs[name].poll() is None, report()[name]

        # every value of the installed preset is in force, read back as `ros2 param get` does
        checked = 0
        for name in NODES:
            stated = file_parameters(data, name)
            if name == 'fake_kobuki':
                assert not stated  # the robot preset has no fake base: its defaults
                continue
            client = AsyncParameterClient(node, f'{ns}/{name}')
            assert client.wait_for_services(timeout_sec=20.0), name
            names = sorted(stated)
            fut = client.get_parameters(names)
            assert spin_until(fut.done, 20.0), name
            values = fut.result().values
            from rclpy.parameter import parameter_value_to_python
            for key, value in zip(names, values):
                got = parameter_value_to_python(value)
                got = list(got) if isinstance(got, (list, tuple)) else got
                assert got == stated[key], (name, key, got, stated[key])
                checked += 1
        assert checked == sum(len(file_parameters(data, n)) for n in NODES) > 70, checked

        # SIGTERM: a zero command, then a quiet exit
        n = len(seen['cmd_vel'])
        assert _stop(procs['mrac_compensator']) == 0, report()['mrac_compensator']
        spin_until(lambda: len(seen['cmd_vel']) > n and seen['cmd_vel'][-1] == (0.0, 0.0),
                   10.0)
        assert seen['cmd_vel'][-1] == (0.0, 0.0)
        for name in NODES:
            assert _stop(procs[name]) == 0, report()[name]
            text = logs[name].read_text()
            assert 'Traceback' not in text and 'FATAL' not in text, text[-3000:]
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
                p.wait()
        node.destroy_node()
        ex.shutdown()
        rclpy.try_shutdown(context=ctx)
