"""The sweep tool's speed on this machine: the same cases in one process and on Dask.

    python tools/bench_sweep.py [--cases 200] [--rounds 3] [--workers N] [--batch-size B]

The cases are the 4 s MVSTC circle (config/experiments/circle_mvstc.yaml) over seeds 1-200,
max |e| over [1, 4] s. Each round runs them once serially in this process (no Dask; BLAS
on one thread, as in a worker) and once on a ``LocalCluster`` of ``--workers`` processes
(default: the cores) with one thread each, in that order, alternating; the cluster is
started and its workers warmed once, before the rounds, and that time is reported apart.
Prints name=value lines:

- ``sweep_startup_s``: the cluster's start and its workers' warm-up (the kernels loaded);
- ``sweep_cases_per_s_serial``, ``sweep_cases_per_s_dask``: of the median round (by the
  ratio), the serial warm-up run excluded as well;
- ``sweep_speedup``: dask over serial in that round (the limit is the number of cores);
- ``sweep_speedup_limit``: the limit measured beside it, in the same round: the cases split
  among ``--workers`` plain processes, each running its share serially (what the machine
  gives two processes, with no Dask); ``sweep_speedup_of_limit`` the ratio of the two;
- ``sweep_overhead_per_task_ms``: what a Dask task costs beyond its cases' own run times
  (wall time × worker threads − the cases' summed times, per task), and per case; on a
  loaded machine it holds the time the workers waited for a core too;
- ``sweep_case_ms_serial``, ``sweep_case_ms_dask``: a case's own run time in each (on a
  machine with cores to spare, the same; longer on Dask when the workers wait for a core);
- ``sweep_empty_task_ms``: the wall time per task of 400 tasks that do nothing (Dask's own
  cost per task, the scheduler's round trip);
- ``sweep_rows_equal``: 1 when every round's rows on Dask equal the serial ones bit for bit.
"""

import argparse
import os
import struct
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SPEC = """
sweep:
  name: bench
  experiment: {root}/config/experiments/circle_mvstc.yaml
  seeds: {{from: 1, to: {cases}}}
  metrics:
    max_error_urad: {{of: max_abs_error, window_s: [1.0, 4.0]}}
"""


def _bits(rows):
    return [{k: struct.pack('<d', v) if isinstance(v, float) else v for k, v in row.items()
             if k != 'wall_s'} for row in sorted(rows, key=lambda row: row['case'])]


def _timed(tasks, scheduler, batch_size):
    from pos_simulation.sweep_dask import run_tasks
    rows = []
    begin = time.perf_counter()
    run_tasks(tasks, rows.extend, scheduler, batch_size)
    return time.perf_counter() - begin, rows


def _empty_task_s(client, count: int = 400) -> float:
    """Wall time per task of ``count`` tasks that do nothing, all in flight at once: Dask's
    own cost per task on this cluster [s]."""
    begin = time.perf_counter()
    client.gather(client.map(_nothing, range(count), pure=False))
    return (time.perf_counter() - begin) / count


def _nothing(index: int) -> int:
    return index


def _pid_after(pause_s: float) -> int:
    """This process's PID, after ``pause_s`` [s] (so that each process takes a task)."""
    time.sleep(pause_s)
    return os.getpid()


def _plain_processes_s(tasks, pool, workers: int) -> float:
    """Wall time of ``tasks`` split among ``workers`` plain processes (``pool``, warmed),
    each running its share serially [s]."""
    from pos_simulation.sweep_cases import run_batch
    begin = time.perf_counter()
    list(pool.map(run_batch, [tasks[i::workers] for i in range(workers)]))
    return time.perf_counter() - begin


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--cases', type=int, default=200)
    parser.add_argument('--rounds', type=int, default=3)
    parser.add_argument('--workers', type=int, default=os.cpu_count() or 1)
    parser.add_argument('--batch-size', type=int, default=None)
    args = parser.parse_args(argv)

    from concurrent.futures import ProcessPoolExecutor
    from multiprocessing import get_context
    from distributed import Client
    from pos_common.machine import machine_fingerprint
    from pos_simulation.sweep import case_tasks
    from pos_simulation.sweep_cases import warm_up
    from pos_simulation.sweep_dask import WarmKernels, default_batch_size, local_cluster
    from pos_simulation.sweep_spec import load_spec

    with tempfile.TemporaryDirectory() as directory:
        path = Path(directory) / 'bench.yaml'
        path.write_text(SPEC.format(root=ROOT, cases=args.cases))
        spec = load_spec(path)
    tasks = case_tasks(spec, machine_fingerprint())
    batch = args.batch_size or default_batch_size(len(tasks), args.workers)
    warm_up(tasks[:1])
    # spawn, not fork: this process runs Dask's threads
    pool = ProcessPoolExecutor(args.workers, mp_context=get_context('spawn'),
                               initializer=warm_up, initargs=(tasks[:1],))
    # Started and warmed: a process takes tasks only once its initializer is done, so
    # seeing every process's PID answer means each is warm.
    pids = set()
    while len(pids) < args.workers:
        pids |= set(pool.map(_pid_after, [0.2] * args.workers))
    begin = time.perf_counter()
    cluster = local_cluster(args.workers, 1)
    client = Client(cluster)
    try:
        client.register_plugin(WarmKernels(tasks[:1]))
        startup = time.perf_counter() - begin
        empty = _empty_task_s(client)
        rounds, equal = [], True
        for _ in range(args.rounds):
            serial_s, serial_rows = _timed(tasks, 'serial', batch)
            dask_s, dask_rows = _timed(tasks, client, batch)
            plain_s = _plain_processes_s(tasks, pool, args.workers)
            equal = equal and _bits(serial_rows) == _bits(dask_rows)
            busy = sum(row['wall_s'] for row in dask_rows)
            tasks_sent = -(-len(tasks) // batch)
            overhead = (dask_s * args.workers - busy) / tasks_sent
            rounds.append((serial_s / dask_s, len(tasks) / serial_s, len(tasks) / dask_s,
                           overhead, overhead * tasks_sent / len(tasks),
                           sum(row['wall_s'] for row in serial_rows) / len(tasks),
                           busy / len(tasks), serial_s / plain_s))
    finally:
        client.close()
        cluster.close()
        pool.shutdown()
    rounds.sort()
    speedup, serial_rate, dask_rate, overhead, per_case, serial_case, dask_case, limit = \
        rounds[len(rounds) // 2]
    print(f'sweep_startup_s={startup:.2f}')
    print(f'sweep_cases_per_s_serial={serial_rate:.2f}')
    print(f'sweep_cases_per_s_dask={dask_rate:.2f}')
    print(f'sweep_speedup={speedup:.3f}')
    print(f'sweep_speedup_min={rounds[0][0]:.3f}')
    print(f'sweep_speedup_max={rounds[-1][0]:.3f}')
    print(f'sweep_speedup_limit={limit:.3f}')
    print(f'sweep_speedup_of_limit={speedup / limit:.3f}')
    print(f'sweep_overhead_per_task_ms={overhead * 1e3:.1f}')
    print(f'sweep_overhead_per_case_ms={per_case * 1e3:.2f}')
    print(f'sweep_case_ms_serial={serial_case * 1e3:.1f}')
    print(f'sweep_case_ms_dask={dask_case * 1e3:.1f}')
    print(f'sweep_empty_task_ms={empty * 1e3:.2f}')
    print(f'sweep_batch_size={batch}')
    print(f'sweep_workers={args.workers}')
    print(f'sweep_rounds={len(rounds)}')
    print(f'sweep_rows_equal={int(equal)}')
    print(f'# median of {len(rounds)} paired rounds of {len(tasks)} cases; speedups: '
          + ', '.join(f'{r[0]:.3f}' for r in rounds), file=sys.stderr)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
