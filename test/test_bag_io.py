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

"""Tests of the bag layer: reading real bags, round trips, alignment, bad input."""

import math
import os
from pathlib import Path
import shutil
import types

from mcap.reader import make_reader
import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer
from rosbags.typesys import get_typestore
from rosbags.typesys import Stores
import yaml

from kobuki_mrac.bag import align_zoh
from kobuki_mrac.bag import BagError
from kobuki_mrac.bag import BagRecorder
from kobuki_mrac.bag import make_odometry
from kobuki_mrac.bag import make_twist
from kobuki_mrac.bag import make_twist_stamped
from kobuki_mrac.bag import open_bag
from kobuki_mrac.bag import read_series
from kobuki_mrac.bag import select_topic
from kobuki_mrac.bag import write_series_bag
from kobuki_mrac.bag.topics import CMD_NAMES
from kobuki_mrac.bag.topics import CMD_TYPES
from kobuki_mrac.bag.writer import DEFAULT_T0_NS

from _bags import EPUCK, needs_bags, RPM, TB3  # noqa: I100


T0 = DEFAULT_T0_NS * 1e-9
TWIST = 'geometry_msgs/msg/Twist'
ODOM = 'nav_msgs/msg/Odometry'


def _one_line(err):
    text = str(err.value)
    assert text and '\n' not in text
    return text


def _leftovers(folder):
    return sorted(p.name for p in Path(folder).iterdir())


# ------------------------------------------------------------------------------------------------
# The three recorded bags (read-only; nothing here writes next to them).


@needs_bags
def test_turtlebot3_ros1_gazebo():
    s = read_series(TB3)
    assert (s.bag_format, s.storage, s.definitions) == ('rosbag1', 'rosbag1', 'stored')
    assert (s.cmd_topic.name, s.cmd_topic.msgtype) == ('/cmd_vel', TWIST)
    assert (s.odom_topic.name, s.odom_topic.msgtype) == ('/odom', ODOM)
    assert 'preferred name' in s.cmd_topic.reason
    assert (s.cmd_topic.count, s.odom_topic.count) == (2335, 2741)
    assert s.duration == pytest.approx(91.34, abs=0.01)
    # 10 commands are exact copies (same receive time and values); odometry is clean.
    assert (s.cmd_stats.duplicates, s.cmd_stats.kept) == (10, 2325)
    assert s.odom_stats.kept == 2741 and s.odom_stats.duplicates == 0
    # Gazebo odometry at 30 Hz on sim time; receive times are sim time too (rosbag play
    # --clock), so the stamps are consistent: |median offset| is one sample period at most.
    assert s.odom_stats.rate == pytest.approx(30.0, abs=0.05)
    assert s.odom_time_base == 'header'
    assert abs(s.odom_clock.median) < 1.0 / 30.0
    assert not s.odom_clock.flagged and not s.odom_clock.sim_time
    assert 20.0 < s.cmd_stats.rate < 30.0
    assert np.all(np.diff(s.odom_t) > 0) and np.all(np.diff(s.cmd_t) >= 0)
    assert np.all(np.isnan(s.cmd_t_header))


@needs_bags
@pytest.mark.parametrize('path', [EPUCK, EPUCK / 'metadata.yaml', EPUCK / 'results_0.db3'])
def test_epuck_rosbag2_sqlite_no_definitions(path):
    s = read_series(path)
    assert (s.bag_format, s.storage) == ('rosbag2', 'sqlite3')
    # The bare .db3 has no metadata version; the version comes from the metadata.yaml next to
    # it, which lists it.
    assert s.version == 5
    assert s.definitions == 'default ros2_humble'
    assert (s.cmd_topic.name, s.odom_topic.name) == ('/cmd_vel', '/odom')
    assert (s.cmd_topic.count, s.odom_topic.count) == (3120, 780)
    assert s.duration == pytest.approx(19.612, abs=0.001)
    assert len(s.message_counts) == 35
    # Webots stamps are simulation time (0.54 s on), receive times wall clock (2025-11-29).
    clock = s.odom_clock
    assert clock.sim_time and clock.flagged and not clock.consistent
    assert clock.header_start == pytest.approx(0.54, abs=1e-9)
    assert clock.receive_start > 1.7e9
    assert s.odom_time_base == 'receive'
    np.testing.assert_array_equal(s.odom_t, s.odom_t_recv)
    assert any('simulation time' in w for w in s.warnings)
    # 182 odometry messages are republished copies (same stamp and values).
    assert (s.odom_stats.duplicates, s.odom_stats.kept) == (182, 598)
    # Commands come in bursts of about four within a millisecond.
    assert s.cmd_stats.median_dt < 1e-3


@needs_bags
def test_raspimouse_clock_offset():
    s = read_series(RPM)
    assert (s.bag_format, s.storage) == ('rosbag1', 'rosbag1')
    assert (s.cmd_topic.name, s.odom_topic.name) == ('/cmd_vel', '/odom')
    assert (s.cmd_topic.count, s.odom_topic.count) == (826, 936)
    assert s.duration == pytest.approx(106.70, abs=0.01)
    clock = s.odom_clock
    # Measured: median(header - receive) = +15.0849 s, robust spread 0.0052 s (min 14.795 s
    # after a 0.3 s delivery stall, max 15.092 s). 0.02 s is about four robust spreads.
    assert clock.median == pytest.approx(15.085, abs=0.02)
    assert clock.spread < 0.02
    assert clock.flagged and not clock.sim_time and clock.consistent
    assert abs(clock.drift) < 1e-3
    assert s.odom_time_base == 'header'
    np.testing.assert_allclose(s.odom_t, s.odom_t_header - clock.median)
    # On the header base the odometry is regular at 10 Hz; its receive times stall by 0.37 s.
    assert s.odom_stats.max_gap < 0.11
    assert np.max(np.diff(s.odom_t_recv)) > 0.3
    assert any('clock offset' in w for w in s.warnings)


@needs_bags
def test_real_bag_alignment_and_progress():
    seen = []
    s = read_series(RPM, progress=seen.append)
    assert seen[-1] == 1.0 and all(0.0 <= f <= 1.0 for f in seen)
    assert all(b >= a for a, b in zip(seen, seen[1:]))
    a = align_zoh(s)
    # Odometry starts 10.7 s before the first command; its linear.x echoes the held command.
    assert np.count_nonzero(~a.cmd_seen) == 107
    m = a.valid
    assert np.mean(np.isclose(a.v[m], a.v_cmd[m])) > 0.95


@needs_bags
def test_open_bag_window():
    with open_bag(TB3) as src:
        assert src.topics['/cmd_vel'] == {TWIST: 2335}
        start = src.start_time
    s = read_series(TB3, start=10.0, end=20.0)
    assert s.window == (10.0, 20.0)
    assert s.cmd_t_recv[0] >= start + 10.0 and s.cmd_t_recv[-1] <= start + 20.0
    assert 250 < len(s.odom_t) < 350


# ------------------------------------------------------------------------------------------------
# Round trip through the writer.


def _series_arrays(n=500, seed=3):
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.015, 0.025, n))
    return {
        't': t, 'x': rng.normal(size=n), 'y': rng.normal(size=n),
        'yaw': rng.uniform(-3.1, 3.1, n), 'v': rng.normal(size=n), 'w': rng.normal(size=n),
        'v_cmd': rng.normal(size=n), 'w_cmd': rng.normal(size=n),
    }


def test_round_trip_exact(tmp_path):
    arr = _series_arrays()
    path = write_series_bag(tmp_path / 'rt', **arr)
    assert path == tmp_path / 'rt'
    assert _leftovers(tmp_path) == ['rt']
    assert _leftovers(path) == ['metadata.yaml', 'rt_0.mcap']
    s = read_series(path)
    assert (s.bag_format, s.storage, s.version, s.definitions) == (
        'rosbag2', 'mcap', 9, 'stored')
    assert s.warnings == ()
    assert s.odom_time_base == 'header' and s.odom_clock.median == 0.0
    for key in ('x', 'y', 'v', 'w'):
        np.testing.assert_array_equal(getattr(s, f'odom_{key}'), arr[key])
    np.testing.assert_array_equal(s.cmd_v, arr['v_cmd'])
    np.testing.assert_array_equal(s.cmd_w, arr['w_cmd'])
    # yaw goes through a quaternion: a few ulp.
    np.testing.assert_allclose(s.odom_yaw, arr['yaw'], rtol=0, atol=1e-14)
    # Times are rounded to ns on writing and read as float64 seconds since the epoch
    # (ulp 2.4e-7 s at 1.7e9 s): 1e-6 s bounds both.
    for got in (s.odom_t, s.odom_t_recv, s.odom_t_header, s.cmd_t):
        np.testing.assert_allclose(got - T0, arr['t'], rtol=0, atol=1e-6)


def test_written_bag_metadata_and_definitions(tmp_path):
    arr = _series_arrays(n=50)
    path = write_series_bag(tmp_path / 'meta', **arr)
    meta = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['version'] == 9 and meta['storage_identifier'] == 'mcap'
    assert meta['relative_file_paths'] == ['meta_0.mcap']
    assert meta['message_count'] == 100
    topics = {x['topic_metadata']['name']: x for x in meta['topics_with_message_count']}
    assert topics['/cmd_vel']['topic_metadata']['type'] == TWIST
    assert topics['/odom']['topic_metadata']['type_description_hash'].startswith('RIHS01_')
    with open(path / 'meta_0.mcap', 'rb') as f:
        summary = make_reader(f).get_summary()
    schemas = {x.name: x for x in summary.schemas.values()}
    assert set(schemas) == {TWIST, ODOM}
    assert all(x.encoding == 'ros2msg' and len(x.data) > 50 for x in schemas.values())
    assert b'MSG: geometry_msgs/PoseWithCovariance' in schemas[ODOM].data
    # rosbags refuses a bag without definitions when given no default typestore.
    with AnyReader([path]) as reader:
        conn = next(c for c in reader.connections if c.topic == '/odom')
        _, _, raw = next(reader.messages([conn]))
        assert reader.deserialize(raw, ODOM).pose.pose.position.x == arr['x'][0]


def test_round_trip_offset_and_sim_time(tmp_path):
    arr = _series_arrays(n=200)
    s = read_series(write_series_bag(tmp_path / 'off', header_offset=15.0, **arr))
    assert s.odom_clock.median == pytest.approx(15.0, abs=1e-6)
    assert s.odom_clock.flagged and s.odom_time_base == 'header'
    np.testing.assert_allclose(s.odom_t - T0, arr['t'], rtol=0, atol=1e-6)
    s = read_series(write_series_bag(tmp_path / 'sim', header_offset=-T0 + 2.0, **arr))
    assert s.odom_clock.sim_time and s.odom_time_base == 'receive'
    np.testing.assert_allclose(s.odom_t_header, arr['t'] + 2.0, rtol=0, atol=1e-9)


def test_round_trip_twist_stamped(tmp_path):
    arr = _series_arrays(n=100)
    s = read_series(write_series_bag(tmp_path / 'st', stamped=True, **arr))
    assert s.cmd_topic.msgtype == 'geometry_msgs/msg/TwistStamped'
    assert s.cmd_clock is not None and s.cmd_clock.median == 0.0
    np.testing.assert_array_equal(s.cmd_t, s.cmd_t_recv)
    np.testing.assert_allclose(s.cmd_t_header - T0, arr['t'], rtol=0, atol=1e-6)
    np.testing.assert_array_equal(s.cmd_v, arr['v_cmd'])


def test_ten_minute_bag(tmp_path):
    n = 600 * 50
    t = np.arange(n) / 50.0
    z = np.zeros(n)
    v = 0.3 * np.sin(0.1 * t)
    s = read_series(write_series_bag(tmp_path / 'long', t, z, z, z, v, z, v, z))
    assert len(s.odom_t) == n and len(s.cmd_t) == n
    assert s.duration == pytest.approx(599.98, abs=1e-9)
    np.testing.assert_array_equal(s.odom_v, v)


# ------------------------------------------------------------------------------------------------
# Cleaning and zero-order-hold alignment.


def _hand_made_bag(path):
    """Sparse, bursty, duplicated and out-of-order commands; 10 Hz odometry from 0 to 3 s."""
    ms = 1_000_000
    cmds = [  # (receive time [ms], v); w = -2 v
        (250.0, 0.1), (250.1, 0.2), (250.2, 0.3),  # burst: the last one is held at 0.3 s
        (450.0, 0.4), (450.0, 0.4),  # exact duplicate
        (650.0, 0.5), (650.0, 0.55),  # same time, two values: the later one wins
        (1050.0, 0.7), (950.0, 0.6),  # written out of order
        (1500.0, 0.8),  # exactly on an odometry sample
        (2500.0, -0.2),  # after a 1 s gap (the base times out after 0.6 s)
    ]
    with BagRecorder(path) as rec:
        rec.add_topic('cmd_vel', TWIST)
        rec.add_topic('/odom', ODOM)
        for k in range(31):
            t_ns = DEFAULT_T0_NS + k * 100 * ms
            rec.write('/odom', t_ns, make_odometry(None, 0, 0, 0, 0, 0, stamp_ns=t_ns))
        for t_ms, v in cmds:
            rec.write('/cmd_vel', DEFAULT_T0_NS + int(round(t_ms * ms)), make_twist(v, -2 * v))
    return path


def test_align_zoh_hand_made(tmp_path):
    s = read_series(_hand_made_bag(tmp_path / 'hand'))
    assert s.cmd_stats.duplicates == 1 and s.cmd_stats.kept == 10
    a = align_zoh(s)
    t = np.round(a.t - T0, 6)
    np.testing.assert_allclose(t, np.arange(31) * 0.1, atol=1e-6)
    held = {0.0: 0.0, 0.1: 0.0, 0.2: 0.0, 0.3: 0.3, 0.4: 0.3, 0.5: 0.4, 0.6: 0.4,
            0.7: 0.55, 0.8: 0.55, 0.9: 0.55, 1.0: 0.6, 1.1: 0.7, 1.4: 0.7, 1.5: 0.8,
            1.6: 0.8, 2.0: 0.8, 2.2: 0.0, 2.4: 0.0, 2.5: -0.2, 3.0: -0.2}
    for when, v in held.items():
        k = int(round(when * 10))
        assert a.v_cmd[k] == v, when
        assert a.w_cmd[k] == -2 * v, when
    np.testing.assert_array_equal(a.cmd_seen, t >= 0.25)
    # 2.1 s is exactly the timeout after 1.5 s, decided by float rounding: not asserted.
    other = np.arange(31) != 21
    np.testing.assert_array_equal(a.timed_out[other], ((t > 2.1) & (t < 2.5))[other])
    assert a.cmd_age[15] == pytest.approx(0.0, abs=1e-6)
    assert math.isinf(a.cmd_age[0]) and math.isnan(a.dt[0])
    np.testing.assert_allclose(a.dt[1:], 0.1, atol=1e-6)
    np.testing.assert_array_equal(a.valid, a.cmd_seen)

    dropped = align_zoh(s, before_first='drop')
    assert len(dropped) == 28 and dropped.v_cmd[0] == 0.3
    no_timeout = align_zoh(s, timeout=None)
    assert no_timeout.v_cmd[22] == 0.8 and not no_timeout.timed_out.any()


def test_align_zoh_resampled():
    series = types.SimpleNamespace(
        cmd_t=np.array([0.5, 1.0]), cmd_v=np.array([1.0, 2.0]), cmd_w=np.array([0.0, 0.5]),
        odom_t=np.array([0.0, 0.2, 0.4, 2.0, 2.2]), odom_x=np.zeros(5), odom_y=np.zeros(5),
        odom_yaw=np.array([3.0, 3.1, -3.0, -2.9, -2.8]), odom_v=np.array([0, 1, 2, 3, 4.0]),
        odom_w=np.zeros(5))
    a = align_zoh(series, rate=10.0)
    assert len(a) == 23 and a.rate == 10.0
    np.testing.assert_allclose(a.t, np.arange(23) * 0.1)
    np.testing.assert_allclose(a.v[:5], [0.0, 0.5, 1.0, 1.5, 2.0])
    # yaw interpolated through the wrap at pi, then wrapped again.
    assert a.yaw[1] == pytest.approx(3.05, abs=1e-12)
    assert a.yaw[3] == pytest.approx(0.5 * (3.1 + 2 * math.pi - 3.0) - 2 * math.pi, abs=1e-12)
    # 0.4 s to 2.0 s is a gap of 8 median intervals (0.2 s): interpolated samples not ok.
    np.testing.assert_array_equal(a.odom_ok, np.r_[np.ones(5, bool), np.zeros(15, bool),
                                                   np.ones(3, bool)])
    # The timeout (0.6 s after the command at 1.0 s) ends the hold before 1.7 s.
    np.testing.assert_array_equal(a.v_cmd[[4, 5, 9, 10, 15, 17, 22]],
                                  [0.0, 1.0, 1.0, 2.0, 2.0, 0.0, 0.0])


def test_cleaning_non_finite_and_out_of_order(tmp_path):
    ts = get_typestore(Stores.ROS2_JAZZY)
    path = tmp_path / 'dirty'
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        cmd = w.add_connection('/cmd_vel', TWIST, typestore=ts)
        odom = w.add_connection('/odom', ODOM, typestore=ts)
        for k in range(20):
            t_ns = DEFAULT_T0_NS + k * 50_000_000
            v = float('nan') if k == 3 else 0.1 * k
            w.write(cmd, t_ns, ts.serialize_cdr(make_twist(v, 0.0, ts), TWIST))
            stamp = t_ns * 1e-9 + (0.08 if k == 5 else 0.0)  # k=5 stamped after k=6
            x = float('inf') if k == 9 else 0.0
            w.write(odom, t_ns, ts.serialize_cdr(
                make_odometry(stamp, x, 0.0, 0.0, 0.0, 0.0, typestore=ts), ODOM))
    s = read_series(path)
    assert s.cmd_stats.non_finite == 1 and s.cmd_stats.kept == 19
    assert s.odom_stats.non_finite == 1 and s.odom_stats.kept == 19
    assert s.odom_stats.out_of_order == 1 and s.odom_time_base == 'header'
    assert np.all(np.diff(s.odom_t) > 0) and np.all(np.isfinite(s.odom_x))
    assert sum('non-finite' in w for w in s.warnings) == 2


def test_select_topic_preferences():
    topics = {
        '/teleop': {TWIST: 500},
        '/robot1/cmd_vel': {TWIST: 5},
        '/mobile_base/commands/velocity': {TWIST: 50},
        '/cmd_vel': {TWIST: 0},
        '/odom': {ODOM: 10},
    }
    choice = select_topic(topics, None, CMD_TYPES, CMD_NAMES, 'command')
    assert (choice.name, choice.count) == ('/robot1/cmd_vel', 5)
    assert "'cmd_vel'" in choice.reason
    del topics['/robot1/cmd_vel']
    assert select_topic(topics, None, CMD_TYPES, CMD_NAMES,
                        'command').name == '/mobile_base/commands/velocity'
    del topics['/mobile_base/commands/velocity']
    choice = select_topic(topics, None, CMD_TYPES, CMD_NAMES, 'command')
    assert choice.name == '/teleop' and 'only topic' in choice.reason
    topics['/other'] = {TWIST: 20}
    choice = select_topic(topics, None, CMD_TYPES, CMD_NAMES, 'command')
    assert choice.name == '/teleop' and 'most messages' in choice.reason
    assert select_topic(topics, 'teleop', CMD_TYPES, CMD_NAMES, 'command').name == '/teleop'


# ------------------------------------------------------------------------------------------------
# Bad input: one-line BagError, and nothing left behind by the writer.


def _small_bag(path, topics=('cmd', 'odom')):
    ts = get_typestore(Stores.ROS2_JAZZY)
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        if 'cmd' in topics:
            c = w.add_connection('/cmd_vel', TWIST, typestore=ts)
            w.write(c, DEFAULT_T0_NS, ts.serialize_cdr(make_twist(0.1, 0.0, ts), TWIST))
        if 'odom' in topics:
            o = w.add_connection('/odom', ODOM, typestore=ts)
            w.write(o, DEFAULT_T0_NS, ts.serialize_cdr(
                make_odometry(T0, 0, 0, 0, 0, 0, typestore=ts), ODOM))
    return path


def _copy(src, dst):
    shutil.copyfile(src, dst)
    os.chmod(dst, 0o644)
    return dst


def _truncate(path, size):
    with open(path, 'r+b') as f:
        f.truncate(size)
    return path


def _random(path, seed=7, size=4096):
    path.write_bytes(np.random.default_rng(seed).bytes(size))
    return path


def _bad_cases(tmp_path):
    cases = {
        'missing': (tmp_path / 'nope', 'does not exist'),
        'random .bag': (_random(tmp_path / 'r.bag'), 'not a bag'),
        'random .mcap': (_random(tmp_path / 'r.mcap'), 'not a bag'),
        'random .db3': (_random(tmp_path / 'r.db3'), 'not a bag'),
        'random other': (_random(tmp_path / 'r.dat'), 'not a bag'),
        'empty file': (_random(tmp_path / 'z.mcap', size=0), 'not a bag'),
    }
    for name in ('m', 'e'):
        (tmp_path / name).mkdir()
    cases['random metadata'] = (_random(tmp_path / 'm' / 'metadata.yaml'), 'not a bag')
    cases['folder without bag'] = (tmp_path / 'e', 'not a bag')
    good = _small_bag(tmp_path / 'good')
    cut = tmp_path / 'cut'
    shutil.copytree(good, cut)
    size = (cut / 'good.mcap').stat().st_size
    _truncate(cut / 'good.mcap', size // 2)
    cases['truncated mcap folder'] = (cut, 'truncated')
    cases['truncated mcap file'] = (cut / 'good.mcap', 'truncated')
    for mode in ('MCAP', 'SQLITE3'):
        with Writer(tmp_path / f'empty_{mode}', version=9,
                    storage_plugin=getattr(StoragePlugin, mode)):
            pass
        cases[f'empty bag {mode}'] = (tmp_path / f'empty_{mode}', 'empty bag')
    cases['no command topic'] = (_small_bag(tmp_path / 'nocmd', ('odom',)), 'no command topic')
    cases['no odometry topic'] = (_small_bag(tmp_path / 'noodom', ('cmd',)),
                                  'no odometry topic')
    if TB3.exists() and EPUCK.exists():
        tb = _copy(TB3, tmp_path / 'tb.bag')
        cases['truncated ROS 1 bag'] = (_truncate(tb, tb.stat().st_size // 2), 'truncated')
        db = _copy(EPUCK / 'results_0.db3', tmp_path / 'e.db3')
        cases['truncated sqlite3'] = (_truncate(db, db.stat().st_size // 2), 'truncated')
    return cases, good


def test_bad_inputs(tmp_path):
    cases, good = _bad_cases(tmp_path)
    assert len(cases) >= 14
    for label, (path, expect) in cases.items():
        with pytest.raises(BagError) as err:
            read_series(path)
        text = _one_line(err)
        assert expect in text, (label, text)
        assert isinstance(err.value, ValueError)
    named = [
        ({'cmd_topic': '/foo'}, "command topic '/foo' is not in the bag"),
        ({'odom_topic': 'odometry'}, "odometry topic 'odometry' is not in the bag"),
        ({'odom_topic': 'cmd_vel'}, "odometry topic '/cmd_vel' has type " + TWIST),
        ({'cmd_topic': '/odom'}, "command topic '/odom' has type " + ODOM),
        ({'start': 5.0, 'end': 1.0}, 'bad time window'),
        ({'start': 10.0}, 'bad time window'),
    ]
    for kwargs, expect in named:
        with pytest.raises(BagError) as err:
            read_series(good, **kwargs)
        assert expect in _one_line(err), kwargs


def test_writer_leaves_nothing_on_failure(tmp_path):
    target = tmp_path / 'bag'
    with pytest.raises(RuntimeError):
        with BagRecorder(target) as rec:
            rec.add_topic('/cmd_vel', TWIST)
            rec.write('/cmd_vel', DEFAULT_T0_NS, make_twist(0.1, 0.0))
            raise RuntimeError('boom')
    assert _leftovers(tmp_path) == []
    with pytest.raises(BagError) as err:
        with BagRecorder(target) as rec:
            rec.add_topic('/cmd_vel', TWIST)
            rec.write('/cmd_vel', DEFAULT_T0_NS, make_twist(float('nan'), 0.0))
    assert 'non-finite command' in _one_line(err)
    assert _leftovers(tmp_path) == []
    with pytest.raises(BagError) as err:
        with BagRecorder(target) as rec:
            rec.add_topic('/cmd_vel', TWIST)
            rec.write('/cmd_vel', DEFAULT_T0_NS, make_twist_stamped(T0, 0.1, 0.0))
    assert 'takes geometry_msgs/msg/Twist' in _one_line(err)
    with pytest.raises(BagError) as err:
        with BagRecorder(target) as rec:
            rec.write('/odom', DEFAULT_T0_NS, make_twist(0.1, 0.0))
    assert 'not added' in _one_line(err)
    with pytest.raises(BagError) as err:
        BagRecorder(tmp_path).start()
    assert 'exists' in _one_line(err)
    with pytest.raises(BagError) as err:
        write_series_bag(target, [0.0, 1.0], [0, 0], [0, 0], [0, 0], [0, 0], [0, 0],
                         [0.1, float('inf')], [0, 0])
    assert 'non-finite' in _one_line(err)
    assert _leftovers(tmp_path) == []
    # A finished bag is never overwritten.
    write_series_bag(target, [0.0], [0], [0], [0], [0], [0], [0], [0])
    with pytest.raises(BagError) as err:
        write_series_bag(target, [0.0], [0], [0], [0], [0], [0], [0], [0])
    assert 'exists' in _one_line(err)
    assert _leftovers(tmp_path) == ['bag']
