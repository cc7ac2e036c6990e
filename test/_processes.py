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

"""Helpers of the tests that run nodes as processes of their own."""

import subprocess


def stop_process(proc, sig, timeout):
    """
    Stop a process with a signal, killing it when it outlives the timeout.

    Parameters
    ----------
    proc : subprocess.Popen
        The process (nothing is sent when it ended already).
    sig : int
        The signal (``signal.SIGINT``, ``signal.SIGTERM``).
    timeout : float
        How long it may take to exit [s].

    Returns
    -------
    int or None
        Its exit code; None when it had to be killed.

    """
    if proc.poll() is None:
        proc.send_signal(sig)
    try:
        return proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        return None
