"""Running a sweep's cases on Dask: a local cluster, a real one, or the synchronous scheduler.

The cases go out in batches (one Dask task runs a batch one case after the other), so that
Dask's per-task overhead stays small against a case of about 0.1 s; no task distribution of
our own. With a ``distributed`` client, each worker warms the kernels once when it starts
(:class:`WarmKernels`, a worker plugin: a worker the nanny restarts warms again), and a
batch whose worker died under it is retried by the scheduler; a batch that kills its
workers repeatedly (``KilledWorker``) is split into its cases, and a case that still kills
its worker is a row with the ``lost`` status — never a missing row. With ``'synchronous'``
each batch is a Dask task computed by Dask's synchronous scheduler in this process; with
``'serial'``, no Dask at all (the benchmark's reference).

A local cluster binds its scheduler and workers to 127.0.0.1 (the suite's servers bind the
loopback only), with its dashboard off or on 127.0.0.1.
"""

import logging
import math
import sys
import time
from typing import Any, Callable, Dict, List, Optional, Sequence, TextIO

from distributed.diagnostics.plugin import WorkerPlugin

from pos_simulation.sweep_cases import CaseTask, pin_blas, run_batch, warm_up
from pos_simulation.sweep_store import LOST

__all__ = ['run_tasks', 'local_cluster', 'WarmKernels', 'Progress', 'batches',
           'default_batch_size']

RowsCallback = Callable[[List[Dict[str, Any]]], None]


def default_batch_size(cases: int, slots: int) -> int:
    """Cases per task: about eight tasks per worker thread (the load stays balanced to the
    end), at most 20 cases (a lost batch costs little), at least 1."""
    return max(1, min(20, cases // max(1, 8 * slots)))


def batches(tasks: Sequence[CaseTask], size: int) -> List[List[CaseTask]]:
    """``tasks`` cut into runs of ``size`` in order."""
    return [list(tasks[i:i + size]) for i in range(0, len(tasks), size)]


def local_cluster(n_workers: int, threads_per_worker: int = 1, processes: bool = True,
                  dashboard: Optional[str] = None):
    """A ``LocalCluster`` on 127.0.0.1 (its dashboard at ``dashboard``, e.g.
    '127.0.0.1:8787', or off)."""
    from distributed import LocalCluster
    if dashboard is not None and not dashboard.startswith(('127.', 'localhost')):
        raise ValueError(f'dashboard = {dashboard!r}: the dashboard binds the loopback only '
                         '(127.0.0.1:<port>)')
    import dask
    # Dask's nanny starts each worker with MALLOC_TRIM_THRESHOLD_=65536, which also fixes
    # glibc's mmap threshold: every large array of a case is then mmap'ed and faulted in
    # afresh, and a 4 s case runs 20 % slower (45.5 ms against 38 here, in plain processes
    # with and without it). The workers get glibc's defaults; the rest of the nanny's
    # environment (BLAS and OpenMP on one thread) stays.
    environ = {name: value for name, value in
               dask.config.get('distributed.nanny.pre-spawn-environ').items()
               if name != 'MALLOC_TRIM_THRESHOLD_'}
    # Worker processes talk TCP on 127.0.0.1; workers in this process (processes=False) talk
    # through memory (Dask's inproc://). The scheduler serves HTTP (health, metrics) even
    # without a dashboard: on a free port of 127.0.0.1, not on the dashboard's 8787.
    # Without a dashboard nobody reads the workers' statistical profiler (a periodic
    # callback on each worker's event loop sampling the running task every 10 ms): off,
    # about 5 % of the speed-up here. A MALLOC_TRIM_THRESHOLD_ in this process's own
    # environment still reaches the workers (it is inherited).
    settings = {'distributed.nanny.pre-spawn-environ': environ}
    if dashboard is None:
        settings['distributed.worker.profile.enabled'] = False
    with dask.config.set(settings):
        return LocalCluster(n_workers=n_workers, threads_per_worker=threads_per_worker,
                            processes=processes, host='127.0.0.1' if processes else None,
                            dashboard_address=dashboard or '127.0.0.1:0',
                            scheduler_kwargs={'dashboard': dashboard is not None},
                            silence_logs=logging.ERROR)


class WarmKernels(WorkerPlugin):
    """A worker plugin: BLAS on one thread and the kernels warmed once per worker."""

    name = 'pos-sweep-warm-kernels'

    def __init__(self, tasks: Sequence[CaseTask]):
        self.tasks = list(tasks)

    def setup(self, worker) -> None:
        warm_up(self.tasks)

    def teardown(self, worker) -> None:
        pass


def _lost_row(task: CaseTask, error: BaseException) -> Dict[str, Any]:
    row: Dict[str, Any] = {'case': task.index, 'key': task.key, 'status': LOST,
                           'error': f'{type(error).__name__}: ' + ' '.join(str(error).split()),
                           'stopped_at_s': math.nan, 'events': '', 'active': '',
                           'model_switches': 0, 'fallbacks': 0, 'wall_s': math.nan}
    row.update({name: math.nan for name, *_ in task.metrics})
    return row


def _failed_rows(batch: Sequence[CaseTask], error: BaseException) -> List[Dict[str, Any]]:
    rows = [_lost_row(task, error) for task in batch]
    for row in rows:
        row['status'] = 'failed'
    return rows


def run_tasks(tasks: Sequence[CaseTask], on_rows: RowsCallback, scheduler: Any = 'serial',
              batch_size: int = 1, function: Callable = run_batch) -> None:
    """Run ``tasks``; ``on_rows(rows)`` with each batch's rows as they come (in the order of
    completion). ``scheduler``: ``'serial'``, ``'synchronous'`` or a ``distributed.Client``.
    ``function`` runs one batch (tests give one that kills its worker)."""
    if not tasks:
        return
    groups = batches(tasks, batch_size)
    if scheduler == 'serial':
        pin_blas()
        for batch in groups:
            on_rows(function(batch))
        return
    if scheduler == 'synchronous':
        import dask
        pin_blas()
        for batch in groups:
            on_rows(dask.delayed(function, pure=False)(batch).compute(scheduler='synchronous'))
        return
    _run_distributed(scheduler, groups, on_rows, function)


def _run_distributed(client, groups: List[List[CaseTask]], on_rows: RowsCallback,
                     function: Callable) -> None:
    from distributed import KilledWorker, as_completed
    pending = {}
    for batch in groups:
        pending[client.submit(function, batch, pure=False)] = batch
    completed = as_completed(list(pending))
    for future in completed:
        batch = pending.pop(future)
        if future.status == 'finished':
            on_rows(future.result())
            continue
        error = future.exception()
        if isinstance(error, KilledWorker) and len(batch) > 1:
            for task in batch:        # find the case that kills its worker: one per task
                single = client.submit(function, [task], pure=False)
                pending[single] = [task]
                completed.add(single)
        elif isinstance(error, KilledWorker):
            on_rows([_lost_row(batch[0], error)])
        else:
            on_rows(_failed_rows(batch, error))
        future.release()


class Progress:
    """A progress bar on a stream: cases done / total, the rate and the time left.

    On a terminal it redraws one line; elsewhere it prints a line every ``every_s`` [s].
    The rate counts from the first case's start (``start()``), not from the start-up.
    """

    def __init__(self, total: int, skipped: int = 0, stream: TextIO = sys.stderr,
                 every_s: float = 10.0, enabled: bool = True):
        self.total, self.done, self.stream, self.every_s = total, skipped, stream, every_s
        self.skipped, self.enabled = skipped, enabled
        self.begin = self.last = time.monotonic()
        self.tty = bool(getattr(stream, 'isatty', lambda: False)())

    def start(self) -> None:
        self.begin = self.last = time.monotonic()

    def rate(self) -> float:
        """Cases per second since ``start()``."""
        elapsed = time.monotonic() - self.begin
        return (self.done - self.skipped) / elapsed if elapsed > 0 else math.nan

    def line(self) -> str:
        rate = self.rate()
        left = (self.total - self.done) / rate if rate > 0 else math.nan
        width = 30
        filled = int(width * self.done / self.total) if self.total else width
        left_text = f'{left:.0f} s left' if math.isfinite(left) else '... left'
        return (f'[{"#" * filled}{"." * (width - filled)}] {self.done}/{self.total} cases  '
                f'{rate:.1f} cases/s  {left_text}')

    def update(self, count: int) -> None:
        self.done += count
        if not self.enabled:
            return
        now = time.monotonic()
        if self.tty:
            self.stream.write('\r' + self.line())
            self.stream.flush()
        elif now - self.last >= self.every_s or self.done == self.total:
            print(self.line(), file=self.stream, flush=True)
            self.last = now

    def close(self) -> None:
        if self.enabled and self.tty:
            self.stream.write('\n')
            self.stream.flush()

