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
Kinematic tracking controller of section 4 (tangent linearization, gain scheduled).

Tracking error, eq. (4.1), in the robot frame::

    e1 =  cos(yaw) (x_r - x) + sin(yaw) (y_r - y)
    e2 = -sin(yaw) (x_r - x) + cos(yaw) (y_r - y)
    e3 = wrap(yaw_r - yaw)

Velocity law, eq. (4.2) with the feedback of eq. (4.3) and the sign corrected (the printed
``-k2 u_r1 e2`` is dimensionally wrong, doc/paper_errata.md; this is Canudas de Wit et al.
1993)::

    v_c = v_r cos(e3) + k1 e1
    w_c = w_r + k2 sign(v_r) e2 + k3 e3 = w_r + b v_r e2 + k3 e3

Gain scheduling (section 4): ``k1 = k3 = 2 zeta sqrt(w_r^2 + b v_r^2)``, ``k2 = b |v_r|``; zero
reference velocities give zero gains. The output is scaled into the limits keeping its curvature
(:func:`kobuki_mrac.core.model.saturate`).
"""

from dataclasses import dataclass
import math
from typing import NamedTuple

from kobuki_mrac.core.model import KobukiLimits, saturate, wrap_angle

__all__ = ['KinematicGains', 'KinematicOutput', 'tracking_error', 'tangent_law',
           'KinematicController']


@dataclass(frozen=True)
class KinematicGains:
    """
    Gains of the kinematic law.

    Attributes
    ----------
    zeta : float
        Damping of the scheduled closed-loop poles [-], > 0 (paper: 0.707).
    b : float
        Scheduling weight [rad^2/m^2], > 0 (paper: 10).

    """

    zeta: float = 0.707
    b: float = 10.0

    def __post_init__(self):
        for name in ('zeta', 'b'):
            val = getattr(self, name)
            if not isinstance(val, (int, float)) or not math.isfinite(val) or val <= 0.0:
                raise ValueError(f'kinematic gain {name} must be finite and > 0, got {val!r}')


class KinematicOutput(NamedTuple):
    """Output of one step of a kinematic controller: the command ``u_c`` and the error."""

    v_c: float
    w_c: float
    e1: float
    e2: float
    e3: float
    saturated: bool


def tracking_error(q, ref):
    """
    Tracking error in the robot frame, eq. (4.1).

    Parameters
    ----------
    q : sequence of float
        Robot pose ``[x, y, yaw]``.
    ref : RefSample
        Reference sample.

    Returns
    -------
    tuple of float
        ``(e1, e2, e3)``: along-track [m], cross-track [m], heading [rad] in [-pi, pi).

    """
    dx = ref.x - q[0]
    dy = ref.y - q[1]
    c, s = math.cos(q[2]), math.sin(q[2])
    return c * dx + s * dy, -s * dx + c * dy, wrap_angle(ref.yaw - q[2])


def tangent_law(q, ref, gains):
    """
    Unsaturated kinematic law, eq. (4.2)-(4.3) with the gain scheduling of section 4.

    Parameters
    ----------
    q : sequence of float
        Robot pose ``[x, y, yaw]``.
    ref : RefSample
        Reference sample (uses x, y, yaw, v, w).
    gains : KinematicGains
        ``zeta`` and ``b``.

    Returns
    -------
    tuple of float
        ``(v_c, w_c, e1, e2, e3)``.

    """
    e1, e2, e3 = tracking_error(q, ref)
    vr, wr = ref.v, ref.w
    k13 = 2.0 * gains.zeta * math.sqrt(wr * wr + gains.b * vr * vr)
    v_c = vr * math.cos(e3) + k13 * e1
    w_c = wr + gains.b * vr * e2 + k13 * e3
    return v_c, w_c, e1, e2, e3


class KinematicController:
    """
    Stateful wrapper of :func:`tangent_law` with saturation (the ``tangent`` controller).

    Parameters
    ----------
    gains : KinematicGains
        Scheduling gains.
    limits : KobukiLimits
        Velocity limits applied to the output (curvature kept).

    """

    def __init__(self, gains=None, limits=None):
        self.gains = gains if gains is not None else KinematicGains()
        self.limits = limits if limits is not None else KobukiLimits()

    def reset(self, q0=None, x0=None):
        """
        Reset the controller (it has no internal state; kept for a uniform interface).

        Parameters
        ----------
        q0 : sequence of float, optional
            Initial pose (unused).
        x0 : sequence of float, optional
            Initial velocities (unused).

        """

    def update(self, t, q, ref, x=None):
        """
        Compute the command for one control period.

        Parameters
        ----------
        t : float
            Time [s].
        q : sequence of float
            Measured pose ``[x, y, yaw]``.
        ref : RefSample
            Reference at ``t``.
        x : sequence of float, optional
            Measured ``[v, w]`` (unused by this law).

        Returns
        -------
        KinematicOutput
            The saturated command and the tracking error.

        """
        v_c, w_c, e1, e2, e3 = tangent_law(q, ref, self.gains)
        v_s, w_s, scale = saturate(v_c, w_c, self.limits)
        return KinematicOutput(v_s, w_s, e1, e2, e3, scale > 1.0)
