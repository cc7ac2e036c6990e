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
Hardening, item 6: a user's mistake ends in one clear line, exit code 2, and no output at all.

Every case runs ``python -m kobuki_mrac.cli ...`` in a folder of its own that holds the inputs
the case needs (a file where a folder is expected, bad YAML, ...); the cases run concurrently
(they are independent processes) and each test then checks its own: exit code 2, no traceback,
exactly one line on stderr naming the problem, and the folder exactly as it was (no output, no
temporary leftovers). Cases that the top-level CLI (kobuki_mrac/cli.py) does not pass yet are
marked xfail (strict) with the fix proposed in the hardening report.
"""

import os
from pathlib import Path
import subprocess
import sys

import pytest

BAGS = Path(os.environ.get('KOBUKI_MRAC_BAGS',
                           Path(__file__).resolve().parents[2] / 'shared' / 'data' / 'bags'))
TB3 = BAGS / 'turtlebot3_gazebo' / 'turtlebot3.bag'

GOOD_TWIN = 'fake_kobuki:\n  ros__parameters:\n    theta: [0.25, 0.25, 0.0, 1.0, 0.0, 1.0]\n'
INPUTS = {
    'a_file': 'not a folder\n',
    'garbage.bag': 'this is not a bag\n',
    'good.yaml': GOOD_TWIN,
    'bad.yaml': 'fake_kobuki: {ros__parameters: {theta: [0.25,\n',
    'types.yaml': 'fake_kobuki:\n  ros__parameters:\n    theta: ["0.25", 0.25, 0, 1, 0, 1]\n',
    'empty.yaml': '',
    'full/keep': 'something already there\n',
    'badbag/metadata.yaml': 'rosbag2_bagfile_information: [unclosed\n',
    'twindir/good.yaml': GOOD_TWIN,
}


def _unwritable():
    """Return a folder this process cannot create anything in (root may write anywhere else)."""
    return '/proc' if os.geteuid() == 0 else None


#: set to True once kobuki_mrac/cli.py has the fix of the hardening report (output_dir() turns
#: the OSError of tempfile.mkdtemp into a UserError; its argparse errors are one line)
CLI_FIXED = True
CLI_FIX = 'needs the cli.py fix'

#: id -> (argv, what the error line must contain, marks); UNWRITABLE is replaced by a folder
#: the process cannot write into, TB3 by the TurtleBot3 bag
CASES = {
    'sim-unknown-scenario': (['sim', '--scenario', 'nope', '--out', 'out'], 'unknown scenario'),
    'sim-out-is-a-file': (['sim', '--scenario', 'kobuki-eight', '--duration', '1',
                           '--no-plots', '--out', 'a_file'], 'not a folder'),
    'sim-out-not-empty': (['sim', '--scenario', 'kobuki-eight', '--duration', '1',
                           '--no-plots', '--out', 'full'], 'not empty'),
    'sim-out-under-a-file': (['sim', '--scenario', 'kobuki-eight', '--duration', '1',
                              '--no-plots', '--out', 'a_file/out'], 'a_file'),
    'sim-out-unwritable': (['sim', '--scenario', 'kobuki-eight', '--duration', '1',
                            '--no-plots', '--out', 'UNWRITABLE/kobuki_mrac_out'],
                           'kobuki_mrac_out', CLI_FIX),
    # --overwrite of the current folder, of one that holds it, or of the input: refused before
    # anything is deleted (an empty --out was the current folder: everything in it was lost)
    'sim-out-empty-overwrite': (['sim', '--scenario', 'kobuki-eight', '--duration', '1',
                                 '--no-plots', '--out', '', '--overwrite'], 'empty path'),
    'sim-out-cwd-overwrite': (['sim', '--scenario', 'kobuki-eight', '--duration', '1',
                               '--no-plots', '--out', '.', '--overwrite'], 'current folder'),
    'sim-out-parent-overwrite': (['sim', '--scenario', 'kobuki-eight', '--duration', '1',
                                  '--no-plots', '--out', '..', '--overwrite'],
                                 'current folder'),
    'sim-negative-seed': (['sim', '--scenario', 'kobuki-eight', '--duration', '1', '--seed',
                           '-1', '--out', 'out'], '--seed'),
    'tune-out-is-the-bag': (['tune', 'badbag', '--out', 'badbag', '--overwrite'],
                            'holds'),
    'replay-out-is-the-bag': (['replay', 'badbag', '--out', 'badbag', '--overwrite'],
                              'holds'),
    'tune-gains-out-holds-the-twin': (['tune-gains', '--twin', 'twindir/good.yaml',
                                       '--scenario', 'kobuki-eight', '--budget', '1', '--out',
                                       'twindir', '--overwrite'], 'holds'),
    'sim-bad-duration': (['sim', '--scenario', 'kobuki-eight', '--duration', '-1', '--out',
                          'out'], 'duration'),
    'sim-wrong-type': (['sim', '--scenario', 'kobuki-eight', '--duration', 'abc', '--out',
                        'out'], 'duration', CLI_FIX),
    'sim-unknown-controller': (['sim', '--scenario', 'kobuki-eight', '--controller', 'pid',
                                '--out', 'out'], 'controller', CLI_FIX),
    'unknown-command': (['simulate'], 'simulate', CLI_FIX),
    'paper-out-is-a-file': (['paper', '--out', 'a_file'], 'not a folder'),
    'paper-out-unwritable': (['paper', '--out', 'UNWRITABLE/kobuki_mrac_out'],
                             'kobuki_mrac_out', CLI_FIX),
    'tune-missing-bag': (['tune', 'missing.bag', '--out', 'out'], 'does not exist'),
    'tune-not-a-bag': (['tune', 'garbage.bag', '--out', 'out'], 'not a bag'),
    'tune-bad-yaml': (['tune', 'badbag', '--out', 'out'], 'badbag'),
    'tune-out-is-a-file': (['tune', 'garbage.bag', '--out', 'a_file'], 'not a folder'),
    'tune-out-unwritable': (['tune', 'garbage.bag', '--out', 'UNWRITABLE/kobuki_mrac_out'],
                            'kobuki_mrac_out'),
    'tune-wrong-type': (['tune', 'garbage.bag', '--out', 'out', '--start', 'abc'], '--start'),
    'tune-bad-delay': (['tune', 'garbage.bag', '--out', 'out', '--delay', '99'], '--delay'),
    'replay-missing-bag': (['replay', 'missing.bag', '--out', 'out'], 'does not exist'),
    'replay-no-reference': (['replay', 'TB3', '--out', 'out'], 'no reference topic'),
    'replay-wrong-type': (['replay', 'garbage.bag', '--out', 'out', '--theta0', '1', '2', 'x',
                           '4', '5', '6'], '--theta0'),
    'replay-bad-theta': (['replay', 'garbage.bag', '--out', 'out', '--theta0', '-1', '1', '0',
                          '1', '0', '1'], 'theta1'),
    'replay-unknown-mode': (['replay', 'garbage.bag', '--out', 'out', '--mode', 'pid'],
                            '--mode'),
    'replay-out-unwritable': (['replay', 'TB3', '--out', 'UNWRITABLE/kobuki_mrac_out'],
                              'kobuki_mrac_out'),
    'tune-gains-missing-twin': (['tune-gains', '--twin', 'missing.yaml', '--scenario',
                                 'kobuki-eight', '--out', 'out'], 'missing.yaml'),
    'tune-gains-bad-yaml': (['tune-gains', '--twin', 'bad.yaml', '--scenario', 'kobuki-eight',
                             '--out', 'out'], 'not valid YAML'),
    'tune-gains-empty-yaml': (['tune-gains', '--twin', 'empty.yaml', '--scenario',
                               'kobuki-eight', '--out', 'out'], 'empty.yaml'),
    'tune-gains-wrong-types': (['tune-gains', '--twin', 'types.yaml', '--scenario',
                                'kobuki-eight', '--out', 'out'], 'theta must be'),
    'tune-gains-unknown-scenario': (['tune-gains', '--twin', 'good.yaml', '--scenario', 'nope',
                                     '--out', 'out'], 'unknown scenario'),
    'tune-gains-out-is-a-file': (['tune-gains', '--twin', 'good.yaml', '--scenario',
                                  'kobuki-eight', '--budget', '1', '--out', 'a_file'],
                                 'not a folder'),
    'tune-gains-out-unwritable': (['tune-gains', '--twin', 'good.yaml', '--scenario',
                                   'kobuki-eight', '--budget', '1', '--out',
                                   'UNWRITABLE/kobuki_mrac_out'], 'kobuki_mrac_out'),
    'tune-gains-wrong-type': (['tune-gains', '--twin', 'good.yaml', '--scenario',
                               'kobuki-eight', '--budget', 'abc', '--out', 'out'], '--budget'),
}


def _snapshot(folder):
    out = {}
    for root, dirs, files in os.walk(folder):
        for name in dirs + files:
            p = Path(root) / name
            out[str(p.relative_to(folder))] = p.read_bytes() if p.is_file() else None
    return out


@pytest.fixture(scope='module')
def results(tmp_path_factory):
    """Run every case at once; return ``id -> (returncode, stderr, before, after, folder)``."""
    unwritable = _unwritable()
    procs = {}
    base = tmp_path_factory.mktemp('cli_cases')
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE='1', MPLBACKEND='Agg')
    for case, spec in CASES.items():
        folder = base / case
        for name, text in INPUTS.items():
            (folder / name).parent.mkdir(parents=True, exist_ok=True)
            (folder / name).write_text(text)
        argv = [a.replace('UNWRITABLE', unwritable or str(folder)) for a in spec[0]]
        if 'TB3' in argv:
            if not TB3.exists():
                procs[case] = None
                continue
            argv = [str(TB3) if a == 'TB3' else a for a in argv]
        if unwritable is None and any('kobuki_mrac_out' in a for a in argv):
            procs[case] = 'skip'
            continue
        before = _snapshot(folder)
        p = subprocess.Popen([sys.executable, '-m', 'kobuki_mrac.cli', *argv], cwd=folder,
                             env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             stdin=subprocess.DEVNULL, text=True)
        procs[case] = (p, before, folder)
    out = {}
    try:
        for case, item in procs.items():
            if item is None or item == 'skip':
                out[case] = item
                continue
            p, before, folder = item
            _, err = p.communicate(timeout=300)
            out[case] = (p.returncode, err, before, _snapshot(folder), folder)
    finally:
        for item in procs.values():
            if isinstance(item, tuple) and item[0].poll() is None:
                item[0].kill()
                item[0].wait()
    return out


def _params():
    xfail = pytest.mark.xfail(strict=True, reason='kobuki_mrac/cli.py: output_dir() lets the '
                              'OSError of tempfile.mkdtemp through (a traceback), and its '
                              'argparse errors print the usage first; see CLI_FIXED')
    for case, spec in CASES.items():
        marks = [xfail] if CLI_FIX in spec[2:] and not CLI_FIXED else []
        yield pytest.param(case, spec[1], id=case, marks=marks)


@pytest.mark.parametrize('case, expect', list(_params()))
def test_a_users_mistake_is_one_line_exit_2_and_no_output(results, case, expect):
    res = results[case]
    if res is None:
        pytest.skip(f'recorded bag not found: {TB3}')
    if res == 'skip':
        pytest.skip('no unwritable folder for a non-root user in this test')
    code, err, before, after, folder = res
    assert 'Traceback' not in err, err
    assert code == 2, (code, err)
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith('kobuki_mrac') and 'error' in lines[0], lines[0]
    assert expect in lines[0], lines[0]
    # no output and no temporary folder left behind, inputs untouched
    assert after == before, sorted(set(after) ^ set(before))


def test_python_m_kobuki_mrac_is_the_cli(tmp_path):
    """``python -m kobuki_mrac`` runs the console script's main: its help, its exit codes."""
    run = [sys.executable, '-m', 'kobuki_mrac']
    ok = subprocess.run([*run, '--help'], cwd=tmp_path, capture_output=True, text=True,
                        timeout=120)
    assert ok.returncode == 0, ok.stderr
    for command in ('sim', 'bringup', 'tune', 'bench', 'calibrate'):
        assert command in ok.stdout
    bad = subprocess.run([*run, 'sim', '--scenario', 'no-such-scenario', '--out', 'out'],
                         cwd=tmp_path, capture_output=True, text=True, timeout=120)
    lines = [line for line in bad.stderr.splitlines() if line.strip()]
    assert bad.returncode == 2 and 'Traceback' not in bad.stderr, bad.stderr
    assert lines[-1].startswith('kobuki_mrac') and 'no-such-scenario' in lines[-1], lines
    assert list(tmp_path.iterdir()) == []  # nothing written


def test_a_closed_stdout_is_no_traceback(tmp_path):
    """``kobuki_mrac scenarios | head -2``: the reader goes away before the output is written."""
    p = subprocess.Popen([sys.executable, '-m', 'kobuki_mrac', 'scenarios'], cwd=tmp_path,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL)
    p.stdout.close()  # closed before the process writes: its write meets a broken pipe
    err = p.stderr.read().decode()
    assert p.wait(timeout=60) == 141 and err == '', err
