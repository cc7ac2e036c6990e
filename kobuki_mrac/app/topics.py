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
The names of the chain's topics and services (relative: a namespace or a remapping applies).

The one place to read or change them: the nodes, the chain's recorders, ``bringup --record``,
replay and calibration take them from here. ``DIAGNOSTICS`` and ``CLOCK`` are absolute, as ROS
has them.
"""

__all__ = ['CMD_VEL', 'CMD_VEL_IN', 'ODOM', 'JOINT_STATES', 'GROUND_TRUTH', 'REFERENCE', 'PATH',
           'KINEMATIC_CMD_VEL', 'TRACKING_ERROR', 'REFERENCE_MODEL', 'THETA_HAT', 'THETA_C',
           'STATUS', 'DIAGNOSTICS', 'CLOCK', 'TRAJECTORY_START', 'TRAJECTORY_PAUSE',
           'TRAJECTORY_RESET', 'MRAC_RESET']

#: the velocity command to the base (Twist; TwistStamped in lockstep)
CMD_VEL = 'cmd_vel'
#: the drop-in mode's velocity requests (the navigation stack's ``cmd_vel``, remapped)
CMD_VEL_IN = 'cmd_vel_in'
#: the base's odometry (nav_msgs/Odometry)
ODOM = 'odom'
#: the wheel joints of the fake base (sensor_msgs/JointState)
JOINT_STATES = 'joint_states'
#: the fake base's true pose and velocity (nav_msgs/Odometry)
GROUND_TRUTH = 'fake_kobuki/ground_truth'
#: the reference samples of the trajectory generator (nav_msgs/Odometry, stamped ahead)
REFERENCE = 'trajectory/reference'
#: the whole reference path, latched for RViz (nav_msgs/Path)
PATH = 'trajectory/path'
#: the kinematic controller's velocity command u_c (TwistStamped)
KINEMATIC_CMD_VEL = 'kinematic/cmd_vel'
#: the tracking error (e1, e2, e3) in the robot frame (Vector3Stamped)
TRACKING_ERROR = 'kinematic/tracking_error'
#: the MRAC's reference-model velocities (TwistStamped)
REFERENCE_MODEL = 'mrac/reference_model'
#: the RLS estimate theta_hat (Float64MultiArray)
THETA_HAT = 'mrac/theta_hat'
#: the MRAC's controller parameters theta_c (Float64MultiArray)
THETA_C = 'mrac/theta_c'
#: the compensator's status numbers (Float64MultiArray)
STATUS = 'mrac/status'
#: diagnostic_msgs/DiagnosticArray, absolute as the ROS tools expect
DIAGNOSTICS = '/diagnostics'
#: the simulated clock of a lockstep run (rosgraph_msgs/Clock)
CLOCK = '/clock'
#: std_srvs/Trigger: start the trajectory
TRAJECTORY_START = 'trajectory/start'
#: std_srvs/SetBool: pause or resume the trajectory
TRAJECTORY_PAUSE = 'trajectory/pause'
#: std_srvs/Trigger: restart the trajectory
TRAJECTORY_RESET = 'trajectory/reset'
#: std_srvs/Trigger: reset the compensator's estimate and adaptation
MRAC_RESET = 'mrac/reset'
