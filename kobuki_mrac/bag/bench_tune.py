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
Benchmark ``kobuki_mrac tune``: ``python -m kobuki_mrac.bag.bench_tune [--rounds N] [--no-hour]``.

Writes a 10-minute 50 Hz bag (random piecewise-constant commands through :class:`KobukiBase`)
into a temporary folder and times, side by side in rounds (the best of each is kept: the
machine is shared), a bare rosbags read of it (every message read and deserialized) and
``tune`` on it without and with figures. Then a 1-hour 50 Hz bag is tuned in a process of its
own, for its time and peak resident memory, next to the same for the 10-minute bag. Each
target prints PASS or MISS; a MISS prints where the time goes (a profile of that run). Nothing
is left behind. Exit code 0 when every target passes, 1 otherwise.

Targets (:data:`TARGETS`): ``tune`` at most 2x the bare read without figures and 3x with them;
the 1-hour bag tuned (figures too) in under 60 s, with a peak memory that grows by less than a
quarter of the growth of the bag's size from the 10-minute to the 1-hour bag (the messages
are streamed, not held).
"""

import argparse
import contextlib
import cProfile
import io
import pstats
import resource
import subprocess
import sys
import tempfile
import time

import numpy as np
from rosbags.highlevel import AnyReader

from kobuki_mrac.bag.tune import main as tune_main
from kobuki_mrac.bag.writer import write_series_bag
from kobuki_mrac.core.base import BaseEffects
from kobuki_mrac.core.model import theta_set
from kobuki_mrac.core.sim import excite_open_loop

__all__ = ['main', 'make_bag', 'TARGETS']

#: The targets: ratios to the bare read, the 1-hour time [s] and memory growth [-].
TARGETS = {'ratio_no_figures': 2.0, 'ratio_figures': 3.0, 'hour_seconds': 60.0,
           'hour_memory_growth': 0.25}


def make_bag(path, duration=600.0, dt=0.02, seed=0):
    """
    Write a bag of random commands and the simulated odometry.

    Parameters
    ----------
    path : str or pathlib.Path
        Bag folder to create.
    duration : float
        [s].
    dt : float
        Odometry and command period [s].
    seed : int
        Seed.

    Returns
    -------
    pathlib.Path
        The bag.

    """
    theta = theta_set('kobuki_nominal').replace(theta1=0.4, theta3=-0.01, theta5=0.02)
    t = np.arange(int(round(duration / dt))) * dt
    od, uv, uw = excite_open_loop(theta, t, seed, BaseEffects(velocity_noise=(0.002, 0.005)))
    return write_series_bag(path, t, *od.T, uv, uw)


def _bare_read(path):
    n = 0
    with AnyReader([path]) as reader:
        for conn, _, raw in reader.messages(connections=reader.connections):
            reader.deserialize(raw, conn.msgtype)
            n += 1
    return n


def _tune(bag, out, extra):
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = tune_main([str(bag), '--out', str(out), '--overwrite', *extra])
    if rc != 0:
        raise RuntimeError(f'tune failed with exit code {rc}')
    return buf.getvalue()


def _peak_mb():
    # ru_maxrss is in kilobytes on Linux
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _bag_mb(path):
    return sum(f.stat().st_size for f in path.rglob('*') if f.is_file()) / 2 ** 20


def _verdict(ok):
    return 'PASS' if ok else 'MISS'


def _profile(func, lines=18):
    """Run ``func`` under cProfile and print the top of the cumulative times."""
    prof = cProfile.Profile()
    prof.runcall(func)
    text = io.StringIO()
    pstats.Stats(prof, stream=text).strip_dirs().sort_stats('cumulative').print_stats(lines)
    body = text.getvalue().split('\n')
    start = next((i for i, ln in enumerate(body) if ln.lstrip().startswith('ncalls')), 0)
    print('\n'.join('    ' + ln for ln in body[start:] if ln.strip()))


_CHILD = r"""
import resource, sys, time
t0 = time.perf_counter()
from kobuki_mrac.bag.tune import main
rc = main([sys.argv[1], '--out', sys.argv[2]])
print(time.perf_counter() - t0, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0)
sys.exit(rc)
"""


def _tune_in_process(bag, out):
    """Tune in a fresh interpreter: (seconds including the imports, peak RSS [MB])."""
    proc = subprocess.run([sys.executable, '-c', _CHILD, str(bag), str(out)],
                          capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise RuntimeError(f'tune of {bag} failed: {proc.stderr.strip()}')
    seconds, rss = (float(x) for x in proc.stdout.strip().splitlines()[-1].split())
    return seconds, rss


def main(argv=None):
    """
    Run the benchmark and print the numbers, PASS or MISS per target.

    Parameters
    ----------
    argv : list of str, optional
        ``--rounds N`` (default 3), ``--no-hour`` (skip the 1-hour case).

    Returns
    -------
    int
        0 when every target passes, 1 otherwise.

    """
    parser = argparse.ArgumentParser(prog='python -m kobuki_mrac.bag.bench_tune')
    parser.add_argument('--rounds', type=int, default=3)
    parser.add_argument('--no-hour', action='store_true')
    opts = parser.parse_args(argv)
    from pathlib import Path
    misses = 0
    with tempfile.TemporaryDirectory(prefix='kobuki_mrac_bench_') as tmp:
        tmp = Path(tmp)
        t0 = time.perf_counter()
        bag = make_bag(tmp / 'bag')
        t_write = time.perf_counter() - t0
        mem0 = _peak_mb()
        runs = {'bare read': lambda: _bare_read(bag),
                'tune --no-plots': lambda: _tune(bag, tmp / 'out_np', ['--no-plots']),
                'tune': lambda: _tune(bag, tmp / 'out', [])}
        best = {k: float('inf') for k in runs}
        for _ in range(max(opts.rounds, 1)):
            for label, func in runs.items():
                t0 = time.perf_counter()
                func()
                best[label] = min(best[label], time.perf_counter() - t0)
        out = _tune(bag, tmp / 'out_np', ['--no-plots'])
        theta = [ln for ln in out.splitlines() if ln.startswith('theta:')]
        n = _bare_read(bag)
        print(f'bag: 10 min at 50 Hz, {n} messages, {_bag_mb(bag):.1f} MB (written in '
              f'{t_write:.2f} s); best of {max(opts.rounds, 1)} rounds')
        t_read = best['bare read']
        print(f'bare rosbags read + deserialize: {t_read:.3f} s')
        for label, target, key in (('tune --no-plots', TARGETS['ratio_no_figures'],
                                    'ratio_no_figures'),
                                   ('tune', TARGETS['ratio_figures'], 'ratio_figures')):
            ratio = best[label] / t_read
            ok = ratio <= target
            misses += not ok
            print(f'{label}: {best[label]:.3f} s = {ratio:.2f} x the bare read (target <= '
                  f'{target:g} x): {_verdict(ok)}')
            if not ok:
                print(f'  where the time of {label} goes (cProfile, cumulative):')
                _profile(runs[label])
        print(f'peak RSS of this process: {_peak_mb():.0f} MB (after writing the bag: '
              f'{mem0:.0f} MB)')
        if theta:
            print(f'identified {theta[0]} (true 0.4, 0.25, -0.01, 1, 0.02, 1)')
        if not opts.no_hour:
            misses += _hour(tmp, bag)
    return 1 if misses else 0


def _hour(tmp, bag10):
    """Tune a 1-hour bag and the 10-minute one in fresh processes; print; return misses."""
    t0 = time.perf_counter()
    bag60 = make_bag(tmp / 'bag60', duration=3600.0)
    t_write = time.perf_counter() - t0
    s10, rss10 = _tune_in_process(bag10, tmp / 'p10')
    s60, rss60 = _tune_in_process(bag60, tmp / 'p60')
    mb10, mb60 = _bag_mb(bag10), _bag_mb(bag60)
    growth = (rss60 - rss10) / (mb60 - mb10)
    ok_t = s60 < TARGETS['hour_seconds']
    ok_m = growth < TARGETS['hour_memory_growth']
    print(f'1-hour bag: 50 Hz, {mb60:.0f} MB (written in {t_write:.1f} s)')
    print(f'  tune (figures too) in a fresh process (imports included): {s60:.2f} s (target < '
          f'{TARGETS["hour_seconds"]:g} s): {_verdict(ok_t)}; the 10-minute bag {s10:.2f} s')
    print(f'  peak RSS {rss60:.0f} MB, the 10-minute bag {rss10:.0f} MB: grows by '
          f'{rss60 - rss10:.0f} MB for {mb60 - mb10:.0f} MB more bag = {growth:.2f} (target < '
          f'{TARGETS["hour_memory_growth"]:g}): {_verdict(ok_m)}')
    if not ok_t:
        print('  where the time of the 1-hour tune goes (cProfile, cumulative):')
        _profile(lambda: _tune(bag60, tmp / 'p60', []))
    return (not ok_t) + (not ok_m)


if __name__ == '__main__':
    sys.exit(main())
