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


"""Start and stop the benchmark's helper processes (relays, nodes, the bringup)."""

import signal
import subprocess
import time

__all__ = ['start_process', 'stop_processes']


def start_process(cmd, env, log_path=None):
    """
    Start a process in its own session.

    Parameters
    ----------
    cmd : list of str
        The command.
    env : dict
        Its environment.
    log_path : str or Path, optional
        Where its stdout and stderr go (default: stdout discarded, stderr kept on a pipe).

    Returns
    -------
    subprocess.Popen
        The process.

    """
    if log_path is None:
        return subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL,
                                stderr=subprocess.PIPE, start_new_session=True)
    with open(log_path, 'w') as log:
        return subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT,
                                start_new_session=True)


def stop_processes(procs, timeout=5.0):
    """
    Stop processes started here: SIGINT (a clean shutdown), then SIGKILL after ``timeout``.

    Parameters
    ----------
    procs : list of subprocess.Popen
        The processes.
    timeout : float
        Time they have together to end [s].

    """
    for p in procs:
        if p.poll() is None:
            try:
                p.send_signal(signal.SIGINT)
            except OSError:
                pass
    deadline = time.monotonic() + timeout
    for p in procs:
        try:
            p.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
