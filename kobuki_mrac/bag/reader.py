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
Open a bag and read its messages: rosbag2 (MCAP, sqlite3) and ROS 1 bags, with rosbags alone.

:func:`open_bag` opens a bag given as a rosbag2 folder, its ``metadata.yaml``, a single ``.db3``
or ``.mcap`` file, or a ROS 1 ``.bag`` file (see :mod:`kobuki_mrac.bag.formats`). Message
definitions stored in the bag are used when present, else the default typestore of the bag's
distribution. :meth:`BagSource.messages` yields deserialized messages;
:meth:`BagSource.read_rows` streams the few numbers of each command or odometry message into
compact arrays (see :mod:`kobuki_mrac.bag.decode`) without holding the messages.

What the bag libraries raise on a damaged or unreadable bag becomes a one-line
:class:`~kobuki_mrac.bag.errors.BagError`; an error raised by our own code keeps its traceback.
"""

from array import array
from pathlib import Path
import struct

import numpy as np
from rosbags.interfaces import MessageDefinitionFormat
from rosbags.rosbag1 import Reader as Reader1
from rosbags.rosbag1 import ReaderError as ReaderError1
from rosbags.rosbag2 import Reader as Reader2
from rosbags.rosbag2 import ReaderError as ReaderError2
from rosbags.serde import SerdeError
from rosbags.typesys import get_types_from_idl
from rosbags.typesys import get_types_from_msg
from rosbags.typesys import get_typestore
from rosbags.typesys import Stores
from rosbags.typesys import TypesysError
import yaml

from kobuki_mrac.bag.decode import norm_type
from kobuki_mrac.bag.decode import row_decoder
from kobuki_mrac.bag.decode import ROW_WIDTH
from kobuki_mrac.bag.errors import BagError
from kobuki_mrac.bag.formats import default_store
from kobuki_mrac.bag.formats import resolve

__all__ = ['BagSource', 'open_bag', 'ns_to_s', 'norm_type']

# Raised by rosbags and its storage back ends on a damaged bag, whoever raises them.
_BAG_ERRORS = (ReaderError1, ReaderError2, SerdeError, TypesysError, OSError, EOFError,
               struct.error, UnicodeDecodeError, yaml.YAMLError)
# Raised on a damaged bag by the libraries' own code; raised by ours they are a bug.
_LIBRARY_ERRORS = (KeyError, IndexError, AssertionError, ValueError, TypeError)
_PACKAGE_DIR = str(Path(__file__).resolve().parents[1])


def bad_bag(exc):
    """
    Tell whether an exception raised while reading says the bag is damaged (not our bug).

    Parameters
    ----------
    exc : BaseException
        The exception.

    Returns
    -------
    bool
        True for the errors of rosbags and its back ends (a ``ReaderError``, a decoding error,
        an OSError, an ``apsw`` error of the sqlite3 back end...), and for a KeyError,
        IndexError, AssertionError, ValueError or TypeError raised inside a library; False for
        anything raised by kobuki_mrac's own code.

    """
    if isinstance(exc, _BAG_ERRORS):
        return True
    if any(c.__module__.split('.')[0] == 'apsw' for c in type(exc).__mro__):
        return True
    if not isinstance(exc, _LIBRARY_ERRORS):
        return False
    tb = exc.__traceback__
    while tb is not None and tb.tb_next is not None:
        tb = tb.tb_next
    return tb is not None and not tb.tb_frame.f_code.co_filename.startswith(_PACKAGE_DIR)


def ns_to_s(t_ns):
    """
    Convert integer nanoseconds to float64 seconds without a 2**53 overflow.

    Parameters
    ----------
    t_ns : int or array_like of int
        Times [ns].

    Returns
    -------
    numpy.ndarray
        Times [s].

    """
    t_ns = np.asarray(t_ns, dtype=np.int64)
    sec, nsec = np.divmod(t_ns, 1_000_000_000)
    return sec.astype(np.float64) + nsec.astype(np.float64) * 1e-9


class BagSource:
    """
    An open bag: topics, counts, times and deserialized messages.

    Use :func:`open_bag` to make one, as a context manager.

    Attributes
    ----------
    path : pathlib.Path
        What was opened (a folder, or a single storage file).
    bag_format : str
        ``'rosbag2'`` or ``'rosbag1'``.
    storage : str
        ``'mcap'``, ``'sqlite3'`` or ``'rosbag1'``.
    version : int or None
        rosbag2 metadata version (None for ROS 1 bags and bare storage files).
    ros_distro : str or None
        ``ros_distro`` from the metadata (version 8 on).
    default_store : rosbags.typesys.Stores
        Typestore used for connections without stored definitions.
    notes : list of str
        Remarks made while opening (e.g. a folder without metadata.yaml).

    """

    def __init__(self, path):
        """
        Open a bag for reading.

        Parameters
        ----------
        path : str or os.PathLike
            rosbag2 folder, its metadata.yaml, a .db3 or .mcap file, or a ROS 1 .bag file.

        Raises
        ------
        BagError
            The path is missing, not a bag, truncated or damaged.

        """
        given = Path(path)
        (self.path, self.bag_format, self.storage, self.version, self.ros_distro,
         self.notes) = resolve(given)
        self.default_store = default_store(self.bag_format, self.version, self.ros_distro)
        self._default_ts = None
        self._stores = {}
        reader_cls = Reader1 if self.bag_format == 'rosbag1' else Reader2
        try:
            self._reader = reader_cls(self.path)
            self._reader.open()
        except Exception as err:
            if not bad_bag(err):
                raise
            raise BagError(f'cannot read bag {given}: {type(err).__name__}: {err}') from None
        self._open = True

    # -- context manager
    def __enter__(self):
        """Return self."""
        return self

    def __exit__(self, exc_type, exc, tb):
        """Close the bag."""
        self.close()
        return False

    def close(self):
        """Close the bag (idempotent)."""
        if self._open:
            self._open = False
            try:
                self._reader.close()
            except Exception as err:
                if not bad_bag(err):
                    raise

    # -- bag facts
    @property
    def message_count(self):
        """Total number of messages in the bag."""
        return int(self._reader.message_count)

    @property
    def start_ns(self):
        """Receive time of the first message [ns] (0 for an empty bag)."""
        return int(self._reader.start_time) if self.message_count else 0

    @property
    def end_ns(self):
        """Receive time of the last message [ns] (0 for an empty bag)."""
        # rosbags reports the end as one nanosecond after the last message.
        return int(self._reader.end_time) - 1 if self.message_count else 0

    @property
    def start_time(self):
        """Receive time of the first message [s]."""
        return float(ns_to_s(self.start_ns))

    @property
    def duration(self):
        """Time from the first to the last message [s]."""
        return (self.end_ns - self.start_ns) * 1e-9

    @property
    def connections(self):
        """Return the rosbags connections of the bag."""
        return list(self._reader.connections)

    @property
    def topics(self):
        """Map topic name -> {message type (ROS 2 form): message count}."""
        out = {}
        for conn in self._reader.connections:
            types = out.setdefault(conn.topic, {})
            msgtype = norm_type(conn.msgtype)
            types[msgtype] = types.get(msgtype, 0) + int(conn.msgcount)
        return out

    @property
    def message_counts(self):
        """Map topic name -> message count (all types)."""
        return {name: sum(types.values()) for name, types in self.topics.items()}

    def definitions(self, topic):
        """
        Say where the definitions used for a topic come from.

        Returns
        -------
        str
            ``'stored'`` or ``'default <store>'`` (e.g. ``'default ros2_humble'``).

        """
        conns = [c for c in self._reader.connections if c.topic == topic]
        if conns and all(c.msgdef.format != MessageDefinitionFormat.NONE for c in conns):
            return 'stored'
        return f'default {self.default_store.value}'

    # -- messages
    def _typestore(self, conn):
        """Typestore for one connection: its stored definitions, else the default store."""
        fmt, data = conn.msgdef.format, conn.msgdef.data
        if fmt != MessageDefinitionFormat.NONE:
            key = (fmt, conn.msgtype, data)
            if key not in self._stores:
                store = get_typestore(Stores.EMPTY)
                try:
                    if fmt == MessageDefinitionFormat.MSG:
                        store.register(get_types_from_msg(data, conn.msgtype))
                    else:
                        sep = '=' * 80 + '\n'
                        if data.startswith(f'{sep}IDL: '):
                            for part in data.split(sep)[1:]:
                                store.register(get_types_from_idl(part.split('\n', 1)[1]))
                        else:
                            store.register(get_types_from_idl(data))
                except Exception as err:  # unusable stored definitions: use the default
                    if not bad_bag(err):
                        raise
                    store = None
                self._stores[key] = store
            if self._stores[key] is not None:
                return self._stores[key]
        if self._default_ts is None:
            self._default_ts = get_typestore(self.default_store)
        return self._default_ts

    def _connections(self, topics, msgtypes=None):
        """Return the connections of some topics (and types, ROS 2 form)."""
        topics = set(topics)
        types = None if msgtypes is None else set(msgtypes)
        return [c for c in self._reader.connections if c.topic in topics
                and (types is None or norm_type(c.msgtype) in types)]

    def _raw(self, conns, start_ns, end_ns, progress):
        """Yield ``(conn, t_ns, raw)`` in receive-time order; a damaged bag is a BagError."""
        lo = self.start_ns if start_ns is None else max(int(start_ns), self.start_ns)
        hi = self.end_ns if end_ns is None else min(int(end_ns), self.end_ns)
        if conns:
            span = max(hi - lo, 1)
            step = max(span // 100, 1)
            due = lo if progress is not None else None
            it = iter(self._reader.messages(conns, start=lo, stop=hi + 1))
            while True:
                try:
                    item = next(it)
                except StopIteration:
                    break
                except Exception as err:
                    if not bad_bag(err):
                        raise
                    raise BagError(f'damaged bag {self.path}: {type(err).__name__}: '
                                   f'{err}') from None
                if due is not None and item[1] >= due:
                    progress(min(max((item[1] - lo) / span, 0.0), 1.0))
                    due = item[1] + step
                yield item
        if progress is not None:
            progress(1.0)

    def _decode_error(self, conn, t_ns, err):
        """Turn a decoding error into a BagError when the message is bad, else re-raise."""
        if not bad_bag(err):
            raise err
        return BagError(f'cannot decode a {conn.msgtype} message on {conn.topic} at t={t_ns} '
                        f'ns with {self.definitions(conn.topic)} definitions: '
                        f'{type(err).__name__}: {err}')

    def messages(self, topics, start_ns=None, end_ns=None, msgtypes=None, progress=None):
        """
        Yield deserialized messages of some topics in receive-time order.

        Parameters
        ----------
        topics : iterable of str
            Topic names.
        start_ns, end_ns : int, optional
            Receive-time window [ns], ``start_ns <= t <= end_ns``.
        msgtypes : iterable of str, optional
            Keep only connections of these types (ROS 2 form).
        progress : callable, optional
            Called with the fraction done (0..1, by receive time), at most about 100 times,
            and with 1.0 at the end.

        Yields
        ------
        tuple
            ``(topic, msgtype, t_ns, msg)`` with ``t_ns`` the receive time.

        Raises
        ------
        BagError
            A message cannot be read or decoded.

        """
        conns = self._connections(topics, msgtypes)
        stores = {id(c): self._typestore(c) for c in conns}
        ros1 = self.bag_format == 'rosbag1'
        for conn, t_ns, raw in self._raw(conns, start_ns, end_ns, progress):
            store = stores[id(conn)]
            try:
                if ros1:
                    msg = store.deserialize_ros1(raw, conn.msgtype)
                else:
                    msg = store.deserialize_cdr(raw, conn.msgtype)
            except Exception as err:
                raise self._decode_error(conn, t_ns, err) from None
            yield conn.topic, norm_type(conn.msgtype), t_ns, msg

    def read_rows(self, wanted, start_ns=None, end_ns=None, progress=None):
        """
        Stream the rows of some topics into arrays (the messages are not kept).

        Parameters
        ----------
        wanted : dict
            Key -> ``(topic, msgtype)``, the type (ROS 2 form) one of
            :data:`kobuki_mrac.bag.decode.ROW_WIDTH`; only the connections of that topic and
            type are read.
        start_ns, end_ns : int, optional
            Receive-time window [ns], ``start_ns <= t <= end_ns``.
        progress : callable, optional
            As for :meth:`messages`.

        Returns
        -------
        dict
            Key -> ``(t_ns, rows)``: receive times (int64, bag order) and the rows
            ``(n, width)`` (float64) of :mod:`kobuki_mrac.bag.decode`.

        Raises
        ------
        BagError
            A message cannot be read or decoded.

        """
        ros1 = self.bag_format == 'rosbag1'
        out = {key: (array('q'), array('d')) for key in wanted}
        plan = {}
        for key, (topic, msgtype) in wanted.items():
            for conn in self._connections([topic], [msgtype]):
                decode = row_decoder(self._typestore(conn), conn.msgtype, ros1)
                plan[id(conn)] = (*out[key], decode, conn)
        for conn, t_ns, raw in self._raw([p[3] for p in plan.values()], start_ns, end_ns,
                                         progress):
            times, rows, decode, _ = plan[id(conn)]
            try:
                row = decode(raw)
            except Exception as err:
                raise self._decode_error(conn, t_ns, err) from None
            times.append(t_ns)
            rows.extend(row)
        result = {}
        for key, (times, rows) in out.items():
            width = ROW_WIDTH[norm_type(wanted[key][1])]
            result[key] = (np.frombuffer(times, dtype=np.int64) if times else
                           np.zeros(0, np.int64),
                           np.frombuffer(rows, dtype=np.float64).reshape(-1, width) if rows
                           else np.zeros((0, width)))
        return result


def open_bag(path):
    """
    Open a bag for reading.

    Parameters
    ----------
    path : str or os.PathLike
        A rosbag2 folder, its ``metadata.yaml``, a ``.db3`` or ``.mcap`` storage file, or a
        ROS 1 ``.bag`` file.

    Returns
    -------
    BagSource
        The open bag; use it as a context manager.

    Raises
    ------
    BagError
        The path is missing, not a bag, truncated or damaged.

    """
    return BagSource(path)
