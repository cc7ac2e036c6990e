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

"""The description of the machine the bench's numbers were measured on."""

import datetime
import os
import platform

import numpy as np

__all__ = ['machine_info']


def machine_info():
    """
    Describe the machine the numbers were measured on.

    Returns
    -------
    dict
        Platform, CPU model (``/proc/cpuinfo``), CPU count, load average, Python, numpy and
        scipy versions, time of the run.

    """
    import scipy
    cpu = platform.processor() or 'unknown'
    try:
        with open('/proc/cpuinfo') as f:
            for line in f:
                if line.startswith('model name'):
                    cpu = line.split(':', 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        load = [round(x, 2) for x in os.getloadavg()]
    except OSError:
        load = None
    return {'platform': platform.platform(), 'cpu': cpu, 'cpu_count': os.cpu_count(),
            'load_average': load, 'python': platform.python_version(),
            'numpy': np.__version__, 'scipy': scipy.__version__,
            'date': datetime.datetime.now().isoformat(timespec='seconds')}
