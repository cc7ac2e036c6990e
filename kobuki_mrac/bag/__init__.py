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
Bag input and output: read command and odometry series, align them, record bags.

ROS-free: only ``rosbags`` (and numpy, PyYAML) are used; no ``rclpy``. The names below
are loaded on first use.
"""

#: where each name of the package lives; loaded on first use (PEP 562), so that importing one
#: submodule (``kobuki_mrac.bag.errors`` from the CLI's helpers) does not load rosbags
_NAMES = {
    'align_zoh': 'kobuki_mrac.bag.align',
    'AlignedSeries': 'kobuki_mrac.bag.align',
    'CMD_TIMEOUT': 'kobuki_mrac.bag.align',
    'ClockOffset': 'kobuki_mrac.bag.clock',
    'BagError': 'kobuki_mrac.bag.errors',
    'BagSource': 'kobuki_mrac.bag.reader',
    'open_bag': 'kobuki_mrac.bag.reader',
    'BagSeries': 'kobuki_mrac.bag.series',
    'read_series': 'kobuki_mrac.bag.series',
    'TopicStats': 'kobuki_mrac.bag.series',
    'select_topic': 'kobuki_mrac.bag.topics',
    'TopicChoice': 'kobuki_mrac.bag.topics',
    'BagRecorder': 'kobuki_mrac.bag.writer',
    'make_header': 'kobuki_mrac.bag.writer',
    'make_odometry': 'kobuki_mrac.bag.writer',
    'make_quaternion': 'kobuki_mrac.bag.writer',
    'make_time': 'kobuki_mrac.bag.writer',
    'make_twist': 'kobuki_mrac.bag.writer',
    'make_twist_stamped': 'kobuki_mrac.bag.writer',
    'write_series_bag': 'kobuki_mrac.bag.writer',
}

__all__ = list(_NAMES)


def __getattr__(name):
    """Load a name of the package from its module on first use."""
    module = _NAMES.get(name)
    if module is None:
        raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
    import importlib
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value
