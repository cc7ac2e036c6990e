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


"""The session's ROS domains (``_domains.py``): reserved, disjoint, in the safe range."""

import os
import socket

import pytest

import _domains  # noqa: I100


def test_the_session_holds_its_domains_and_they_are_disjoint():
    own = int(os.environ['ROS_DOMAIN_ID'])
    extra = [_domains.domain_id(i) for i in range(4)]
    bench = int(os.environ['KOBUKI_MRAC_BENCH_DOMAIN_ID'])
    mine = [own, *extra, bench]
    assert len(set(mine)) == 6 and all(1 <= d <= 100 for d in mine), mine
    for d in mine:  # held by this session: nobody else can bind the port
        s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        with pytest.raises(OSError):
            s.bind(('', _domains.PORT_BASE + d))
        s.close()


def test_a_second_reservation_skips_taken_and_avoided_domains():
    first, held = _domains.reserve(3, start=40)
    try:
        avoid = {first[-1] + 1}
        second, more = _domains.reserve(3, avoid=avoid, start=40)
        try:
            assert not set(second) & set(first) and not set(second) & avoid
            assert not set(second) & {int(os.environ['ROS_DOMAIN_ID'])}
        finally:
            for s in more:
                s.close()
    finally:
        for s in held:
            s.close()
    again, held = _domains.reserve(3, start=40)  # released: free again
    for s in held:
        s.close()
    assert again == first


def test_too_many_is_an_error_that_releases_what_it_took():
    with pytest.raises(RuntimeError, match='ROS domains'):
        _domains.reserve(101)
    domains, held = _domains.reserve(1, start=70)
    for s in held:
        s.close()
    assert len(domains) == 1
