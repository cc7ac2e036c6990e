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

ROS-free: only ``rosbags`` (and numpy, PyYAML) are used; no ``rclpy``.
"""

from kobuki_mrac.bag.align import align_zoh
from kobuki_mrac.bag.align import AlignedSeries
from kobuki_mrac.bag.align import CMD_TIMEOUT
from kobuki_mrac.bag.clock import ClockOffset
from kobuki_mrac.bag.errors import BagError
from kobuki_mrac.bag.reader import BagSource
from kobuki_mrac.bag.reader import open_bag
from kobuki_mrac.bag.series import BagSeries
from kobuki_mrac.bag.series import read_series
from kobuki_mrac.bag.series import TopicStats
from kobuki_mrac.bag.topics import select_topic
from kobuki_mrac.bag.topics import TopicChoice
from kobuki_mrac.bag.writer import BagRecorder
from kobuki_mrac.bag.writer import make_header
from kobuki_mrac.bag.writer import make_odometry
from kobuki_mrac.bag.writer import make_quaternion
from kobuki_mrac.bag.writer import make_time
from kobuki_mrac.bag.writer import make_twist
from kobuki_mrac.bag.writer import make_twist_stamped
from kobuki_mrac.bag.writer import write_series_bag

__all__ = [
    'BagError', 'BagSource', 'BagSeries', 'TopicChoice', 'TopicStats', 'ClockOffset',
    'AlignedSeries', 'open_bag', 'read_series', 'align_zoh', 'select_topic', 'CMD_TIMEOUT',
    'BagRecorder', 'make_time', 'make_header', 'make_twist', 'make_twist_stamped',
    'make_quaternion', 'make_odometry', 'write_series_bag',
]
