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
Planar angles: the yaw of a quaternion, the quaternion of a yaw, wrapping to [-pi, pi).

Every function takes a float or a numpy array (elementwise). The yaw of a quaternion is the
z-y-x Euler yaw ``atan2(2 (w z + x y), w^2 + x^2 - y^2 - z^2)``: for a unit quaternion the
denominator equals ``1 - 2 (y^2 + z^2)``, and unlike that form it does not depend on the norm,
so a quaternion that is not normalised (a rounding error, a driver that does not normalise)
gives the yaw of the rotation it stands for.
"""

import math

import numpy as np

__all__ = ['quaternion_to_yaw', 'yaw_to_quaternion', 'wrap_angle']


def quaternion_to_yaw(x, y, z, w):
    """
    Return the yaw of a quaternion, which need not be normalised.

    Parameters
    ----------
    x, y, z, w : float or numpy.ndarray
        The quaternion's components (any non-zero norm).

    Returns
    -------
    float or numpy.ndarray
        Yaw in [-pi, pi] [rad].

    """
    num = 2.0 * (w * z + x * y)
    den = w * w + x * x - y * y - z * z
    if num.__class__ is float and den.__class__ is float:  # plain floats: skip np.ndim
        return math.atan2(num, den)
    if np.ndim(num) == 0 and np.ndim(den) == 0:
        return math.atan2(num, den)
    return np.arctan2(num, den)


def yaw_to_quaternion(yaw):
    """
    Return the unit quaternion of a rotation by ``yaw`` about z.

    Parameters
    ----------
    yaw : float or numpy.ndarray
        [rad].

    Returns
    -------
    tuple
        ``(x, y, z, w) = (0, 0, sin(yaw / 2), cos(yaw / 2))``.

    """
    if yaw.__class__ is float or np.ndim(yaw) == 0:  # (a plain float: no np.ndim)
        half = 0.5 * float(yaw)
        return 0.0, 0.0, math.sin(half), math.cos(half)
    half = 0.5 * np.asarray(yaw, dtype=np.float64)
    zero = np.zeros_like(half)
    return zero, zero.copy(), np.sin(half), np.cos(half)


def wrap_angle(a):
    """
    Wrap an angle to [-pi, pi).

    Parameters
    ----------
    a : float or numpy.ndarray
        Angle [rad].

    Returns
    -------
    float or numpy.ndarray
        The same direction in [-pi, pi).

    """
    return (a + math.pi) % (2.0 * math.pi) - math.pi
