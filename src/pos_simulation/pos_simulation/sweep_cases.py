"""The sweep's case runner: one case of a spec on the ROS-free loop, as a row (ROS-free).

A case runs :func:`pos_simulation.simulation.run_experiment` — the nodes' arithmetic bit
for bit — on its experiment with every node parameter given (no params file read), and its
metrics come from :func:`pos_analysis.metrics.tracking_error_stats`, as a recording's
summary's do. Nothing here depends on where the case runs: a row is a function of the case
and the machine's kind alone. A case that raises is a row with its error (``failed``); one
whose tilt leaves the finite numbers is ``diverged``; one the safety step stopped is
``stopped_safely`` (its metrics NaN, as the report's sweeps count them).

BLAS is pinned to one thread in the process that runs cases (threadpoolctl): Dask's nanny
does that for its workers through the environment, but not for the client that runs cases
itself (the synchronous scheduler, the serial runs), and two cases on two threads of one
worker must not share a BLAS pool either.
"""

import math
import threading
import time
from dataclasses import dataclass, replace
from typing import Any, Dict, List, Sequence, Tuple

import numpy as np

from pos_analysis.metrics import step_responses, tracking_error_stats
from pos_simulation.experiment import ExperimentConfig
from pos_simulation.simulation import run_experiment

__all__ = ['CaseTask', 'run_case', 'run_batch', 'pin_blas', 'warm_up', 'case_row', 'figure',
           'metric_value', 'settling_time_ms']

_PINNED = threading.Lock()
_pinned = [False]


@dataclass(frozen=True)
class CaseTask:
    """What a worker needs for one case: its template, overrides, seed and metrics."""

    index: int
    key: str
    template: ExperimentConfig
    overrides: Dict[str, Dict[str, Any]]
    seed: int
    metrics: Tuple[Tuple[str, str, str, Tuple[float, float]], ...]
    """(name, of, axis, window [s]) of each metric."""

    def config(self) -> ExperimentConfig:
        """The experiment this case runs."""
        nodes = dict(self.template.nodes)
        for role, values in self.overrides.items():
            nodes[role] = replace(nodes[role], parameters={**nodes[role].parameters,
                                                           **values})
        return replace(self.template, seed=self.seed, nodes=nodes)


def pin_blas() -> None:
    """Limit BLAS (OpenBLAS, MKL) to one thread in this process, once."""
    with _PINNED:
        if not _pinned[0]:
            from threadpoolctl import threadpool_limits
            threadpool_limits(limits=1, user_api='blas')
            _pinned[0] = True


def _one_line(error: BaseException) -> str:
    text = ' '.join(str(error).split()) or '(no message)'
    return f'{type(error).__name__}: {text}'


def figure(stats, of: str, axis: str) -> float:
    """One metric of :func:`~pos_analysis.metrics.tracking_error_stats`' result [µrad]."""
    field = 'max_abs_urad' if of == 'max_abs_error' else 'rms_urad'
    values = [getattr(stats[name], field) for name in (('x', 'y') if axis == 'both'
                                                       else (axis,))]
    return float(max(values))


def metric_value(data, of: str, axis: str, window: Tuple[float, float]) -> float:
    """One metric (``sweep_spec.METRIC_KINDS``) of a run's data (:class:`~pos_analysis.
    run_data.RunData`: from memory or read from a recording) over ``window`` [s]: µrad, or ms
    for ``settling_time_ms``."""
    if of == 'settling_time_ms':
        return settling_time_ms(data, axis, window)
    return figure(tracking_error_stats(data.steps, data.truth_rad, data.reference_rad,
                                       data.sample_period_s, window), of, axis)


def settling_time_ms(data, axis: str, window: Tuple[float, float]) -> float:
    """The longest settling time [ms] of the reference steps (:func:`pos_analysis.metrics.
    step_responses`: |e| within 3 % of the step for good) that start in ``window`` [s] on
    ``axis`` (``both``: either axis), the record cut at the window's end: ``inf`` when one
    does not settle by then, NaN when no step starts in the window."""
    first, end = (int(round(t / data.sample_period_s)) for t in window)
    steps = step_responses(data.reference_rad[:end], data.truth_rad[:end],
                           data.sample_period_s)
    times = [s.settling_time_s for s in steps if not s.back_to_start
             and axis in ('both', s.axis) and s.time_s >= first * data.sample_period_s]
    if not times:
        return math.nan
    return math.inf if any(math.isnan(t) for t in times) else 1e3 * max(times)


def case_row(task: CaseTask) -> Dict[str, Any]:
    """The row of ``task`` before it runs: status ok, no events, its metrics NaN."""
    row: Dict[str, Any] = {'case': task.index, 'key': task.key, 'status': 'ok', 'error': '',
                           'stopped_at_s': math.nan, 'events': '', 'active': '',
                           'model_switches': 0, 'fallbacks': 0}
    row.update({name: math.nan for name, *_ in task.metrics})
    return row


def run_case(task: CaseTask) -> Dict[str, Any]:
    """The row of one case: its metrics [µrad], status, error, events and wall time [s]."""
    begin = time.perf_counter()
    row = case_row(task)
    try:
        run = run_experiment(task.config())
        codes = [code for code, _ in run.law.take_events()]
        row['active'] = str(getattr(run.law, 'active', 'pid'))
        row['model_switches'] = codes.count('model_switch')
        row['fallbacks'] = codes.count('estimator_fallback')
        if run.trip is not None:
            codes.append('safety_stop')
            row['status'], row['stopped_at_s'] = 'stopped_safely', float(run.trip.time_s)
        else:
            data = run.data
            for name, of, axis, window in task.metrics:
                row[name] = metric_value(data, of, axis, window)
            if not np.isfinite(data.truth_rad).all():
                row['status'] = 'diverged'
        row['events'] = ','.join(codes)
    except Exception as error:   # a case that fails is a row, never a lost sweep
        row['status'], row['error'] = 'failed', _one_line(error)
    row['wall_s'] = time.perf_counter() - begin
    return row


def run_batch(tasks: Sequence[CaseTask]) -> List[Dict[str, Any]]:
    """The rows of ``tasks``, one after the other, BLAS on one thread (one Dask task)."""
    pin_blas()
    return [run_case(task) for task in tasks]


def warm_up(tasks: Sequence[CaseTask], duration_s: float = 0.01) -> None:
    """Load (or compile) the kernels ``tasks`` use: each distinct law's loop run once on
    ``duration_s`` [s] of its case, so that a sweep's rates exclude the start-up."""
    pin_blas()
    seen = set()
    for task in tasks:
        values = {**task.template.nodes['controller'].parameters,
                  **task.overrides.get('controller', {})}
        law = (values.get('control_law'), values.get('switchable'), task.template.switchable)
        if law in seen:
            continue
        seen.add(law)
        short = replace(task, template=replace(task.template, duration_s=duration_s),
                        metrics=())
        run_case(short)
