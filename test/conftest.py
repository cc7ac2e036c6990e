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
Shared pytest configuration for the kobuki_mrac tests.

- Tests marked ``ros`` are skipped, with the reason, when rclpy cannot be imported.
- The session reserves its ROS domains (``_domains.py``: ROS_DOMAIN_ID, four more for the tests
  that start node processes on domains of their own, one for the bench's ROS parts) for its
  whole run, so that parallel sessions on one machine never talk to each other; the domain the
  environment had (scripts/test sets one from its pid; it may be a live robot's) is avoided.
  DDS discovery stays on localhost.
- Hypothesis runs derandomized and without deadlines (tests are deterministic and make no
  timing assertions); set HYPOTHESIS_PROFILE to pick another registered profile.
"""

import functools
import importlib
import os

import pytest

import _domains  # noqa: I100


def pytest_configure(config):
    # Before any test module can import rclpy.
    inherited = os.environ.get('ROS_DOMAIN_ID', '')
    avoid = {int(inherited)} if inherited.isdigit() else set()
    domains, sockets = _domains.reserve(6, avoid, start=os.getpid())
    config._kobuki_mrac_domain_sockets = sockets  # held until the process ends
    os.environ['ROS_DOMAIN_ID'] = str(domains[0])
    os.environ[_domains.TEST_DOMAINS_ENV] = ','.join(str(d) for d in domains[1:5])
    os.environ['KOBUKI_MRAC_BENCH_DOMAIN_ID'] = str(domains[5])
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('MPLBACKEND', 'Agg')
    try:
        from hypothesis import settings
    except ImportError:
        return
    settings.register_profile('kobuki_mrac', derandomize=True, deadline=None, database=None)
    settings.load_profile(os.environ.get('HYPOTHESIS_PROFILE', 'kobuki_mrac'))


@functools.lru_cache(maxsize=None)
def rclpy_import_error():
    """
    Try to import rclpy once per session.

    Returns
    -------
    str or None
        None when ``import rclpy`` works, else a one-line description of why it does not.

    """
    try:
        importlib.import_module('rclpy')
    except Exception as exc:  # a broken ROS install raises more than ImportError
        return '%s: %s' % (type(exc).__name__, exc)
    return None


def pytest_collection_modifyitems(config, items):
    ros_items = [item for item in items if item.get_closest_marker('ros') is not None]
    if not ros_items:
        return
    error = rclpy_import_error()
    if error is None:
        return
    skip = pytest.mark.skip(
        reason='ROS 2 test: rclpy cannot be imported (%s); use scripts/test (Python 3.11 '
               'venv with the Jazzy wheels) or source a ROS 2 Jazzy install' % error)
    for item in ros_items:
        item.add_marker(skip)
