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
The pieces every command-line tool shares: one-line user errors, the subcommand runner, output.

A user's mistake is a :class:`UserError` (or a :class:`~kobuki_mrac.bag.errors.BagError`, or an
:class:`OSError` on a path the user gave): :func:`tool_main` reports it in one line on stderr with
exit code 2; anything else is a bug and keeps its traceback. Output is written into a temporary
folder by :func:`output_dir` and moved into place only when complete.
"""

import argparse
import contextlib
import datetime
import json
import math
import os
import shutil
import sys
import tempfile

from kobuki_mrac.bag.errors import BagError
from kobuki_mrac.bag.errors import os_error_line
from kobuki_mrac.bag.errors import out_argument
from kobuki_mrac.core.files import publish_mode

__all__ = ['UserError', 'Terminated', 'terminate_as_interrupt', 'interrupt_status',
           'user_checked', 'user_scenario', 'ToolParser', 'tool_main', 'check_output',
           'output_dir', 'seed_arg', 'SEED_MAX', 'write_json', 'default_run_dir']


class UserError(Exception):
    """A mistake of the user's: reported in one line, exit code 2."""


class Terminated(KeyboardInterrupt):
    """
    SIGTERM, raised where the process is (:func:`terminate_as_interrupt`).

    A ``KeyboardInterrupt``, so a tool unwinds as on Ctrl-C: a driving tool sends its zero
    command, :func:`output_dir` removes its temporary folder; the exit code is 143 (``bringup``
    handles both signals itself and keeps what it recorded, exit 0).
    """


def _raise_terminated(signum, frame):
    raise Terminated()


def terminate_as_interrupt():
    """
    Make SIGTERM raise :class:`Terminated` (in the main thread; elsewhere nothing changes).

    Returns
    -------
    callable
        Puts the previous handler back (the command line's main calls it on the way out). A
        handler installed from C that Python reports as ``SIG_DFL`` (rclpy.init's, when the
        command line is called after it in one process) comes back as ``SIG_DFL``.

    """
    import signal
    import threading
    if threading.current_thread() is not threading.main_thread():
        return lambda: None   # signal handlers belong to the main thread
    if signal.getsignal(signal.SIGTERM) is None:
        return lambda: None   # a handler installed from C (rclpy.init's): it stays, unseen
    old = signal.signal(signal.SIGTERM, _raise_terminated)
    return lambda: signal.signal(signal.SIGTERM, old)


def interrupt_status(exc):
    """Return the exit code of an interrupt: 143 for :class:`Terminated`, else 130."""
    return 143 if isinstance(exc, Terminated) else 130


def user_checked(check, *args, **kwargs):
    """
    Call a check of the user's input: its ValueError is the user's mistake.

    Keep ``check`` to the validation of what the user gave (a name, a value): a ValueError
    raised anywhere else is a bug and must keep its traceback.

    Parameters
    ----------
    check : callable
        Validates (and builds) from the user's input, raising ValueError when it is wrong.
    *args, **kwargs
        Passed to ``check``.

    Returns
    -------
    object
        What ``check`` returns.

    Raises
    ------
    UserError
        With the ValueError's message.

    """
    try:
        return check(*args, **kwargs)
    except ValueError as exc:
        raise UserError(str(exc)) from None


def user_scenario(name):
    """
    Return the scenario the user named; an unknown name is a :class:`UserError`.

    Parameters
    ----------
    name : str
        A name of :func:`kobuki_mrac.core.scenarios.scenario_names`.

    Returns
    -------
    kobuki_mrac.core.scenarios.Scenario
        The scenario.

    """
    from kobuki_mrac.core.scenarios import get_scenario
    return user_checked(get_scenario, name)


#: the largest seed a node takes (its ``seed`` parameter is an int32)
SEED_MAX = 2 ** 31 - 1


def seed_arg(text):
    """
    Parse a ``--seed``: an integer in 0 .. :data:`SEED_MAX` (an argparse ``type``).

    Parameters
    ----------
    text : str
        The argument.

    Returns
    -------
    int
        The seed.

    Raises
    ------
    ValueError
        Not an integer in range (argparse reports it in one line).

    """
    val = int(text)
    if not 0 <= val <= SEED_MAX:
        raise ValueError
    return val


seed_arg.__name__ = f'seed (an integer in 0..{SEED_MAX})'


class ToolParser(argparse.ArgumentParser):
    """
    The parser of a subcommand module: a mistake becomes a :class:`UserError` (one line).

    The description (a docstring's first paragraph) loses its reStructuredText literal quotes.
    """

    def __init__(self, *args, **kwargs):
        if kwargs.get('description'):
            kwargs['description'] = kwargs['description'].replace('``', '`')
        super().__init__(*args, **kwargs)

    def error(self, message):
        """Raise the mistake (``tune: argument --delay: ...``) instead of printing the usage."""
        name = self.prog[len('kobuki_mrac '):] if self.prog.startswith('kobuki_mrac ') \
            else self.prog
        raise UserError(f'{name}: {message}')


def tool_main(args, build_parser, run, user_os_errors=True):
    """
    Run a subcommand module (``tune``, ``bringup``, ``bench``...): parse, run, report mistakes.

    Parameters
    ----------
    args : argparse.Namespace or list of str
        The CLI namespace with ``rest`` (the remaining argv), or the argv list itself; a
        leading ``--`` is dropped.
    build_parser : callable
        Returns the subcommand's :class:`ToolParser`.
    run : callable
        Takes the parsed options and does the work (writing through :func:`output_dir`).
    user_os_errors : bool
        An ``OSError`` out of ``run`` is a path of the user's that cannot be read or written
        (one line, exit 2); False for a tool whose paths are all checked before it starts
        (``bringup``, ``bench``): there an ``OSError`` is a bug and keeps its traceback.

    Returns
    -------
    int
        0 done (or ``--help``), 2 a user's mistake: one line on stderr, nothing written.

    """
    argv = list(args.rest if hasattr(args, 'rest') else args)
    if argv[:1] == ['--']:
        argv = argv[1:]
    try:
        if any(a in ('-h', '--help') for a in argv):
            build_parser().print_help()
            return 0
        run(build_parser().parse_args(argv))
    except (UserError, BagError, OSError) as exc:
        if isinstance(exc, OSError) and not user_os_errors:
            raise
        # OSError: a path of the user's cannot be read or written (nothing was left behind)
        msg = os_error_line(exc, out_argument(argv)) if isinstance(exc, OSError) else exc
        print(f'kobuki_mrac: error: {msg}', file=sys.stderr)
        return 2
    return 0


def _holds(folder, path):
    """Tell whether ``path`` is ``folder`` or lies inside it (symbolic links resolved)."""
    folder, path = os.path.realpath(folder), os.path.realpath(path)
    return os.path.commonpath([folder, path]) == folder


def check_output(path, overwrite=False, inputs=()):
    """
    Check an output folder before anything runs (what :func:`output_dir` checks first).

    Parameters
    ----------
    path : str
        Target folder (see :func:`output_dir`).
    overwrite : bool
        Replace an existing non-empty folder.
    inputs : sequence of str
        The paths the tool reads or writes besides (a bag, a params file).

    Returns
    -------
    str
        The absolute path.

    Raises
    ------
    UserError
        An empty path; a symbolic link; a file; the current folder or one that holds it, or one
        that holds an input (replacing it would delete them); a non-empty folder without
        ``overwrite``.

    """
    if not str(path).strip():
        raise UserError('output folder: empty path (give the folder to write)')
    path = os.path.abspath(path)
    if os.path.islink(path):
        raise UserError(f'output folder {path} is a symbolic link (it would be replaced by a '
                        'folder): give the folder itself')
    if os.path.exists(path) and not os.path.isdir(path):
        raise UserError(f'output {path} exists and is not a folder')
    try:
        cwd = os.getcwd()
    except OSError:   # the current folder was removed: nothing of it to protect
        cwd = None
    if cwd is not None and _holds(path, cwd):
        raise UserError(f'output folder {path} is the current folder or holds it (it would be '
                        'replaced): give a folder of its own')
    for p in inputs:
        if p is not None and str(p).strip() and _holds(path, p):
            raise UserError(f'output folder {path} holds {p} (it would be replaced): give '
                            'another folder')
    if os.path.isdir(path) and os.listdir(path) and not overwrite:
        raise UserError(f'output folder {path} is not empty (use --overwrite to replace it)')
    return path


@contextlib.contextmanager
def output_dir(path, overwrite=False, inputs=()):
    """
    Yield a temporary folder that becomes ``path`` only if the block succeeds.

    Parameters
    ----------
    path : str
        Target folder, checked by :func:`check_output`: it may exist only if empty (or with
        ``overwrite``), and may not be the current folder or hold it, or hold an input.
    overwrite : bool
        Replace an existing non-empty folder.
    inputs : sequence of str
        The paths the tool reads (a bag, a params file).

    Yields
    ------
    str
        The temporary folder to write into (moved into place with the mode ``os.mkdir`` gives).

    """
    path = check_output(path, overwrite, inputs)
    parent = os.path.dirname(path)
    try:
        os.makedirs(parent, exist_ok=True)
    except OSError as exc:
        raise UserError(f'cannot create {parent}: {exc.strerror or exc}') from None
    try:
        tmp = tempfile.mkdtemp(prefix='.' + os.path.basename(path) + '.', dir=parent)
    except OSError as exc:
        raise UserError(f'cannot write {path}: {exc.strerror or exc}') from None
    try:
        yield tmp
        publish_mode(tmp, folder=True)
        if os.path.isdir(path):
            shutil.rmtree(path)
        os.replace(tmp, path)
    except OSError as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        raise UserError(f'cannot write {path}: {exc.strerror or exc}') from None
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _json_default(obj):
    if hasattr(obj, 'tolist'):
        return obj.tolist()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return str(obj)


def write_json(path, data):
    """
    Write JSON (NaN and inf as null).

    Parameters
    ----------
    path : str
        File.
    data : object
        JSON-serializable data (numpy arrays allowed).

    """
    def clean(x):
        if isinstance(x, float) and not math.isfinite(x):
            return None
        if isinstance(x, dict):
            return {k: clean(v) for k, v in x.items()}
        if isinstance(x, (list, tuple)):
            return [clean(v) for v in x]
        return x
    with open(path, 'w') as f:
        json.dump(clean(data), f, indent=2, default=_json_default)
        f.write('\n')


def default_run_dir(kind):
    """
    Return a new folder name ``runs/<date>-<time>-<kind>`` below the current directory.

    Parameters
    ----------
    kind : str
        What runs there (e.g. ``demo``).

    Returns
    -------
    str
        A path that does not exist yet.

    """
    stamp = datetime.datetime.now().strftime('%Y%m%d-%H%M%S')
    base = os.path.join(os.getcwd(), 'runs', f'{stamp}-{kind}')
    path, i = base, 1
    while os.path.exists(path):
        i += 1
        path = f'{base}-{i}'
    return path
