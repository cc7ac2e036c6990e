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
One control period of the cascade: measure, kinematic law, compensator, supervisor, command.

Every offline closed loop runs the same step: the simulator
(:func:`kobuki_mrac.core.sim.simulate`), the replay of a bag
(:func:`kobuki_mrac.bag.replay.replay`, on recorded odometry instead of a base) and the compute
benchmark (:func:`kobuki_mrac.bench.compute.step_loop`, which times
:meth:`ControlStep.update`). The nodes run the two halves in two processes (the kinematic
controller and the compensator), paired by stamps (:mod:`kobuki_mrac.app`).

The supervisor is any object with ``prepare(compensator)`` (before every compensator step) and
``update(t, u_c, out, compensator)`` (after it), the application layer's
:class:`kobuki_mrac.app.supervisor.AdaptationSupervisor`: the core does not import it.
"""

__all__ = ['ControlStep']


class ControlStep:
    """
    The kinematic law and the compensator of one control period, and what watches them.

    Parameters
    ----------
    kinematic : object
        ``update(t, pose, ref, velocity)`` returns the virtual command ``(v_c, w_c)`` and the
        tracking errors (:class:`kobuki_mrac.core.kinematic.KinematicController`,
        :class:`kobuki_mrac.core.dfl.DflController`); ``reset(pose, velocity)``.
    compensator : object
        ``update(t, velocity, u_c)`` returns the command ``(v_cmd, w_cmd)`` and its state
        (:class:`kobuki_mrac.core.mrac.MracCompensator`,
        :class:`kobuki_mrac.core.martins.MartinsCompensator`); ``reset(velocity)``.
    supervisor : object, optional
        ``prepare(compensator)`` before and ``update(t, u_c, out, compensator)`` after every
        compensator step.

    """

    __slots__ = ('kinematic', 'compensator', 'supervisor')

    def __init__(self, kinematic, compensator, supervisor=None):
        self.kinematic = kinematic
        self.compensator = compensator
        self.supervisor = supervisor

    def reset(self, velocity, pose=None):
        """
        Start from a measured velocity (and pose).

        Parameters
        ----------
        velocity : tuple of float
            ``(v, w)`` [m/s, rad/s]: the compensator's reference model starts there.
        pose : sequence of float, optional
            ``(x, y, yaw)`` [m, m, rad]: also reset the kinematic law (with ``velocity``).

        """
        self.compensator.reset(velocity)
        if pose is not None:
            self.kinematic.reset(pose, velocity)

    def update(self, t, pose, velocity, ref):
        """
        Run the kinematic law, the compensator and the supervisor on one measurement.

        Parameters
        ----------
        t : float
            Time [s].
        pose : tuple of float
            Measured ``(x, y, yaw)`` [m, m, rad].
        velocity : tuple of float
            Measured ``(v, w)`` [m/s, rad/s].
        ref : kobuki_mrac.core.trajectory.RefSample
            The reference at ``t``.

        Returns
        -------
        tuple
            ``(kinematic output, compensator output)``: ``v_c, w_c, e1, e2, e3`` and
            ``v_cmd, w_cmd`` with the compensator's state.

        """
        ko = self.kinematic.update(t, pose, ref, velocity)
        u_c = (ko.v_c, ko.w_c)
        sup = self.supervisor
        if sup is not None:
            sup.prepare(self.compensator)
        out = self.compensator.update(t, velocity, u_c)
        if sup is not None:
            sup.update(t, u_c, out, self.compensator)
        return ko, out

    def drive(self, base, t, ref):
        """
        Measure the base, run :meth:`update` and command the base (the caller steps it).

        Parameters
        ----------
        base : object
            ``measure()`` returns ``(t, x, y, yaw, v, w)``; ``command(t, v, w)``
            (:class:`kobuki_mrac.core.base.KobukiBase`).
        t : float
            Time [s].
        ref : kobuki_mrac.core.trajectory.RefSample
            The reference at ``t``.

        Returns
        -------
        tuple
            ``(measurement, kinematic output, compensator output)``.

        """
        m = base.measure()
        ko, out = self.update(t, (m[1], m[2], m[3]), (m[4], m[5]), ref)
        base.command(t, out.v_cmd, out.w_cmd)
        return m, ko, out
