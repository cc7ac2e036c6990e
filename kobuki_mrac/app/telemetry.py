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
What the application layer hands to the nodes to report: counters, log lines, levels.

The loops of the application layer (:mod:`.compensator_loop`, :mod:`.kinematic_loop`) return
what is to be logged as :class:`Log` items, in order, among what is to be published; the node
logs them (throttled per ``key`` when one is given, on the node's clock). :class:`Rejections`
counts rejected inputs per reason for the counters and the next diagnostics message. Levels
are those of ``diagnostic_msgs/DiagnosticStatus`` (``OK``, ``WARN``, ``ERROR``), by name.
"""

from typing import NamedTuple, Optional

__all__ = ['Counters', 'Log', 'Rejections', 'RateWarning', 'OK', 'WARN', 'ERROR', 'INFO']

OK = 'ok'
WARN = 'warn'
ERROR = 'error'
#: a log level only (diagnostics have no INFO)
INFO = 'info'


class Counters(dict):
    """Named event counters (reported in the diagnostics)."""

    def bump(self, name, n=1):
        """Add ``n`` to a counter and return its new value."""
        self[name] = self.get(name, 0) + n
        return self[name]


class Log(NamedTuple):
    """
    A line to log.

    Attributes
    ----------
    level : str
        :data:`INFO`, :data:`WARN` or :data:`ERROR`.
    text : str
        The line.
    key : str or None
        Throttle key: at most one line per key and throttle period (counted as
        ``log_warnings`` / ``log_errors``); None: logged every time, not counted.

    """

    level: str
    text: str
    key: Optional[str] = None


#: how many rejection reasons a diagnostics summary names, and how long each explanation may be
SUMMARY_REASONS = 3
SUMMARY_DETAIL = 60


class Rejections:
    """
    Rejected inputs, counted per topic and reason, summarised once per diagnostics message.

    Parameters
    ----------
    counters : Counters
        Where ``<topic>_rejected`` and ``<topic>_rejected.<reason>`` are counted.

    """

    def __init__(self, counters):
        self._counters = counters
        self._since = {}
        self._detail = {}   # the last rejection's explanation per topic and reason

    def reject(self, topic, verdict):
        """
        Count one rejection.

        Parameters
        ----------
        topic : str
            ``odom``, ``reference``, ``command``.
        verdict : kobuki_mrac.app.guard.Verdict
            The rejection.

        Returns
        -------
        Log
            The throttled warning to log.

        """
        key = f'{topic}_rejected'
        self._counters.bump(key)
        self._counters.bump(f'{key}.{verdict.reason}')
        name = f'{topic} {verdict.reason}'
        self._since[name] = self._since.get(name, 0) + 1
        self._detail[name] = verdict.detail
        return Log(WARN, f'{topic} rejected ({verdict.reason}): {verdict.detail}',
                   key + verdict.reason)

    def take_summary(self):
        """
        Return and forget what was rejected since the last call.

        Returns
        -------
        str or None
            ``'rejected <n> <topic> <reason> (<the last one's explanation>), ...'``, the most
            frequent :data:`SUMMARY_REASONS` first (explanations clipped to
            :data:`SUMMARY_DETAIL` characters; the counters hold every one), ``+<k> more``;
            None when nothing was rejected.

        """
        if not self._since:
            return None
        items = sorted(self._since.items(), key=lambda kv: (-kv[1], kv[0]))
        parts = []
        for k, n in items[:SUMMARY_REASONS]:
            detail = self._detail[k]
            if len(detail) > SUMMARY_DETAIL:
                detail = detail[:SUMMARY_DETAIL - 3] + '...'
            parts.append(f'{n} {k} ({detail})')
        if len(items) > SUMMARY_REASONS:
            parts.append(f'+{len(items) - SUMMARY_REASONS} more')
        self._since, self._detail = {}, {}
        return 'rejected ' + ', '.join(parts)


class RateWarning:
    """
    Say once when the odometry disagrees with ``control_period`` (:class:`.sync.RateCheck`).

    Parameters
    ----------
    rate : kobuki_mrac.app.sync.RateCheck
        The check.
    counters : Counters
        The warning is counted as ``log_warnings``.

    """

    def __init__(self, rate, counters):
        self.rate = rate
        self._counters = counters
        self.warned = False

    def add(self, stamp_ns):
        """
        Take an odometry stamp.

        Returns
        -------
        Log or None
            The one warning, the first time the rate disagrees.

        """
        self.rate.add(stamp_ns)
        if self.rate.disagrees and not self.warned:
            self.warned = True
            self._counters.bump('log_warnings')
            return Log(WARN, self.rate.describe())
        return None
