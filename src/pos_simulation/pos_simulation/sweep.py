"""``sweep SPEC.yaml --output DIR``: a study of many ROS-free runs, on Dask.

Reads and validates the spec (:mod:`pos_simulation.sweep_spec`) — a bad one is refused in
one line, exit status 2, before anything runs or is written — then runs every case not
already in ``DIR`` (:mod:`pos_simulation.sweep_store`: the key of a case hashes its full
configuration, the installed suite's sources and the machine fingerprint) on Dask
(:mod:`pos_simulation.sweep_dask`), with a progress bar on stderr, and writes
``DIR/results.parquet``, ``DIR/results.csv``, ``DIR/summary.md`` (each metric's median
and worst over seeds by the swept axes), ``DIR/figures/`` and ``DIR/sweep.json`` (the spec,
the machine, the counts and times).

Schedulers: none given, a ``LocalCluster`` on this machine's cores (127.0.0.1; dashboard
off unless ``--dashboard 127.0.0.1:8787``); ``--scheduler tcp://host:port`` a running
cluster, whose workers need only the suite installed (docs/sweeps.md); ``--scheduler
synchronous``, Dask's synchronous scheduler in this process; ``--scheduler serial``, no
Dask. Exit status 0 when every case has a row (``failed``, ``diverged`` and
``stopped_safely`` are rows), 1 when a case was lost.
"""

import argparse
import functools
import json
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional

from pos_common.machine import fingerprint_differences, machine_fingerprint
from pos_simulation.sweep_cases import CaseTask, run_batch
from pos_simulation.sweep_nodes import run_batch_through_nodes
from pos_simulation.sweep_dask import (Progress, WarmKernels, default_batch_size, local_cluster,
                                       run_tasks)
from pos_simulation.sweep_spec import SweepSpec, SweepSpecError, case_key, load_spec
from pos_simulation.sweep_store import (LOST, RESULTS, consolidate, finished_rows,
                                        summary_markdown, table_schema, write_part)

__all__ = ['main', 'run_sweep', 'SweepOutcome', 'case_tasks', 'SCHEDULERS']

SCHEDULERS = ('local', 'synchronous', 'serial')
"""``--scheduler`` besides a cluster's address."""


@dataclass
class SweepOutcome:
    """A finished sweep: its table, what ran and how long it took [s]."""

    table: Any
    computed: int
    skipped: int
    lost: int
    startup_s: float
    """Cluster start and the workers' warm-up (0 without a cluster)."""
    run_s: float
    """From the first case sent to the last row written."""
    figures: List[Path]


def case_tasks(spec: SweepSpec, machine: Dict[str, str],
               nodes_machine: Optional[Dict[str, str]] = None) -> List[CaseTask]:
    """Every case of ``spec`` as a task, keyed for ``machine``, the cases through the nodes
    for ``nodes_machine`` (they run where the sweep runs; default ``machine``)."""
    return [CaseTask(case.index, case_key(spec.configuration(case),
                                          nodes_machine or machine if case.through_nodes
                                          else machine),
                     spec.templates[case.experiment], case.overrides, case.seed,
                     tuple((m.name, m.of, m.axis, window)
                           for m, window in zip(spec.metrics, case.windows, strict=True)))
            for case in spec.cases]


def _worker_machine(client) -> Dict[str, str]:
    prints = list(client.run(machine_fingerprint).values())
    if not prints:
        raise RuntimeError('the cluster has no workers')
    for other in prints[1:]:
        differences = fingerprint_differences(prints[0], other)
        if differences:
            name, (one, two) = next(iter(differences.items()))
            raise RuntimeError(f'the workers differ in {name} ({one!r} and {two!r}): one kind '
                               'of machine per sweep, or the numbers mix')
    return prints[0]


def run_sweep(spec: SweepSpec, output, scheduler: Any = 'local',
              workers: Optional[int] = None, threads_per_worker: int = 1,
              processes: bool = True, dashboard: Optional[str] = None,
              batch_size: Optional[int] = None, progress: bool = True, plots: bool = True,
              function: Callable = run_batch) -> SweepOutcome:
    """Run ``spec``'s cases not yet in ``output``; write the table (see the module docstring).

    ``scheduler``: ``'local'`` (a LocalCluster of ``workers`` processes, or threads with
    ``processes=False``), ``'synchronous'``, ``'serial'``, a cluster's address or a
    ``distributed.Client`` (used as it is, left open).
    """
    output = Path(output)
    begin = time.monotonic()
    if spec.all_through_nodes:      # no cluster to start
        scheduler = 'serial'
    client, cluster = None, None
    try:
        if scheduler == 'local':
            from distributed import Client
            cluster = local_cluster(workers or os.cpu_count() or 1, threads_per_worker,
                                    processes, dashboard)
            client = Client(cluster)
        elif isinstance(scheduler, str) and scheduler not in SCHEDULERS:
            from distributed import Client
            client = Client(scheduler)
        elif not isinstance(scheduler, str):
            client = scheduler
        here = machine_fingerprint()
        machine = _worker_machine(client) if client is not None else here
        tasks = case_tasks(spec, machine, here)
        rows = finished_rows(output)
        todo = [task for task in tasks if task.key not in rows or rows[task.key]['status'] == LOST]
        cases = {case.index: case for case in spec.cases}
        on_nodes = [task for task in todo if cases[task.index].through_nodes]
        on_loop = [task for task in todo if not cases[task.index].through_nodes]
        if client is not None and on_loop:
            # One case of each base experiment: each law's kernels loaded once per worker.
            firsts = {id(task.template): task for task in reversed(on_loop)}
            client.register_plugin(WarmKernels(list(firsts.values())))
        startup = time.monotonic() - begin
        slots = (sum(client.nthreads().values()) if client is not None else 1)
        size = batch_size or spec.batch_size or default_batch_size(len(on_loop), slots)
        schema = table_schema(spec)
        bar = Progress(len(tasks), len(tasks) - len(todo), enabled=progress)

        def take(batch_rows: List[Dict[str, Any]]) -> None:
            for row in batch_rows:
                case = cases[row['case']]
                row.update(case.columns)
                row['config'] = json.dumps(spec.configuration(case), sort_keys=True)
            write_part(output, batch_rows, schema)
            rows.update({row['key']: row for row in batch_rows})
            bar.update(len(batch_rows))

        output.mkdir(parents=True, exist_ok=True)
        bar.start()
        started = time.monotonic()
        run_tasks(on_loop, take, scheduler if client is None else client, size, function)
        # One at a time on this host, each in a ROS domain of its own (sweep_nodes).
        run_tasks(on_nodes, take, 'serial', 1,
                  functools.partial(run_batch_through_nodes, directory=output / 'nodes'))
        run_s = time.monotonic() - started
        bar.close()
    finally:
        if cluster is not None:
            client.close()
            cluster.close()
    table = consolidate(output, spec, [task.key for task in tasks], rows, schema)
    lost = table.column('status').to_pylist().count(LOST)
    figures = []
    if plots:
        from pos_simulation.sweep_plots import sweep_figures
        figures = sweep_figures(table, spec.axes, [m.name for m in spec.metrics],
                                output / 'figures', spec.name)
    (output / 'summary.md').write_text(summary_markdown(
        table, spec.axes, [m.name for m in spec.metrics], spec.name))
    record = {'name': spec.name, 'spec': spec.source_text, 'machine': machine,
              'cases': len(tasks), 'computed': len(todo), 'skipped': len(tasks) - len(todo),
              'lost': lost, 'batch_size': size, 'startup_s': startup, 'run_s': run_s}
    (output / 'sweep.json').write_text(json.dumps(record, indent=1, sort_keys=True) + '\n')
    return SweepOutcome(table, len(todo), len(tasks) - len(todo), lost, startup, run_s,
                        figures)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='sweep', description=__doc__.splitlines()[0])
    parser.add_argument('spec', help='the sweep spec (YAML; docs/sweeps.md)')
    parser.add_argument('--output', required=True, help='directory of the table and figures')
    parser.add_argument('--scheduler', default='local',
                        help='local (default), synchronous, serial, or tcp://host:port')
    parser.add_argument('--workers', type=int, default=None,
                        help='local cluster: worker processes (default: the cores)')
    parser.add_argument('--threads-per-worker', type=int, default=1)
    parser.add_argument('--dashboard', default=None,
                        help='local cluster: serve the dashboard at this 127.0.0.1:<port>')
    parser.add_argument('--batch-size', type=int, default=None,
                        help='cases per Dask task (default: the spec\'s, else about eight '
                             'tasks per worker thread, at most 20 cases)')
    parser.add_argument('--no-plots', action='store_true')
    parser.add_argument('--quiet', action='store_true', help='no progress bar')
    args = parser.parse_args(argv)
    try:
        spec = load_spec(args.spec)
        output = Path(args.output)
        if output.exists() and not output.is_dir():
            raise SweepSpecError(f'--output {output}: exists and is not a directory')
        for name, value in (('--workers', args.workers), ('--batch-size', args.batch_size),
                            ('--threads-per-worker', args.threads_per_worker)):
            if value is not None and value < 1:
                raise SweepSpecError(f'{name} = {value}: expected an integer >= 1')
        if args.dashboard is not None and not args.dashboard.startswith('127.'):
            raise SweepSpecError(f'--dashboard {args.dashboard}: the dashboard binds the '
                                 'loopback only (127.0.0.1:<port>)')
    except SweepSpecError as error:
        print(f'sweep: {error}', file=sys.stderr)
        return 2
    try:
        outcome = run_sweep(spec, output, args.scheduler, args.workers,
                            args.threads_per_worker, dashboard=args.dashboard,
                            batch_size=args.batch_size, progress=not args.quiet,
                            plots=not args.no_plots)
    except (OSError, RuntimeError) as error:
        # No cluster at the address, or workers of different kinds: before any case ran.
        print(f'sweep: {args.scheduler}: {" ".join(str(error).split())}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f'sweep: interrupted; the cases done are in {output / "parts"}: the same '
              'command finishes the sweep', file=sys.stderr)
        return 130
    rate = outcome.computed / outcome.run_s if outcome.run_s > 0 else float('nan')
    print(f'sweep: {spec.name}: {len(spec.cases)} cases ({outcome.computed} run, '
          f'{outcome.skipped} already done, {outcome.lost} lost) in {outcome.run_s:.1f} s '
          f'({rate:.1f} cases/s; start-up {outcome.startup_s:.1f} s); wrote '
          f'{output / RESULTS}.parquet, .csv and {len(outcome.figures)} figures')
    return 1 if outcome.lost else 0


if __name__ == '__main__':
    raise SystemExit(main())
