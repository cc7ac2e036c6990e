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
The import graph of kobuki_mrac: no circle, layers that point down, nothing imports the CLI.

Every import of a kobuki_mrac module counts, also one inside a function and one named by a
string (``importlib.import_module('kobuki_mrac.x')`` or a ``'kobuki_mrac.x'`` literal, as the
CLI's table of delegated subcommands has). The layers: ``core`` <- ``app`` <- ``nodes`` and the
tools <- ``cli``; ``app`` imports no ROS (the standard library, numpy, scipy, core and app
only), ``nodes`` import no tools.
"""

import ast
import json
import os
from pathlib import Path
import subprocess
import sys

PKG = Path(__file__).resolve().parents[1] / 'kobuki_mrac'
CLI = 'kobuki_mrac.cli'

#: modules allowed to import the CLI: none (the console entry point is the only importer)
CLI_ALLOWLIST = set()
#: the CLI's own runner (``python -m kobuki_mrac``), part of the CLI layer
CLI_RUNNER = 'kobuki_mrac.__main__'
BENCH = 'kobuki_mrac.bench'
#: what the bench (a tool) may import: the layers below it, and itself
BENCH_MAY_IMPORT = ('kobuki_mrac.core', 'kobuki_mrac.app', 'kobuki_mrac.nodes', 'kobuki_mrac.bag',
                    'kobuki_mrac.tools', 'kobuki_mrac.presets', BENCH)
APP = 'kobuki_mrac.app'
NODES = 'kobuki_mrac.nodes'
#: the tools: bag I/O and identification, replay, gain tuning, bench, bringup, calibration, plots
TOOLS = ('kobuki_mrac.bag', 'kobuki_mrac.tools', 'kobuki_mrac.bench', 'kobuki_mrac.bringup',
         'kobuki_mrac.calibrate', 'kobuki_mrac.plots')


def _modules():
    out = {}
    for path in sorted(PKG.rglob('*.py')):
        parts = path.relative_to(PKG.parent).with_suffix('').parts
        name = '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)
        out[name] = path
    return out


def _target(name, modules):
    """Return the kobuki_mrac module an imported name stands for (a module or its package)."""
    while name and name not in modules:
        name = name.rpartition('.')[0]
    return name or None


def import_graph():
    """Map each kobuki_mrac module to the kobuki_mrac modules it imports (anywhere in it)."""
    modules = _modules()
    graph = {}
    for name, path in modules.items():
        edges = set()
        package = name if path.name == '__init__.py' else name.rpartition('.')[0]
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ''
                if node.level:
                    up = package.split('.')[:len(package.split('.')) - node.level + 1]
                    base = '.'.join(up + ([base] if base else []))
                names = [f'{base}.{a.name}' for a in node.names] + [base]
            elif isinstance(node, ast.Constant) and isinstance(node.value, str):
                if node.value.startswith('kobuki_mrac.') and ' ' not in node.value:
                    names = [node.value]
            for n in names:
                if n.startswith('kobuki_mrac'):
                    t = _target(n, modules)
                    # 'from kobuki_mrac.bag import tune' names the submodule, not the package
                    if t is not None and t != name:
                        edges.add(t)
        graph[name] = edges
    return graph


def _within(name, *packages):
    """Tell whether a module is one of the packages or inside one."""
    return any(name == p or name.startswith(p + '.') for p in packages)


def _cycles(graph):
    """Return the circles found by a depth-first search, as lists of module names."""
    found, state, stack = [], {}, []

    def visit(n):
        state[n] = 1
        stack.append(n)
        for m in sorted(graph.get(n, ())):
            if state.get(m) == 1:
                found.append(stack[stack.index(m):] + [m])
            elif m not in state:
                visit(m)
        stack.pop()
        state[n] = 2
    for n in sorted(graph):
        if n not in state:
            visit(n)
    return found


def test_nothing_imports_the_cli():
    graph = import_graph()
    importers = sorted(n for n, edges in graph.items() if CLI in edges and n != CLI)
    assert [n for n in importers if n not in CLI_ALLOWLIST] == [CLI_RUNNER]
    assert not any(CLI_RUNNER in edges for edges in graph.values())  # nothing imports it


def test_no_import_circle():
    graph = import_graph()
    # the allowlisted modules' imports of the CLI are known and go once they are switched
    for n in CLI_ALLOWLIST:
        graph[n] = graph[n] - {CLI}
    assert _cycles(graph) == []


def test_the_checks_see_a_circle_and_a_cli_import():
    """The graph has the edges of the code (also lazy and string ones); a circle is found."""
    graph = import_graph()
    assert 'kobuki_mrac.bag.tune' in graph[CLI]  # a string in the table of subcommands
    assert 'kobuki_mrac.tools.results' in graph['kobuki_mrac.bringup']  # inside a function
    assert _cycles({'a': {'b'}, 'b': {'c'}, 'c': {'a'}}) == [['a', 'b', 'c', 'a']]


def test_only_the_cli_imports_the_bench():
    graph = import_graph()
    importers = sorted(n for n, edges in graph.items() if not _within(n, BENCH)
                       and any(_within(m, BENCH) for m in edges))
    assert importers == [CLI]


def test_the_bench_imports_only_the_layers_below():
    graph = import_graph()
    wrong = {n: sorted(m for m in edges if not any(_within(m, p) for p in BENCH_MAY_IMPORT))
             for n, edges in graph.items() if _within(n, BENCH)}
    assert {n: m for n, m in wrong.items() if m} == {}


def test_the_checks_see_the_bench_package():
    """The bench is a package; its edges (a string of the CLI, ``python -m``, lazy ones) count."""
    graph = import_graph()
    modules = {n for n in graph if _within(n, BENCH)}
    assert {BENCH, f'{BENCH}.__main__', f'{BENCH}.cli', f'{BENCH}.latency',
            f'{BENCH}.targets', f'{BENCH}.report'} <= modules
    assert f'{BENCH}.cli' in graph[CLI]  # the table of subcommands names it by string
    assert BENCH in graph[f'{BENCH}.latency']  # its processes: python -m kobuki_mrac.bench
    assert 'kobuki_mrac.nodes.chain' in graph[f'{BENCH}.speed']  # inside a function
    assert graph[BENCH] == set()  # the package imports none of its modules: no circle


def test_app_imports_only_core_and_app():
    graph = import_graph()
    app = [n for n in graph if _within(n, APP)]
    assert 'kobuki_mrac.app.compensator_loop' in app and 'kobuki_mrac.app.guard' in app
    bad = {n: sorted(m for m in graph[n] if not _within(m, 'kobuki_mrac.core', APP)) for n in app}
    assert {n: b for n, b in bad.items() if b} == {}


def _third_party(path):
    """Return the top-level names of the non-kobuki_mrac modules a file imports."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out.update(a.name.split('.')[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            out.add(node.module.split('.')[0])
    return out - {'kobuki_mrac'}


def test_app_sources_import_no_ros():
    allowed = set(sys.stdlib_module_names) | {'numpy', 'scipy'}
    bad = {str(p.relative_to(PKG)): sorted(_third_party(p) - allowed)
           for p in sorted((PKG / 'app').rglob('*.py'))}
    assert {k: v for k, v in bad.items() if v} == {}


def test_importing_the_app_layer_loads_no_rclpy():
    probe = ('import importlib, json, pkgutil, sys\n'
             'import kobuki_mrac.app as app\n'
             'for m in pkgutil.walk_packages(app.__path__, "kobuki_mrac.app."):\n'
             '    importlib.import_module(m.name)\n'
             'print(json.dumps(sorted({m.split(".")[0] for m in sys.modules})))\n')
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join([str(PKG.parent)] + (
        [env['PYTHONPATH']] if env.get('PYTHONPATH') else []))
    proc = subprocess.run([sys.executable, '-c', probe], cwd=str(PKG.parent), env=env,
                          capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr
    loaded = set(json.loads(proc.stdout.strip().splitlines()[-1]))
    ros = {m for m in loaded if m.startswith(('rclpy', 'rosidl', 'rcl_')) or m.endswith('_msgs')
           or m.endswith('_srvs')}
    assert ros == set()


def test_nodes_import_no_tools():
    graph = import_graph()
    bad = {n: sorted(m for m in graph[n] if _within(m, *TOOLS))
           for n in graph if _within(n, NODES)}
    assert {n: b for n, b in bad.items() if b} == {}
    # the check sees the edges: tools (the bench, bringup) import the nodes, not the reverse
    assert any(_within(m, NODES) for n in graph if _within(n, *TOOLS) for m in graph[n])
