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
Hardening, item 7: the nodes open nothing but DDS; the CLI writes nothing outside its --out.

What Fast DDS (rmw_fastrtps_cpp, the Jazzy default) opens, as measured here: UDP sockets only,
8 per process: the participant's unicast metatraffic and user-data ports
``7410 + 250 d + 2 p`` and ``7411 + 250 d + 2 p`` (domain ``d``, participant ``p``), a port 700x,
an ephemeral port and one bound to the host's address, plus 3 unbound sender sockets (no
multicast discovery port ``7400 + 250 d`` under ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, as
the tests run); shared-memory segments ``/dev/shm/fastrtps_*`` with their ``*_el`` lock files
and ``sem.fastrtps_*`` semaphores (the SHM transport between processes on one host, left
behind by a process killed with SIGKILL until Fast DDS reclaims them); no TCP socket, no
listening socket, no unix socket. Besides those, rcl's logger writes one file per
process into ``$ROS_LOG_DIR`` (default ``~/.ros/log``).
"""

import os
from pathlib import Path
import socket
import subprocess
import sys

import pytest

from _domains import domain_id  # noqa: I100
from test_hardening_failures import converged_chain

BAGS = Path(os.environ.get('KOBUKI_MRAC_BAGS',
                           Path(__file__).resolve().parents[2] / 'shared' / 'data' / 'bags'))
TB3 = BAGS / 'turtlebot3_gazebo' / 'turtlebot3.bag'


def _socket_protocols(pid):
    """Return the protocol of every socket the process holds (as ``lsof`` reads it)."""
    out = []
    fd_dir = Path(f'/proc/{pid}/fd')
    for fd in fd_dir.iterdir():
        try:
            if os.readlink(fd).startswith('socket:'):
                out.append(os.getxattr(fd, 'system.sockprotoname').decode().rstrip('\x00'))
        except OSError:
            continue  # closed meanwhile
    return out


@pytest.mark.ros
def test_the_nodes_open_only_dds_sockets_and_files(tmp_path):
    import psutil
    domain = domain_id(1)
    log_dir = tmp_path / 'ros_log'
    cwd = tmp_path / 'cwd'
    cwd.mkdir()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_LOG_DIR=str(log_dir))
    report = {}
    with converged_chain(tmp_path, env, domain, cwd=cwd) as (procs, _):
        for name, p in procs.procs.items():
            proc = psutil.Process(p.pid)
            protocols = _socket_protocols(p.pid)
            conns = proc.net_connections(kind='all')
            files = [f.path for f in proc.open_files()]
            report[name] = {'sockets': len(protocols),
                            'bound_udp_ports': sorted(c.laddr.port for c in conns),
                            'shm': sum(f.startswith('/dev/shm/fastrtps_') for f in files)}
            assert protocols and set(protocols) <= {'UDP', 'UDPv6'}, (name, protocols)
            assert all(c.type == socket.SOCK_DGRAM for c in conns), (name, conns)
            assert all(c.family in (socket.AF_INET, socket.AF_INET6) for c in conns), conns
            assert not [c for c in conns if c.status == psutil.CONN_LISTEN], conns
            for f in files:
                assert f.startswith('/dev/shm/fastrtps_') or f.startswith(str(log_dir)) or \
                    f.startswith(str(tmp_path)) and f.endswith('.log'), (name, f)
        print('open by the nodes:', report)
    assert not list(cwd.iterdir())  # nothing written where they ran
    assert all(f.suffix == '.log' for f in log_dir.rglob('*') if f.is_file())


def _tree(folder):
    return sorted(str(p.relative_to(folder)) for p in folder.rglob('*'))


@pytest.mark.parametrize('command', ['sim', 'paper', 'tune'])
def test_the_cli_writes_only_inside_its_output_folder(tmp_path, command):
    if command == 'tune' and not TB3.exists():
        pytest.skip(f'recorded bag not found: {TB3}')
    home, tmpdir, cwd, parent = (tmp_path / n for n in ('home', 'tmp', 'cwd', 'parent'))
    for d in (home, tmpdir, cwd, parent):
        d.mkdir()
    (parent / 'neighbour.txt').write_text('untouched\n')
    out = parent / 'out'
    argv = {'sim': ['sim', '--scenario', 'kobuki-eight', '--duration', '5'],
            'paper': ['paper'],
            'tune': ['tune', str(TB3)]}[command] + ['--out', str(out)]
    env = dict(os.environ, HOME=str(home), TMPDIR=str(tmpdir), PYTHONDONTWRITEBYTECODE='1',
               MPLBACKEND='Agg')
    env.pop('MPLCONFIGDIR', None)
    before = _tree(parent)
    res = subprocess.run([sys.executable, '-m', 'kobuki_mrac.cli', *argv], cwd=cwd, env=env,
                         capture_output=True, text=True, timeout=300, stdin=subprocess.DEVNULL)
    assert res.returncode == 0, res.stderr[-2000:]
    assert out.is_dir() and any(out.iterdir())
    # the parent gained the output folder and nothing else (no temporary folder left)
    assert _tree(parent) == sorted(before + [p for p in _tree(parent) if p.startswith('out')])
    assert (parent / 'neighbour.txt').read_text() == 'untouched\n'
    assert not list(cwd.iterdir()) and not list(tmpdir.iterdir())
    # the only thing written elsewhere: matplotlib's font cache in the user's home (set
    # MPLCONFIGDIR to move it)
    assert all(p.startswith(('.cache', '.config')) and 'matplotlib' in p or p in ('.cache',
                                                                                  '.config')
               for p in _tree(home)), _tree(home)


@pytest.mark.ros
def test_enforced_security_without_the_enclave_refuses_to_start(tmp_path):
    # fail closed: with ROS_SECURITY_STRATEGY=Enforce and no enclave, no unsecured node runs
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id(2)), ROS_SECURITY_ENABLE='true',
               ROS_SECURITY_STRATEGY='Enforce', ROS_SECURITY_KEYSTORE=str(tmp_path / 'keys'),
               ROS_LOG_DIR=str(tmp_path / 'ros_log'))
    res = subprocess.run([sys.executable, '-m', 'kobuki_mrac.nodes.mrac_compensator',
                          '--ros-args', '--enclave', '/kobuki_mrac/mrac_compensator'],
                         env=env, capture_output=True, text=True, timeout=60,
                         stdin=subprocess.DEVNULL)
    assert res.returncode == 1, res.stderr
    assert 'Traceback' not in res.stderr
    lines = [line for line in res.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and 'SECURITY ERROR' in lines[0], res.stderr
