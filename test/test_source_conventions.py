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
Conventions of the sources that no linter checks: one place for each name and number.

- Outside ``core``, the columns of a trace are taken by name (``TRACE_COLUMNS``), never by a
  numeric slice of ``trace.data``; replay's columns likewise by name.
- A QoS depth is set in ``nodes/qos.py`` only.
- The nodes, the chain and ``bringup`` name a topic or a service through
  ``kobuki_mrac.app.topics``, never by a string literal.
- A docstring or comment states what the code relies on; it does not point at a file outside
  the repository (``NOTES.md``), at an issue number, or at "the brief".
"""

from pathlib import Path
import re

PKG = Path(__file__).resolve().parents[1] / 'kobuki_mrac'
TESTS = Path(__file__).resolve().parent
#: the chain's topic and service names, as kobuki_mrac.app.topics has them
TOPIC_LITERAL = re.compile(r"""['"](/?(?:cmd_vel(?:_in)?|odom|joint_states|/diagnostics|"""
                           r"""/clock|(?:trajectory|kinematic|mrac|fake_kobuki)/[a-z_]+))['"]""")


def _sources(*parts):
    return sorted((PKG.joinpath(*parts)).rglob('*.py'))


def _hits(paths, pattern, line_filter=None):
    out = []
    for p in paths:
        for i, line in enumerate(p.read_text().splitlines(), 1):
            if re.search(pattern, line) and (line_filter is None or line_filter(line)):
                out.append(f'{p.relative_to(PKG.parent)}:{i}: {line.strip()}')
    return out


def test_trace_columns_by_name_outside_the_core():
    paths = [p for p in _sources() if 'core' not in p.relative_to(PKG).parts]
    assert _hits(paths, r'\.data\[:, *:?-?\d') == []
    assert _hits([PKG / 'bag' / 'replay.py'], r"\('[vw]', \d+, \d+") == []


def test_qos_depths_in_the_qos_module_only():
    paths = [p for p in _sources() if p != PKG / 'nodes' / 'qos.py']
    assert _hits(paths, r'depth *= *\d') == []


def test_topic_names_from_the_topics_module():
    # nodes/qos.py names QoS roles (one is 'joint_states'), not topics
    paths = [p for p in _sources('nodes') if p.name != 'qos.py'] + [PKG / 'bringup.py']
    assert _hits(paths, TOPIC_LITERAL.pattern, lambda line: 'frame' not in line) == []
    # the check sees a literal
    assert TOPIC_LITERAL.search("create_publisher(Odometry, 'trajectory/reference', q)")


def test_docstrings_point_inside_the_repository():
    paths = [p for p in _sources() + sorted(TESTS.glob('*.py'))
             if p != Path(__file__).resolve()]
    assert _hits(paths, r'NOTES\.md|\b[Ii]ssue \d|the brief') == []
