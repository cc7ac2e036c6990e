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

"""Tests of kobuki_mrac.core.angles: yaw of a (non-normalised) quaternion, its inverse, wrap."""

import math

import numpy as np
import pytest

from kobuki_mrac.core.angles import quaternion_to_yaw
from kobuki_mrac.core.angles import wrap_angle
from kobuki_mrac.core.angles import yaw_to_quaternion


def test_round_trip_scalar_and_array():
    yaws = np.linspace(-math.pi + 1e-9, math.pi - 1e-9, 101)
    for yaw in yaws:
        q = yaw_to_quaternion(float(yaw))
        assert math.isclose(math.hypot(*q), 1.0, rel_tol=1e-15)
        assert quaternion_to_yaw(*q) == pytest.approx(yaw, abs=1e-12)
        assert isinstance(quaternion_to_yaw(*q), float)
    q = yaw_to_quaternion(yaws)
    np.testing.assert_allclose(quaternion_to_yaw(*q), yaws, atol=1e-12)


def test_yaw_does_not_depend_on_the_norm():
    # a quaternion with a roll/pitch part, scaled: the yaw stays that of the unit quaternion
    x, y, z, w = 0.1, -0.2, 0.5, 0.8
    n = math.sqrt(x * x + y * y + z * z + w * w)
    unit = (x / n, y / n, z / n, w / n)
    ref = math.atan2(2.0 * (unit[3] * unit[2] + unit[0] * unit[1]),
                     1.0 - 2.0 * (unit[1] ** 2 + unit[2] ** 2))
    for scale in (1e-3, 0.5, 1.0, 1.7, 1e3):
        q = [c * scale for c in unit]
        assert quaternion_to_yaw(*q) == pytest.approx(ref, abs=1e-12)
    # the unit-only form 1 - 2 (y^2 + z^2) gets a scaled quaternion wrong (by 0.35 rad here)
    q = [c * 1.2 for c in unit]
    wrong = math.atan2(2.0 * (q[3] * q[2] + q[0] * q[1]), 1.0 - 2.0 * (q[1] ** 2 + q[2] ** 2))
    assert abs(wrong - ref) > 0.1


def test_wrap():
    assert wrap_angle(math.pi) == pytest.approx(-math.pi)
    assert wrap_angle(-math.pi) == pytest.approx(-math.pi)
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    a = np.array([0.0, 7.0, -7.0, 100.0])
    w = wrap_angle(a)
    assert np.all((w >= -math.pi) & (w < math.pi))
    np.testing.assert_allclose(np.cos(w), np.cos(a), atol=1e-12)
    np.testing.assert_allclose(np.sin(w), np.sin(a), atol=1e-12)
