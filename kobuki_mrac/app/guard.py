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
Input checks: what an odometry, reference or ``u_c`` message must satisfy before the core sees it.

The checks, in order (the first failing one is the reason, a counter name):

- ``bad_stamp``: a zero time (``header.stamp`` never set: ROS's "no time"), a negative one or
  ``nanosec >= 1e9``;
- ``wrong_frame``: ``header.frame_id`` (odometry, reference) is not ``odom_frame``, or
  ``child_frame_id`` (odometry; ``header.frame_id`` of ``u_c``) is not ``base_frame`` (an empty
  setting accepts any frame);
- ``non_finite``: a nan or inf anywhere in the fields used (pose, quaternion, twist);
- ``out_of_range``: a finite value no robot produces, ``|x|, |y| > max_position``,
  ``|v| > max_speed``, ``|w| > max_yaw_rate`` (1e308 is finite);
- ``bad_orientation``: a quaternion whose norm is not 1 (to 1 %; the zero quaternion of an
  unset message);
- ``duplicate`` (the stamp of the newest accepted message again), ``out_of_order`` (an older
  stamp), ``future`` (later than the node's clock by more than ``future_tolerance``). A stamp
  older than the newest accepted one while the clock itself is back behind that newest stamp
  (a restarted simulation) is accepted as a ``restart``: the caller clears its buffers;
- ``jump`` (odometry only): the pose is further than ``jump_distance`` or ``jump_yaw`` from the
  pose predicted from the last accepted sample (its velocities over the stamp difference, up to
  :data:`JUMP_MAX_GAP`). A jump is rejected once; the next sample, if consistent with the
  jumped one, confirms it (a teleport or an odometry reset) and is accepted with ``jump`` set,
  else the jumped sample was a glitch and stays rejected.

ROS-free (pure Python) so it is tested without a middleware; the nodes turn messages into the
plain values checked here (``kobuki_mrac.nodes.convert.odometry_fields``).
"""

from dataclasses import dataclass, fields
import math
from typing import NamedTuple

from kobuki_mrac.core.fields import documented
from kobuki_mrac.core.model import wrap_angle

__all__ = ['GuardConfig', 'OdomFields', 'Verdict', 'StampGate', 'OdomGuard', 'ReferenceGuard',
           'CommandGuard', 'REASONS', 'SUSPECT_REASONS', 'JUMP_MAX_GAP', 'BAD_STAMP',
           'WRONG_FRAME', 'NON_FINITE', 'OUT_OF_RANGE', 'BAD_ORIENTATION', 'DUPLICATE',
           'OUT_OF_ORDER', 'FUTURE', 'JUMP', 'stamp_valid']

BAD_STAMP = 'bad_stamp'
WRONG_FRAME = 'wrong_frame'
NON_FINITE = 'non_finite'
OUT_OF_RANGE = 'out_of_range'
BAD_ORIENTATION = 'bad_orientation'
DUPLICATE = 'duplicate'
OUT_OF_ORDER = 'out_of_order'
FUTURE = 'future'
JUMP = 'jump'
REASONS = (BAD_STAMP, WRONG_FRAME, NON_FINITE, OUT_OF_RANGE, BAD_ORIENTATION, DUPLICATE,
           OUT_OF_ORDER, FUTURE, JUMP)
#: reasons that say the sensor itself misbehaves (the compensator freezes its adaptation); the
#: others are transport or configuration problems and leave the accepted data trustworthy
SUSPECT_REASONS = (NON_FINITE, OUT_OF_RANGE, BAD_ORIENTATION, JUMP)
#: no jump check across a gap longer than this [s] (the pose cannot be predicted; the nodes
#: treat such a gap as stale inputs anyway)
JUMP_MAX_GAP = 1.0
#: tolerance on the quaternion norm
_NORM_TOL = 0.01


class OdomFields(NamedTuple):
    """Everything the input checks look at in an ``Odometry`` message (or a reference sample)."""

    valid_stamp: bool
    stamp_ns: int
    frame_id: str
    child_frame_id: str
    x: float
    y: float
    yaw: float
    v: float
    w: float
    quat: tuple


def stamp_valid(sec, nanosec):
    """
    Tell whether a ``builtin_interfaces/Time`` is a valid time, set and positive.

    Returns
    -------
    bool
        False for zero (a stamp nobody set: it would pass the stamp order checks once, and its
        sample would be answered), a negative ``sec`` or ``nanosec`` outside ``[0, 1e9)``.

    """
    return (sec > 0 or (sec == 0 and nanosec > 0)) and 0 <= nanosec < 1_000_000_000


@dataclass(frozen=True)
class GuardConfig:
    """
    Limits of the input checks (the ``input.*`` parameters of the controller nodes).

    Attributes
    ----------
    odom_frame : str
        Required ``header.frame_id`` of odometry and reference; empty: any.
    base_frame : str
        Required ``child_frame_id`` of odometry (and frame of ``u_c``); empty: any.
    max_position : float
        Largest plausible ``|x|``, ``|y|`` [m].
    max_speed : float
        Largest plausible ``|v|`` [m/s].
    max_yaw_rate : float
        Largest plausible ``|w|`` [rad/s].
    future_tolerance : float
        How far a stamp may be ahead of the node's clock [s].
    jump_distance : float
        Largest distance from the predicted position that is not a jump [m].
    jump_yaw : float
        Largest heading difference from the predicted heading that is not a jump [rad].

    """

    odom_frame: str = documented(
        'odom', 'Frame the odometry pose and the reference must be in (header.frame_id); empty: '
        'any.')
    base_frame: str = documented(
        '', 'Child frame the odometry must have (child_frame_id; also the frame of '
        'kinematic/cmd_vel); empty: any.')
    max_position: float = documented(
        1e4, 'Odometry or reference with |x| or |y| beyond this is rejected [m].',
        unit='m', lo=1.0, hi=1e7)
    max_speed: float = documented(
        10.0, 'Odometry, reference or u_c with |v| beyond this is rejected [m/s].',
        unit='m/s', lo=0.1, hi=100.0)
    max_yaw_rate: float = documented(
        20.0, 'Odometry, reference or u_c with |w| beyond this is rejected [rad/s].',
        unit='rad/s', lo=0.1, hi=200.0)
    future_tolerance: float = documented(
        1.0, 'A stamp ahead of the clock by more than this is rejected [s]; keep it above a '
        "control period (lockstep) and the generator's preview.", unit='s', lo=0.0, hi=60.0)
    jump_distance: float = documented(
        0.2, 'Odometry further than this from the pose predicted from the last sample is a jump '
        '(teleport, odometry reset): rejected until the next sample confirms it [m].',
        unit='m', lo=0.01, hi=100.0)
    jump_yaw: float = documented(
        0.5, 'Heading difference from the prediction that is a jump [rad].',
        unit='rad', lo=0.01, hi=math.pi)

    def __post_init__(self):
        for f in fields(self):
            val = getattr(self, f.name)
            if f.name.endswith('_frame'):
                if not isinstance(val, str):
                    raise ValueError(f'input.{f.name} must be a string, got {val!r}')
                continue
            if isinstance(val, bool) or not isinstance(val, (int, float)) or \
                    not math.isfinite(val):
                raise ValueError(f'input.{f.name} must be a finite number, got {val!r}')
            if val < 0.0 or (val == 0.0 and f.name != 'future_tolerance'):
                raise ValueError(f'input.{f.name} must be > 0, got {val!r}')


class Verdict(NamedTuple):
    """
    The outcome of a check.

    Attributes
    ----------
    ok : bool
        The message is accepted.
    reason : str
        One of :data:`REASONS` when rejected, '' when accepted.
    detail : str
        A short human-readable explanation (for the throttled warning).
    restart : bool
        Accepted after the clock went back: the caller clears what it buffered.
    jump : bool
        Accepted as the confirmation of a jump (teleport, odometry reset).

    """

    ok: bool
    reason: str = ''
    detail: str = ''
    restart: bool = False
    jump: bool = False


_ACCEPT = Verdict(True)
_BAD_STAMP_DETAIL = 'stamp zero (header.stamp not set), negative or nanosec >= 1e9'


def _reject(reason, detail):
    return Verdict(False, reason, detail)


class StampGate:
    """
    Strictly increasing stamps, none far ahead of the clock; a clock that went back restarts.

    :meth:`check` only looks; :meth:`accept` records the stamp of an accepted message.
    """

    def __init__(self):
        self.clear()

    def clear(self):
        """Forget the newest stamp."""
        self.newest = None

    def check(self, stamp_ns, now_ns, future_tolerance):
        """
        Check a stamp against the newest accepted one and the clock.

        Parameters
        ----------
        stamp_ns : int
            The message's stamp [ns].
        now_ns : int
            The node's clock [ns].
        future_tolerance : float
            [s].

        Returns
        -------
        Verdict
            Accepted (possibly with ``restart``) or rejected as ``future``, ``duplicate`` or
            ``out_of_order``.

        """
        tol_ns = int(future_tolerance * 1e9)
        if stamp_ns - now_ns > tol_ns:
            return _reject(FUTURE, f'stamp {(stamp_ns - now_ns) * 1e-9:.3f} s ahead of the '
                           'clock (check use_sim_time and the clocks of both machines)')
        newest = self.newest
        if newest is None or stamp_ns > newest:
            return _ACCEPT
        if now_ns < newest - tol_ns:
            return Verdict(True, restart=True,
                           detail=f'clock went back from {newest * 1e-9:.3f} s to '
                           f'{now_ns * 1e-9:.3f} s')
        if stamp_ns == newest:
            return _reject(DUPLICATE, f'stamp {stamp_ns * 1e-9:.3f} s seen already')
        return _reject(OUT_OF_ORDER, f'stamp {stamp_ns * 1e-9:.3f} s older than the newest '
                       f'{newest * 1e-9:.3f} s')

    def accept(self, stamp_ns):
        """Record the stamp of an accepted message."""
        self.newest = stamp_ns


def _check_pose(gate, cfg, valid_stamp, stamp_ns, frame_id, child_frame_id, x, y, yaw, v, w,
                quat, now_ns):
    # the checks of a reference or odometry sample in their order: stamp, frames, values,
    # orientation, then the gate's verdict on the stamp (not recorded: the caller accepts)
    if not valid_stamp:
        return _reject(BAD_STAMP, _BAD_STAMP_DETAIL)
    if cfg.odom_frame and frame_id != cfg.odom_frame:
        return _reject(WRONG_FRAME, f'frame_id {frame_id!r}, expected {cfg.odom_frame!r}')
    if child_frame_id is not None and cfg.base_frame and child_frame_id != cfg.base_frame:
        return _reject(WRONG_FRAME, f'child_frame_id {child_frame_id!r}, expected '
                       f'{cfg.base_frame!r}')
    isfinite = math.isfinite
    qx, qy, qz, qw = quat
    if not (isfinite(x) and isfinite(y) and isfinite(yaw) and isfinite(v) and isfinite(w)
            and isfinite(qx) and isfinite(qy) and isfinite(qz) and isfinite(qw)):
        return _reject(NON_FINITE, 'nan or inf in the pose or twist')
    if abs(x) > cfg.max_position or abs(y) > cfg.max_position:
        return _reject(OUT_OF_RANGE, f'position ({x:.6g}, {y:.6g}) beyond '
                       f'input.max_position {cfg.max_position:g} m')
    if abs(v) > cfg.max_speed or abs(w) > cfg.max_yaw_rate:
        return _reject(OUT_OF_RANGE, f'twist ({v:.6g}, {w:.6g}) beyond input.max_speed '
                       f'{cfg.max_speed:g} m/s or input.max_yaw_rate {cfg.max_yaw_rate:g} rad/s')
    norm = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)  # the order of sum(): same bits
    if abs(norm - 1.0) > _NORM_TOL:
        return _reject(BAD_ORIENTATION, f'quaternion norm {norm:.6g}, not 1')
    return gate.check(stamp_ns, now_ns, cfg.future_tolerance)


class ReferenceGuard:
    """
    The checks of ``trajectory/reference`` samples (frame, values, orientation, stamps).

    The reference may jump (the generator's reset service puts it back on its start pose), so
    no jump check.
    """

    def __init__(self):
        self.gate = StampGate()

    def check(self, cfg, valid_stamp, stamp_ns, frame_id, x, y, yaw, v, w, quat, now_ns):
        """
        Check one reference sample; an accepted stamp is recorded.

        Parameters
        ----------
        cfg : GuardConfig
            Limits.
        valid_stamp : bool
            From :func:`stamp_valid`.
        stamp_ns : int
            Stamp [ns].
        frame_id : str
            ``header.frame_id``.
        x, y, yaw, v, w : float
            Pose and twist.
        quat : tuple of float
            ``(x, y, z, w)`` of the orientation.
        now_ns : int
            The node's clock [ns].

        Returns
        -------
        Verdict
            The outcome.

        """
        verdict = _check_pose(self.gate, cfg, valid_stamp, stamp_ns, frame_id, None, x, y, yaw,
                              v, w, quat, now_ns)
        if verdict.ok:
            self.gate.accept(stamp_ns)
        return verdict


class OdomGuard:
    """The checks of odometry (frames, values, orientation, stamps, jumps)."""

    def __init__(self):
        self.gate = StampGate()
        self.clear()

    def clear(self):
        """Forget the last sample (and any jump waiting for confirmation)."""
        self._last = None  # (stamp_ns, x, y, yaw, v, w)
        self._candidate = None

    def _consistent(self, cfg, prev, stamp_ns, x, y, yaw):
        s0, x0, y0, yaw0, v0, w0 = prev
        dt = (stamp_ns - s0) * 1e-9
        if dt <= 0.0:
            return False, 0.0, 0.0
        if dt > JUMP_MAX_GAP:
            return True, 0.0, 0.0
        ym = yaw0 + 0.5 * w0 * dt
        px = x0 + v0 * dt * math.cos(ym)
        py = y0 + v0 * dt * math.sin(ym)
        dist = math.hypot(x - px, y - py)
        dyaw = abs(wrap_angle(yaw - (yaw0 + w0 * dt)))
        return dist <= cfg.jump_distance and dyaw <= cfg.jump_yaw, dist, dyaw

    def check(self, cfg, valid_stamp, stamp_ns, frame_id, child_frame_id, x, y, yaw, v, w,
              quat, now_ns):
        """
        Check one odometry message; an accepted one becomes the base of the next jump check.

        Parameters
        ----------
        cfg : GuardConfig
            Limits.
        valid_stamp : bool
            From :func:`stamp_valid`.
        stamp_ns : int
            Stamp [ns].
        frame_id, child_frame_id : str
            ``header.frame_id`` and ``child_frame_id``.
        x, y, yaw, v, w : float
            Pose and twist.
        quat : tuple of float
            ``(x, y, z, w)`` of the orientation.
        now_ns : int
            The node's clock [ns].

        Returns
        -------
        Verdict
            The outcome.

        """
        verdict = _check_pose(self.gate, cfg, valid_stamp, stamp_ns, frame_id, child_frame_id, x,
                              y, yaw, v, w, quat, now_ns)
        if not verdict.ok:
            return verdict
        sample = (stamp_ns, x, y, yaw, v, w)
        if verdict.restart:
            self.clear()
        elif self._last is not None:
            ok, dist, dyaw = self._consistent(cfg, self._last, stamp_ns, x, y, yaw)
            if not ok:
                cand = self._candidate
                if cand is not None and self._consistent(cfg, cand, stamp_ns, x, y, yaw)[0]:
                    self._candidate = None
                    self._last = sample
                    self.gate.accept(stamp_ns)
                    return Verdict(True, jump=True,
                                   detail='jump confirmed by the next sample (teleport or '
                                   'odometry reset): new pose accepted')
                self._candidate = sample
                return _reject(JUMP, f'pose {dist:.3f} m / {dyaw:.3f} rad from the prediction '
                               f'(input.jump_distance {cfg.jump_distance:g} m, input.jump_yaw '
                               f'{cfg.jump_yaw:g} rad)')
        self._candidate = None
        self._last = sample
        self.gate.accept(stamp_ns)
        return verdict


class CommandGuard:
    """The checks of ``u_c`` (stamps, frame, values)."""

    def __init__(self):
        self.gate = StampGate()

    def check(self, cfg, valid_stamp, stamp_ns, frame_id, v, w, now_ns):
        """
        Check one kinematic command; an accepted stamp is recorded.

        Parameters
        ----------
        cfg : GuardConfig
            Limits.
        valid_stamp : bool
            From :func:`stamp_valid`.
        stamp_ns : int
            Stamp [ns] (that of the odometry it answers).
        frame_id : str
            ``header.frame_id`` (the odometry's child frame).
        v, w : float
            ``(v_c, w_c)``.
        now_ns : int
            The node's clock [ns].

        Returns
        -------
        Verdict
            The outcome; ``non_finite`` and ``out_of_range`` mean the upstream controller is
            broken (the compensator answers with zero), the others are dropped.

        """
        if not valid_stamp:
            return _reject(BAD_STAMP, _BAD_STAMP_DETAIL)
        if cfg.base_frame and frame_id != cfg.base_frame:
            return _reject(WRONG_FRAME, f'frame_id {frame_id!r}, expected {cfg.base_frame!r}')
        if not (math.isfinite(v) and math.isfinite(w)):
            return _reject(NON_FINITE, f'u_c ({v}, {w}) not finite')
        if abs(v) > cfg.max_speed or abs(w) > cfg.max_yaw_rate:
            return _reject(OUT_OF_RANGE, f'u_c ({v:.6g}, {w:.6g}) beyond input.max_speed '
                           f'{cfg.max_speed:g} m/s or input.max_yaw_rate {cfg.max_yaw_rate:g} '
                           'rad/s')
        verdict = self.gate.check(stamp_ns, now_ns, cfg.future_tolerance)
        if verdict.ok:
            self.gate.accept(stamp_ns)
        return verdict
