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
ROS domains of a test session, reserved so that parallel sessions on one machine never share one.

DDS keeps ROS graphs apart by domain only. A session that picked its domains from its pid (as
the suite did before 2026-12-22) could meet another session's on a shared machine, and the
process tests' domains 102-202 put Fast DDS's ports (7400 + 250 d + ...) into Linux's ephemeral
range (32768-60999), where any outgoing socket may hold one; the ROS 2 documentation ("About
Domain ID") calls 0-101 the safe range on Linux. Here a domain ``d`` in 1..100 is taken while
this process holds TCP port ``PORT_BASE + d`` bound, the scheme of ROS 2's own
``domain_coordinator`` (behind ament_cmake_ros's isolated tests), so the two respect each
other. The sockets are not inherited by child processes (PEP 446) and close with the session.
"""

import errno
import os
import socket

__all__ = ['PORT_BASE', 'TEST_DOMAINS_ENV', 'domain_id', 'reserve']

#: domain_coordinator's base: domain d is reserved while port PORT_BASE + d is bound
PORT_BASE = 32768
#: the session's extra domains (for the tests that start node processes), comma-separated
TEST_DOMAINS_ENV = 'KOBUKI_MRAC_TEST_DOMAINS'


def reserve(n, avoid=(), start=0):
    """
    Reserve ``n`` ROS domains in 1..100 for as long as the returned sockets stay open.

    Parameters
    ----------
    n : int
        How many.
    avoid : iterable of int
        Domains not to take (the one the caller's environment had, perhaps a live robot's).
    start : int
        Where the search starts (spreads parallel sessions; any int).

    Returns
    -------
    tuple
        ``(domains, sockets)``: the domains in the order found, and the bound sockets.

    Raises
    ------
    RuntimeError
        When fewer than ``n`` domains are free.

    """
    avoid = set(avoid)
    domains, sockets = [], []
    for i in range(100):
        d = (start + i) % 100 + 1
        if d in avoid:
            continue
        s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        try:
            s.bind(('', PORT_BASE + d))
        except OSError as exc:
            s.close()
            if exc.errno == errno.EADDRINUSE:
                continue  # another session's (or any program's) port: not ours
            raise
        domains.append(d)
        sockets.append(s)
        if len(domains) == n:
            return domains, sockets
    for s in sockets:
        s.close()
    raise RuntimeError(f'only {len(domains)} of {n} ROS domains in 1..100 are free '
                       f'(ports {PORT_BASE + 1}-{PORT_BASE + 100} bound by others)')


def domain_id(index):
    """
    Return the session's extra domain ``index`` (reserved by conftest.py, apart from its own).

    Parameters
    ----------
    index : int
        0 .. 3: one per test that starts node processes on a domain of its own.

    Returns
    -------
    int
        The domain.

    """
    return int(os.environ[TEST_DOMAINS_ENV].split(',')[index])
