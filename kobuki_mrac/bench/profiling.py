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
    # rclpy 7: '<built-in method rclpy._rclpy_pybind11.wait>' (older: WaitSet.wait)
    return filename == '~' and 'rclpy' in name and (
        name.endswith('.wait>') or 'WaitSet.wait' in name)


def profile_top(func, n=8):
    """
    Run ``func`` under cProfile.

    Returns
    -------
    dict
        ``top``: the ``n`` functions with the most own time; ``by_area``: own time summed by
        area (core, nodes, message classes, rclpy Python, rclpy C, stdlib, other).

    """
    prof = cProfile.Profile()
    prof.enable()
    try:
        func()
    finally:
        prof.disable()
    st = pstats.Stats(prof)
    total = sum(v[2] for v in st.stats.values()) or 1.0
    rows = sorted(st.stats.items(), key=lambda kv: kv[1][2], reverse=True)[:n]
    areas = {}
    for (fn, _, name), v in st.stats.items():
        a = _area(fn, name)
        areas[a] = areas.get(a, 0.0) + v[2]
    return {'total_s': float(total),
            'by_area': [{'area': a, 'tottime_s': float(t), 'share': float(t / total)}
                        for a, t in sorted(areas.items(), key=lambda kv: -kv[1])],
            'top': [{'function': f'{os.path.basename(fn)}:{line}({name})', 'calls': int(v[1]),
                     'tottime_s': float(v[2]), 'share': float(v[2] / total)}
                    for (fn, line, name), v in rows]}


def process_profile(path, messages):
    """
    Summarize a node process's profile: busy time per message and its areas.

    Own time of the wait-set ``wait`` (the executor blocking for the next message) is idle
    time, not cost; everything else is busy.
    """
    st = pstats.Stats(path)
    idle = busy = 0.0
    areas = {}
    for (fn, _, name), v in st.stats.items():
        if _is_wait(fn, name):
            idle += v[2]
            continue
        busy += v[2]
        a = _area(fn, name)
        areas[a] = areas.get(a, 0.0) + v[2]
    rows = sorted(((k, v) for k, v in st.stats.items() if not _is_wait(k[0], k[2])),
                  key=lambda kv: kv[1][2], reverse=True)[:6]
    return {'busy_s': busy, 'idle_s': idle,
            'busy_us_per_message': busy / messages * 1e6 if messages else None,
            'by_area': [{'area': a, 'tottime_s': float(t), 'share': float(t / (busy or 1.0))}
                        for a, t in sorted(areas.items(), key=lambda kv: -kv[1])],
            'top': [{'function': f'{os.path.basename(fn)}:{line}({name})', 'calls': int(v[1]),
                     'tottime_s': float(v[2]), 'share': float(v[2] / (busy or 1.0))}
                    for (fn, line, name), v in rows]}
