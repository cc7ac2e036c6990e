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
Which topic of a bag holds the commands, the odometry or the reference, and why.

Commands are a ``geometry_msgs/msg/Twist`` or ``TwistStamped`` topic named ``cmd_vel``,
``commands/velocity`` or ``mobile_base/commands/velocity`` (in that order, with or without
namespace), else the command topic with most messages; odometry is a ``nav_msgs/msg/Odometry``
topic named ``odom``, else the one with most messages.
"""

from dataclasses import dataclass

from kobuki_mrac.app.topics import CMD_VEL
from kobuki_mrac.app.topics import ODOM
from kobuki_mrac.bag.errors import BagError

__all__ = ['TopicChoice', 'select_topic', 'CMD_TYPES', 'ODOM_TYPES', 'CMD_NAMES', 'ODOM_NAMES']

#: Message types accepted as velocity commands.
CMD_TYPES = ('geometry_msgs/msg/Twist', 'geometry_msgs/msg/TwistStamped')
#: Message types accepted as odometry.
ODOM_TYPES = ('nav_msgs/msg/Odometry',)
#: Preferred command topic names, best first (matched with or without namespace).
CMD_NAMES = (CMD_VEL, 'commands/velocity', 'mobile_base/commands/velocity')
#: Preferred odometry topic names, best first.
ODOM_NAMES = (ODOM,)


def _short_list(names, limit=8):
    """Format up to ``limit`` names for a one-line message."""
    names = sorted(names)
    text = ', '.join(names[:limit])
    if len(names) > limit:
        text += f', ... ({len(names)} in all)'
    return text or 'none'


@dataclass(frozen=True)
class TopicChoice:
    """
    A topic picked for reading, and why.

    Attributes
    ----------
    name : str
        Topic name as stored in the bag.
    msgtype : str
        Message type (ROS 2 form, e.g. ``geometry_msgs/msg/Twist``).
    count : int
        Messages on the topic with that type in the whole bag.
    reason : str
        Why it was picked.

    """

    name: str
    msgtype: str
    count: int
    reason: str


def _name_rank(name, prefs):
    """Rank a topic name against preferred names: (pref index, namespaced) or None."""
    bare = name.lstrip('/')
    best = None
    for i, pref in enumerate(prefs):
        if bare == pref:
            rank = (i, 0)
        elif bare.endswith('/' + pref):
            rank = (i, 1)
        else:
            continue
        if best is None or rank < best:
            best = rank
    return best


def select_topic(topics, wanted, msgtypes, prefs, role):
    """
    Pick the topic of a role (command or odometry).

    Parameters
    ----------
    topics : dict
        Topic name -> {msgtype: count}, as :attr:`BagSource.topics`.
    wanted : str or None
        A topic name given by the caller (with or without the leading slash), or None to detect
        it.
    msgtypes : tuple of str
        Accepted message types (ROS 2 form).
    prefs : tuple of str
        Preferred names, best first; a name matches with or without leading slash or namespace.
    role : str
        ``'command'`` or ``'odometry'``, for messages.

    Returns
    -------
    TopicChoice
        The topic, its type, its message count and the reason.

    Raises
    ------
    BagError
        No topic of the role, or the named topic is missing, of the wrong type or empty.

    """
    type_text = ' or '.join(msgtypes)
    if wanted is not None:
        name = wanted if wanted in topics else '/' + wanted.lstrip('/')
        if name not in topics:
            raise BagError(f'{role} topic {wanted!r} is not in the bag '
                           f'(topics: {_short_list(topics)})')
        ok = {t: n for t, n in topics[name].items() if t in msgtypes}
        if not ok:
            have = ', '.join(sorted(topics[name]))
            raise BagError(f'{role} topic {name!r} has type {have}, expected {type_text}')
        msgtype = max(ok, key=lambda t: ok[t])
        if ok[msgtype] == 0:
            raise BagError(f'{role} topic {name!r} has no messages')
        return TopicChoice(name, msgtype, ok[msgtype], 'given by the caller')

    cands = []
    for name, types in topics.items():
        for msgtype, count in types.items():
            if msgtype in msgtypes and count > 0:
                cands.append((name, msgtype, count))
    if not cands:
        raise BagError(f'no {role} topic: no topic of type {type_text} with messages '
                       f'(topics: {_short_list(topics)})')

    def key(c):
        rank = _name_rank(c[0], prefs)
        rank = (len(prefs), 0) if rank is None else rank
        return rank + (-c[2], c[0])

    cands.sort(key=key)
    name, msgtype, count = cands[0]
    rank = _name_rank(name, prefs)
    others = len(cands) - 1
    also = f'; {others} other candidate(s)' if others else ''
    if rank is not None:
        reason = f'preferred name {prefs[rank[0]]!r}{also}'
    elif others:
        reason = f'most messages of {len(cands)} topics of type {type_text} (no preferred name)'
    else:
        reason = f'only topic of type {type_text}'
    return TopicChoice(name, msgtype, count, reason)
