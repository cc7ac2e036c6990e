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
Golden traces of the offline simulator (``test/data/sim_golden.json``) and how to make them.

Each case is a run of :func:`kobuki_mrac.core.sim.simulate` (or of
:func:`kobuki_mrac.app.simulation.simulate_supervised`, the MRAC as the node runs it): both
plants, the four compensators, both kinematic laws, the fault scenarios whose plant events
take other paths of the wheel plant (blocked, lifted, battery ramp, floor change). The file
keeps, per case, the SHA-256 of the trace's bytes (``float64``, row-major) and every 250th
row, so that a mismatch says where the traces part. Run ``python test/_sim_golden.py`` to
rewrite it; the file was recorded from the simulator before it was made faster (main at
229f3b2), which must not change one bit of a trace. The MRAC cases were recorded again when
the law took the base's DC gain as one (``MracGains.unit_dc_gain``), and the supervised ones
when the warm-up began at the first command (``AdaptationSupervisor.prepare``: the first
command had been the adaptive law's); the others kept their digests.
"""

import hashlib
import json
from pathlib import Path

from kobuki_mrac.app.simulation import simulate_supervised
from kobuki_mrac.core.scenarios import get_scenario
from kobuki_mrac.core.sim import SimConfig, simulate

GOLDEN = Path(__file__).resolve().parent / 'data' / 'sim_golden.json'

#: rows kept in the file: every this many
EVERY = 250

#: (name, scenario, supervised, SimConfig keywords)
CASES = (
    ('eight-wheels-mrac-supervised', 'kobuki-eight', True, {'plant': 'wheels'}),
    ('eight-theta-mrac-supervised', 'kobuki-eight', True, {'plant': 'theta'}),
    ('eight-theta-martins', 'kobuki-eight', False,
     {'plant': 'theta', 'controller': 'martins', 'duration': 20.0}),
    ('eight-theta-kinematic-dfl', 'kobuki-eight', False,
     {'plant': 'theta', 'controller': 'kinematic', 'kinematic': 'dfl', 'duration': 20.0}),
    ('payload-wheels-fixed', 'kobuki-payload', False,
     {'controller': 'fixed', 'duration': 30.0}),
    ('stall-wheels-mrac-supervised', 'fault-stall', True, {'duration': 30.0}),
    ('lift-wheels-mrac', 'fault-lift', False, {'duration': 30.0}),
    ('battery-wheels-martins', 'fault-battery', False,
     {'controller': 'martins', 'duration': 20.0}),
    ('floor-wheels-kinematic', 'fault-floor', False,
     {'controller': 'kinematic', 'duration': 35.0}),
    ('paper-disturbance-theta-mrac', 'paper-disturbance', True, {'duration': 20.0}),
)


def run_case(scenario, supervised, config):
    """Return the trace data of one case (a numpy array, one row per period)."""
    sc = get_scenario(scenario)
    run = simulate_supervised if supervised else simulate
    return run(sc, SimConfig(**config)).data


def digest(data):
    """Return the SHA-256 of a trace's float64 bytes, row-major."""
    return hashlib.sha256(data.astype('<f8', copy=False).tobytes(order='C')).hexdigest()


def record(data):
    """Return what the file keeps of a trace."""
    return {'shape': list(data.shape), 'sha256': digest(data),
            'rows': {str(k): [float(x) for x in data[k]] for k in range(0, len(data), EVERY)}}


def main():
    """Rewrite the golden file from the simulator in use."""
    golden = {name: record(run_case(sc, sup, cfg)) for name, sc, sup, cfg in CASES}
    GOLDEN.write_text(json.dumps(golden, indent=1, sort_keys=True) + '\n')
    print(f'wrote {GOLDEN}')


if __name__ == '__main__':
    main()
