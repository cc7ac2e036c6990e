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
Atomic output that ends with the permissions of an ordinary file.

:func:`atomic_write` writes a text file through a temporary one in the same folder, moved into
place only when the writing succeeded (a failure, or Ctrl-C, leaves the old file and nothing
else).

``tempfile.mkstemp`` and ``mkdtemp`` create their file (0600) and folder (0700) for the owner
alone, whatever the umask; what is moved into place from them gets the mode a plain ``open`` or
``os.mkdir`` would have given (0666 or 0777 less the umask).
"""

import contextlib
import os
import tempfile

__all__ = ['atomic_write', 'current_umask', 'publish_mode']


def current_umask():
    """
    Return the process's umask without changing it.

    Read from ``/proc/self/status`` (Linux); elsewhere set and restored at once (another
    thread creating a file in between would get the temporary 022).

    Returns
    -------
    int
        The umask, e.g. ``0o022``.

    """
    try:
        with open('/proc/self/status') as f:
            for line in f:
                if line.startswith('Umask:'):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def publish_mode(path, folder=False):
    """
    Give a temporary file or folder the mode ``open`` or ``os.mkdir`` would have given it.

    Parameters
    ----------
    path : str or os.PathLike
        Made by ``tempfile.mkstemp`` (a file) or ``tempfile.mkdtemp`` (a folder).
    folder : bool
        ``path`` is a folder (0777 less the umask; a file: 0666 less the umask).

    """
    os.chmod(path, (0o777 if folder else 0o666) & ~current_umask())


@contextlib.contextmanager
def atomic_write(path, newline=None, keep_mode=False):
    """
    Yield a text file that replaces ``path`` only when the block succeeds.

    Parameters
    ----------
    path : str or os.PathLike
        The file to write.
    newline : str, optional
        As :func:`open`'s (``''`` for :mod:`csv`).
    keep_mode : bool
        Give the new file the mode of the existing ``path`` (an edit of it) instead of the one
        ``open`` would have given (:func:`publish_mode`).

    Yields
    ------
    file
        The temporary file, open for writing.

    """
    path = os.fspath(path)
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(os.path.abspath(path)), suffix='.tmp')
    try:
        with os.fdopen(fd, 'w', newline=newline) as f:
            yield f
        if keep_mode:
            os.chmod(tmp, os.stat(path).st_mode & 0o7777)
        else:
            publish_mode(tmp)
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise
