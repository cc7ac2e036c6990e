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

"""Setuptools entry for the kobuki_mrac ament_python package."""

from glob import glob

from setuptools import find_packages
from setuptools import setup

PACKAGE_NAME = 'kobuki_mrac'

# On a robot the ROS 2 Python packages come from the system Jazzy install (apt, rosdep on
# package.xml); they are never a hard requirement of this distribution. The 'ros' extra pins the
# PyPI wheels used for development and CI on a machine without a ROS install, by the names the
# package is specified with (the Jazzy meta-packages; the fastrtps extra brings the RMW).
ROS_WHEELS = [
    'ros-jazzy-rclpy[fastrtps]==7.1.6',
    'ros-jazzy-common-interfaces==5.3.6',
]

TEST_REQUIRES = [
    'pytest',
    'hypothesis',
    'psutil',
    'flake8',
    'flake8-blind-except',
    'flake8-builtins',
    'flake8-class-newline',
    'flake8-comprehensions',
    'flake8-deprecated',
    'flake8-docstrings',
    'flake8-import-order',
    'flake8-quotes',
    'pep8-naming',
    'ros-ament-flake8==0.17.3',
    'ros-ament-pep257==0.17.3',
    'ros-ament-package==0.17.2',
    'colcon-core==0.21.3',
    'colcon-ros==0.5.0',
    'colcon-python-setup-py==0.2.9',
]

setup(
    name=PACKAGE_NAME,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE_NAME]),
        ('share/' + PACKAGE_NAME, ['package.xml']),
        ('share/' + PACKAGE_NAME + '/config', sorted(glob('config/*.yaml'))),
        ('share/' + PACKAGE_NAME + '/launch', sorted(glob('launch/*.launch.xml'))),
    ],
    python_requires='>=3.10',
    install_requires=[
        'numpy',
        'scipy',
        'matplotlib',
        'pyyaml',
        'rosbags',
        'mcap',
    ],
    extras_require={
        'ros': ROS_WHEELS,
        'test': TEST_REQUIRES,
    },
    tests_require=['pytest'],
    zip_safe=True,
    maintainer='The kobuki_mrac authors',
    maintainer_email='kobuki_mrac@example.com',
    description='Model reference adaptive control of a Kobuki base with ROS 2 nodes.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'kobuki_mrac = kobuki_mrac.cli:main',
            'trajectory_generator = kobuki_mrac.nodes.trajectory_generator:main',
            'kinematic_controller = kobuki_mrac.nodes.kinematic_controller:main',
            'mrac_compensator = kobuki_mrac.nodes.mrac_compensator:main',
            'fake_kobuki = kobuki_mrac.nodes.fake_kobuki:main',
        ],
    },
)
