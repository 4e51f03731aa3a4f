"""Deadline figures of the paced loop on this machine (docs/realtime.md), as name=value lines.

Rounds of N periods of 100 µs at real time, alternating: the empty loop (the deadline wait
and the stamps only: the machine's own limit under its current load) and the loop with the
law and the simulated stage (PID or MVSTC on the circle, paced_pid / paced_supervised); each
in blocks of 10,000 steps, one compiled call each without the GIL, the thread's timer slack
at 1 ns. Also the deadline wait's sleep alone (no spin margin) to show the wake-up lateness
the margin covers. Prints per round, then the medians over the rounds.

    python tools/bench_realtime.py [--rounds 3] [--periods 200000] [--law mvstc]
"""

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from pos_controller.laws import make_control_law
from pos_controller.parameters import PARAMETERS
from pos_plant_sim.parameters import PARAMETERS as PLANT_PARAMETERS
from pos_plant_sim.plant import plant_config
from pos_realtime.clock import DEFAULT_SPIN_NS, monotonic_ns, set_timer_slack_ns
from pos_realtime.deadline import deadline_stats
from pos_realtime.loop import paced_empty, run_paced
from pos_realtime.seam import SimulatedStage
from pos_trajectory.shapes import Ellipse

TS = 1e-4
BLOCK = 10_000


def _empty(periods, spin_ns):
    lateness = np.zeros(periods, dtype=np.int64)
    missed = np.zeros(periods, dtype=bool)
    timing = np.array([monotonic_ns() + 1_000_000, 100_000, spin_ns], dtype=np.int64)
    for start in range(0, periods, BLOCK):
        paced_empty(start, min(start + BLOCK, periods), timing, lateness, missed)
    return deadline_stats(lateness, missed)


def _loop(periods, law_name):
    values = dict(PARAMETERS.defaults(), control_law=law_name)
    law = make_control_law(values, TS)
    stage = SimulatedStage(plant_config(PLANT_PARAMETERS.defaults(), TS, 1))
    shape = Ellipse(600e-6, 600e-6, 1.0, 0.0)
    reference = np.column_stack(shape.sample(np.arange(periods + 1) * TS))
    run = run_paced(stage, law, reference, periods, pace=1.0, block_steps=BLOCK)
    return deadline_stats(run.lateness_ns, run.missed)


def _remote(periods):
    """The PID over a remote_stage process for ``periods`` of its clock: (the stage's own
    wake-up lateness, the loop's deadline statistics, the stage's late commands)."""
    from pos_realtime.remote_stage import RemoteStageClient, run_remote
    with tempfile.TemporaryDirectory() as directory:
        report = Path(directory) / 'stage.npz'
        stage = subprocess.Popen([sys.executable, '-m', 'pos_realtime.remote_stage', '--port',
                                  '0', '--link-timeout-s', '1', '--report', str(report)],
                                 stdout=subprocess.PIPE, text=True)
        try:
            port = int(stage.stdout.readline().rsplit(':', 1)[1])
            client = RemoteStageClient(('127.0.0.1', port), TS, timeout_s=5.0)
            law = make_control_law(dict(PARAMETERS.defaults(), control_law='pid'), TS)
            try:
                run = run_remote(client, law, np.zeros((periods + 1, 2)), periods)
            finally:
                client.close()
            stage.terminate()
            stage.wait(timeout=30)
            record = np.load(report)
            own = deadline_stats(record['lateness_ns'], np.zeros(int(record['steps']), bool))
            late = int(record['late'])
        finally:
            if stage.poll() is None:
                stage.kill()
                stage.wait()
            stage.stdout.close()
    stamped = run.lateness_ns != np.iinfo(np.int64).min
    return own, deadline_stats(run.lateness_ns[stamped], run.missed[stamped]), run, late


def _print(name, stats):
    print(f'{name}_p50_late_us={stats.p50_late_us:.2f}')
    print(f'{name}_p999_late_us={stats.p999_late_us:.2f}')
    print(f'{name}_max_late_us={stats.max_late_us:.1f}')
    print(f'{name}_missed_ppm={stats.missed_ppm:.1f}')
    print(f'{name}_longest_missed_run={stats.longest_missed_run}')


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--rounds', type=int, default=3)
    parser.add_argument('--periods', type=int, default=200_000)
    parser.add_argument('--law', choices=('pid', 'mvstc'), default='mvstc')
    parser.add_argument('--remote-periods', type=int, default=0)
    args = parser.parse_args()
    set_timer_slack_ns(1)
    _empty(1000, DEFAULT_SPIN_NS), _loop(1000, args.law)          # compiled before timing
    print(f'periods={args.periods}')
    print(f'rounds={args.rounds}')
    print(f'spin_ns={DEFAULT_SPIN_NS}')
    print(f'cpus={os.cpu_count()}')
    print(f'load_1min={os.getloadavg()[0]:.2f}')
    rounds = {'rt_empty': [], 'rt_loop': []}
    for round_ in range(args.rounds):
        for name, run in (('rt_empty', lambda: _empty(args.periods, DEFAULT_SPIN_NS)),
                          ('rt_loop', lambda: _loop(args.periods, args.law))):
            cpu, wall = time.process_time(), time.perf_counter()
            stats = run()
            cpu_share = (time.process_time() - cpu) / (time.perf_counter() - wall)
            rounds[name].append(stats)
            _print(f'{name}_round{round_}', stats)
            print(f'{name}_round{round_}_cpu_share={cpu_share:.2f}')
    for name, runs in rounds.items():
        for field in ('p50_late_us', 'p999_late_us', 'max_late_us', 'missed_ppm') * bool(runs):
            median = statistics.median(getattr(s, field) for s in runs)
            print(f'{name}_{field}_median={median:.2f}')
    sleep_only = _empty(min(args.periods, 20_000), 0)
    _print('sleep_only', sleep_only)
    if args.remote_periods:
        own, loop, run, late = _remote(args.remote_periods)
        _print('remote_stage_own', own)
        _print('rt_remote_read', loop)
        print(f'rt_remote_missed_ppm={1e6 * run.missed.mean():.1f}')
        print(f'rt_remote_skipped_steps={int(np.count_nonzero(np.isnan(run.u[:, 0])))}')
        print(f'rt_remote_late_commands={late}')


if __name__ == '__main__':
    main()
