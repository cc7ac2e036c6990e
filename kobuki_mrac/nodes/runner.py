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
The ``main()`` of every node executable (rclpy 7.1.x pattern) and the nodes' logging.

rclpy's own SIGINT/SIGTERM handlers shut the context down *before* ``spin`` returns, so a node
could no longer publish anything in its ``finally`` block. The compensator must send a zero
command when it stops (a base must not keep its last command until the driver's 0.6 s timeout),
so the executables install plain Python handlers instead (``SignalHandlerOptions.NO``): SIGINT
and SIGTERM (what launch and systemd send) only set a flag, which the spin loop checks between
two ``spin_once``; then ``destroy_node`` publishes the zero and the context is shut down. The
handler never raises: an exception raised inside a callback (a timer's, a subscription's) would
be logged by the executor as a fatal error with its traceback. The loop waits at most 0.2 s at
a time, since a Python handler only runs between two waits (a node on ``use_sim_time`` without
``/clock`` has no timer firing).
"""

import signal
import sys

from diagnostic_msgs.msg import DiagnosticStatus
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future
from rclpy.utilities import remove_ros_args

from kobuki_mrac.app import telemetry
from kobuki_mrac.nodes.parameters import PARAMETER_ERRORS

__all__ = ['run', 'make_executor', 'Pacer', 'Throttle', 'write_log', 'DIAGNOSTIC_LEVELS']

#: the application layer's diagnostics levels as DiagnosticStatus levels
DIAGNOSTIC_LEVELS = {telemetry.OK: DiagnosticStatus.OK, telemetry.WARN: DiagnosticStatus.WARN,
                     telemetry.ERROR: DiagnosticStatus.ERROR}

#: longest time the executable waits without returning to Python [s]
_WAKE_UP = 0.2


def make_executor(context=None):
    """
    Return the executor the chain runs on: rclpy's C++ EventsExecutor where it exists.

    The chain's values depend on message stamps only, so the order in which an executor serves
    the callbacks does not change the trace (two lockstep runs, SingleThreadedExecutor or
    EventsExecutor, give the same bytes); the EventsExecutor spends about half the time of the
    Python SingleThreadedExecutor per message: most of a lockstep step, and of the odom ->
    cmd_vel latency of the node processes.

    Parameters
    ----------
    context : rclpy.context.Context, optional
        The context (default: the global one).

    Returns
    -------
    rclpy.executors.Executor
        The executor.

    """
    try:
        from rclpy.experimental import EventsExecutor
    except ImportError:  # older rclpy
        return SingleThreadedExecutor(context=context)
    return EventsExecutor(context=context)


class Pacer:
    """
    Spin an executor until a future is done, handing back at least every ``period`` s.

    ``spin_until_future_complete`` serves the callbacks back to back inside the executor;
    ``spin_once`` returns to Python after each one (with rclpy's EventsExecutor: a call into
    C++, a GIL hand-over and a context check per callback, about a sixth of a lockstep control
    period). The EventsExecutor checks that call's timeout only while no event is waiting,
    which in a busy lockstep run is never: a steady timer on ``node`` ends each turn instead,
    so the caller still gets control back to poll a stop request or a deadline.

    Parameters
    ----------
    node : rclpy.node.Node
        A node of the executor (it holds the timer until :meth:`destroy`).
    done : rclpy.task.Future
        Ends the spinning once done.
    period : float
        Longest turn [s] (wall clock).

    """

    def __init__(self, node, done, period):
        self._node = node
        self._done = done
        self._turn = Future()
        self._timer = node.create_timer(period, self._end_turn,
                                        clock=Clock(clock_type=ClockType.STEADY_TIME))
        done.add_done_callback(lambda _: self._end_turn())

    def _end_turn(self):
        if not self._turn.done():
            self._turn.set_result(None)

    def spin(self, executor):
        """Spin until ``done`` is done or a turn is over; return whether ``done`` is done."""
        if not self._done.done():
            self._turn = Future()
            executor.spin_until_future_complete(self._turn)
        return self._done.done()

    def destroy(self):
        """Remove the timer from the node."""
        self._node.destroy_timer(self._timer)


def run(node_class, args=None):
    """
    Initialize rclpy, spin one node until interrupted, then clean up.

    Parameters
    ----------
    node_class : type
        The node class (constructed without arguments).
    args : list of str, optional
        Command line as ``sys.argv`` holds it, the program first (``[prog, '--ros-args',
        ...]``); ``sys.argv`` when None.

    Returns
    -------
    int
        Exit status: 0, or 1 when ROS could not be initialized (e.g. security enforced without
        the node's enclave) or the node could not be built (invalid parameters).

    """
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except RuntimeError as exc:  # rcl's RCLError: e.g. a missing SROS2 enclave under Enforce
        print(f'{node_class.__name__}: cannot initialize ROS: '
              f'{" ".join(str(exc).split())}', file=sys.stderr)
        return 1
    # rcl reads only what follows --ros-args: a `--params-file f.yaml` before it is ignored
    stray = remove_ros_args(list(sys.argv if args is None else args))[1:]
    if stray:
        print(f'{node_class.__name__}: warning: ignoring {" ".join(stray)} (ROS arguments '
              'go after --ros-args)', file=sys.stderr)
    stop = []

    def interrupt(signum, frame):
        stop.append(signum)  # no exception: this may run inside a callback

    old = {sig: signal.signal(sig, interrupt) for sig in (signal.SIGINT, signal.SIGTERM)}
    node = None
    executor = None
    status = 0
    try:
        try:
            node = node_class()
        except PARAMETER_ERRORS as exc:  # invalid parameters: the reason, not a traceback
            print(f'{node_class.__name__}: {" ".join(str(exc).split())}', file=sys.stderr)
            status = 1
        else:
            executor = make_executor()
            executor.add_node(node)
            while rclpy.ok() and not stop:
                # a bounded wait: Python runs the signal handler between two waits, also when
                # no timer fires (use_sim_time without /clock)
                executor.spin_once(timeout_sec=_WAKE_UP)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if executor is not None:
            executor.remove_node(node)
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in old.items():
            signal.signal(sig, handler)
    return status


class Throttle:
    """
    Throttled log messages per key, counted, on the node's clock.

    Each key (e.g. a rejection reason) logs at most once per ``period`` of the node's clock
    (simulated time under ``use_sim_time``, so a lockstep run logs the same lines every time);
    a clock that went back lets the next message through. ``counters['log_warnings']`` and
    ``counters['log_errors']`` count the lines actually logged (the soak tests bound them).

    Parameters
    ----------
    node : rclpy.node.Node
        Its logger and clock are used.
    counters : Counters
        Where the logged lines are counted.
    period : float
        Seconds between two lines of the same key.

    """

    def __init__(self, node, counters, period=2.0):
        self._node = node
        self._counters = counters
        self._period_ns = int(period * 1e9)
        self._last = {}

    def _due(self, key):
        now = self._node.get_clock().now().nanoseconds
        last = self._last.get(key)
        if last is not None and 0 <= now - last < self._period_ns:
            return False
        self._last[key] = now
        return True

    def _log(self, key, counter, level, message):
        if not self._due(key):
            return False
        self._counters.bump(counter)
        getattr(self._node.get_logger(), level)(message)
        return True

    def warn(self, key, message):
        """Log a warning unless one with the same key was logged within the period."""
        return self._log(key, 'log_warnings', 'warning', message)

    def error(self, key, message):
        """Log an error unless one with the same key was logged within the period."""
        return self._log(key, 'log_errors', 'error', message)


def write_log(node, throttle, line):
    """
    Log one :class:`kobuki_mrac.app.telemetry.Log` line of the application layer.

    Parameters
    ----------
    node : rclpy.node.Node
        Its logger is used for the lines without a throttle key.
    throttle : Throttle
        The node's throttled, counted logging (the lines with a key).
    line : kobuki_mrac.app.telemetry.Log
        The line.

    """
    if line.key is not None:
        (throttle.error if line.level == telemetry.ERROR else throttle.warn)(line.key, line.text)
    elif line.level == telemetry.INFO:
        node.get_logger().info(line.text)
    elif line.level == telemetry.ERROR:
        node.get_logger().error(line.text)
    else:
        node.get_logger().warning(line.text)
