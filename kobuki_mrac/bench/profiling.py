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
cProfile summaries of the bench: own time by area of the code and the top functions.

An area is where a function lives: the core, the nodes (and the bench's own relays), the message
classes, rclpy's Python and its C extension, the standard library, or other.
"""

import cProfile
import os
import pstats

__all__ = ['profile_top', 'process_profile']

_AREAS = (
    ('kobuki_mrac core', ('/kobuki_mrac/core/',)),
    ('kobuki_mrac nodes', ('/kobuki_mrac/nodes/', '/kobuki_mrac/bench/')),
    ('message classes (Python)', ('_msgs/', '/builtin_interfaces/', '/rosgraph_msgs/')),
    ('rclpy (Python: executor, callbacks, publish)', ('/rclpy/',)),
    ('rclpy C extension (wait, take, publish)', ('rclpy',)),
    ('stdlib (contextlib, threading, ...)', ('/lib/python3',)),
)


def _area(filename, name):
    key = filename if filename != '~' else name
    for label, needles in _AREAS:
        if any(n in key for n in needles):
            return label
    return 'other'


def _is_wait(filename, name):
    # rclpy 7: '<built-in method rclpy._rclpy_pybind11.wait>' (older: WaitSet.wait); the
    # EventsExecutor's C++ spin_once waits for the next event (its own time also holds the
    # C++ take and dispatch: counted as waiting)
    return filename == '~' and 'rclpy' in name and (
        name.endswith(('.wait>', '.spin_once>')) or 'WaitSet.wait' in name)


def _summary(stats, total, n):
    """Return ``by_area`` and the ``n`` functions with the most own time (``top``)."""
    areas = {}
    for (fn, _, name), v in stats.items():
        a = _area(fn, name)
        areas[a] = areas.get(a, 0.0) + v[2]
    rows = sorted(stats.items(), key=lambda kv: kv[1][2], reverse=True)[:n]
    return {'by_area': [{'area': a, 'tottime_s': float(t), 'share': float(t / total)}
                        for a, t in sorted(areas.items(), key=lambda kv: -kv[1])],
            'top': [{'function': f'{os.path.basename(fn)}:{line}({name})', 'calls': int(v[1]),
                     'tottime_s': float(v[2]), 'share': float(v[2] / total)}
                    for (fn, line, name), v in rows]}


def profile_top(func, n=8):
    """
    Run ``func`` under cProfile.

    Parameters
    ----------
    func : callable
        What to profile (no arguments).
    n : int
        How many functions ``top`` lists.

    Returns
    -------
    dict
        ``total_s``; ``top``: the ``n`` functions with the most own time; ``by_area``: own
        time summed by area (core, nodes, message classes, rclpy Python, rclpy C, stdlib,
        other).

    """
    prof = cProfile.Profile()
    prof.enable()
    try:
        func()
    finally:
        prof.disable()
    st = pstats.Stats(prof)
    total = sum(v[2] for v in st.stats.values()) or 1.0
    return dict({'total_s': float(total)}, **_summary(st.stats, total, n))


def process_profile(path, messages):
    """
    Summarize a node process's profile: busy time per message and its areas.

    Own time of the wait-set ``wait`` (the executor blocking for the next message) and of the
    EventsExecutor's C++ ``spin_once`` is idle time, not cost; everything else is busy.

    Parameters
    ----------
    path : str
        The process's cProfile dump.
    messages : int
        Odometry messages the process was sent.

    Returns
    -------
    dict
        ``busy_s``, ``idle_s``, ``busy_us_per_message``, ``by_area`` and the six busiest
        functions (``top``), their shares of the busy time.

    """
    st = pstats.Stats(path)
    busy = {k: v for k, v in st.stats.items() if not _is_wait(k[0], k[2])}
    idle = sum((v[2] for k, v in st.stats.items() if k not in busy), 0.0)
    total = sum((v[2] for v in busy.values()), 0.0)
    return dict({'busy_s': total, 'idle_s': idle,
                 'busy_us_per_message': total / messages * 1e6 if messages else None},
                **_summary(busy, total or 1.0, 6))
