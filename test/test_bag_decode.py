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
The rows read from the serialized bytes equal the deserialized messages; errors are sorted.

A damaged bag or message is a one-line BagError (exit 2 in the tools); an error raised by our
own code while reading keeps its type and traceback.
"""

import math

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer

from kobuki_mrac.bag import BagError
from kobuki_mrac.bag import decode
from kobuki_mrac.bag import open_bag
from kobuki_mrac.bag import read_series
from kobuki_mrac.bag import write_series_bag
from kobuki_mrac.bag.reader import bad_bag
from kobuki_mrac.bag.tune import main as tune_main
from kobuki_mrac.bag.writer import default_typestore
from kobuki_mrac.bag.writer import make_odometry
from kobuki_mrac.bag.writer import make_twist_stamped

from _bags import EPUCK, needs_bags, RPM, TB3  # noqa: I100

TYPES = (decode.TWIST, decode.TWIST_STAMPED, decode.ODOMETRY)


def _same(a, b):
    return len(a) == len(b) and all(x == y or (math.isnan(x) and math.isnan(y))
                                    for x, y in zip(a, b))


def _check_every_message(path):
    """Decode every command and odometry message both ways; return how many were compared."""
    n = 0
    with open_bag(path) as src:
        ros1 = src.bag_format == 'rosbag1'
        conns = [c for c in src.connections if decode.norm_type(c.msgtype) in TYPES]
        assert conns
        for conn in conns:
            store = src._typestore(conn)
            fast = decode.row_decoder(store, conn.msgtype, ros1)
            kind = decode.norm_type(conn.msgtype)
            for c, _, raw in src._reader.messages([conn]):
                msg = (store.deserialize_ros1(raw, c.msgtype) if ros1 else
                       store.deserialize_cdr(raw, c.msgtype))
                assert _same(fast(raw), decode.message_row(msg, kind)), (conn.topic, n)
                n += 1
    return n


@needs_bags
@pytest.mark.parametrize('path', [TB3, EPUCK, RPM], ids=['turtlebot3', 'epuck', 'raspimouse'])
def test_rows_equal_deserialized_messages_recorded(path):
    assert _check_every_message(path) > 1000


@pytest.mark.parametrize('stamped', [False, True])
def test_rows_equal_deserialized_messages_written(tmp_path, stamped):
    rng = np.random.default_rng(3)
    n = 200
    t = np.arange(n) * 0.02
    cols = rng.normal(size=(7, n))
    bag = write_series_bag(tmp_path / 'b', t, *cols, stamped=stamped)
    assert _check_every_message(bag) == 2 * n


def test_odd_string_lengths_and_big_endian(tmp_path):
    """Frame names of every length mod 8 (alignment), and big-endian CDR through rosbags."""
    ts = default_typestore()
    fast = decode.row_decoder(ts, decode.ODOMETRY, False)
    stamped = decode.row_decoder(ts, decode.TWIST_STAMPED, False)
    for k in range(9):
        msg = make_odometry(1.5, 1.0, -2.0, 0.3, 0.2, -0.1, frame='o' * k, child='b' * (8 - k))
        raw = ts.serialize_cdr(msg, decode.ODOMETRY)
        assert _same(fast(raw), decode.message_row(msg, decode.ODOMETRY))
        big = ts.serialize_cdr(msg, decode.ODOMETRY, little_endian=False)
        assert big[1] == 0 and _same(fast(bytes(big)), decode.message_row(msg, decode.ODOMETRY))
        tw = make_twist_stamped(2.0, 0.4, -0.3, frame='x' * k)
        raw = ts.serialize_cdr(tw, decode.TWIST_STAMPED)
        assert _same(stamped(raw), decode.message_row(tw, decode.TWIST_STAMPED))


def _bag_with_raw_odometry(path, raws):
    ts = default_typestore()
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        odom = w.add_connection('/odom', decode.ODOMETRY, typestore=ts)
        cmd = w.add_connection('/cmd_vel', decode.TWIST, typestore=ts)
        for i, raw in enumerate(raws):
            t_ns = 1_700_000_000_000_000_000 + i * 20_000_000
            w.write(cmd, t_ns, ts.serialize_cdr(ts.types[decode.TWIST](
                linear=ts.types['geometry_msgs/msg/Vector3'](x=0.1, y=0.0, z=0.0),
                angular=ts.types['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=0.0)),
                decode.TWIST))
            w.write(odom, t_ns, raw)
    return path


def test_damaged_message_is_a_one_line_bag_error(tmp_path):
    ts = default_typestore()
    good = bytes(ts.serialize_cdr(make_odometry(0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
                                  decode.ODOMETRY))
    bag = _bag_with_raw_odometry(tmp_path / 'cut', [good] * 20 + [good[:60]] + [good] * 5)
    with pytest.raises(BagError) as err:
        read_series(bag)
    text = str(err.value)
    assert 'cannot decode a nav_msgs/msg/Odometry message on /odom' in text
    assert '\n' not in text
    rc = tune_main([str(bag), '--out', str(tmp_path / 'out')])
    assert rc == 2 and not (tmp_path / 'out').exists()


def test_our_bug_keeps_its_traceback(tmp_path, monkeypatch):
    """A KeyError, IndexError or AssertionError of our code is not turned into a BagError."""
    t = np.arange(100) * 0.02
    z = np.zeros(100)
    bag = write_series_bag(tmp_path / 'b', t, z, z, z, z, z, z + 0.1, z)

    def broken_progress(frac):
        raise KeyError('a bug in a progress callback')
    with pytest.raises(KeyError):
        read_series(bag, progress=broken_progress)

    class Short:
        """A struct that unpacks nothing: the decoder's indexing fails in our code."""

        def unpack_from(self, raw, offset=0):
            return ()
    monkeypatch.setattr(decode, '_TWIST', Short())
    with pytest.raises(IndexError):
        read_series(bag)
    with pytest.raises(IndexError):  # the tool does not swallow it either (no exit 2)
        tune_main([str(bag), '--out', str(tmp_path / 'out'), '--no-plots'])
    assert not (tmp_path / 'out').exists()
    monkeypatch.undo()

    def broken_clock(*args):
        raise AssertionError('a bug in the clock analysis')
    monkeypatch.setattr('kobuki_mrac.bag.series.clock_offset', broken_clock)
    with pytest.raises(AssertionError):
        read_series(bag)


def test_bad_bag_sorts_exceptions():
    assert bad_bag(EOFError()) and bad_bag(OSError(5, 'I/O error'))
    assert not bad_bag(RuntimeError('x'))
