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
A user's mistake against a bug in the tools, and the checks before a run.

A user's mistake is a ``UserError`` (one line, exit code 2); any other exception, a ValueError
included, is a bug and keeps its traceback. ``bringup``'s argument checks change nothing on
disk; the folders are made ready only when the run starts. ``demo`` after a run that recorded
nothing says so instead of failing on the missing bag.
"""

import argparse

import numpy as np
import pytest

from kobuki_mrac import bringup
from kobuki_mrac import cli
from kobuki_mrac.core.sim import Trace, TRACE_COLUMNS
from kobuki_mrac.tools.common import user_checked, user_scenario, UserError


def test_a_value_error_of_ours_keeps_its_traceback(monkeypatch):
    import kobuki_mrac.core.scenarios as scenarios

    def broken():
        raise ValueError('a bug')
    monkeypatch.setattr(scenarios, 'scenario_names', broken)
    with pytest.raises(ValueError, match='a bug'):
        cli.main(['scenarios'])


def test_user_checks_turn_the_value_error_into_a_user_error():
    with pytest.raises(UserError, match='unknown scenario'):
        user_scenario('nope')
    assert user_scenario('kobuki-eight').name == 'kobuki-eight'
    with pytest.raises(UserError, match='must be'):
        user_checked(_positive, -1.0)


def _positive(x):
    if x <= 0:
        raise ValueError(f'x must be > 0, got {x}')
    return x


@pytest.mark.parametrize('argv, expect', [
    (['sim', '--scenario', 'nope', '--out', 'OUT'], 'unknown scenario'),
    (['sim', '--scenario', 'kobuki-eight', '--duration', '-1', '--out', 'OUT'], 'duration'),
    (['bench', '--', '--sections', 'tracking', '--scenarios', 'nope', '--out', 'OUT'],
     'unknown scenario'),
    (['bench', '--', '--sections', 'montecarlo', '--mc-duration', '-1', '--out', 'OUT'],
     '--mc-duration'),
    (['bringup', '--scenario', 'nope', '--out', 'OUT'], 'unknown scenario'),
    # an option the tool does not know: one line too (argparse printed its usage before)
    (['bringup', '--no-such-flag', '--out', 'OUT'], 'unrecognized arguments: --no-such-flag'),
    (['bench', '--', '--no-such-flag', '--out', 'OUT'], 'unrecognized arguments'),
    (['bench', '--', '--mc-runs', 'many', '--out', 'OUT'], "invalid int value: 'many'"),
])
def test_a_users_mistake_is_one_line_and_exit_2(tmp_path, capsys, argv, expect):
    out = tmp_path / 'out'
    assert cli.main([str(out) if a == 'OUT' else a for a in argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and expect in err[0], err
    assert not out.exists()


def _opts(argv):
    opts = bringup._parser().parse_args(argv)
    return opts, bringup._check_args(opts)


def test_bringup_checks_change_nothing_on_disk(tmp_path):
    empty = tmp_path / 'empty_bag'
    empty.mkdir()
    _opts(['--record', str(empty)])
    assert empty.is_dir()  # was removed by the check
    nested = tmp_path / 'a' / 'b' / 'bag'
    _opts(['--record', str(nested)])
    assert not (tmp_path / 'a').exists()  # was created by the check


def test_bringup_makes_room_for_the_bag_when_the_run_starts(tmp_path):
    empty = tmp_path / 'empty_bag'
    empty.mkdir()
    bringup._prepare_record(str(empty))
    assert not empty.exists()  # the recorder creates it anew
    nested = tmp_path / 'a' / 'b' / 'bag'
    bringup._prepare_record(str(nested))
    assert (tmp_path / 'a' / 'b').is_dir() and not nested.exists()


@pytest.mark.parametrize('interrupted, code', [(True, 0), (False, 1)])
def test_demo_without_a_recorded_bag(tmp_path, monkeypatch, capsys, interrupted, code):
    """The recorder aborted (fewer than two control periods): no rename, no identification."""
    import kobuki_mrac.bag.tune as tune
    empty = Trace(np.zeros((1, len(TRACE_COLUMNS))), meta={})
    monkeypatch.setattr(bringup, 'run', lambda opts: {'metrics': None, 'trace': empty,
                                                      'interrupted': interrupted})

    def no_tune(argv):
        raise AssertionError('identification without a bag')
    monkeypatch.setattr(tune, 'main', no_tune)
    out = tmp_path / 'res'
    assert bringup.demo(argparse.Namespace(out=str(out), seed=0, overwrite=False)) == code
    text = capsys.readouterr().out
    assert 'nothing was recorded' in text and text.strip().splitlines()[-1] == str(out)
    assert not (out / 'bag').exists()


def test_output_gets_the_modes_of_the_umask(tmp_path, monkeypatch):
    """The output folder and its files as ``mkdir``/``open`` make them (mkdtemp's 0700 before)."""
    import os
    import stat
    monkeypatch.chdir(tmp_path)
    old = os.umask(0o027)
    try:
        assert cli.main(['sim', '--scenario', 'kobuki-eight', '--duration', '1', '--no-plots',
                         '--out', 'run']) == 0
    finally:
        os.umask(old)
    modes = {p: stat.S_IMODE(os.stat(tmp_path / 'run' / p).st_mode)
             for p in ('', 'trace.csv', 'metrics.json')}
    assert modes == {'': 0o750, 'trace.csv': 0o640, 'metrics.json': 0o640}, modes


@pytest.mark.parametrize('argv', [['--out', '.', '--overwrite'], ['--out', ''],
                                  ['--out', 'OUTSIDE/..', '--overwrite']])
def test_the_current_folder_is_never_replaced(tmp_path, monkeypatch, capsys, argv):
    """An empty ``--out`` was the current folder: ``--overwrite`` deleted everything in it."""
    import os
    work = tmp_path / 'work'
    work.mkdir()
    (work / 'precious.txt').write_text('keep me\n')
    monkeypatch.chdir(work)
    argv = [a.replace('OUTSIDE', str(work / 'sub')) for a in argv]
    assert cli.main(['sim', '--scenario', 'kobuki-eight', '--duration', '1', '--no-plots']
                    + argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and ('current folder' in err[0] or 'empty path' in err[0]), err
    assert sorted(os.listdir(work)) == ['precious.txt']


def test_a_symlinked_out_is_refused_before_the_run(tmp_path, monkeypatch, capsys):
    """A symlinked --out is refused before the run (rmtree refused it after the run)."""
    import os
    (tmp_path / 'real').mkdir()
    (tmp_path / 'real' / 'keep.txt').write_text('x\n')
    os.symlink(tmp_path / 'real', tmp_path / 'link')
    monkeypatch.chdir(tmp_path)
    assert cli.main(['sim', '--scenario', 'kobuki-eight', '--duration', '1', '--no-plots',
                     '--out', 'link', '--overwrite']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'symbolic link' in err[0], err
    assert os.listdir(tmp_path / 'real') == ['keep.txt']


def test_the_command_line_puts_the_sigterm_handler_back():
    import signal
    before = signal.getsignal(signal.SIGTERM)
    assert cli.main(['scenarios']) == 0
    assert signal.getsignal(signal.SIGTERM) is before
