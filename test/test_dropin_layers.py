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

"""Layers point down: the drop-in and calibration logic imports no ROS and no tools."""

import ast
from pathlib import Path
import sys

import pytest

ROOT = Path(__file__).resolve().parents[1]
APP_FILES = ('kobuki_mrac/app/velocity_request.py', 'kobuki_mrac/app/excitation.py',
             'kobuki_mrac/app/calibration.py')


def _imports(path):
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            yield node.module


@pytest.mark.parametrize('rel', APP_FILES)
def test_app_modules_import_only_the_core(rel):
    for mod in _imports(ROOT / rel):
        top = mod.split('.')[0]
        ok = (top in sys.stdlib_module_names or top in ('numpy', 'scipy')
              or mod == 'kobuki_mrac.core' or mod.startswith('kobuki_mrac.core.'))
        assert ok, f'{rel} imports {mod}'


def test_calibrate_tool_uses_the_identification_through_one_function():
    text = (ROOT / 'kobuki_mrac' / 'calibrate.py').read_text()
    # one wrapper (identify_bag) holds the calls into the bag tools' identification
    assert text.count('from kobuki_mrac.bag.identify import identify') == 1
    assert text.count('identify(series') == 1
    assert 'kobuki_mrac.cli' not in ''.join(
        m for m in _imports(ROOT / 'kobuki_mrac' / 'app' / 'calibration.py'))
