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
What the fake base reports besides its state, without ROS: covariances and wheel joints.

- :func:`odometry_covariances`: kobuki_node's pose covariances (the yaw variance smaller with
  the gyro) and a twist covariance from the configured noise;
- :func:`wheel_joints`: the ``joint_states`` of the two wheels, positions from the wheel
  travel (quantised to encoder ticks with the encoder effect) and velocities from ``(v, w)``.
"""

import math

__all__ = ['odometry_covariances', 'wheel_joints', 'ODOM_POSE_COVARIANCE', 'UNUSED_COVARIANCE',
           'GYRO_YAW_VARIANCE', 'ENCODER_YAW_VARIANCE', 'TWIST_VARIANCE_FLOOR']

#: covariance of the dimensions a planar base does not measure (z, roll, pitch), as kobuki_node
UNUSED_COVARIANCE = 1e10
#: kobuki_node's pose covariance diagonal [x, y, z, roll, pitch, yaw] (yaw from the gyro)
ODOM_POSE_COVARIANCE = (0.1, 0.1, UNUSED_COVARIANCE, UNUSED_COVARIANCE, UNUSED_COVARIANCE, 0.05)
#: yaw variance with the gyro [rad^2] (kobuki_node's)
GYRO_YAW_VARIANCE = 0.05
#: yaw variance from the encoders alone [rad^2]
ENCODER_YAW_VARIANCE = 0.2
#: variance added to the measured ``v`` and ``w`` and given to the lateral velocity
TWIST_VARIANCE_FLOOR = 1e-4


def odometry_covariances(effects):
    """
    Return the covariance diagonals of the fake base's odometry.

    Parameters
    ----------
    effects : kobuki_mrac.core.base.BaseEffects
        Gyro and noise settings.

    Returns
    -------
    tuple
        ``(pose, twist)``: diagonals ``[x, y, z, roll, pitch, yaw]`` of the pose and
        ``[v_x, v_y, v_z, w_x, w_y, w_z]`` of the twist.

    """
    yaw_var = GYRO_YAW_VARIANCE if effects.gyro else ENCODER_YAW_VARIANCE
    pose = ODOM_POSE_COVARIANCE[:5] + (yaw_var,)
    nv, nw = effects.velocity_noise
    w_noise = (effects.gyro_noise if effects.gyro else 0.0) ** 2 + nw ** 2
    twist = (nv ** 2 + TWIST_VARIANCE_FLOOR, TWIST_VARIANCE_FLOOR, UNUSED_COVARIANCE,
             UNUSED_COVARIANCE, UNUSED_COVARIANCE, w_noise + TWIST_VARIANCE_FLOOR)
    return pose, twist


def wheel_joints(geometry, wheel_travel, v, w, encoders):
    """
    Return the wheel joints of a differential base.

    Parameters
    ----------
    geometry : object
        ``wheel_radius``, ``wheel_separation`` and ``metres_per_tick`` [m].
    wheel_travel : tuple of float
        ``(left, right)`` distance travelled by each wheel [m].
    v, w : float
        Body velocities [m/s], [rad/s].
    encoders : bool
        Quantise the positions to whole encoder ticks (rounded down).

    Returns
    -------
    tuple
        ``((left, right) positions [rad], (left, right) velocities [rad/s])``.

    """
    r, hb = geometry.wheel_radius, 0.5 * geometry.wheel_separation
    left, right = wheel_travel
    if encoders:
        mpt = geometry.metres_per_tick
        right, left = math.floor(right / mpt) * mpt, math.floor(left / mpt) * mpt
    return (left / r, right / r), ((v - hb * w) / r, (v + hb * w) / r)
