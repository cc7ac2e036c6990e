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
``kobuki_mrac bench``: tracking, robustness, compute, latency and speed benchmarks.

Sections (``--sections``, all by default), one module each:

- ``tracking`` (:mod:`.tracking`): every ``kobuki-*`` and ``fault-*`` scenario and
  ``paper-circle`` with the controllers kinematic only, fixed model-following, MRAC (ours),
  MRAC behind the DFL kinematic law and the adaptive dynamic compensator of Martins et al. 2008
  (:mod:`kobuki_mrac.core.martins`), all on the same 50 Hz loop; RMS, maximum, IAE of the
  position error, control energy and the ratio to the floor (the tangent law on a base that
  follows its command at once).
- ``robustness`` (:mod:`.robustness`): the MRAC against kinematic only over the wheel-plant
  family of :func:`kobuki_mrac.core.scenarios.robustness_family`.
- ``montecarlo`` (:mod:`.montecarlo`): ``kobuki-eight`` with random physical wheel plants,
  and with random theta plants (theta1, theta2, theta4, theta6 of ``kobuki_nominal`` times
  U(0.5, 1.5); theta3, theta5 in U(-0.02, 0.02)) and random initial estimates (each positive
  parameter of the drawn plant times U(0.5, 1.5), theta3 = theta5 = 0: the estimate error is
  relative to the truth), drawn from ``numpy.random.default_rng(seed)``; RMS distribution and
  failures (non-finite, a simulation error, or RMS > 10 cm).
- ``identification`` (:mod:`.identification`): theta identified from a wheel-plant bag and
  judged by its free-run R^2 on an independent run; the plant's step responses.
- ``velocity`` (:mod:`.velocity`): velocity tracking of the drop-in mode
  (:mod:`kobuki_mrac.core.velocity_profiles`).
- ``compute`` (:mod:`.compute`): one control step of the core,
  ``KinematicController.update`` plus ``MracCompensator.update`` (the RLS inside), timed with
  ``time.perf_counter_ns`` in the closed loop of ``kobuki-eight``.
- ``latency`` (:mod:`.latency`): odometry -> ``cmd_vel`` through the ``kinematic_controller``
  and ``mrac_compensator`` executables (separate processes), against two bare relay processes
  (Odometry -> TwistStamped -> Twist, same QoS; :mod:`.ros`) measured interleaved in the same
  run.
- ``speed`` (:mod:`.speed`): lockstep real-time factor of the node chain
  (:mod:`kobuki_mrac.nodes.chain`) and of the offline simulator.

Every target (:mod:`.targets`, one table of goals keyed by id) is printed PASS or MISS; a MISS
says why and, for a speed target, where the time goes (:mod:`.diagnosis`, a cProfile summary
by :mod:`.profiling`). ``--out DIR`` gets ``bench.json``, ``bench.md`` (:mod:`.report`) and
PNG figures (:mod:`.figures`), written atomically. The command line is :mod:`.cli`
(``kobuki_mrac bench``, ``python -m kobuki_mrac.bench``); every controller runs through
:mod:`.simulation`. The bench is a tool: it imports the core, the application layer, the nodes
and the bag tools; only the command line imports it.
"""
