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
Quality of service of every topic, chosen by the role of the topic (the one place to change it).

- ``command`` (reliable, depth 10, volatile): ``cmd_vel``, ``kinematic/cmd_vel``; kobuki_node
  subscribes its velocity command with QoS(10).
- ``odometry`` (reliable, depth 50, volatile): the publishers of ``odom`` and
  ``fake_kobuki/ground_truth``; as kobuki_node publishes ``odom``.
- ``odometry_in`` (best effort, depth 50, volatile): the subscriptions of ``odom``; a best-effort
  subscription takes a reliable publisher (kobuki_node, fake_kobuki) and a best-effort one (the
  sensor-data profile of many drivers and simulators) alike.
- ``joint_states`` (reliable, depth 100, volatile): ``joint_states``, as kobuki_node.
- ``reference`` (reliable, depth 100, transient local): ``trajectory/reference``; a late
  subscriber still gets the samples already published for the preview window.
- ``path`` (reliable, depth 1, transient local): ``trajectory/path``, latched for RViz.
- ``state`` (reliable, depth 50, volatile): ``kinematic/tracking_error``, ``mrac/*``
  (monitoring, the chain's recorder).
- ``diagnostics`` (reliable, depth 10, volatile): ``/diagnostics``, the rclcpp default.
- ``clock`` (best effort, depth 1, volatile): ``/clock``, rclcpp's ClockQoS, what rclpy's time
  source subscribes with.

Reliable command topics matter for lockstep (:mod:`.fake_kobuki`): a lost message would cost a
wall-clock timeout and make the run non-deterministic; the chain of :mod:`.chain` also makes
its odometry subscriptions reliable in lockstep, through the QoS overrides below.

Every publisher and subscription of the nodes is made with :func:`publisher` /
:func:`subscription`, which pass ``QoSOverridingOptions.with_default_policies()``: history,
depth and reliability of each topic can be overridden from a parameter file, e.g. for a
reliable odometry subscription::

    kinematic_controller:
      ros__parameters:
        qos_overrides:
          /odom:
            subscription:
              reliability: reliable

(the read-only parameters ``qos_overrides.<fully qualified topic>.<publisher|subscription>.
<history|depth|reliability>``).

The recorders of the chain (the trace recorder of :mod:`.chain`, the bag tap of ``bringup
--record``) subscribe with :func:`record_qos`: reliable, :data:`RECORD_DEPTH` deep, so that
nothing is dropped while the executor is busy with the chain.
"""

from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy)
from rclpy.qos_overriding_options import QoSOverridingOptions

__all__ = ['ROLES', 'qos_for', 'publisher', 'subscription', 'COMMAND', 'ODOMETRY',
           'ODOMETRY_IN', 'JOINT_STATES', 'REFERENCE', 'PATH', 'STATE', 'DIAGNOSTICS', 'CLOCK',
           'RECORD_DEPTH', 'record_qos']

COMMAND = 'command'
ODOMETRY = 'odometry'
ODOMETRY_IN = 'odometry_in'
JOINT_STATES = 'joint_states'
REFERENCE = 'reference'
PATH = 'path'
STATE = 'state'
DIAGNOSTICS = 'diagnostics'
CLOCK = 'clock'

#: role -> (reliability, depth, durability)
ROLES = {
    COMMAND: (ReliabilityPolicy.RELIABLE, 10, DurabilityPolicy.VOLATILE),
    ODOMETRY: (ReliabilityPolicy.RELIABLE, 50, DurabilityPolicy.VOLATILE),
    ODOMETRY_IN: (ReliabilityPolicy.BEST_EFFORT, 50, DurabilityPolicy.VOLATILE),
    JOINT_STATES: (ReliabilityPolicy.RELIABLE, 100, DurabilityPolicy.VOLATILE),
    REFERENCE: (ReliabilityPolicy.RELIABLE, 100, DurabilityPolicy.TRANSIENT_LOCAL),
    PATH: (ReliabilityPolicy.RELIABLE, 1, DurabilityPolicy.TRANSIENT_LOCAL),
    STATE: (ReliabilityPolicy.RELIABLE, 50, DurabilityPolicy.VOLATILE),
    DIAGNOSTICS: (ReliabilityPolicy.RELIABLE, 10, DurabilityPolicy.VOLATILE),
    CLOCK: (ReliabilityPolicy.BEST_EFFORT, 1, DurabilityPolicy.VOLATILE),
}


def qos_for(role):
    """
    Return the QoS profile of a topic role.

    Parameters
    ----------
    role : str
        One of the keys of :data:`ROLES`.

    Returns
    -------
    rclpy.qos.QoSProfile
        A new profile (keep last, the role's reliability, depth and durability).

    """
    if role not in ROLES:
        raise ValueError(f'unknown QoS role {role!r}; known: {", ".join(ROLES)}')
    reliability, depth, durability = ROLES[role]
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=reliability,
                      durability=durability)


#: history depth of the recorders' subscriptions (:func:`record_qos`)
RECORD_DEPTH = 5000


def record_qos(latched=False):
    """
    Return the QoS profile of a recorder's subscription.

    Parameters
    ----------
    latched : bool
        Transient local (``trajectory/reference``: the samples published before the recorder
        subscribed), else volatile.

    Returns
    -------
    rclpy.qos.QoSProfile
        Keep last :data:`RECORD_DEPTH`, reliable.

    """
    durability = DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=RECORD_DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE, durability=durability)


def publisher(node, msg_type, topic, role, **kwargs):
    """
    Create a publisher with the QoS of its role, overridable from parameters.

    Parameters
    ----------
    node : rclpy.node.Node
        The node.
    msg_type : type
        Message class.
    topic : str
        Topic name.
    role : str
        One of the keys of :data:`ROLES`.
    **kwargs
        Passed to ``create_publisher``.

    Returns
    -------
    rclpy.publisher.Publisher
        The publisher.

    """
    return node.create_publisher(
        msg_type, topic, qos_for(role),
        qos_overriding_options=QoSOverridingOptions.with_default_policies(), **kwargs)


def subscription(node, msg_type, topic, callback, role, **kwargs):
    """
    Create a subscription with the QoS of its role, overridable from parameters.

    Returns
    -------
    rclpy.subscription.Subscription
        The subscription (arguments as for :func:`publisher`, plus the callback).

    """
    return node.create_subscription(
        msg_type, topic, callback, qos_for(role),
        qos_overriding_options=QoSOverridingOptions.with_default_policies(), **kwargs)
